"""Every geotri:* algorithm through processing.run in a headless QGIS.

Each triangulation read back is checked against an oracle: the Euler count
(n + 2h - 2 for a polygon, 2n - 2 - hull for points), areas against shapely,
scipy's Delaunay for unique point sets, a plane for interpolation.
"""
import math

import numpy as np
import pytest
import shapely

pytestmark = pytest.mark.usefixtures("qgis_app")


# --- helpers ------------------------------------------------------------------

def memory_layer(kind, crs, wkts, fields=(), values=()):
    """A memory layer from WKT strings (None: a feature with no geometry)."""
    from qgis.core import QgsFeature, QgsGeometry, QgsVectorLayer
    spec = "&".join([f"crs={crs}"] + [f"field={name}:{t}" for name, t in fields])
    layer = QgsVectorLayer(f"{kind}?{spec}", "layer", "memory")
    feats = []
    for i, wkt in enumerate(wkts):
        f = QgsFeature(layer.fields())
        if wkt is not None:
            f.setGeometry(QgsGeometry.fromWkt(wkt))
        if values:
            f.setAttributes(list(values[i]))
        feats.append(f)
    ok, _ = layer.dataProvider().addFeatures(feats)
    assert ok and layer.featureCount() == len(wkts)
    return layer


def shapes(layer):
    """(shapely geometries, attribute dicts) of every feature of a layer."""
    geoms, attrs = [], []
    for f in layer.getFeatures():
        geoms.append(shapely.from_wkb(bytes(f.geometry().asWkb())))
        attrs.append(dict(zip(f.fields().names(), f.attributes())))
    return np.array(geoms, dtype=object), attrs


def run(alg, params, feedback=None):
    import processing
    from qgis.core import QgsProcessingContext, QgsProcessingFeedback
    context = QgsProcessingContext()
    return processing.run(f"geotri:{alg}", params, feedback=feedback or QgsProcessingFeedback(),
                          context=context)


def corner_xy(triangles):
    """(m, 3, 2) corner coordinates of triangle polygons."""
    return np.array([shapely.get_coordinates(t)[:3] for t in triangles])


def assert_triangulates(triangles, domain, rtol=1e-9):
    """Triangles are counter-clockwise, do not overlap and exactly cover the domain."""
    areas = shapely.area(triangles)
    assert (areas > 0).all()
    assert math.fsum(areas.tolist()) == pytest.approx(domain.area, rel=rtol)
    union = shapely.union_all(triangles)
    assert union.symmetric_difference(domain).area <= rtol * domain.area
    c = corner_xy(triangles)
    signed = ((c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1])
              - (c[:, 1, 1] - c[:, 0, 1]) * (c[:, 2, 0] - c[:, 0, 0]))
    assert (signed > 0).all(), "triangles must be counter-clockwise"


def random_points(n, seed=0, lon=7.0, lat=50.0, span=0.5):
    rng = np.random.default_rng(seed)
    xy = np.column_stack([lon + span * rng.random(n), lat + span * rng.random(n)])
    z = 100 + 50 * rng.random(n)
    return xy, z


def point_layer(xy, z=None, crs="EPSG:4326", field=False):
    if z is not None and not field:
        wkts = [f"POINT Z ({x!r} {y!r} {h!r})" for (x, y), h in zip(xy, z)]
        return memory_layer("PointZ", crs, wkts)
    wkts = [f"POINT ({x!r} {y!r})" for x, y in xy]
    if z is None:
        return memory_layer("Point", crs, wkts)
    return memory_layer("Point", crs, wkts, [("h", "double")], [(float(h),) for h in z])


# --- provider -----------------------------------------------------------------

def test_provider_lists_every_algorithm_with_help():
    from qgis.core import QgsApplication
    provider = QgsApplication.processingRegistry().providerById("geotri")
    assert provider is not None and provider.name() == "geotri"
    assert not provider.icon().isNull()
    ids = sorted(a.id() for a in provider.algorithms())
    assert ids == ["geotri:buildtin", "geotri:constraineddelaunay", "geotri:cutfill",
                   "geotri:delaunay", "geotri:drape", "geotri:surfaceinformation",
                   "geotri:tininterpolation", "geotri:triangulatepolygons"]
    for alg in provider.algorithms():
        help_text = alg.shortHelpString()
        for p in alg.parameterDefinitions():
            assert f"<b>{p.name()}</b>" in help_text, f"{alg.id()}: {p.name()} not explained"


def test_plugin_class_factory_registers_and_unloads():
    from qgis.core import QgsApplication
    import geotri_processing
    registry = QgsApplication.processingRegistry()
    provider = registry.providerById("geotri")
    registry.removeProvider(provider)        # the session's provider: re-added below
    plugin = geotri_processing.classFactory(None)
    plugin.initProcessing()
    assert registry.providerById("geotri") is plugin.provider
    plugin.unload()
    assert registry.providerById("geotri") is None
    from geotri_processing.provider import GeotriProvider
    again = GeotriProvider()
    assert registry.addProvider(again)
    test_plugin_class_factory_registers_and_unloads.keep = again   # keep it alive


# --- delaunay -----------------------------------------------------------------

def test_delaunay_geographic_points_go_to_utm_and_match_scipy(tmp_path, recording_feedback):
    from qgis.core import QgsVectorLayer, QgsWkbTypes
    from scipy.spatial import Delaunay
    xy, z = random_points(300)
    layer = point_layer(xy, z)
    fb = recording_feedback()
    res = run("delaunay", {"INPUT": layer, "OUTPUT": str(tmp_path / "d.gpkg")}, fb)
    out = QgsVectorLayer(res["OUTPUT"], "d", "ogr")
    assert out.isValid() and out.crs().authid() == "EPSG:32632"
    assert out.wkbType() == QgsWkbTypes.PolygonZ
    assert out.featureCount() == res["TRIANGLES"]
    tris, attrs = shapes(out)
    # Oracle: scipy's Delaunay of the same (projected) vertices; random points
    # have a unique Delaunay triangulation.
    corners = corner_xy(tris)
    verts, index = np.unique(corners.reshape(-1, 2), axis=0, return_inverse=True)
    assert len(verts) == 300 == res["VERTICES"]
    ours = {tuple(sorted(t)) for t in index.reshape(-1, 3).tolist()}
    ref = {tuple(sorted(t)) for t in Delaunay(verts).simplices.tolist()}
    assert ours == ref
    assert_triangulates(tris, shapely.MultiPoint(verts).convex_hull)
    # Z and the source feature id of each corner survive (memory fids are 1-based).
    zc = np.array([shapely.get_coordinates(t, include_z=True)[:3, 2] for t in tris])
    fids = np.array([[a["fid_a"], a["fid_b"], a["fid_c"]] for a in attrs])
    assert np.array_equal(zc, z[fids - 1])
    assert fb.values and fb.values[-1] == pytest.approx(100)
    assert all(b >= a for a, b in zip(fb.values, fb.values[1:]))


def test_delaunay_z_field_and_working_crs():
    xy, z = random_points(50, seed=1)
    layer = point_layer(xy, z, field=True)
    res = run("delaunay", {"INPUT": layer, "Z_FIELD": "h", "WORKING_CRS": "EPSG:3035",
                           "OUTPUT": "memory:"})
    out = res["OUTPUT"]
    assert out.crs().authid() == "EPSG:3035"
    tris, _ = shapes(out)
    zs = np.unique(np.concatenate([shapely.get_coordinates(t, include_z=True)[:, 2]
                                   for t in tris]))
    assert np.array_equal(zs, np.unique(z))


def test_delaunay_bad_input_says_why():
    from qgis.core import QgsProcessingException
    layer = point_layer(np.array([[0.0, 0.0], [1.0, 1.0]]), crs="EPSG:3857")
    with pytest.raises(QgsProcessingException, match="at least 3"):
        run("delaunay", {"INPUT": layer, "OUTPUT": "memory:"})
    collinear = point_layer(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), crs="EPSG:3857")
    with pytest.raises(QgsProcessingException, match="collinear"):
        run("delaunay", {"INPUT": collinear, "OUTPUT": "memory:"})
    xy, _ = random_points(10)
    with pytest.raises(QgsProcessingException, match="geographic"):
        run("delaunay", {"INPUT": point_layer(xy), "WORKING_CRS": "EPSG:4326",
                         "OUTPUT": "memory:"})


def test_null_geometries_are_skipped_and_named(recording_feedback):
    wkts = ["POINT (0 0)", None, "POINT (10 0)", "POINT (0 10)", "POINT (10 10)"]
    layer = memory_layer("Point", "EPSG:3857", wkts)
    fb = recording_feedback()
    res = run("delaunay", {"INPUT": layer, "OUTPUT": "memory:"}, fb)
    assert res["TRIANGLES"] == 2
    assert any("ids 2" in w for w in fb.warnings), fb.warnings


def test_cancel_before_and_during_a_run(recording_feedback):
    from qgis.core import QgsProcessingException
    xy, z = random_points(2000, seed=3)
    layer = point_layer(xy, z)
    fb = recording_feedback()
    fb.cancel()
    with pytest.raises(QgsProcessingException, match="Canceled"):
        run("delaunay", {"INPUT": layer, "OUTPUT": "memory:"}, fb)
    fb = recording_feedback(cancel_when=lambda value: len(fb.values) >= 2)
    with pytest.raises(QgsProcessingException, match="Canceled"):
        run("buildtin", {"INPUT": layer, "OUTPUT": "memory:"}, fb)


# --- constrained Delaunay -----------------------------------------------------

SQUARE_WITH_HOLE = "POLYGON ((0 0, 100 0, 100 100, 0 100, 0 0), (40 40, 60 40, 60 60, 40 60, 40 40))"
TRIANGLE = "POLYGON ((200 0, 300 0, 250 80, 200 0))"


def test_constrained_delaunay_polygons_with_holes():
    layer = memory_layer("Polygon", "EPSG:3857", [SQUARE_WITH_HOLE, TRIANGLE])
    res = run("constraineddelaunay", {"INPUT": layer, "OUTPUT": "memory:"})
    out = res["OUTPUT"]
    assert out.crs().authid() == "EPSG:3857"
    tris, attrs = shapes(out)
    region = np.array([a["region_fid"] for a in attrs])
    # n + 2h - 2 per polygon: 8 vertices and 1 hole, then 3 vertices.
    assert (region == 1).sum() == 8 and (region == 2).sum() == 1
    assert_triangulates(tris[region == 1], shapely.from_wkt(SQUARE_WITH_HOLE))
    assert_triangulates(tris[region == 2], shapely.from_wkt(TRIANGLE))


def test_constrained_delaunay_keeps_breaklines_as_edges():
    poly = memory_layer("Polygon", "EPSG:3857", [SQUARE_WITH_HOLE])
    lines = memory_layer("LineString", "EPSG:3857",
                         ["LINESTRING (5 5, 30 20, 95 10)", "LINESTRING (5 95, 95 70)"])
    res = run("constraineddelaunay", {"INPUT": poly, "BREAKLINES": [lines],
                                      "OUTPUT": "memory:"})
    tris, _ = shapes(res["OUTPUT"])
    assert_triangulates(tris, shapely.from_wkt(SQUARE_WITH_HOLE))
    edges = shapely.union_all(shapely.boundary(tris))
    for line in shapes(lines)[0]:
        assert line.difference(edges.buffer(1e-9)).length == 0


def test_constrained_delaunay_refinement_options():
    """MIN_ANGLE/MAX_AREA reach geotri.triangulate: the bounds hold in the output."""
    layer = memory_layer("Polygon", "EPSG:3857", [SQUARE_WITH_HOLE])
    params = {"INPUT": layer, "MIN_ANGLE": 25, "MAX_AREA": 200, "OUTPUT": "memory:"}
    tris, attrs = shapes(run("constraineddelaunay", params)["OUTPUT"])
    assert_triangulates(tris, shapely.from_wkt(SQUARE_WITH_HOLE))
    assert min(a["min_angle"] for a in attrs) >= 25 - 1e-9
    assert max(a["area"] for a in attrs) <= 200 * (1 + 1e-9)


# --- TIN ------------------------------------------------------------------------

def plane(x, y):
    return 5.0 + 0.02 * x - 0.01 * y


def plane_points(n, seed=0):
    """Points on a plane in EPSG:32632 (so linear interpolation must be exact),
    with the corners of their 1 km square so that boundaries inside it are inside
    the data (outside, geotri extends z from the nearest vertex)."""
    rng = np.random.default_rng(seed)
    corners = np.array([[0.0, 0.0], [1000, 0], [1000, 1000], [0, 1000]])
    xy = np.concatenate([corners, 1000 * rng.random((n - 4, 2))]) + [400_000, 5_500_000]
    return xy, plane(xy[:, 0], xy[:, 1])


def test_buildtin_all_outputs(tmp_path, recording_feedback):
    from qgis.core import QgsMeshLayer, QgsRasterLayer, QgsVectorLayer, QgsWkbTypes
    xy, z = plane_points(400)
    points = point_layer(xy, z, crs="EPSG:32632", field=True)
    x0, y0 = 400_000, 5_500_000
    ridge = f"LINESTRING Z ({x0 + 100} {y0 + 100} {plane(x0 + 100, y0 + 100)}, " \
            f"{x0 + 900} {y0 + 900} {plane(x0 + 900, y0 + 900)})"
    hard = memory_layer("LineStringZ", "EPSG:32632", [ridge])
    soft = memory_layer("LineString", "EPSG:32632",
                        [f"LINESTRING ({x0 + 100} {y0 + 900}, {x0 + 900} {y0 + 100})"])
    boundary_wkt = (f"POLYGON (({x0 + 50} {y0 + 50}, {x0 + 950} {y0 + 50}, {x0 + 950} {y0 + 950}, "
                    f"{x0 + 50} {y0 + 950}, {x0 + 50} {y0 + 50}))")
    hole_wkt = (f"POLYGON (({x0 + 600} {y0 + 200}, {x0 + 700} {y0 + 200}, {x0 + 700} {y0 + 300}, "
                f"{x0 + 600} {y0 + 300}, {x0 + 600} {y0 + 200}))")
    boundary = memory_layer("Polygon", "EPSG:32632", [boundary_wkt])
    holes = memory_layer("Polygon", "EPSG:32632", [hole_wkt])
    fb = recording_feedback()
    res = run("buildtin", {
        "INPUT": points, "Z_FIELD": "h", "BREAKLINES": [hard], "SOFT_BREAKLINES": [soft],
        "BOUNDARY": boundary, "HOLES": [holes], "CROSSING_Z": 2,
        "OUTPUT": str(tmp_path / "tin.gpkg"), "EDGES": str(tmp_path / "edges.gpkg"),
        "NODES": str(tmp_path / "nodes.gpkg"), "MESH": str(tmp_path / "tin.2dm"),
        "RASTER": str(tmp_path / "dem.tif"), "CELL_SIZE": 50,
        "CONTOURS": str(tmp_path / "contours.gpkg"), "CONTOUR_INTERVAL": 2}, fb)
    tin = QgsVectorLayer(res["OUTPUT"], "tin", "ogr")
    assert tin.crs().authid() == "EPSG:32632" and tin.wkbType() == QgsWkbTypes.PolygonZ
    assert tin.featureCount() == res["TRIANGLES"]
    tris, attrs = shapes(tin)
    domain = shapely.from_wkt(boundary_wkt).difference(shapely.from_wkt(hole_wkt))
    assert_triangulates(tris, domain)
    # Every vertex lies on the plane (points, and the ridge which is on it too).
    xyz = np.concatenate([shapely.get_coordinates(t, include_z=True) for t in tris])
    assert np.allclose(xyz[:, 2], plane(xyz[:, 0], xyz[:, 1]), rtol=0, atol=1e-9)
    assert {"fid_a", "slope", "aspect", "area", "min_angle"} <= set(attrs[0])
    slope = math.degrees(math.atan(math.hypot(0.02, 0.01)))
    assert np.allclose([a["slope"] for a in attrs], slope, rtol=1e-6)
    # Edges: both breaklines are chains of edges of their kind.
    edges, eattrs = shapes(QgsVectorLayer(res["EDGES"], "e", "ogr"))
    kinds = np.array([a["kind"] for a in eattrs])
    for kind, wkt in (("breakline", ridge), ("soft breakline", None)):
        chain = shapely.union_all(edges[kinds == kind])
        line = shapely.from_wkt(wkt) if wkt else shapes(soft)[0][0]
        assert chain.length > 0
        assert line.intersection(domain).difference(chain.buffer(1e-6)).length < 1e-6
    assert (kinds == "boundary").any()
    nodes = QgsVectorLayer(res["NODES"], "n", "ogr")
    assert nodes.featureCount() == res["VERTICES"] and nodes.wkbType() == QgsWkbTypes.PointZ
    mesh = QgsMeshLayer(res["MESH"], "m", "mdal")
    assert mesh.isValid()
    assert mesh.dataProvider().vertexCount() == res["VERTICES"]
    assert mesh.dataProvider().faceCount() == res["TRIANGLES"]
    raster = QgsRasterLayer(res["RASTER"], "r")
    assert raster.isValid() and raster.crs().authid() == "EPSG:32632"
    check_plane_raster(res["RASTER"], domain)
    contours, cattrs = shapes(QgsVectorLayer(res["CONTOURS"], "c", "ogr"))
    assert len(contours) > 0
    for line, a in zip(contours, cattrs):
        c = shapely.get_coordinates(line, include_z=True)
        assert np.allclose(c[:, 2], a["level"])
        assert np.allclose(plane(c[:, 0], c[:, 1]), a["level"], rtol=0, atol=1e-6)
    assert fb.values[-1] == pytest.approx(100)


def check_plane_raster(path, domain):
    """Cells whose centre is inside the domain carry the plane's value; none outside."""
    from osgeo import gdal
    ds = gdal.Open(path)
    band = ds.GetRasterBand(1)
    values = band.ReadAsArray().astype(np.float64)
    nodata = band.GetNoDataValue()
    x0, cell, _, y0, _, _ = ds.GetGeoTransform()
    rows, cols = values.shape
    cx, cy = np.meshgrid(x0 + (np.arange(cols) + 0.5) * cell, y0 - (np.arange(rows) + 0.5) * cell)
    inside = shapely.contains_xy(domain, cx, cy)
    assert inside.any()
    assert np.allclose(values[inside], plane(cx, cy)[inside], rtol=1e-6, atol=0)   # float32
    outside = ~shapely.intersects_xy(domain, cx, cy)
    assert (values[outside] == nodata).all()


def test_buildtin_needs_z():
    from qgis.core import QgsProcessingException
    xy, _ = plane_points(10)
    layer = point_layer(xy, crs="EPSG:32632")
    with pytest.raises(QgsProcessingException, match="no Z"):
        run("buildtin", {"INPUT": layer, "OUTPUT": "memory:"})
    with pytest.raises(QgsProcessingException, match="no field"):
        run("buildtin", {"INPUT": layer, "Z_FIELD": "nope", "OUTPUT": "memory:"})


def test_buildtin_crossing_error_rule():
    from qgis.core import QgsProcessingException
    xy, z = plane_points(30)
    points = point_layer(xy, z, crs="EPSG:32632")
    x0, y0 = 400_000, 5_500_000
    lines = memory_layer("LineStringZ", "EPSG:32632", [
        f"LINESTRING Z ({x0 + 100} {y0 + 500} 10, {x0 + 900} {y0 + 500} 10)",
        f"LINESTRING Z ({x0 + 500} {y0 + 100} 30, {x0 + 500} {y0 + 900} 30)"])
    with pytest.raises(QgsProcessingException, match="different z"):
        run("buildtin", {"INPUT": points, "BREAKLINES": [lines], "CROSSING_Z": 5,
                         "OUTPUT": "memory:"})
    res = run("buildtin", {"INPUT": points, "BREAKLINES": [lines], "CROSSING_Z": 1,
                           "OUTPUT": "memory:"})
    assert res["CROSSINGS"] == 1
    tris, _ = shapes(res["OUTPUT"])
    xyz = np.concatenate([shapely.get_coordinates(t, include_z=True) for t in tris])
    at = (xyz[:, 0] == x0 + 500) & (xyz[:, 1] == y0 + 500)
    assert at.any() and (xyz[at, 2] == 30).all()          # "max"


def test_tininterpolation_reproduces_a_plane(tmp_path):
    from qgis.core import QgsRasterLayer
    xy, z = plane_points(300, seed=5)
    layer = point_layer(xy, z, crs="EPSG:32632")
    x0, y0 = 400_000, 5_500_000
    res = run("tininterpolation", {"INPUT": layer, "CELL_SIZE": 25,
                                   "EXTENT": f"{x0 + 200},{x0 + 800},{y0 + 200},{y0 + 700} "
                                             "[EPSG:32632]",
                                   "OUTPUT": str(tmp_path / "i.tif")})
    raster = QgsRasterLayer(res["OUTPUT"], "r")
    assert raster.isValid() and (raster.width(), raster.height()) == (24, 20)
    hull = shapely.MultiPoint(xy).convex_hull
    check_plane_raster(res["OUTPUT"], hull)


@pytest.mark.parametrize("method", [1, 2])
def test_tininterpolation_methods(tmp_path, method):
    """METHOD 1 (natural) and 2 (cubic): the cells are the library's values,
    a plane is kept, and a hard breakline's far side is not used."""
    from osgeo import gdal
    from geotri.tin import build_tin
    xy, z = plane_points(300, seed=6)
    layer = point_layer(xy, z, crs="EPSG:32632")
    x0, y0 = 400_000, 5_500_000
    extent = f"{x0},{x0 + 1000},{y0},{y0 + 1000} [EPSG:32632]"
    res = run("tininterpolation", {"INPUT": layer, "CELL_SIZE": 25, "METHOD": method,
                                   "EXTENT": extent, "OUTPUT": str(tmp_path / "m.tif")})
    check_plane_raster(res["OUTPUT"], shapely.MultiPoint(xy).convex_hull)
    # A curved surface with a hard breakline: exactly the library's raster.
    bumpy = z + 30 * np.sin((xy[:, 0] - x0) / 90)
    line = [(x0 + 500, y0 - 10, 50.0), (x0 + 500, y0 + 1010, 80.0)]
    lines = memory_layer("LineStringZ", "EPSG:32632",
                         ["LINESTRING Z (" + ", ".join(f"{x} {y} {h}" for x, y, h in line) + ")"])
    res = run("tininterpolation", {"INPUT": point_layer(xy, bumpy, crs="EPSG:32632"),
                                   "BREAKLINES": [lines], "CELL_SIZE": 25, "METHOD": method,
                                   "EXTENT": extent, "OUTPUT": str(tmp_path / "b.tif")})
    ds = gdal.Open(res["OUTPUT"])          # kept: its band dies with it
    values = ds.GetRasterBand(1).ReadAsArray()
    tin = build_tin(np.column_stack([xy, bumpy]), breaklines=[shapely.LineString(line)]).validate()
    name = ["linear", "natural", "cubic"][method]
    expected = tin.to_raster(25.0, (x0, y0, x0 + 1000, y0 + 1000), method=name).values
    expected = np.where(np.isnan(expected), -9999, expected).astype(np.float32)
    assert np.array_equal(values, expected)
    linear = tin.to_raster(25.0, (x0, y0, x0 + 1000, y0 + 1000)).values.astype(np.float32)
    assert not np.array_equal(values, np.where(np.isnan(linear), -9999, linear))


def test_tininterpolation_bad_cell_size():
    from qgis.core import QgsProcessingException
    xy, z = plane_points(10)
    with pytest.raises(QgsProcessingException, match="CELL_SIZE"):
        run("tininterpolation", {"INPUT": point_layer(xy, z, crs="EPSG:32632"),
                                 "CELL_SIZE": 0, "OUTPUT": "/tmp/never.tif"})


# --- polygon algorithms -----------------------------------------------------------

MULTI = "MULTIPOLYGON (((0 0, 10 0, 10 10, 5 4, 0 10, 0 0)), ((20 0, 30 0, 30 10, 20 10, 20 0)))"


@pytest.mark.parametrize("method", [0, 1, 3, 4, 5])
def test_triangulatepolygons_counts_and_areas(method):
    layer = memory_layer("Polygon", "EPSG:3857", [MULTI, SQUARE_WITH_HOLE])
    if method == 3:        # minimum weight takes no holes
        layer = memory_layer("Polygon", "EPSG:3857", [MULTI])
    res = run("triangulatepolygons", {"INPUT": layer, "METHOD": method, "OUTPUT": "memory:"})
    tris, attrs = shapes(res["OUTPUT"])
    key = np.array([(a["src_fid"], a["part"]) for a in attrs])
    expected = {(1, 0): (5, shapely.from_wkt(MULTI).geoms[0]),
                (1, 1): (4, shapely.from_wkt(MULTI).geoms[1]),
                (2, 0): (8, shapely.from_wkt(SQUARE_WITH_HOLE))}
    seen = {tuple(k) for k in key.tolist()}
    assert seen == set(expected) - ({(2, 0)} if method == 3 else set())
    for k in seen:
        n_vertices, poly = expected[k]
        mine = tris[(key == k).all(axis=1)]
        assert len(mine) == n_vertices + 2 * len(poly.interiors) - 2   # n + 2h - 2
        assert_triangulates(mine, poly)


# A valid OGC polygon whose hole touches the exterior's corner and another hole.
TOUCHING = ("POLYGON ((0 0, 8 0, 8 8, 0 8, 0 0), (8 8, 5 6, 6 5, 8 8), "
            "(5 6, 3 5, 4 3, 5 6))")


@pytest.mark.parametrize("method", [0, 1, 2, 4, 5])
def test_triangulatepolygons_touching_rings(method):
    layer = memory_layer("Polygon", "EPSG:3857", [TOUCHING])
    res = run("triangulatepolygons", {"INPUT": layer, "METHOD": method, "OUTPUT": "memory:"})
    tris, _ = shapes(res["OUTPUT"])
    # 10 ring vertices, 2 holes, 2 shared vertices: 10 + 4 - 2 - 2 * 2
    assert len(tris) == 8
    assert_triangulates(tris, shapely.from_wkt(TOUCHING))


def test_triangulatepolygons_rejects_holes_for_minimum_weight():
    from qgis.core import QgsProcessingException
    layer = memory_layer("Polygon", "EPSG:3857", [SQUARE_WITH_HOLE])
    with pytest.raises(QgsProcessingException, match="feature 1"):
        run("triangulatepolygons", {"INPUT": layer, "METHOD": 3, "OUTPUT": "memory:"})


# --- buildtin's replace and tag polygons ------------------------------------------------

def test_buildtin_replace_is_flat_and_tags_match_shapely():
    from qgis.core import QgsProcessingException
    xy, z = plane_points(400)
    points = point_layer(xy, z, crs="EPSG:32632")
    x0, y0 = 400_000, 5_500_000
    pond = shapely.box(x0 + 200, y0 + 200, x0 + 450, y0 + 420)
    fields = [shapely.box(x0, y0, x0 + 500, y0 + 1000), shapely.box(x0 + 300, y0 + 600,
                                                                   x0 + 1000, y0 + 1000)]
    replace = memory_layer("Polygon", "EPSG:32632", [pond.wkt], [("level", "double")], [(7.25,)])
    tag = memory_layer("Polygon", "EPSG:32632", [g.wkt for g in fields], [("class", "integer")],
                       [(3,), (8,)])
    res = run("buildtin", {"INPUT": points, "REPLACE": replace, "REPLACE_Z_FIELD": "level",
                           "TAG": tag, "TAG_FIELD": "class", "OUTPUT": "memory:"})
    tris, attrs = shapes(res["OUTPUT"])
    xyz = np.concatenate([shapely.get_coordinates(t, include_z=True) for t in tris])
    at = shapely.intersects_xy(pond, xyz[:, 0], xyz[:, 1])
    assert at.sum() >= 4 and (xyz[at, 2] == 7.25).all()          # flat inside, exactly
    centroid = np.array([shapely.get_coordinates(t)[:3].mean(axis=0) for t in tris])
    in_pond = shapely.contains_xy(pond, centroid[:, 0], centroid[:, 1])
    assert in_pond.sum() >= 2
    tags = np.array([a["tag"] for a in attrs], dtype=object)
    domain = shapely.union_all(tris)
    area = shapely.area(tris)
    for value, mine in ((3, shapely.difference(fields[0], fields[1])), (8, fields[1])):
        assert np.isclose(area[tags == value].sum(), mine.intersection(domain).area,
                          rtol=1e-9)
    untagged = np.array([v is None or (hasattr(v, "isNull") and v.isNull()) for v in tags])
    assert np.isclose(area[untagged].sum(), domain.difference(shapely.union_all(fields)).area,
                      rtol=1e-9)
    with pytest.raises(QgsProcessingException, match="a replace polygon needs a z"):
        run("buildtin", {"INPUT": points, "REPLACE": replace, "OUTPUT": "memory:"})
    with pytest.raises(QgsProcessingException, match="TAG_FIELD"):
        run("buildtin", {"INPUT": points, "TAG": tag, "OUTPUT": "memory:"})
