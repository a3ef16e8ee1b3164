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

from geotri.errors import InputError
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


def test_2dm_numbers_read_back_exactly_and_short(tmp_path):
    """Coordinates of every kind (centimetre LiDAR, random doubles of 17
    digits, tiny, huge, negative, beyond 2**53, -0.0) read back bit for bit;
    centimetre ones are written as they were measured (``500123.45``), the
    others as Python's shortest repr would write them.  Material and node
    ids are exact past a million lines (a second block of lines)."""
    from geotri.tin import build_tin
    from geotri.io import mesh as writer
    rng = np.random.default_rng(5)
    xy = rng.random((3000, 2)) * 1000 + [500000, 5000000]
    xy[:1500] = np.round(xy[:1500], 2)
    z = rng.normal(0, 50, 3000)
    z[:4] = [-0.0, 1e-20, -3.5e300, 2.0 ** 60 + 1024]
    tin = build_tin(np.column_stack([xy, z])).validate()
    lines = Path(write_2dm(tmp_path / "t.2dm", tin)).read_text().splitlines()
    nodes = [l.split() for l in lines if l.startswith("ND")]
    assert [int(l[1]) for l in nodes] == list(range(1, 3001))
    values = np.array([[float(v) for v in l[2:]] for l in nodes])
    assert np.array_equal(values, np.column_stack([tin.points, tin.z]))
    assert all(len(text) <= len(repr(float(v)))
               for l, row in zip(nodes, values) for text, v in zip(l[2:], row))
    measured = [f"{v:.2f}".rstrip("0").rstrip(".") for v in xy[:1500, 0]]
    assert [l[2] for l in nodes[:1500]] == measured
    cells = [l.split() for l in lines if l.startswith("E3T")]
    assert [int(l[1]) for l in cells] == list(range(1, len(tin.triangles) + 1))
    assert np.array_equal(np.array([[int(v) for v in l[2:5]] for l in cells]) - 1,
                          tin.triangles)
    big = writer._number_lines(b"E3T", 1_048_577, np.array([[2 ** 40, -7, 0, 3]]),
                               np.empty((1, 0)))
    assert big.tobytes() == b"E3T 1048577 1099511627776 -7 0 3\n"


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


@pytest.mark.parametrize("command", ["raster", "tin"])
def test_raster_too_big_is_refused_before_the_tin_is_built(files, command, capsys):
    """#14.10: exit 2 with the grid's size and the disk it could need, before
    any TIN work (#15.4: it is written tile by tile, so memory is not the
    limit): these breaklines cross with different z, which --crossing-z
    error would refuse while building, so the raster's message shows it
    came first."""
    out = files["out"]
    target = ["-o", out / "r.tif"] if command == "raster" else \
        ["-o", out / "tin.gpkg", "--raster", out / "r.tif"]
    code = run(command, files["points"], "--breaklines", files["lines"], "--crossing-z",
               "error", "--cell-size", 1e-4, *target)
    err = capsys.readouterr().err
    assert code == 2, err
    (line,) = err.strip().splitlines()
    assert line.startswith("geotri: error: raster: ") and " x " in line
    assert "on disk" in line and "is free in" in line and "cross" not in line
    assert list(out.iterdir()) == []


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


def test_z_conflicts_are_noted_with_their_kind_and_error_exits_2(files, tmp_path, capsys):
    x0, y0 = ORIGIN
    low = [(x0 + 100, y0 + 500, 101.0), (x0 + 600, y0 + 500, 101.0)]
    high = [(x0 + 400, y0 + 500, 109.0), (x0 + 900, y0 + 500, 109.0)]   # overlaps low
    lines = write_lines(tmp_path / "dykes.gpkg", [low, high])
    xy = np.vstack([files["xy"], [files["xy"][0]]])          # a duplicate point ...
    z = np.append(files["z"], files["z"][0] + 50)            # ... 50 m higher
    points = write_points(tmp_path / "dup.gpkg", xy, z)
    out = files["out"]
    assert run("tin", points, "--breaklines", lines, "-o", out / "t.gpkg",
               "--crossing-z", "max", "--merge-z", "first") == 0
    err = capsys.readouterr().err
    assert ("note: 2 vertex(es) lying on a breakline with different z (z chosen by "
            "crossing-z); first: ") in err
    assert f"-> 109" in err and "z [101.0, 109.0]" in err
    assert "note: 1 duplicate point(s) with different z (z chosen by merge-z)" in err
    os.remove(out / "t.gpkg")
    assert run("tin", points, "--breaklines", lines, "-o", out / "t.gpkg",
               "--crossing-z", "error") == 2
    err = capsys.readouterr().err
    assert err.startswith("geotri: error: crossing_z='error': 2 place(s)") and \
        "layer 'dykes' feature" in err and len(err.strip().splitlines()) == 1
    assert os.listdir(out) == []


def test_boundary_away_from_the_points_exits_2_naming_it(files, tmp_path, capsys):
    far = write_polygon(tmp_path / "far.gpkg", shapely.box(*(ORIGIN + 5000), *(ORIGIN + 6000)))
    out = files["out"]
    assert run("tin", files["points"], "--boundary", far, "-o", out / "t.gpkg") == 2
    err = capsys.readouterr().err
    assert "geotri: error: boundary 'far' holds none of the 200 points" in err
    assert len(err.strip().splitlines()) == 1 and os.listdir(out) == []


def test_boundary_beyond_the_points_warns_naming_it(files, tmp_path, capsys):
    wide = write_polygon(tmp_path / "wide.gpkg", shapely.box(*(ORIGIN - 100), *(ORIGIN + 500)))
    assert run("tin", files["points"], "--boundary", wide, "-o", files["out"] / "t.gpkg") == 0
    err = capsys.readouterr().err
    assert "geotri: warning: " in err
    assert "lie beyond the points and hard breaklines" in err
    assert "on layer 'wide' (boundary)" in err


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


# --- write_tin: every layer read back and compared with the TIN's arrays ---------------

EDGE_KINDS = ["", "breakline", "soft breakline", "boundary"]
VERTEX_KINDS = ["point", "breakline", "soft breakline", "boundary", "crossing", "steiner"]
TIN_FORMATS = {".gpkg": "GPKG", ".shp": "ESRI Shapefile", ".geojson": "GeoJSON",
               ".fgb": "FlatGeobuf"}


@pytest.fixture(params=["arrow", "raw"])
def writer(request, monkeypatch):
    """write_tin through pyogrio.write_arrow (pyarrow) and through pyogrio.raw.write."""
    import geotri.io.write as write_module
    if request.param == "arrow":
        pytest.importorskip("pyarrow")
        assert write_module._arrow() is not None
    else:
        monkeypatch.setattr(write_module, "_arrow", lambda: None)
    return request.param


@pytest.fixture
def clipped_tin(files):
    """Hard breaklines, a crossing and a boundary: every edge and vertex kind but steiner."""
    tin = build_tin_from_files(files["points"], breaklines=files["lines"],
                               boundary=files["boundary"]).validate()
    assert {1, 3} <= set(np.asarray(tin.edge_kind).tolist())
    return tin


def tin_edges(tin):
    """{(i, j) with i < j: half-edge} for every edge of the TIN, from its triangles."""
    tri = np.asarray(tin.triangles)
    edges = {}
    for h in range(3 * len(tri)):
        a, b = tri[h // 3, h % 3], tri[h // 3, (h % 3 + 1) % 3]
        edges.setdefault((min(a, b), max(a, b)), h)
    return edges


def check_tin_layers(tin, paths, exact=True):
    """Read the written layers back with fiona and compare them with the TIN."""
    # A .dbf cannot tell an empty string from a null one: fiona reads None.
    text = (lambda v: "" if v is None else v) if paths["edges"][0].endswith(".shp") else \
        (lambda v: v)
    vertices = np.column_stack([tin.points, tin.z])
    close = (lambda a, b: np.array_equal(a, b)) if exact else \
        (lambda a, b: np.allclose(a, b, rtol=0, atol=1e-6))
    layer_names = list(tin.layers)
    # triangles
    triangles, crs = read_layer(*paths["triangles"])
    assert crs.to_epsg() == 32632 and len(triangles) == len(tin)
    ids = np.array([f.properties["id"] for f in triangles])
    assert sorted(ids.tolist()) == list(range(len(tin)))
    rings = np.array([f.geometry.coordinates[0] for f in triangles])    # (m, 4, 3)
    assert rings.shape == (len(tin), 4, 3)
    expected = vertices[np.asarray(tin.triangles)[ids]]
    if paths["triangles"][0].endswith(".shp"):
        # shapefiles store outer rings clockwise: compare vertex sets
        assert close(np.sort(rings[:, :3], axis=1), np.sort(expected, axis=1))
    else:
        assert close(rings[:, :3], expected)
    assert np.array_equal(rings[:, 3], rings[:, 0])
    a, b, c = expected[:, 0, :2], expected[:, 1, :2], expected[:, 2, :2]
    area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    prop = {k: np.array([f.properties[k] for f in triangles], dtype=float)
            for k in ("area", "slope", "aspect", "min_angle", "region")}
    assert np.allclose(prop["area"], area, rtol=1e-12) and (area > 0).all()
    assert np.allclose(prop["slope"], np.asarray(tin.slope)[ids], rtol=1e-12, equal_nan=True)
    assert np.allclose(prop["aspect"], np.asarray(tin.aspect)[ids], rtol=1e-12, equal_nan=True)
    assert np.array_equal(prop["region"], np.asarray(tin.region)[ids])
    sides = [np.linalg.norm(q - p, axis=1) for p, q in ((b, c), (c, a), (a, b))]
    cosines = [(sides[(k + 1) % 3] ** 2 + sides[(k + 2) % 3] ** 2 - sides[k] ** 2)
               / (2 * sides[(k + 1) % 3] * sides[(k + 2) % 3]) for k in range(3)]
    min_angle = np.degrees(np.arccos(np.clip(np.max(cosines, axis=0), -1, 1)))
    assert np.allclose(prop["min_angle"], min_angle, atol=1e-6)
    # edges: each edge of the TIN exactly once, with its kind, layer and feature id
    edges, crs = read_layer(*paths["edges"])
    assert crs.to_epsg() == 32632
    expected_edges = tin_edges(tin)
    assert len(edges) == len(expected_edges)
    lines = np.array([f.geometry.coordinates for f in edges])          # (e, 2, 3)
    index = {tuple(v): k for k, v in enumerate(vertices.tolist())}
    seen = set()
    for f, line in zip(edges, lines):
        if exact:
            i, j = index[tuple(line[0])], index[tuple(line[1])]
        else:
            i, j = (int(np.argmin(np.abs(vertices - p).sum(axis=1))) for p in line)
            assert close(vertices[[i, j]], line)
        key = (min(i, j), max(i, j))
        assert key in expected_edges and key not in seen
        seen.add(key)
        h = expected_edges[key]
        kind = int(tin.edge_kind[h])
        props = f.properties
        assert props["breakline"] == int(kind in (1, 2))
        assert text(props["kind"]) == EDGE_KINDS[max(kind, 0)]
        assert text(props["layer"]) == (layer_names[tin.edge_layer[h]] if tin.edge_layer[h] >= 0 else "")
        assert props["src_fid"] == tin.edge_fid[h]
    assert sum(f.properties["breakline"] for f in edges) > 0
    # nodes
    nodes, crs = read_layer(*paths["nodes"])
    assert crs.to_epsg() == 32632 and len(nodes) == len(vertices)
    order = np.array([f.properties["id"] for f in nodes])
    assert sorted(order.tolist()) == list(range(len(vertices)))
    assert close(np.array([f.geometry.coordinates for f in nodes]), vertices[order])
    assert [text(f.properties["kind"]) for f in nodes] == \
        [VERTEX_KINDS[k] for k in np.asarray(tin.vertex_kind)[order]]
    assert [text(f.properties["layer"]) for f in nodes] == \
        [layer_names[k] if k >= 0 else "" for k in np.asarray(tin.vertex_layer)[order]]
    assert [f.properties["src_fid"] for f in nodes] == np.asarray(tin.vertex_fid)[order].tolist()
    assert [f.properties["src_row"] for f in nodes] == \
        np.asarray(tin.source_index)[order].tolist()


def test_write_tin_geopackage_round_trip(clipped_tin, files, writer):
    import sqlite3

    path = files["out"] / "tin.gpkg"
    assert write_tin(path, clipped_tin) == [os.fspath(path)]
    assert fiona.listlayers(path) == ["triangles", "edges", "nodes"]
    assert sorted(os.listdir(files["out"])) == ["tin.gpkg"]
    check_tin_layers(clipped_tin, {name: (os.fspath(path), name)
                                   for name in ("triangles", "edges", "nodes")})
    with fiona.open(path, layer="triangles") as src:
        assert src.schema["geometry"] == "3D Polygon"
    with fiona.open(path, layer="edges") as src:
        assert src.schema["geometry"] == "3D LineString"
        assert list(src.schema["properties"]) == ["breakline", "kind", "layer", "src_fid"]
    with fiona.open(path, layer="nodes") as src:
        assert src.schema["geometry"] == "3D Point"
    # An R-tree spatial index per layer, holding every feature.
    con = sqlite3.connect(path)
    try:
        indexed = {t for (t,) in con.execute(
            "SELECT table_name FROM gpkg_extensions WHERE extension_name = 'gpkg_rtree_index'")}
        assert indexed == {"triangles", "edges", "nodes"}
        for name, count in (("triangles", len(clipped_tin)), ("nodes", len(clipped_tin.points))):
            assert con.execute(f"SELECT count(*) FROM rtree_{name}_geom").fetchone()[0] == count
        # a fresh, complete file: no journal left behind, integrity intact
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        con.close()


@pytest.mark.parametrize("ext", [".shp", ".geojson", ".fgb"])
def test_write_tin_one_file_per_layer(clipped_tin, files, writer, ext):
    path = files["out"] / f"tin{ext}"
    written = write_tin(path, clipped_tin)
    assert written == [os.fspath(files["out"] / f"tin_{n}{ext}")
                       for n in ("triangles", "edges", "nodes")]
    check_tin_layers(clipped_tin, {name: (p, None) for name, p in
                                   zip(("triangles", "edges", "nodes"), written)},
                     exact=ext != ".geojson")


def test_write_tin_restores_gdal_config(clipped_tin, files):
    import pyogrio

    pyogrio.set_gdal_config_options({"OGR_SQLITE_SYNCHRONOUS": "FULL"})
    try:
        write_tin(files["out"] / "tin.gpkg", clipped_tin)
        assert pyogrio.get_gdal_config_option("OGR_SQLITE_SYNCHRONOUS") == "FULL"
    finally:
        pyogrio.set_gdal_config_options({"OGR_SQLITE_SYNCHRONOUS": None})
    write_tin(files["out"] / "tin2.gpkg", clipped_tin)
    assert pyogrio.get_gdal_config_option("OGR_SQLITE_SYNCHRONOUS") is None


@pytest.mark.parametrize("existing", [False, True])
@pytest.mark.parametrize("ext", [".gpkg", ".shp"])
def test_write_tin_failure_leaves_nothing_behind(clipped_tin, files, writer, monkeypatch,
                                                 ext, existing):
    import pyogrio
    import pyogrio.raw

    out = files["out"]
    if existing:
        write_tin(out / f"tin{ext}", clipped_tin, layers=("nodes",))
    before = {name: (out / name).read_bytes() for name in os.listdir(out)}
    target, name = (pyogrio, "write_arrow") if writer == "arrow" else (pyogrio.raw, "write")
    real = getattr(target, name)
    calls = []

    def write_then_fail(*args, **kwargs):
        calls.append(kwargs["layer"])
        real(*args, **kwargs)            # the first layers are complete ...
        if len(calls) == 2:
            raise RuntimeError("disk on fire")     # ... then the second one fails

    monkeypatch.setattr(target, name, write_then_fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_tin(out / f"tin{ext}", clipped_tin, overwrite=True)
    assert calls == ["triangles", "edges"]
    assert {name: (out / name).read_bytes() for name in os.listdir(out)} == before


def test_write_tin_needs_overwrite_and_keeps_the_old_file(clipped_tin, files):
    path = files["out"] / "tin.gpkg"
    write_tin(path, clipped_tin, layers=("nodes",))
    before = path.read_bytes()
    with pytest.raises(InputError, match="already exists"):
        write_tin(path, clipped_tin)
    assert path.read_bytes() == before
    write_tin(path, clipped_tin, overwrite=True)
    assert fiona.listlayers(path) == ["triangles", "edges", "nodes"]
    assert sorted(os.listdir(files["out"])) == ["tin.gpkg"]


@pytest.mark.parametrize("dim", [2, 3])
def test_wkb_columns_are_byte_identical_to_geos_iso_wkb(dim):
    from geotri.io.write import _WKB_LINESTRING, _WKB_POINT, _WKB_POLYGON, _Wkb

    rng = np.random.default_rng(dim)
    pts = rng.normal(size=(50, dim)) * 1e5
    pts[0] = 0.0            # zero coordinates: trailing zero bytes must survive
    rings = np.concatenate([pts.reshape(-1, 1, dim)[:48].reshape(16, 3, dim),
                            pts.reshape(-1, 1, dim)[:48].reshape(16, 3, dim)[:, :1]], axis=1)
    cases = [(pts[:, None, :], _WKB_POINT, shapely.points(pts)),
             (pts[:48].reshape(24, 2, dim), _WKB_LINESTRING,
              shapely.linestrings(pts[:48].reshape(24, 2, dim))),
             (rings, _WKB_POLYGON, shapely.polygons(rings))]
    for coords, kind, geoms in cases:
        ours = _Wkb.of_coordinates(coords, kind)
        expected = shapely.to_wkb(geoms, flavor="iso", output_dimension=dim, byte_order=1)
        assert ours.to_numpy().tolist() == expected.tolist()
        pa = pytest.importorskip("pyarrow")
        assert ours.to_arrow(pa).to_pylist() == expected.tolist()


@pytest.mark.parametrize("method", ["natural", "cubic"])
def test_raster_method_option(files, method, capsys):
    rasterio = pytest.importorskip("rasterio")
    out = files["out"]
    tin = build_tin_from_files(files["points"], breaklines=files["lines"]).validate()
    for command in (["raster", files["points"], "-o", out / "a.tif"],
                    ["tin", files["points"], "-o", out / "tin.gpkg", "--raster", out / "a.tif"]):
        code = run(*command, "--breaklines", files["lines"], "--cell-size", 40, "--method",
                   method, "--overwrite")
        assert code == 0, capsys.readouterr().err
        with rasterio.open(out / "a.tif") as src:
            values = src.read(1, masked=True).filled(np.nan)
        expected = tin.to_raster(40.0, method=method).values.astype(np.float32)
        assert np.array_equal(values, expected, equal_nan=True)
        assert not np.array_equal(values, tin.to_raster(40.0).values.astype(np.float32),
                                  equal_nan=True)
    # In another CRS: the cells are the method's values at their centres too.
    code = run("raster", files["points"], "--breaklines", files["lines"], "-o", out / "b.tif",
               "--output-crs", "EPSG:4326", "--cell-size", 0.001, "--method", method)
    assert code == 0, capsys.readouterr().err
    with rasterio.open(out / "b.tif") as src:
        values = src.read(1, masked=True).filled(np.nan)
        rows, cols = np.indices(values.shape)
        t = src.transform
        cx, cy = t.c + (cols + 0.5) * t.a, t.f + (rows + 0.5) * t.e
    x, y = pyproj.Transformer.from_crs("EPSG:4326", UTM, always_xy=True).transform(cx, cy)
    expected = tin.interpolate(x, y, method=method).astype(np.float32)
    assert np.isfinite(values).sum() > 50
    assert np.array_equal(values, expected, equal_nan=True)


def test_method_needs_a_raster(files, capsys):
    code = run("tin", files["points"], "-o", files["out"] / "tin.gpkg", "--method", "cubic")
    assert code == 2
    assert capsys.readouterr().err.strip() == "geotri: error: --method needs --raster"
    assert run("raster", files["points"], "-o", files["out"] / "r.tif", "--cell-size", 50,
               "--method", "spline") == 2
    assert "invalid choice: 'spline'" in capsys.readouterr().err


# --- the layers and the mesh, written at the same time ---------------------------------

def slow_mesh_lines(monkeypatch, calls):
    """Format the 2DM 64 lines at a time, 20 ms a block: a mesh write that
    is still under way when the layers fail."""
    import time

    import geotri.io.mesh as mesh

    real = mesh._node_lines

    def node_lines(*args):
        calls.append(1)
        time.sleep(0.02)
        return real(*args)

    monkeypatch.setattr(mesh, "_TEXT_ROWS", 64)
    monkeypatch.setattr(mesh, "_node_lines", node_lines)


def test_a_failing_layer_stops_the_mesh_written_beside_it_and_leaves_nothing(
        tmp_path, monkeypatch, capsys):
    import threading
    import time

    import pyarrow.parquet as pq

    out = tmp_path / "out"
    out.mkdir()
    write_points(tmp_path / "pts.gpkg", *site(n=20_000))
    calls = []
    slow_mesh_lines(monkeypatch, calls)
    real = pq.ParquetWriter.write_batch

    def fail_once_the_mesh_is_under_way(self, batch, *args, **kwargs):
        if "area" in batch.schema.names:
            deadline = time.monotonic() + 60
            while len(calls) < 3 and time.monotonic() < deadline:
                time.sleep(0.01)
            raise OSError(28, "No space left on device")
        return real(self, batch, *args, **kwargs)

    monkeypatch.setattr(pq.ParquetWriter, "write_batch", fail_once_the_mesh_is_under_way)
    threads = threading.active_count()
    assert run("tin", tmp_path / "pts.gpkg", "-o", out / "t.parquet", "--mesh",
               out / "t.2dm") == 2
    err = capsys.readouterr().err
    assert "t_triangles.parquet: the disk is full" in err
    assert os.listdir(out) == []                       # no output, no temporary
    assert 3 <= len(calls) < 20_000 // 64              # the mesh stopped part way
    assert threading.active_count() == threads


def test_a_failing_mesh_leaves_no_layer(tmp_path, monkeypatch, capsys):
    import geotri.io.mesh as mesh

    out = tmp_path / "out"
    out.mkdir()
    write_points(tmp_path / "pts.gpkg", *site(n=2_000))

    def fail(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mesh, "_cell_lines", fail)
    assert run("tin", tmp_path / "pts.gpkg", "-o", out / "t.parquet", "--mesh",
               out / "t.2dm") == 2
    assert "t.2dm: the disk is full" in capsys.readouterr().err
    assert os.listdir(out) == []


def test_layers_and_mesh_written_together_equal_those_written_alone(tmp_path):
    write_points(tmp_path / "pts.gpkg", *site(n=5_000))
    assert run("tin", tmp_path / "pts.gpkg", "-o", tmp_path / "t.parquet", "--mesh",
               tmp_path / "t.2dm") == 0
    tin = build_tin_from_files(str(tmp_path / "pts.gpkg")).validate()
    alone = tmp_path / "alone"
    alone.mkdir()
    write_tin(alone / "t.parquet", tin, layers=("triangles", "nodes"))
    write_2dm(alone / "t.2dm", tin)
    for name in ("t_triangles.parquet", "t_nodes.parquet", "t.2dm"):
        assert (tmp_path / name).read_bytes() == (alone / name).read_bytes(), name


# --- replace and tag polygons -------------------------------------------------------

def write_polygons(path, polygons, properties, crs=UTM):
    """A polygon layer with the given fields ({name: fiona type}) and rows of values."""
    fields, rows = properties
    schema = {"geometry": "Polygon", "properties": fields}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.writerecords([{"geometry": shapely.geometry.mapping(p), "properties": row}
                          for p, row in zip(polygons, rows)])
    return path


POND = shapely.box(*(ORIGIN + 200), *(ORIGIN + 450))
FIELDS = [shapely.box(*ORIGIN, *(ORIGIN + [500, 1000])),
          shapely.box(*(ORIGIN + [300, 600]), *(ORIGIN + 1000))]


@pytest.mark.parametrize("option, level", [("zfield=level", 104.25), ("z=101.5", 101.5)])
def test_replace_from_a_file_is_flat_inside(files, tmp_path, option, level):
    lakes = write_polygons(tmp_path / "lakes.gpkg", [POND],
                           ({"level": "float"}, [{"level": 104.25}]))
    out = tmp_path / "tin.gpkg"
    assert run("tin", files["points"], "--replace", f"{lakes}|{option}", "-o", out,
               "--quiet") == 0
    tin = build_tin_from_files(files["points"], replace=f"{lakes}|{option}").validate()
    q = ORIGIN + 200 + np.random.default_rng(3).random((500, 2)) * 250
    assert (tin.interpolate(q[:, 0], q[:, 1]) == level).all()
    import pyogrio
    nodes = pyogrio.read_dataframe(out, layer="nodes")
    xyz = shapely.get_coordinates(nodes.geometry, include_z=True)
    at = shapely.intersects_xy(POND, xyz[:, 0], xyz[:, 1])
    assert at.sum() >= 4 and (xyz[at, 2] == level).all()
    assert "tag" not in pyogrio.read_info(out, layer="triangles")["fields"]


@pytest.mark.parametrize("ext", [".gpkg", ".shp", ".parquet"])
def test_tag_field_in_every_triangles_output(files, tmp_path, ext):
    import pyogrio
    landuse = write_polygons(tmp_path / "landuse.gpkg", FIELDS,
                             ({"class": "str"}, [{"class": "wood"}, {"class": "town"}]))
    out = tmp_path / f"tin{ext}"
    assert run("tin", files["points"], "--tag", f"{landuse}|field=class", "-o", out,
               "--quiet") == 0
    path = out if ext == ".gpkg" else tmp_path / f"tin_triangles{ext}"
    if ext == ".parquet":           # (this GDAL has no Parquet driver)
        import pyarrow.parquet as pq
        table = pq.read_table(path)
        tags = table["tag"].to_pylist()
        geometries = shapely.from_wkb(table["geometry"].to_numpy(zero_copy_only=False))
    else:
        triangles = pyogrio.read_dataframe(path, layer="triangles" if ext == ".gpkg" else None)
        tags = [None if v is None or v != v else v for v in triangles["tag"]]
        geometries = triangles.geometry.values
    tin = build_tin_from_files(files["points"], tag=f"{landuse}|field=class").validate()
    expected = [None if masked else v for v, masked in zip(tin.tags.data, tin.tags.mask)]
    assert tags == expected
    assert tags.count(None) == tin.tags.mask.sum() > 0
    # The areas per value are shapely's: the later polygon wins where they overlap.
    cover = shapely.union_all(shapely.polygons(tin.points[tin.triangles]))
    wood = shapely.intersection(shapely.difference(FIELDS[0], FIELDS[1]), cover).area
    area = shapely.area(geometries)
    assert np.isclose(area[np.array(tags) == "wood"].sum(), wood, rtol=1e-9)


@pytest.mark.parametrize("spec, message", [
    ("{lakes}", "feature 1: a replace polygon needs a z"),
    ("{lakes}|zfield=depth", "z field 'depth' not found"),
    ("{lakes}|z=high", "z=high is not a finite number"),
    ("{lakes}|field=level", "cannot read the option 'field=level'"),
])
def test_bad_replace_layers_exit_2_naming_them(files, tmp_path, capsys, spec, message):
    lakes = write_polygons(tmp_path / "lakes.gpkg", [POND],
                           ({"level": "float"}, [{"level": 104.25}]))
    assert run("tin", files["points"], "--replace", spec.format(lakes=lakes),
               "-o", tmp_path / "tin.gpkg") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("geotri: error:") and message in err[0]
    assert not (tmp_path / "tin.gpkg").exists()


@pytest.mark.parametrize("spec, message", [
    ("{landuse}", "a tag layer needs the field of its values"),
    ("{landuse}|field=kind", "field 'kind' not found; fields: 'class'"),
])
def test_bad_tag_layers_exit_2_naming_them(files, tmp_path, capsys, spec, message):
    landuse = write_polygons(tmp_path / "landuse.gpkg", FIELDS[:1],
                             ({"class": "str"}, [{"class": "wood"}]))
    assert run("tin", files["points"], "--tag", spec.format(landuse=landuse),
               "-o", tmp_path / "tin.gpkg") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_replace_and_tag_are_refused_by_the_tiled_tin(files, tmp_path, capsys):
    lakes = write_polygons(tmp_path / "lakes.gpkg", [POND],
                           ({"level": "float"}, [{"level": 104.25}]))
    assert run("tin", files["points"], "--replace", f"{lakes}|z=1", "--tile-size", 500,
               "-o", tmp_path / "parts") == 2
    assert "--replace is not available with --tile-size" in capsys.readouterr().err


def test_the_sample_tin_with_water_replaced_and_tagged(tmp_path):
    import pyogrio
    out = tmp_path / "tin_edited.gpkg"
    water, outline = f"{SAMPLE}/water.gpkg|zfield=level", \
        f"{SAMPLE}/boundary.gpkg|layername=basin_outline|field=what"
    with pytest.warns(Warning):             # the outline beyond the points (as without it)
        assert run("tin", SAMPLE / "elevation_points.gpkg", "--soft-breaklines",
                   SAMPLE / "rivers.gpkg", "--replace", water, "--tag", outline, "-o", out,
                   "--quiet") == 0
        tin = build_tin_from_files(SAMPLE / "elevation_points.gpkg",
                                   soft_breaklines=SAMPLE / "rivers.gpkg", replace=water,
                                   tag=outline).validate()
    polygon = pyogrio.read_dataframe(SAMPLE / "water.gpkg").to_crs(tin.crs).geometry[0]
    at = shapely.intersects_xy(polygon, tin.points[:, 0], tin.points[:, 1])
    assert at.sum() >= 138 and (tin.z[at] == 0.3).all()
    triangles = pyogrio.read_dataframe(out, layer="triangles")
    assert triangles["tag"].notna().sum() == tin.tags.count() > 0.9 * len(tin)


@pytest.mark.parametrize("ext", [".gpkg", ".shp", ".parquet"])
def test_numeric_tags_are_written_with_nulls(tmp_path, ext):
    from geotri.tin import Layer, build_tin
    xy, z = site()
    tin = build_tin(np.column_stack([xy, z]),
                    tag=Layer(FIELDS, values=[4, 9], name="landuse")).validate()
    paths = write_tin(tmp_path / f"tin{ext}", tin, crs=UTM, layers=("triangles",))
    if ext == ".parquet":
        import pyarrow.parquet as pq
        column = pq.read_table(paths[0])["tag"]
        assert str(column.type) == "int64"
        tags = column.to_pylist()
    else:
        import pyogrio
        _, _, _, fields = pyogrio.raw.read(paths[0], columns=["tag"], read_geometry=False)
        tags = [None if v != v else int(v) for v in fields[0].astype(float)]
    assert tags == [None if m else int(v) for v, m in zip(tin.tags.data, tin.tags.mask)]
    assert tags.count(None) > 0 and {4, 9} <= set(tags)
