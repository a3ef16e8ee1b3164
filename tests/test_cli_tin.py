"""TINs from real files: geotri.io.build_tin_from_files, the writers, and the
`geotri tin / contours / raster / triangulate` commands (written and read back)."""
import math
import os
from pathlib import Path

import fiona
import numpy as np
import pyproj
import pytest
import shapely

from geotri.cli import main
from geotri.io import build_tin_from_files, write_2dm, write_raster, write_tin

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "rhine_basin"
UTM = "EPSG:32632"
ORIGIN = np.array([400_000.0, 5_600_000.0])


def run(*argv):
    return main([str(a) for a in argv])


def site(seed=0, n=200):
    rng = np.random.default_rng(seed)
    xy = ORIGIN + rng.random((n, 2)) * 1000
    return xy, 100 + rng.random(n) * 20


def write_points(path, xy, z, crs=UTM, z_field=False):
    schema = {"geometry": "Point" if z_field else "3D Point",
              "properties": {"elev": "float"} if z_field else {}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.writerecords([{"geometry": {"type": "Point",
                                        "coordinates": (x, y) if z_field else (x, y, h)},
                           "properties": {"elev": h} if z_field else {}}
                          for (x, y), h in zip(xy.tolist(), z.tolist())])
    return path


def write_lines(path, lines, crs=UTM, z=True, layer=None):
    schema = {"geometry": "3D LineString" if z else "LineString", "properties": {}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs, layer=layer) as dst:
        dst.writerecords([{"geometry": {"type": "LineString", "coordinates": line},
                           "properties": {}} for line in lines])
    return path


def write_polygon(path, polygon, crs=UTM):
    schema = {"geometry": "Polygon", "properties": {}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.write({"geometry": shapely.geometry.mapping(polygon), "properties": {}})
    return path


@pytest.fixture
def files(tmp_path):
    xy, z = site()
    points = write_points(tmp_path / "points.gpkg", xy, z)
    x0, y0 = ORIGIN
    road = [(x0 + 50, y0 + 500, 130.0), (x0 + 950, y0 + 520, 130.0)]
    river = [(x0 + 500, y0 + 20, 90.0), (x0 + 480, y0 + 980, 95.0)]
    lines = write_lines(tmp_path / "lines.gpkg", [road, river])
    boundary = write_polygon(tmp_path / "boundary.gpkg",
                             shapely.Point(*(ORIGIN + 500)).buffer(420, 16))
    out = tmp_path / "out"
    out.mkdir()
    return {"points": points, "lines": lines, "boundary": boundary, "xy": xy, "z": z,
            "road": road, "river": river, "out": out}


def read_layer(path, layer=None):
    with fiona.open(path, layer=layer) as src:
        return list(src), src.crs


# --- building from files ------------------------------------------------------------

def test_tin_from_files_keeps_point_z_and_breaklines(files):
    tin = build_tin_from_files(files["points"], breaklines=files["lines"],
                               crossing_z="max").validate()
    assert tin.crs == pyproj.CRS(UTM)
    v = tin.vertex_of_input[:len(files["xy"])]
    assert np.array_equal(tin.z[v], files["z"])
    (crossing,) = tin.crossings
    assert crossing.z == max(crossing.z_values) and crossing.layers == ("lines", "lines")
    road = shapely.LineString(files["road"])
    q = shapely.get_coordinates(shapely.line_interpolate_point(road, np.linspace(0, 1, 30),
                                                               normalized=True))
    got = tin.interpolate(q[:, 0], q[:, 1])
    far = np.hypot(q[:, 0] - crossing.x, q[:, 1] - crossing.y) > 1e-6
    assert np.allclose(got[far], 130.0, atol=1e-9)


def test_same_tin_from_degrees_and_from_metres(files, tmp_path):
    to_deg = pyproj.Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    lon, lat = to_deg.transform(files["xy"][:, 0], files["xy"][:, 1])
    deg = write_points(tmp_path / "deg.gpkg", np.column_stack([lon, lat]), files["z"],
                       crs="EPSG:4326")
    metric = build_tin_from_files(files["points"]).validate()
    geographic = build_tin_from_files(deg).validate()
    assert geographic.crs.to_epsg() == 32632           # its UTM zone, never degrees
    assert np.allclose(geographic.points, metric.points, rtol=0, atol=1e-6)
    same = {tuple(sorted(t)) for t in metric.triangles.tolist()}
    assert {tuple(sorted(t)) for t in geographic.triangles.tolist()} == same


def test_z_from_a_field_and_boundary_from_a_file(files, tmp_path):
    flat = write_points(tmp_path / "flat.gpkg", files["xy"], files["z"], z_field=True)
    tin = build_tin_from_files(f"{flat}|zfield=elev", boundary=files["boundary"]).validate()
    disc = shapely.Point(*(ORIGIN + 500)).buffer(420, 16)
    assert math.isclose(tin.areas.sum(), disc.area, rel_tol=1e-9)
    inside = shapely.contains_xy(disc, files["xy"][:, 0], files["xy"][:, 1])
    assert np.array_equal(tin.z[tin.vertex_of_input[:len(inside)][inside]], files["z"][inside])


# --- writers, read back ----------------------------------------------------------------

def test_tin_layers_written_and_read_back(files):
    tin = build_tin_from_files(files["points"], breaklines=files["lines"]).validate()
    path = files["out"] / "tin.gpkg"
    assert write_tin(path, tin) == [os.fspath(path)]
    assert fiona.listlayers(path) == ["triangles", "edges", "nodes"]
    triangles, crs = read_layer(path, "triangles")
    assert len(triangles) == len(tin) and crs == UTM
    areas = [shapely.geometry.shape(f.geometry).area for f in triangles]
    assert np.allclose(areas, [f.properties["area"] for f in triangles])
    assert np.allclose([f.properties["slope"] for f in triangles], tin.slope)
    nodes, _ = read_layer(path, "nodes")
    coords = np.array([f.geometry.coordinates for f in nodes])
    assert np.array_equal(coords[:, 2], tin.z)
    kinds = [f.properties["kind"] for f in nodes]
    assert kinds.count("point") == len(files["xy"]) and kinds.count("crossing") == 1
    edges, _ = read_layer(path, "edges")
    flagged = [shapely.geometry.shape(f.geometry) for f in edges if f.properties["breakline"]]
    lines_length = sum(shapely.LineString(c).length for c in (files["road"], files["river"]))
    assert math.isclose(sum(g.length for g in flagged), lines_length, rel_tol=1e-9)
    assert {f.properties["layer"] for f in edges if f.properties["breakline"]} == {"lines"}


def test_2dm_mesh_round_trip(files):
    tin = build_tin_from_files(files["points"]).validate()
    path = write_2dm(files["out"] / "tin.2dm", tin)
    lines = Path(path).read_text().splitlines()
    assert lines[0] == "MESH2D"
    nodes = np.array([[float(v) for v in l.split()[2:]] for l in lines if l.startswith("ND")])
    cells = np.array([[int(v) for v in l.split()[2:5]] for l in lines if l.startswith("E3T")])
    assert np.array_equal(nodes[:, :2], tin.points) and np.array_equal(nodes[:, 2], tin.z)
    assert np.array_equal(cells - 1, tin.triangles)


def test_geotiff_round_trip(files):
    rasterio = pytest.importorskip("rasterio")
    tin = build_tin_from_files(files["points"]).validate()
    grid = tin.to_raster(25.0)
    path = write_raster(files["out"] / "dem.tif", grid, dtype="float64")
    with rasterio.open(path) as src:
        values = src.read(1)
        assert src.crs.to_epsg() == 32632
        assert src.transform.a == 25.0 and src.transform.c == grid.x0
    cx, cy = grid.cell_centres()
    assert np.array_equal(values, tin.interpolate(cx, cy), equal_nan=True)


# --- the commands ------------------------------------------------------------------------

def test_tin_command_writes_every_product(files, capsys):
    out = files["out"]
    code = run("tin", files["points"], "--breaklines", files["lines"], "--boundary",
               files["boundary"], "-o", out / "tin.gpkg", "--mesh", out / "tin.2dm",
               "--raster", out / "dem.tif", "--cell-size", 50, "--contours",
               out / "contours.gpkg", "--interval", 5, "--png", out / "tin.png")
    assert code == 0, capsys.readouterr().err
    assert sorted(os.listdir(out)) == ["contours.gpkg", "dem.tif", "tin.2dm", "tin.gpkg",
                                       "tin.png"]
    contours, _ = read_layer(out / "contours.gpkg")
    tin = build_tin_from_files(files["points"], breaklines=files["lines"],
                               boundary=files["boundary"]).validate()
    for f in contours[:20]:
        c = np.array(f.geometry.coordinates)
        assert (c[:, 2] == f.properties["level"]).all()
        got = tin.interpolate(c[:, 0], c[:, 1])
        # An end on the boundary may round to just outside the TIN: NaN there only.
        assert np.isfinite(got[1:-1]).all()
        assert np.allclose(got[np.isfinite(got)], f.properties["level"], atol=1e-6)
    assert "1 breakline crossing(s) with different z" in capsys.readouterr().err


def test_existing_output_needs_overwrite(files, capsys):
    target = files["out"] / "tin.gpkg"
    assert run("tin", files["points"], "-o", target) == 0
    before = target.read_bytes()
    assert run("tin", files["points"], "-o", target) == 2
    assert "already exists" in capsys.readouterr().err
    assert target.read_bytes() == before
    assert run("tin", files["points"], "-o", target, "--overwrite") == 0


def test_contours_and_raster_commands(files):
    out = files["out"]
    assert run("contours", files["points"], "--levels", 105, 110, "-o", out / "c.gpkg") == 0
    levels = {f.properties["level"] for f in read_layer(out / "c.gpkg")[0]}
    assert levels == {105.0, 110.0}
    assert run("raster", files["points"], "--cell-size", 100, "-o", out / "r.tif") == 0
    assert (out / "r.tif").stat().st_size > 0


def test_triangulate_command_on_polygons_and_lines(files, tmp_path):
    out = files["out"] / "cdt.gpkg"
    assert run("triangulate", files["boundary"], files["lines"], "-o", out) == 0
    triangles, crs = read_layer(out)
    disc = shapely.Point(*(ORIGIN + 500)).buffer(420, 16)
    area = sum(shapely.geometry.shape(f.geometry).area for f in triangles)
    assert math.isclose(area, disc.area, rel_tol=1e-9) and crs == UTM


@pytest.fixture
def bad_inputs(tmp_path, files):
    corrupt = tmp_path / "corrupt.gpkg"
    corrupt.write_bytes(b"this is not a geopackage" * 20)
    no_crs = write_points(tmp_path / "nocrs.gpkg", files["xy"], files["z"], crs=None)
    flat = write_points(tmp_path / "flat.gpkg", files["xy"], files["z"], z_field=True)
    with fiona.open(tmp_path / "empty.gpkg", "w", driver="GPKG", crs=UTM,
                    schema={"geometry": "3D Point", "properties": {}}):
        pass
    return {"missing": (tmp_path / "nope.gpkg", "file not found"),
            "corrupt": (corrupt, "cannot read it"),
            "wrong type": (files["lines"], "geometry is LineString"),
            "no z": (flat, "no z"),
            "no CRS": (no_crs, "has no CRS"),
            "empty": (tmp_path / "empty.gpkg", "no points")}


@pytest.mark.parametrize("case", ["missing", "corrupt", "wrong type", "no z", "no CRS", "empty"])
def test_bad_input_files_exit_2_and_write_nothing(case, bad_inputs, files, capsys):
    path, message = bad_inputs[case]
    out = files["out"]
    code = run("tin", path, "-o", out / "tin.gpkg", "--mesh", out / "tin.2dm")
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert os.listdir(out) == []


def test_bad_breakline_layer_exits_2(files, capsys):
    out = files["out"]
    assert run("tin", files["points"], "--breaklines", files["points"], "-o",
               out / "t.gpkg") == 2
    assert "breaklines must be LineString" in capsys.readouterr().err
    assert os.listdir(out) == []


def test_no_crs_is_fine_when_the_user_names_one(files, tmp_path):
    no_crs = write_points(tmp_path / "nocrs.gpkg", files["xy"], files["z"], crs=None)
    assert run("tin", no_crs, "--crs", UTM, "-o", files["out"] / "t.gpkg") == 0


def test_inputs_are_never_modified(files):
    before = {k: Path(files[k]).read_bytes() for k in ("points", "lines", "boundary")}
    assert run("tin", files["points"], "--breaklines", files["lines"], "--boundary",
               files["boundary"], "-o", files["out"] / "t.gpkg") == 0
    assert {k: Path(files[k]).read_bytes() for k in before} == before
    assert run("tin", files["points"], "-o", files["points"], "--overwrite") == 2


def test_the_sample_tin_with_rivers_and_boundary(tmp_path):
    """The README's main job on the real Rhine data (rivers are 2D: soft)."""
    out = tmp_path / "sample.gpkg"
    code = run("tin", SAMPLE / "elevation_points.gpkg", "--breaklines",
               SAMPLE / "rivers.gpkg", "--boundary",
               f"{SAMPLE / 'boundary.gpkg'}|layername=basin_outline", "-o", out, "--quiet")
    assert code == 0
    nodes, crs = read_layer(out, "nodes")
    assert crs == UTM
    kinds = [f.properties["kind"] for f in nodes]
    assert kinds.count("point") == 38_851
    with fiona.open(SAMPLE / "elevation_points.gpkg") as src:
        z_in = sorted(f.geometry.coordinates[2] for f in src)
    z_out = sorted(f.geometry.coordinates[2] for f in nodes if f.properties["kind"] == "point")
    assert z_out == z_in
