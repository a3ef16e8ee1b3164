"""The bulk feature reading and writing of bridge.py, in a real QGIS.

Oracles: geometries QGIS builds one by one (QgsGeometry.fromWkt, transform),
the attribute columns the features were written from, MDAL's reading of a
2DM, and Euler's formula for the TIN's edges.
"""
import math

import numpy as np
import pytest
import shapely

pytestmark = pytest.mark.usefixtures("qgis_app")


def bridge():
    from geotri_processing import bridge as module
    return module


def memory(kind, crs, wkts, fields=()):
    from qgis.core import QgsFeature, QgsGeometry, QgsVectorLayer
    spec = "&".join([f"crs={crs}"] + [f"field={n}:{t}" for n, t in fields])
    layer = QgsVectorLayer(f"{kind}?{spec}", "layer", "memory")
    feats = []
    for wkt in wkts:
        f = QgsFeature(layer.fields())
        if wkt is not None:
            f.setGeometry(QgsGeometry.fromWkt(wkt))
        feats.append(f)
    assert layer.dataProvider().addFeatures(feats)[0]
    return layer


def sink_layer(kind, spec):
    """A memory layer with the fields of ``spec`` (bridge.make_fields) to write into."""
    from qgis.core import QgsVectorLayer
    layer = QgsVectorLayer(f"{kind}?crs=EPSG:32632", "out", "memory")
    layer.dataProvider().addAttributes(bridge().make_fields(spec).toList())
    layer.updateFields()
    return layer


def test_write_features_in_chunks_keeps_order_geometry_and_attributes(recording_feedback):
    from qgis.core import NULL, QgsWkbTypes
    b = bridge()
    rng = np.random.default_rng(4)
    points = rng.random((30, 2)) * 1000 + [400_000, 5_500_000]
    z = rng.random(30) * 100
    tri = rng.integers(0, 30, (25, 3))
    value = rng.random(25)
    value[[3, 17]] = np.nan                          # NULL attributes
    name = np.array(["a", "bb", ""] * 8 + ["x"], dtype=object)
    spec = [("id", "int"), ("big", "int"), ("value", "double"), ("name", "string")]
    layer = sink_layer("PolygonZ", spec)
    fb = recording_feedback()
    table = b.attribute_table(np.arange(25), np.arange(25) * 10**12, value, name)
    b.write_features(layer.dataProvider(), b.triangle_records(points, z, tri), table, fb,
                     progress=fb.setProgress, chunk=4)      # 7 chunks, the last of 1
    assert layer.featureCount() == 25
    assert fb.values == pytest.approx([min(k, 25) / 25 for k in range(4, 29, 4)])
    feats = sorted(layer.getFeatures(), key=lambda f: f["id"])
    for i, f in enumerate(feats):
        g = f.geometry()
        assert g.wkbType() == QgsWkbTypes.PolygonZ
        corners = tri[i, [0, 1, 2, 0]]
        expected = shapely.Polygon(np.column_stack([points[corners], z[corners]]))
        assert shapely.from_wkb(bytes(g.asWkb())).equals_exact(expected, 0)
        assert shapely.has_z(shapely.from_wkb(bytes(g.asWkb())))
        assert f["id"] == i and f["big"] == i * 10**12 and f["name"] == name[i]
        if math.isnan(value[i]):
            assert f["value"] == NULL
        else:
            assert f["value"] != NULL and f["value"] == value[i]    # exact: no text


def test_records_of_each_geometry_type_match_qgis_wkt():
    from qgis.core import QgsGeometry
    b = bridge()
    points = np.array([[0.5, 1.25], [3.0, -2.0], [7.0, 4.0]])
    z = np.array([10.0, 20.0, 30.0])
    cases = [
        (b.triangle_records(points, None, np.array([[0, 1, 2]])),
         ["Polygon ((0.5 1.25, 3 -2, 7 4, 0.5 1.25))"]),
        (b.triangle_records(points, z, np.array([[2, 0, 1]])),
         ["PolygonZ ((7 4 30, 0.5 1.25 10, 3 -2 20, 7 4 30))"]),
        (b.segment_records(points, z, np.array([[0, 1], [1, 2]])),
         ["LineStringZ (0.5 1.25 10, 3 -2 20)", "LineStringZ (3 -2 20, 7 4 30)"]),
        (b.segment_records(points, None, np.array([[2, 0]])), ["LineString (7 4, 0.5 1.25)"]),
        (b.point_records(points, z),
         ["PointZ (0.5 1.25 10)", "PointZ (3 -2 20)", "PointZ (7 4 30)"]),
        (b.point_records(points[:1], None), ["Point (0.5 1.25)"]),
    ]
    for records, wkts in cases:
        geoms = records.geometries(0, len(records))
        assert len(geoms) == len(wkts)
        for i, (g, wkt) in enumerate(zip(geoms, wkts)):
            expected = QgsGeometry.fromWkt(wkt)
            assert g.equals(expected) and g.wkbType() == expected.wkbType(), (g.asWkt(), wkt)
            assert bytes(expected.asWkb()) == records.wkb(i)      # the same bytes as QGIS's


def test_read_features_skips_null_and_empty_and_keeps_fids(recording_feedback):
    from qgis.core import QgsCoordinateReferenceSystem, QgsProcessingContext, \
        QgsProcessingFeatureSource
    b = bridge()
    wkts = ["POINT (1 2)", None, "POINT EMPTY", "POINT (3 4)", None, "POINT (5 6)"]
    layer = memory("Point", "EPSG:32632", wkts)
    context = QgsProcessingContext()
    fb = recording_feedback()
    feats = b.read_features(QgsProcessingFeatureSource(layer, context),
                            QgsCoordinateReferenceSystem("EPSG:32632"), context, fb, "INPUT",
                            chunk=2)
    assert feats.fids.tolist() == [1, 4, 6]
    assert shapely.get_coordinates(feats.geoms).tolist() == [[1, 2], [3, 4], [5, 6]]
    assert any("skipped 3" in w and "ids 2, 3, 5" in w for w in fb.warnings), fb.warnings


def test_read_features_replaces_curves_by_line_segments_with_a_warning(recording_feedback):
    # shapely cannot hold curves: from_wkb raised NotImplementedError.
    from qgis.core import QgsCoordinateReferenceSystem, QgsProcessingContext, \
        QgsProcessingFeatureSource
    b = bridge()
    wkts = ["POLYGON ((0 0, 20 0, 20 -5, 0 -5, 0 0))",
            "CURVEPOLYGON (CIRCULARSTRING (10 0, 20 10, 10 20, 0 10, 10 0))",
            "MULTISURFACE (CURVEPOLYGON (COMPOUNDCURVE (CIRCULARSTRING (30 0, 40 10, 50 0), "
            "(50 0, 30 0))))"]
    layer = memory("MultiSurface", "EPSG:32632", wkts)
    context = QgsProcessingContext()
    fb = recording_feedback()
    feats = b.read_features(QgsProcessingFeatureSource(layer, context),
                            QgsCoordinateReferenceSystem("EPSG:32632"), context, fb, "INPUT")
    assert feats.fids.tolist() == [1, 2, 3]
    assert shapely.get_type_id(feats.geoms).tolist() == [3, 3, 6]     # Polygon, MultiPolygon
    assert shapely.area(feats.geoms).tolist() == pytest.approx(
        [100, math.pi * 100, math.pi * 50], rel=1e-3)
    assert [w for w in fb.warnings if "curve" in w] == [
        "INPUT: 2 curved feature(s) segmentized into straight line segments (QGIS's "
        "segmentize, at most 1 degree of arc each): ids 2, 3"], fb.warnings


def test_read_features_reprojects_like_qgsgeometry_transform(recording_feedback):
    from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsGeometry,
                           QgsProcessingContext, QgsProcessingFeatureSource)
    b = bridge()
    rng = np.random.default_rng(2)
    xy = rng.random((50, 2)) + [7, 50]
    wkts = [f"POINT Z ({x!r} {y!r} {i})" for i, (x, y) in enumerate(xy)]
    layer = memory("PointZ", "EPSG:4326", wkts)
    context = QgsProcessingContext()
    utm = QgsCoordinateReferenceSystem("EPSG:32632")
    feats = b.read_features(QgsProcessingFeatureSource(layer, context), utm, context,
                            recording_feedback(), "INPUT", chunk=7)
    xform = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"), utm,
                                   context.transformContext())
    assert feats.fids.tolist() == list(range(1, 51))
    for wkt, geom in zip(wkts, feats.geoms):
        g = QgsGeometry.fromWkt(wkt)
        g.transform(xform)
        assert shapely.from_wkb(bytes(g.asWkb())).equals_exact(geom, 0)
        assert shapely.has_z(geom)


def test_the_mesh_writer_needs_no_gdal_binding_and_mdal_reads_its_vertices_exactly(tmp_path):
    """buildtin's MESH is written by geotri.io.mesh: in this process it must
    not bring fiona's or rasterio's GDAL, nor pyproj's PROJ; QGIS's MDAL
    reads every vertex of it bit for bit."""
    import subprocess
    import sys

    from qgis.core import QgsMesh, QgsMeshLayer

    from geotri.io.mesh import write_2dm
    from geotri.tin import build_tin

    code = ("import sys, geotri.io.mesh; print(sorted({m.split('.')[0] for m in sys.modules} "
            "& {'fiona', 'rasterio', 'pyogrio', 'pyproj', 'osgeo'}))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "[]"
    rng = np.random.default_rng(7)
    xyz = np.column_stack([rng.random((300, 2)) * 1e4 + [400_000, 5_500_000],
                           rng.random(300) * 300 - 50])
    tin = build_tin(xyz).validate()
    path = write_2dm(str(tmp_path / "m.2dm"), tin)
    mesh = QgsMeshLayer(path, "m", "mdal")
    assert mesh.isValid()
    read = QgsMesh()
    mesh.dataProvider().populateMesh(read)
    assert read.vertexCount() == len(tin.points) and read.faceCount() == len(tin)
    got = np.array([[v.x(), v.y(), v.z()] for v in
                    (read.vertex(i) for i in range(read.vertexCount()))])
    assert np.array_equal(got, np.column_stack([tin.points, tin.z]))
    faces = np.array([list(read.face(i)) for i in range(read.faceCount())])
    assert np.array_equal(faces, tin.triangles)


def test_buildtin_edges_and_nodes_are_each_edge_once_with_provenance():
    """Euler (V - E + T = 1 for a TIN without holes) and every edge's provenance."""
    import processing
    from qgis.core import QgsProcessingFeedback
    rng = np.random.default_rng(11)
    x0, y0 = 400_000, 5_500_000
    xy = rng.random((300, 2)) * 1000 + [x0, y0]
    z = 0.01 * (xy[:, 0] - x0) + 0.02 * (xy[:, 1] - y0)
    points = memory("PointZ", "EPSG:32632",
                    [f"POINT Z ({x!r} {y!r} {h!r})" for (x, y), h in zip(xy, z)])
    lines = memory("LineStringZ", "EPSG:32632", [
        f"LINESTRING Z ({x0 + 100} {y0 + 500} 9, {x0 + 900} {y0 + 500} 9)",
        f"LINESTRING Z ({x0 + 500} {y0 + 100} 11, {x0 + 500} {y0 + 900} 11)"])
    lines.setName("ridges")
    res = processing.run("geotri:buildtin", {
        "INPUT": points, "BREAKLINES": [lines], "OUTPUT": "memory:", "EDGES": "memory:",
        "NODES": "memory:"}, feedback=QgsProcessingFeedback())
    n_tri, n_vert = res["TRIANGLES"], res["VERTICES"]
    edges = list(res["EDGES"].getFeatures())
    nodes = list(res["NODES"].getFeatures())
    assert n_vert - len(edges) + n_tri == 1
    assert len(nodes) == n_vert == 300 + 4 + 1          # points, line ends, one crossing
    ends = {tuple(sorted(map(tuple, shapely.get_coordinates(
        shapely.from_wkb(bytes(f.geometry().asWkb())))[:, :2].tolist()))) for f in edges}
    assert len(ends) == len(edges)                      # no edge twice
    assert sorted(f["edge_id"] for f in edges) == list(range(len(edges)))
    on_line = 0
    for f in edges:
        c = shapely.get_coordinates(shapely.from_wkb(bytes(f.geometry().asWkb())),
                                    include_z=True)
        horizontal = (c[:, 1] == y0 + 500).all() and (c[:, 0] >= x0 + 100).all() and \
            (c[:, 0] <= x0 + 900).all()
        vertical = (c[:, 0] == x0 + 500).all() and (c[:, 1] >= y0 + 100).all() and \
            (c[:, 1] <= y0 + 900).all()
        if horizontal or vertical:
            on_line += 1
            assert (f["kind"], f["layer"], f["src_fid"]) == ("breakline", "BREAKLINES 'ridges'",
                                                             1 if horizontal else 2)
        else:
            assert (f["kind"], f["layer"], f["src_fid"]) == ("", "", -1)
    assert on_line >= 4                                 # both lines, split at the crossing
    kinds = [f["kind"] for f in nodes]
    assert kinds.count("point") == 300 and kinds.count("crossing") == 1
    for f in nodes:
        g = shapely.from_wkb(bytes(f.geometry().asWkb()))
        assert g.has_z and f["z"] == shapely.get_coordinates(g, include_z=True)[0, 2]


def test_buildtin_makes_only_the_outputs_asked_for():
    import processing
    from qgis.core import QgsProcessingFeedback
    rng = np.random.default_rng(3)
    xy = rng.random((50, 2)) * 100 + [400_000, 5_500_000]
    points = memory("PointZ", "EPSG:32632",
                    [f"POINT Z ({x!r} {y!r} 5)" for x, y in xy])
    res = processing.run("geotri:buildtin", {"INPUT": points, "OUTPUT": "memory:"},
                         feedback=QgsProcessingFeedback())
    assert res["OUTPUT"].featureCount() == res["TRIANGLES"] > 0
    for name in ("EDGES", "NODES", "MESH", "RASTER", "CONTOURS"):
        assert not res.get(name), (name, res.get(name))
