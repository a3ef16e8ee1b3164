"""`geotri drape / surface-info / profile / cut-fill` on real files (written
with fiona, read back), against the library and analytic volumes."""
import csv
import os

import fiona
import numpy as np
import pyproj
import pytest
import shapely

from geotri.cli import main
from geotri.io import build_tin_from_files

UTM = "EPSG:32632"
ORIGIN = np.array([400_000.0, 5_600_000.0])
SIZE = 1000.0
TO_UTM = pyproj.Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
TO_LONLAT = pyproj.Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)


def run(*argv):
    return main([str(a) for a in argv])


def write_points(path, xyz, crs=UTM):
    schema = {"geometry": "3D Point", "properties": {}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.writerecords([{"geometry": {"type": "Point", "coordinates": tuple(p)},
                           "properties": {}} for p in xyz.tolist()])
    return path


def write_geometries(path, geometries, crs=UTM):
    kind = geometries[0].geom_type
    schema = {"geometry": kind, "properties": {"name": "str"}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.writerecords([{"geometry": shapely.geometry.mapping(g),
                           "properties": {"name": f"g{i}"}} for i, g in enumerate(geometries)])
    return path


def site_points(surface, n=300, seed=0):
    rng = np.random.default_rng(seed)
    xy = np.vstack([[[0, 0], [SIZE, 0], [SIZE, SIZE], [0, SIZE]], rng.random((n, 2)) * SIZE])
    return np.column_stack([ORIGIN + xy, surface(xy)])


def paraboloid(xy):
    return 100 + 1e-4 * ((xy[:, 0] - 400) ** 2 + (xy[:, 1] - 550) ** 2)


def read(path):
    with fiona.open(path) as src:
        return [(shapely.geometry.shape(f["geometry"]), dict(f["properties"])) for f in src], \
            src.crs


def to_lonlat(g):
    return shapely.transform(g, lambda c: np.column_stack(TO_LONLAT.transform(c[:, 0],
                                                                               c[:, 1])))


@pytest.fixture
def site(tmp_path):
    points = write_points(tmp_path / "points.gpkg", site_points(paraboloid))
    return points, build_tin_from_files(points).validate()


def test_drape_writes_lines_in_their_own_crs_on_the_surface(site, tmp_path, capsys):
    points, tin = site
    lines = [shapely.LineString(ORIGIN + np.array(c)) for c in
             ([(10, 10), (900, 300), (500, 950)], [(-500, 500), (500, 500)])]
    layer = write_geometries(tmp_path / "lines.gpkg", [to_lonlat(g) for g in lines],
                             crs="EPSG:4326")
    out = tmp_path / "draped.gpkg"
    assert run("drape", points, "--features", layer, "-o", out) == 0
    assert "2 features" in capsys.readouterr().out
    features, crs = read(out)
    assert pyproj.CRS(crs).to_epsg() == 4326
    for (geometry, props), expected in zip(features, [0, 1]):
        assert props["src_fid"] == expected + 1
        xyz = shapely.get_coordinates(geometry, include_z=True)
        x, y = TO_UTM.transform(xyz[:, 0], xyz[:, 1])
        assert np.allclose(tin.interpolate(x, y), xyz[:, 2], atol=1e-6)
    # The second line starts off the TIN: it begins at the TIN's west edge.
    start = shapely.get_coordinates(features[1][0])[0]
    assert TO_UTM.transform(*start)[0] == pytest.approx(ORIGIN[0], abs=1e-3)


def test_surface_info_fields_match_the_library(site, tmp_path):
    points, tin = site
    polygons = [shapely.box(*(ORIGIN + 100), *(ORIGIN + 600)),
                shapely.Polygon(ORIGIN + np.array([(500, 100), (900, 200), (700, 800)]))]
    layer = write_geometries(tmp_path / "areas.gpkg", polygons)
    out = tmp_path / "info.gpkg"
    assert run("surface-info", points, "--features", layer, "--reference-z", 110,
               "-o", out) == 0
    features, _ = read(out)
    info = tin.surface_info(polygons, reference_z=110)
    for k, (geometry, props) in enumerate(features):
        assert shapely.equals(geometry, polygons[k])
        for name in ("area_3d", "volume_above", "volume_below", "z_min", "z_max", "z_mean"):
            assert props[name] == pytest.approx(getattr(info, name)[k], rel=1e-12)
        assert "length_3d" not in props
    assert features[0][1]["area_3d"] > polygons[0].area


def test_profile_csv_and_picture(site, tmp_path):
    points, tin = site
    line = shapely.LineString(ORIGIN + np.array([(50, 50), (950, 700)]))
    layer = write_geometries(tmp_path / "line.gpkg", [line])
    out, png = tmp_path / "profile.csv", tmp_path / "profile.png"
    assert run("profile", points, "--line", layer, "-o", out, "--png", png) == 0
    with open(out) as f:
        rows = list(csv.DictReader(f))
    expected = tin.profile(line)
    assert len(rows) == len(expected.distance)
    assert [float(r["z"]) for r in rows] == expected.z.tolist()
    assert [float(r["distance"]) for r in rows] == expected.distance.tolist()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stepped = tmp_path / "stepped.csv"
    assert run("profile", points, "--line", layer, "--step", 100, "-o", stepped) == 0
    with open(stepped) as f:
        distances = [float(r["distance"]) for r in csv.DictReader(f)]
    assert distances[:3] == [0.0, 100.0, 200.0]
    assert distances[-1] == pytest.approx(line.length)


def test_cut_fill_of_a_pyramid_against_a_plane(tmp_path, capsys):
    h, c = 40.0, 10.0
    corners = np.array([[0, 0], [SIZE, 0], [SIZE, SIZE], [0, SIZE], [SIZE / 2, SIZE / 2]])
    pyramid = np.column_stack([ORIGIN + corners, [0, 0, 0, 0, h]])
    before = write_points(tmp_path / "before.gpkg", site_points(lambda xy: np.full(len(xy), c)))
    after = write_points(tmp_path / "after.gpkg", pyramid)
    west = write_geometries(tmp_path / "west.gpkg",
                            [shapely.box(*ORIGIN, ORIGIN[0] + SIZE / 2, ORIGIN[1] + SIZE)])
    out, tif = tmp_path / "cutfill.gpkg", tmp_path / "difference.tif"
    assert run("cut-fill", before, after, "--polygon", west, "-o", out, "--raster", tif,
               "--cell-size", 50) == 0
    assert "cut-fill: cut" in capsys.readouterr().out
    B = SIZE * SIZE / 2
    scale = (h - c) / h
    fill = B * h / 3 * scale ** 3
    features = {props["kind"]: (g, props) for g, props in read(out)[0]}
    assert set(features) == {"cut", "fill"}          # no ground is unchanged here
    assert features["fill"][1]["volume"] == pytest.approx(fill, rel=1e-9)
    assert features["fill"][1]["area"] == pytest.approx(B * scale ** 2, rel=1e-9)
    assert features["cut"][1]["volume"] == pytest.approx(c * B - B * h / 3 + fill, rel=1e-9)
    assert features["fill"][0].area == pytest.approx(B * scale ** 2, rel=1e-9)
    rasterio = pytest.importorskip("rasterio")
    with rasterio.open(tif) as src:
        values = src.read(1)
        x0, y0 = src.transform.c, src.transform.f
        assert pyproj.CRS(src.crs.to_wkt()).to_epsg() == 32632
    assert values.shape == (20, 10) and (x0, y0) == (ORIGIN[0], ORIGIN[1] + SIZE)
    cx = x0 + 25 + 50 * np.arange(10)
    cy = y0 - 25 - 50 * np.arange(20)
    gx, gy = np.meshgrid(cx - ORIGIN[0], cy - ORIGIN[1])
    apex = h * (1 - np.maximum(abs(gx - 500), abs(gy - 500)) / 500)
    assert np.allclose(values, apex - c, atol=1e-4)        # float32 in the file


def test_surface_commands_refuse_bad_input_with_one_line(site, tmp_path, capsys):
    points, _ = site
    far = write_geometries(tmp_path / "far.gpkg",
                           [shapely.LineString([(0, 0), (10, 10)])])
    out = tmp_path / "draped.gpkg"
    assert run("drape", points, "--features", far, "-o", out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"geotri: error: {far}: no feature lies on the TIN"]
    assert not os.path.exists(out)
    assert run("cut-fill", points, points, "-o", tmp_path / "cf.gpkg",
               "--raster", tmp_path / "d.tif") == 2
    assert capsys.readouterr().err.strip() == "geotri: error: --raster needs --cell-size"
    assert run("profile", points, "--line", far, "-o", tmp_path / "p.txt") == 2
    assert "must end in .csv" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["far.gpkg", "points.gpkg"]
