"""geotri:drape, geotri:surfaceinformation and geotri:cutfill in a real QGIS,
against the library and analytic volumes."""
import math

import numpy as np
import pytest
import shapely

from test_algorithms import memory_layer, plane, plane_points, point_layer, run, shapes

pytestmark = pytest.mark.usefixtures("qgis_app")

X0, Y0 = 400_000, 5_500_000


def utm_lines():
    return ["LINESTRING (400100 5500100, 400900 5500300, 400500 5500950)",
            "LINESTRING (399500 5500500, 400500 5500500)"]


def test_drape_lines_lie_on_the_plane(tmp_path, recording_feedback):
    xy, z = plane_points(300, seed=21)
    points = point_layer(xy, z, crs="EPSG:32632")
    # The lines in degrees: QGIS reprojects them into the working CRS.
    from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform,
                           QgsGeometry, QgsProject)
    to_lonlat = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:32632"),
                                       QgsCoordinateReferenceSystem("EPSG:4326"),
                                       QgsProject.instance())
    wkts = []
    for wkt in utm_lines():
        g = QgsGeometry.fromWkt(wkt)
        g.transform(to_lonlat)
        wkts.append(g.asWkt(12))
    lines = memory_layer("LineString", "EPSG:4326", wkts)
    out = str(tmp_path / "draped.gpkg")
    res = run("drape", {"INPUT": points, "FEATURES": lines, "OUTPUT": out})
    from qgis.core import QgsVectorLayer, QgsWkbTypes
    layer = QgsVectorLayer(res["OUTPUT"], "d")
    assert layer.isValid() and layer.wkbType() == QgsWkbTypes.MultiLineStringZ
    geoms, attrs = shapes(layer)
    assert [a["src_fid"] for a in attrs] == [1, 2]
    for g in geoms:
        xyz = shapely.get_coordinates(g, include_z=True)
        assert np.allclose(xyz[:, 2], plane(xyz[:, 0], xyz[:, 1]), atol=1e-6)
        assert len(xyz) > 10               # a vertex at every TIN edge crossed
    # The second line starts off the TIN: it is cut at the TIN's west edge.
    assert shapely.get_coordinates(geoms[1])[:, 0].min() == pytest.approx(X0, abs=1e-3)


def test_surface_information_of_polygons_is_analytic():
    xy, z = plane_points(300, seed=22)
    points = point_layer(xy, z, crs="EPSG:32632")
    square = shapely.box(X0 + 100, Y0 + 200, X0 + 700, Y0 + 600)
    areas = memory_layer("Polygon", "EPSG:32632", [square.wkt])
    low = -50_000.0                           # below the plane over the whole square
    res = run("surfaceinformation", {"INPUT": points, "FEATURES": areas, "REFERENCE_Z": low,
                                     "OUTPUT": "memory:"})
    _, attrs = shapes(res["OUTPUT"])
    a, b = 0.02, -0.01                        # the plane's slopes
    assert attrs[0]["area_3d"] == pytest.approx(square.area * math.sqrt(1 + a * a + b * b),
                                                rel=1e-9)
    c = square.centroid
    assert attrs[0]["volume_above"] == pytest.approx(square.area * (plane(c.x, c.y) - low),
                                                     rel=1e-9)
    assert attrs[0]["volume_below"] == pytest.approx(0, abs=1e-6)
    assert set(attrs[0]) == {"src_fid", "z_min", "z_max", "z_mean", "area_3d",
                             "volume_above", "volume_below"}


def test_surface_information_of_lines_and_points():
    xy, z = plane_points(300, seed=23)
    points = point_layer(xy, z, crs="EPSG:32632")
    lines = memory_layer("LineString", "EPSG:32632", utm_lines()[:1])
    res = run("surfaceinformation", {"INPUT": points, "FEATURES": lines, "OUTPUT": "memory:"})
    _, attrs = shapes(res["OUTPUT"])
    line = shapely.from_wkt(utm_lines()[0])
    pieces = np.asarray(line.coords)
    flat = np.hypot(*np.diff(pieces, axis=0).T)
    rise = np.diff(plane(pieces[:, 0], pieces[:, 1]))
    assert attrs[0]["length_3d"] == pytest.approx(np.hypot(flat, rise).sum(), rel=1e-9)
    spots = point_layer(np.array([[X0 + 300.0, Y0 + 400.0]]), crs="EPSG:32632")
    res = run("surfaceinformation", {"INPUT": points, "FEATURES": spots, "OUTPUT": "memory:"})
    _, attrs = shapes(res["OUTPUT"])
    assert attrs[0]["z"] == pytest.approx(plane(X0 + 300.0, Y0 + 400.0), abs=1e-9)


def test_cutfill_pyramid_against_a_plane(tmp_path):
    from qgis.core import QgsRasterLayer
    h, c, size = 40.0, 10.0, 1000.0
    corners = np.array([[0, 0], [size, 0], [size, size], [0, size], [size / 2, size / 2]])
    pyramid = point_layer(corners + [X0, Y0], np.array([0, 0, 0, 0, h]), crs="EPSG:32632")
    xy, _ = plane_points(200, seed=24)
    flat = point_layer(xy, np.full(len(xy), c), crs="EPSG:32632")
    west = memory_layer("Polygon", "EPSG:32632",
                        [shapely.box(X0, Y0, X0 + size / 2, Y0 + size).wkt])
    tif = str(tmp_path / "difference.tif")
    res = run("cutfill", {"BEFORE": flat, "AFTER": pyramid, "POLYGON": west,
                          "OUTPUT": "memory:", "DIFFERENCE": tif, "CELL_SIZE": 50})
    B = size * size / 2
    scale = (h - c) / h
    fill = B * h / 3 * scale ** 3
    assert res["FILL"] == pytest.approx(fill, rel=1e-9)
    assert res["CUT"] == pytest.approx(c * B - B * h / 3 + fill, rel=1e-9)
    assert res["FILL_AREA"] == pytest.approx(B * scale ** 2, rel=1e-9)
    assert res["UNCHANGED_AREA"] == pytest.approx(0, abs=1e-6)
    geoms, attrs = shapes(res["OUTPUT"])
    kinds = {a["kind"]: (g, a) for g, a in zip(geoms, attrs)}
    assert set(kinds) == {"cut", "fill"}
    assert kinds["fill"][0].area == pytest.approx(B * scale ** 2, rel=1e-9)
    assert kinds["fill"][1]["volume"] == pytest.approx(fill, rel=1e-9)
    raster = QgsRasterLayer(res["DIFFERENCE"], "d")
    assert raster.isValid() and (raster.width(), raster.height()) == (10, 20)


def test_cutfill_refuses_difference_without_cell_size():
    from qgis.core import QgsProcessingException
    xy, z = plane_points(20, seed=25)
    points = point_layer(xy, z, crs="EPSG:32632")
    with pytest.raises(QgsProcessingException, match="DIFFERENCE needs a CELL_SIZE"):
        run("cutfill", {"BEFORE": points, "AFTER": points, "OUTPUT": "memory:",
                        "DIFFERENCE": "/tmp/never.tif"})


def test_cutfill_after_a_design_from_a_z_field_and_a_ridge_breakline():
    """AFTER: four corners at z 0 from a field, and a hard ridge at h down the
    middle; without the breakline that TIN would be flat.  The tent
    z = h (1 - |2x/S - 1|) against a flat BEFORE at c: fill S² (h-c)² / 2h."""
    h, c, size = 30.0, 6.0, 1000.0
    corners = np.array([[0, 0], [size, 0], [size, size], [0, size]]) + [X0, Y0]
    design = point_layer(corners, np.zeros(4), crs="EPSG:32632", field=True)
    ridge = memory_layer("LineStringZ", "EPSG:32632", [
        f"LINESTRING Z ({X0 + size / 2} {Y0} {h}, {X0 + size / 2} {Y0 + size} {h})"])
    xy, _ = plane_points(200, seed=26)
    ground = point_layer(xy, np.full(len(xy), c), crs="EPSG:32632")
    res = run("cutfill", {"BEFORE": ground, "AFTER": design, "AFTER_Z_FIELD": "h",
                          "AFTER_BREAKLINES": [ridge], "OUTPUT": "memory:"})
    fill = size ** 2 * (h - c) ** 2 / (2 * h)
    assert res["FILL"] == pytest.approx(fill, rel=1e-9)
    assert res["CUT"] == pytest.approx(fill - size ** 2 * (h / 2 - c), rel=1e-9)
    assert res["FILL_AREA"] == pytest.approx(size ** 2 * (1 - c / h), rel=1e-9)
