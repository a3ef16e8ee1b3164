"""Findings of hostile testing on parameters, CRS checks and messages (issue #20),
each through processing.run in a real QGIS, and the behaviour that held there."""
import math
import re
import threading
import warnings

import numpy as np
import pytest
import shapely

from test_algorithms import (assert_triangulates, check_plane_raster, memory_layer,
                             plane_points, point_layer, random_points, run, shapes)

pytestmark = pytest.mark.usefixtures("qgis_app")

X0, Y0 = 400_000, 5_500_000


def refused(alg, params, match):
    from qgis.core import QgsProcessingException
    with pytest.raises(QgsProcessingException, match=match) as info:
        run(alg, params)
    return str(info.value)


def tin_points(n=40, seed=0):
    xy, z = plane_points(n, seed)
    return point_layer(xy, z, crs="EPSG:32632")


def square(size=100.0, crs="EPSG:32632"):
    return memory_layer("Polygon", crs, [f"POLYGON ((0 0, {size} 0, {size} {size}, 0 {size}, "
                                         "0 0))"])


def vertices_of(triangles):
    return np.unique(np.concatenate([shapely.get_coordinates(t, include_z=True)[:3]
                                     for t in triangles]), axis=0)


# --- 9: the working CRS must be projected ----------------------------------------

def test_geocentric_working_crs_is_refused_naming_it():
    message = refused("delaunay", {"INPUT": tin_points(), "WORKING_CRS": "EPSG:4978",
                                   "OUTPUT": "memory:"}, "geocentric")
    assert "EPSG:4978" in message
    refused("constraineddelaunay", {"INPUT": square(), "WORKING_CRS": "EPSG:4978",
                                    "OUTPUT": "memory:"}, "WORKING_CRS EPSG:4978.*geocentric")


def test_geocentric_input_without_working_crs_is_refused():
    layer = memory_layer("PointZ", "EPSG:4978", [
        "POINT Z (4000000 600000 4900000)", "POINT Z (4000100 600000 4900000)",
        "POINT Z (4000000 600100 4900000)"])
    refused("delaunay", {"INPUT": layer, "OUTPUT": "memory:"}, "EPSG:4978.*geocentric")


def test_geographic_working_crs_is_still_refused():
    refused("delaunay", {"INPUT": tin_points(), "WORKING_CRS": "EPSG:4326",
                         "OUTPUT": "memory:"}, "geographic")


@pytest.mark.parametrize("lon, lat, zone", [(7.2, 50.1, "EPSG:32632"), (-70.5, -33.4, "EPSG:32719"),
                                            (15.0, 86.0, "EPSG:5041"),
                                            (10.0, -82.0, "EPSG:5042")])
def test_utm_and_ups_zone_choice(lon, lat, zone, recording_feedback):
    xy, _ = random_points(12, lon=lon, lat=lat, span=0.2)
    fb = recording_feedback()
    res = run("delaunay", {"INPUT": point_layer(xy), "OUTPUT": "memory:"}, fb)
    assert res["OUTPUT"].crs().authid() == zone
    assert any(zone in line for line in fb.infos)


# --- 10: a boundary away from all points -------------------------------------------

def _library_flags_far_boundary():
    """Does this geotri warn of (or refuse) a boundary outside the points' hull?"""
    from geotri import GeotriError, GeotriWarning
    from geotri.tin import Layer, build_tin
    pts = [[0, 0, 1], [10, 0, 2], [0, 10, 3], [10, 10, 4]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            build_tin(pts, boundary=Layer([shapely.box(1000, 1000, 1010, 1010)], name="B"))
        except GeotriError:
            return True
    return any(issubclass(w.category, GeotriWarning) for w in caught)


def test_boundary_away_from_the_points_reaches_the_log_or_fails(recording_feedback):
    if not _library_flags_far_boundary():
        pytest.xfail("this geotri does not yet flag a boundary outside the points "
                     "(the library side of finding 10)")
    from qgis.core import QgsProcessingException
    far = memory_layer("Polygon", "EPSG:32632", [
        f"POLYGON (({X0 + 5000} {Y0}, {X0 + 5100} {Y0}, {X0 + 5100} {Y0 + 100}, "
        f"{X0 + 5000} {Y0 + 100}, {X0 + 5000} {Y0}))"])
    fb = recording_feedback()
    try:
        run("buildtin", {"INPUT": tin_points(), "BOUNDARY": far, "OUTPUT": "memory:"}, fb)
    except QgsProcessingException as exc:
        assert "BOUNDARY" in str(exc)
    else:
        assert any("BOUNDARY" in w for w in fb.warnings), fb.warnings


# --- 11: z conflicts reach the user ----------------------------------------------

def duplicate_points():
    """Four corners of a 100 m square and its centre twice, at z 100 and -100."""
    wkts = [f"POINT Z ({X0 + x} {Y0 + y} 10)" for x, y in ((0, 0), (100, 0), (100, 100),
                                                          (0, 100))]
    wkts += [f"POINT Z ({X0 + 50} {Y0 + 50} 100)", f"POINT Z ({X0 + 50} {Y0 + 50} -100)"]
    return memory_layer("PointZ", "EPSG:32632", wkts)


def z_at_centre(triangles):
    v = vertices_of(triangles)
    return v[(v[:, 0] == X0 + 50) & (v[:, 1] == Y0 + 50), 2]


def test_buildtin_reports_merged_z_and_follows_merge_z(recording_feedback):
    fb = recording_feedback()
    res = run("buildtin", {"INPUT": duplicate_points(), "OUTPUT": "memory:"}, fb)
    tris, _ = shapes(res["OUTPUT"])
    assert_triangulates(tris, shapely.box(X0, Y0, X0 + 100, Y0 + 100))
    assert z_at_centre(tris).tolist() == [0.0]                  # the default rule: mean
    report = [w for w in fb.warnings if "merged point" in w]
    assert len(report) == 1 and report[0].startswith("1 merged point(s)")
    assert f"({X0 + 50:.3f}, {Y0 + 50:.3f})" in report[0] and "100, -100" in report[0]
    res = run("buildtin", {"INPUT": duplicate_points(), "MERGE_Z": 1, "OUTPUT": "memory:"})
    assert z_at_centre(shapes(res["OUTPUT"])[0]).tolist() == [100.0]     # max
    refused("buildtin", {"INPUT": duplicate_points(), "MERGE_Z": 5, "OUTPUT": "memory:"},
            "different z|conflict")


def test_point_on_a_breakline_vertex_follows_the_rules(recording_feedback):
    points = tin_points(30)
    line = memory_layer("LineStringZ", "EPSG:32632", [
        f"LINESTRING Z ({X0 + 100} {Y0 + 500} 10, {X0 + 500} {Y0 + 500} 10, "
        f"{X0 + 900} {Y0 + 500} 10)"])
    on_vertex = memory_layer("PointZ", "EPSG:32632", [f"POINT Z ({X0 + 500} {Y0 + 500} 50)"])
    from qgis.core import QgsFeature
    f = QgsFeature(points.fields())
    f.setGeometry(next(on_vertex.getFeatures()).geometry())
    assert points.dataProvider().addFeatures([f])[0]
    refused("buildtin", {"INPUT": points, "BREAKLINES": [line], "CROSSING_Z": 5,
                         "MERGE_Z": 5, "OUTPUT": "memory:"}, "different z|conflict")
    fb = recording_feedback()
    run("tininterpolation", {"INPUT": points, "BREAKLINES": [line], "CELL_SIZE": 50,
                             "OUTPUT": "TEMPORARY_OUTPUT"}, fb)
    # A merge, or (geotri deciding by the breakline's rule) a breakline meeting another z.
    place = f"({X0 + 500:.3f}, {Y0 + 500:.3f})"
    report = [w for w in fb.warnings if place in w]
    assert len(report) == 1 and report[0].startswith("1 "), fb.warnings
    assert re.search(r"z (50, 10|10, 50) from", report[0])


def test_breakline_crossings_are_counted_with_first_places(recording_feedback):
    points = tin_points(30)
    lines = memory_layer("LineStringZ", "EPSG:32632", [
        f"LINESTRING Z ({X0 + 100} {Y0 + 300} 10, {X0 + 900} {Y0 + 300} 10)",
        f"LINESTRING Z ({X0 + 100} {Y0 + 600} 20, {X0 + 900} {Y0 + 600} 20)"]
        + [f"LINESTRING Z ({X0 + x} {Y0 + 100} 30, {X0 + x} {Y0 + 900} 30)"
           for x in (200, 400, 600, 800)])
    for alg, extra in (("buildtin", {"OUTPUT": "memory:"}),
                       ("tininterpolation", {"CELL_SIZE": 50, "OUTPUT": "TEMPORARY_OUTPUT"})):
        fb = recording_feedback()
        run(alg, {"INPUT": points, "BREAKLINES": [lines], **extra}, fb)
        report = [w for w in fb.warnings if "hard breakline meets a different z" in w]
        assert len(report) == 1, fb.warnings
        assert report[0].startswith("8 place(s)") and "(and 5 more)" in report[0]
        assert "CROSSING_Z" in report[0] and "fid" in report[0]
        assert report[0].count("->") == 3


def test_delaunay_reports_duplicate_points_with_different_z(recording_feedback):
    fb = recording_feedback()
    res = run("delaunay", {"INPUT": duplicate_points(), "OUTPUT": "memory:"}, fb)
    tris, attrs = shapes(res["OUTPUT"])
    assert len(tris) == 4 and z_at_centre(tris).tolist() == [100.0]     # the first
    report = [w for w in fb.warnings if "duplicate" in w]
    assert len(report) == 1 and report[0].startswith("INPUT: 1 place(s)")
    assert "z 100, -100 from fids 5, 6 -> 100" in report[0]


def test_delaunay_names_layer_and_fid_of_a_point_without_z():
    layer = memory_layer("PointZ", "EPSG:32632", [
        f"POINT Z ({X0} {Y0} 1)", f"POINT Z ({X0 + 10} {Y0} 2)", f"POINT Z ({X0} {Y0 + 10} 3)",
        f"POINT ({X0 + 10} {Y0 + 10})"])
    message = refused("delaunay", {"INPUT": layer, "OUTPUT": "memory:"}, "without z")
    assert "INPUT 'layer'" in message and "fids 4" in message and "row" not in message


# --- 12: overlapping parts of one MultiPolygon -------------------------------------

@pytest.mark.parametrize("method", [0, 5])
def test_overlapping_multipolygon_parts_are_unioned_with_a_warning(method, recording_feedback):
    multi = ("MULTIPOLYGON (((0 0, 60 0, 60 60, 0 60, 0 0)), "
             "((40 40, 100 40, 100 100, 40 100, 40 40)))")
    layer = memory_layer("MultiPolygon", "EPSG:32632", [None, multi])
    fb = recording_feedback()
    tris, attrs = shapes(run("triangulatepolygons", {"INPUT": layer, "METHOD": method,
                                                     "OUTPUT": "memory:"}, fb)["OUTPUT"])
    union = shapely.union_all(shapely.get_parts(shapely.from_wkt(multi)))
    assert union.area == 6800
    assert_triangulates(tris, union)
    assert {a["src_fid"] for a in attrs} == {2}
    assert any("INPUT fid 2" in w and "overlap" in w and "400" in w for w in fb.warnings)


# --- 13: layers without a CRS, and reprojection failures ---------------------------

def test_breaklines_without_crs_are_taken_in_the_input_crs(recording_feedback):
    xy, z = random_points(40, lon=7.0, lat=50.0, span=0.1)
    points = point_layer(xy, z)                                   # EPSG:4326
    line = memory_layer("LineStringZ", "", ["LINESTRING Z (7.02 50.05 120, 7.08 50.05 120)"])
    assert not line.crs().isValid()
    fb = recording_feedback()
    res = run("buildtin", {"INPUT": points, "BREAKLINES": [line], "OUTPUT": "memory:"}, fb)
    assert any("has no CRS" in w and "BREAKLINES 'layer'" in w and "EPSG:4326" in w
               for w in fb.warnings), fb.warnings
    from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsPointXY,
                           QgsProject)
    crs = res["OUTPUT"].crs()
    xform = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"), crs,
                                   QgsProject.instance())
    end = xform.transform(QgsPointXY(7.02, 50.05))
    v = vertices_of(shapes(res["OUTPUT"])[0])
    near = np.hypot(v[:, 0] - end.x(), v[:, 1] - end.y()) < 1e-6
    assert near.sum() == 1 and v[near, 2] == 120


def test_boundary_without_crs_is_taken_in_the_input_crs(recording_feedback):
    xy, z = random_points(60, lon=7.0, lat=50.0, span=0.1)
    boundary = memory_layer("Polygon", "", [
        "POLYGON ((7.02 50.02, 7.08 50.02, 7.08 50.08, 7.02 50.08, 7.02 50.02))"])
    fb = recording_feedback()
    res = run("buildtin", {"INPUT": point_layer(xy, z), "BOUNDARY": boundary,
                           "OUTPUT": "memory:"}, fb)
    assert any("BOUNDARY has no CRS" in w for w in fb.warnings), fb.warnings
    tris, _ = shapes(res["OUTPUT"])
    area = math.fsum(shapely.area(tris).tolist())
    assert 4000 ** 2 < area < 7000 ** 2       # about 4.3 km x 6.7 km, not 0.06 m²


def test_input_without_crs_is_taken_in_the_working_crs(recording_feedback):
    xy, z = plane_points(20)
    layer = point_layer(xy, z, crs="")
    fb = recording_feedback()
    res = run("delaunay", {"INPUT": layer, "WORKING_CRS": "EPSG:32632", "OUTPUT": "memory:"},
              fb)
    assert any("INPUT has no CRS" in w and "EPSG:32632" in w for w in fb.warnings)
    got = vertices_of(shapes(res["OUTPUT"])[0])[:, :2]
    assert np.array_equal(np.unique(xy, axis=0), got)


def test_breakline_beyond_the_pole_is_a_reprojection_error_naming_layer_and_fid():
    xy, z = random_points(20, lon=7.0, lat=50.0, span=0.1)
    lines = memory_layer("LineString", "EPSG:4326", [
        "LINESTRING (7.01 50.01, 7.05 50.05)", "LINESTRING (7.01 50.02, 7.2 95)"])
    message = refused("buildtin", {"INPUT": point_layer(xy, z), "BREAKLINES": [lines],
                                   "OUTPUT": "memory:"}, "cannot be reprojected")
    assert "BREAKLINES 'layer'" in message and "ids 2" in message


def test_mixed_crs_inputs_give_the_same_tin_as_one_crs():
    from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsGeometry,
                           QgsProject)
    xy, z = plane_points(60, seed=3)
    line = f"LINESTRING Z ({X0 + 100} {Y0 + 500} 10, {X0 + 900} {Y0 + 520} 10)"
    box = (f"POLYGON (({X0 + 50} {Y0 + 50}, {X0 + 950} {Y0 + 50}, {X0 + 950} {Y0 + 950}, "
           f"{X0 + 50} {Y0 + 950}, {X0 + 50} {Y0 + 50}))")
    xform = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:32632"),
                                   QgsCoordinateReferenceSystem("EPSG:4326"),
                                   QgsProject.instance())

    def in_4326(wkt):
        g = QgsGeometry.fromWkt(wkt)
        g.transform(xform)
        return g.asWkt(17)

    same = run("buildtin", {"INPUT": point_layer(xy, z, crs="EPSG:32632"),
                            "BREAKLINES": [memory_layer("LineStringZ", "EPSG:32632", [line])],
                            "BOUNDARY": memory_layer("Polygon", "EPSG:32632", [box]),
                            "OUTPUT": "memory:"})
    mixed = run("buildtin", {"INPUT": point_layer(xy, z, crs="EPSG:32632"),
                             "BREAKLINES": [memory_layer("LineStringZ", "EPSG:4326",
                                                         [in_4326(line)])],
                             "BOUNDARY": memory_layer("Polygon", "EPSG:3857",
                                                      [_in_3857(box)]),
                             "OUTPUT": "memory:"})
    a, b = shapes(same["OUTPUT"])[0], shapes(mixed["OUTPUT"])[0]
    assert same["TRIANGLES"] == mixed["TRIANGLES"] and same["OUTPUT"].crs().authid() == \
        mixed["OUTPUT"].crs().authid() == "EPSG:32632"
    assert math.fsum(shapely.area(a).tolist()) == pytest.approx(
        math.fsum(shapely.area(b).tolist()), rel=1e-6)


def _in_3857(wkt):
    from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsGeometry,
                           QgsProject)
    g = QgsGeometry.fromWkt(wkt)
    g.transform(QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:32632"),
                                       QgsCoordinateReferenceSystem("EPSG:3857"),
                                       QgsProject.instance()))
    return g.asWkt(17)


# --- 14: parameters ----------------------------------------------------------------

@pytest.mark.parametrize("name", ["CELL_SIZE", "CONTOUR_INTERVAL"])
def test_buildtin_refuses_zero_like_tininterpolation(tmp_path, name):
    outputs = {"CELL_SIZE": {"RASTER": str(tmp_path / "r.tif")},
               "CONTOUR_INTERVAL": {"CONTOURS": "memory:"}}[name]
    refused("buildtin", {"INPUT": tin_points(), name: 0, "OUTPUT": "memory:", **outputs},
            f"{name} must be a number > 0, got 0")
    refused("tininterpolation", {"INPUT": tin_points(), "CELL_SIZE": 0,
                                 "OUTPUT": str(tmp_path / "i.tif")},
            "CELL_SIZE must be a number > 0, got 0")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("alg", ["buildtin", "constraineddelaunay"])
def test_bad_numbers_are_refused_as_written(alg):
    layer = tin_points() if alg == "buildtin" else square()
    for name, value in (("MIN_ANGLE", "abc"), ("MIN_ANGLE", 0), ("MAX_AREA", "1e400"),
                        ("MAX_AREA", 0), ("MAX_STEINER", "2.5")):
        extra = {} if name == "MIN_ANGLE" else {"MIN_ANGLE": 20}
        message = refused(alg, {"INPUT": layer, name: value, "OUTPUT": "memory:", **extra},
                          f"{name} must be")
        assert repr(value) in message
    refused(alg, {"INPUT": layer, "MIN_ANGLE": 70, "OUTPUT": "memory:"}, "min_angle")
    refused(alg, {"INPUT": layer, "MIN_ANGLE": -5, "OUTPUT": "memory:"}, "MIN_ANGLE")


@pytest.mark.parametrize("alg", ["buildtin", "constraineddelaunay"])
def test_max_steiner_alone_is_refused_alike(alg):
    layer = tin_points() if alg == "buildtin" else square()
    message = refused(alg, {"INPUT": layer, "MAX_STEINER": 5, "OUTPUT": "memory:"},
                      "MAX_STEINER limits the refinement")
    assert "conforming" not in message
    refused(alg, {"INPUT": layer, "MAX_STEINER": 0, "OUTPUT": "memory:"},
            "MAX_STEINER limits the refinement")


def thin_rectangle():
    return memory_layer("Polygon", "EPSG:32632", [
        f"POLYGON (({X0} {Y0}, {X0 + 1000} {Y0}, {X0 + 1000} {Y0 + 10}, {X0} {Y0 + 10}, "
        f"{X0} {Y0}))"])


def test_max_steiner_zero_adds_no_point():
    layer = thin_rectangle()
    refined = run("constraineddelaunay", {"INPUT": layer, "MIN_ANGLE": 30, "OUTPUT": "memory:"})
    assert refined["VERTICES"] > 4
    none = run("constraineddelaunay", {"INPUT": layer, "MIN_ANGLE": 30, "MAX_STEINER": 0,
                                       "OUTPUT": "memory:"})
    assert none["VERTICES"] == 4 and none["TRIANGLES"] == 2
    assert_triangulates(shapes(none["OUTPUT"])[0], shapely.box(X0, Y0, X0 + 1000, Y0 + 10))
    corners = memory_layer("PointZ", "EPSG:32632", [
        f"POINT Z ({X0 + x} {Y0 + y} 1)" for x, y in ((0, 0), (1000, 0), (1000, 10), (0, 10))])
    tin = run("buildtin", {"INPUT": corners, "MIN_ANGLE": 30, "MAX_STEINER": 0,
                           "OUTPUT": "memory:"})
    assert tin["VERTICES"] == 4


def _driver(path):
    from osgeo import gdal
    ds = gdal.Open(str(path))
    return ds.GetDriver().ShortName, ds.RasterXSize, ds.RasterYSize


def test_raster_format_follows_the_extension(tmp_path):
    xy, z = plane_points(60)
    points = point_layer(xy, z, crs="EPSG:32632")
    asc = run("tininterpolation", {"INPUT": points, "CELL_SIZE": 100,
                                   "OUTPUT": str(tmp_path / "i.asc")})["OUTPUT"]
    assert _driver(asc)[0] == "AAIGrid"
    check_plane_raster(asc, shapely.MultiPoint(xy).convex_hull)
    from osgeo import gdal, osr
    srs = osr.SpatialReference(gdal.Open(asc).GetProjection())
    assert srs.GetUTMZone() == 32
    res = run("buildtin", {"INPUT": points, "RASTER": str(tmp_path / "t.tif"),
                           "CELL_SIZE": 100, "OUTPUT": "memory:"})
    assert _driver(res["RASTER"])[0] == "GTiff"
    res = run("buildtin", {"INPUT": points, "RASTER": str(tmp_path / "t.asc"),
                           "CELL_SIZE": 100, "OUTPUT": "memory:"})
    assert _driver(res["RASTER"])[0] == "AAIGrid"
    for name in ("p.png", "g.gpkg"):
        refused("tininterpolation", {"INPUT": points, "CELL_SIZE": 100,
                                     "OUTPUT": str(tmp_path / name)}, r"\.tif.*\.asc")
        refused("buildtin", {"INPUT": points, "RASTER": str(tmp_path / name),
                             "OUTPUT": "memory:"}, "RASTER: cannot write")
        assert not (tmp_path / name).exists()


def test_extent_outside_the_data_warns(recording_feedback):
    fb = recording_feedback()
    run("tininterpolation", {"INPUT": tin_points(), "CELL_SIZE": 50,
                             "EXTENT": f"{X0 + 5000},{X0 + 6000},{Y0},{Y0 + 1000} [EPSG:32632]",
                             "OUTPUT": "TEMPORARY_OUTPUT"}, fb)
    assert any("does not overlap the TIN" in w for w in fb.warnings), fb.warnings
    fb = recording_feedback()
    run("tininterpolation", {"INPUT": tin_points(), "CELL_SIZE": 50,
                             "EXTENT": f"{X0 + 500},{X0 + 1500},{Y0},{Y0 + 1000} [EPSG:32632]",
                             "OUTPUT": "TEMPORARY_OUTPUT"}, fb)
    assert not any("overlap" in w for w in fb.warnings)


# --- 15: messages name QGIS's ids; warnings captured per run -------------------------

def test_constraineddelaunay_warnings_name_layer_and_fid(recording_feedback):
    polygons = memory_layer("Polygon", "EPSG:32632", [
        "POLYGON ((0 0, 100 0, 100 100, 0 100, 0 0))", "POLYGON ((200 0, 300 0, 300 100, "
        "200 100, 200 0))"])
    lines = memory_layer("LineString", "EPSG:32632", [
        "LINESTRING (10 10, 20 20)", "LINESTRING (30 30, 40 40)",
        "LINESTRING (50 10, 50 10)"])      # a line of zero length: geotri drops it
    fb = recording_feedback()
    run("constraineddelaunay", {"INPUT": polygons, "BREAKLINES": [lines],
                                "OUTPUT": "memory:"}, fb)
    zero = [w for w in fb.warnings if "zero length" in w]
    assert len(zero) == 1 and "BREAKLINES 'layer' fid 3" in zero[0], fb.warnings
    assert "feature 4" not in zero[0]


def test_constraineddelaunay_errors_name_layer_and_fid(tmp_path):
    """geotri names the list position of a bad feature; the message names the fid."""
    import json
    from qgis.core import QgsVectorLayer
    path = tmp_path / "lines.geojson"
    lines = [[[10, 10], [20, 20]], [[30, 30], [40, 40]], [[50, 10], [1e999, 20]]]
    crs = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}
    path.write_text(json.dumps({"type": "FeatureCollection", "crs": crs, "features": [
        {"type": "Feature", "id": i + 1, "properties": {},
         "geometry": {"type": "LineString", "coordinates": c}} for i, c in enumerate(lines)]})
        .replace("Infinity", "1e999"))
    layer = QgsVectorLayer(str(path), "lines", "ogr")
    assert layer.isValid() and layer.featureCount() == 3
    assert layer.crs().authid() == "EPSG:3857"
    polygons = memory_layer("Polygon", "EPSG:3857", [
        "POLYGON ((0 0, 100 0, 100 100, 0 100, 0 0))",
        "POLYGON ((200 0, 300 0, 300 100, 200 100, 200 0))"])
    message = refused("constraineddelaunay", {"INPUT": polygons, "BREAKLINES": [layer],
                                              "OUTPUT": "memory:"}, "not finite")
    fids = [f.id() for f in layer.getFeatures()]
    assert f"BREAKLINES 'lines' fid {fids[2]}" in message and "feature 4" not in message


def test_warnings_of_three_runs_at_once_land_in_their_own_log():
    """Three runs on three threads wait for each other inside the run, then each
    issues its own warning (a different MIN_ANGLE above the safe bound)."""
    from qgis.core import QgsApplication, QgsProcessingContext, QgsProcessingFeedback
    barrier = threading.Barrier(3, timeout=60)
    angles = [34.1, 34.2, 34.3]
    logs, errors = {}, []

    class Waiting(QgsProcessingFeedback):
        def __init__(self):
            super().__init__()
            self.warnings, self.waited = [], False

        def setProgress(self, value):
            if not self.waited:
                self.waited = True
                barrier.wait()
            super().setProgress(value)

        def pushWarning(self, text):
            self.warnings.append(text)

    def one_run(angle):
        try:
            alg = QgsApplication.processingRegistry().createAlgorithmById(
                "geotri:constraineddelaunay")
            context, fb = QgsProcessingContext(), Waiting()
            layer = memory_layer("Polygon", "EPSG:32632", [
                "POLYGON ((0 0, 100 0, 100 100, 0 100, 0 0))"])
            params = {"INPUT": layer, "MIN_ANGLE": angle, "MAX_STEINER": 200,
                      "OUTPUT": "memory:"}
            _, ok = alg.run(params, context, fb)
            assert ok
            logs[angle] = fb.warnings
        except Exception as exc:       # reported below, on the test's thread
            errors.append(exc)

    threads = [threading.Thread(target=one_run, args=(a,)) for a in angles]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert not errors, errors
    for angle in angles:
        mine = [w for w in logs[angle] if "min_angle" in w]
        assert len(mine) == 1 and f"min_angle {angle:g}" in mine[0], logs


def test_same_warning_twice_in_a_row_is_logged_both_times(recording_feedback):
    for _ in range(2):
        fb = recording_feedback()
        run("constraineddelaunay", {"INPUT": square(), "MIN_ANGLE": 34.5, "MAX_STEINER": 50,
                                    "OUTPUT": "memory:"}, fb)
        assert sum("min_angle 34.5" in w for w in fb.warnings) == 1, fb.warnings


# --- 16: triangulatepolygons keeps Z ------------------------------------------------

@pytest.mark.parametrize("method", [0, 1, 5])
def test_triangulatepolygons_keeps_z_of_polygonz(method):
    from qgis.core import QgsWkbTypes
    wkt = ("POLYGON Z ((0 0 1, 100 0 2, 100 100 3, 50 60 4, 0 100 5, 0 0 1), "
           "(20 20 7, 30 20 8, 30 30 9, 20 30 10, 20 20 7))")
    layer = memory_layer("PolygonZ", "EPSG:32632", [wkt])
    out = run("triangulatepolygons", {"INPUT": layer, "METHOD": method,
                                      "OUTPUT": "memory:"})["OUTPUT"]
    assert QgsWkbTypes.hasZ(out.wkbType())
    tris, _ = shapes(out)
    poly = shapely.from_wkt(wkt)
    assert_triangulates(tris, shapely.force_2d(poly))
    given = {tuple(c[:2]): c[2] for c in shapely.get_coordinates(poly, include_z=True)}
    got = vertices_of(tris)
    assert len(got) == 9 and all(given[(x, y)] == z for x, y, z in got)


# --- held in hostile testing -------------------------------------------------------

@pytest.mark.parametrize("alg", ["delaunay", "buildtin", "constraineddelaunay"])
@pytest.mark.parametrize("wkts", [[], [None, None]])
def test_empty_and_all_null_layers_are_refused(alg, wkts):
    kind = "PointZ" if alg in ("delaunay", "buildtin") else "Polygon"
    refused(alg, {"INPUT": memory_layer(kind, "EPSG:32632", wkts), "OUTPUT": "memory:"},
            "INPUT: (0 point|no .*features)")


@pytest.mark.parametrize("wkts", [[], [None, None]])
def test_triangulatepolygons_of_an_empty_layer_is_empty(wkts):
    res = run("triangulatepolygons", {"INPUT": memory_layer("Polygon", "EPSG:32632", wkts),
                                      "OUTPUT": "memory:"})
    assert res["TRIANGLES"] == 0 and res["OUTPUT"].featureCount() == 0
