"""geotri.tiled with breaklines: the tiled TIN equals the single run's.

Equal means: the same triangles as sets of source ids (points: their row;
breakline row r: LINE_ID_BASE + r; crossing c of the lines: CROSSING_ID_BASE
+ c, see geotri.tiled.source_ids), each owned once, with the single run's z
at every vertex, and the union of the tiles a valid triangulation.  The
lines cross several seams, run along one, cross each other on and near
seams, end inside tiles; some points lie exactly on them.
"""
import os
import warnings

import numpy as np
import pytest
import shapely

import geotri
from geotri import tiled
from geotri.predicates import orient2d
from geotri.tiled import CROSSING_ID_BASE, LINE_ID_BASE, TileGrid, array_reader, tile_triangles
from test_tiled import blobs, duplicate_rich, gridded, uniform

ORIGIN = np.array([500_000.0, 5_000_000.0])


def line(coords):
    c = np.asarray(coords, float)
    c[:, :2] += ORIGIN
    return shapely.LineString(c)


def lines_over_1000_m():
    """Hard and soft lines over the 1000 m square of the point sets."""
    hard = [line([(50, 100, 10), (950, 900, 30)]),
            line([(100, 800, 20), (400, 300, 5), (900, 150, 40)]),
            line([(300, 10, 3), (300, 990, 9)]),                 # along the seam x = 300
            line([(150, 600, 1), (450, 600, 2)]),                # crosses it at (300, 600)
            line([(620, 640, 4), (700, 700, 6), (660, 760, 8)])]  # inside tiles
    soft = [line([(20, 500), (980, 520)]), line([(500, 30), (510, 970)]),
            # soft x soft on the seam x = 300, at (300, 300); and near x = 150
            line([(250, 250), (350, 350)]), line([(250, 350), (350, 250)]),
            line([(140, 700), (160, 720)]), line([(140.000001, 720), (160, 700.5)])]
    return hard, soft


def on_the_lines(lines, count, seed):
    """Points exactly on the lines' segments (orient2d == 0), with their own z."""
    rng = np.random.default_rng(seed)
    out = []
    for geom in lines:
        xy = shapely.get_coordinates(geom)
        for a, b in zip(xy[:-1], xy[1:]):
            for t in np.arange(1, 8) / 8:          # dyadic: often exact
                p = a + t * (b - a)
                if orient2d(a, b, p) == 0 and len(out) < count:
                    out.append([*p, rng.random() * 50])
    return np.array(out).reshape(-1, 3)


def single_run(points, hard, soft, **rules):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tin = geotri.tin.build_tin(points, breaklines=hard, soft_breaklines=soft,
                                   **rules).validate()
    ids = tiled.source_ids(tin, len(points))
    assert len(set(ids.tolist())) == len(ids)
    return tin, {frozenset(t) for t in ids[tin.triangles].tolist()}, dict(zip(ids.tolist(),
                                                                           tin.z.tolist()))


def breakline_edges(triangles, kinds):
    """``{(frozenset of the two source ids, kind)}`` of the breakline edges."""
    t = np.asarray(triangles)
    ends = np.stack([t, np.roll(t, -1, axis=1)], axis=2).reshape(-1, 2)
    kinds = np.asarray(kinds).reshape(-1)
    return {(frozenset(e), int(k)) for e, k in zip(ends[kinds >= 0].tolist(),
                                                    kinds[kinds >= 0].tolist())}


def grid_of(points, lines, size):
    xy = np.concatenate([points[:, :2], lines.vertex_xy])
    return TileGrid.covering((*xy.min(axis=0), *xy.max(axis=0)), size)


def assert_same(triangles, xyz, expected, z_of):
    got = {frozenset(t) for t in np.asarray(triangles).tolist()}
    assert len(got) == len(triangles), "a triangle was owned twice"
    assert got == expected, f"{len(got - expected)} extra, {len(expected - got)} missing"
    assert [z_of[i] for i in np.asarray(triangles).ravel().tolist()] == \
        xyz[:, :, 2].ravel().tolist()


SETS = {"uniform": uniform, "clustered": blobs, "duplicates": duplicate_rich}


# --- the single run: crossings from the lines alone -----------------------------------------

def test_a_crossing_does_not_depend_on_the_points():
    """A point exactly on a line, between its start and a crossing, split the line
    there before the crossing was computed: the crossing's rounding then depended
    on the points (so two tiles seeing different points made different vertices).
    Found from the lines alone, it is the same with or without the point."""
    a, b, p = (0.0, 0.0), (30.0, 10.0), (6.0, 2.0)
    u, w = (10.856491671436244, -12.631894934039003), (18.01274465206397, 20.821620360643678)
    hard = [shapely.LineString([(*a, 1), (*b, 2)]), shapely.LineString([(*u, 3), (*w, 4)])]
    corners = np.array([[-5, -20, 0], [40, -20, 0], [40, 30, 0], [-5, 30, 0.]])
    alone = geotri.tin.build_tin(corners, breaklines=hard).validate()
    with_point = geotri.tin.build_tin(np.concatenate([corners, [[*p, 1]]]),
                                      breaklines=hard).validate()
    made = alone.points[alone.source_index < 0]
    assert len(made) == 1
    assert with_point.points[with_point.source_index < 0].tolist() == made.tolist()
    assert alone.crossing_index[alone.source_index < 0].tolist() == [0]
    prepared = geotri.tin.line_rows(hard).prepared
    assert prepared.crossing_xy.tolist() == made.tolist()


def test_source_ids_name_every_vertex_once():
    points = uniform(500)
    hard, soft = lines_over_1000_m()
    tin = geotri.tin.build_tin(points, breaklines=hard, soft_breaklines=soft).validate()
    ids = tiled.source_ids(tin, len(points))
    crossings = ids[ids >= CROSSING_ID_BASE] - CROSSING_ID_BASE
    assert sorted(crossings.tolist()) == list(range(len(crossings))) and len(crossings) >= 6
    line_ids = ids[(ids >= LINE_ID_BASE) & (ids < CROSSING_ID_BASE)] - LINE_ID_BASE
    assert len(line_ids) == sum(len(shapely.get_coordinates(g)) for g in hard + soft)
    assert ((ids < len(points)) | (ids >= LINE_ID_BASE)).all()


# --- tiles alone (no cluster) -----------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(SETS))
@pytest.mark.parametrize("tile_size,halo", [(300.0, 40.0), (150.0, 5.0), (90.0, 20.0)])
def test_tiles_with_breaklines_give_the_single_runs_triangles_and_z(name, tile_size, halo):
    hard, soft = lines_over_1000_m()
    points = np.concatenate([SETS[name](2500), on_the_lines(hard + soft, 40, 7)])
    tin, expected, z_of = single_run(points, hard, soft)
    assert (tin.vertex_kind == geotri.tin.CROSSING).sum() >= 6
    lines = geotri.tin.line_rows(hard, soft)
    grid = grid_of(points, lines, tile_size)
    # A window takes the lines near it, not all of them.
    near, rows, _ = tiled._lines_near(lines, [grid.window(0, halo)])
    assert len(near.xy) == len(rows) < len(lines.xy)
    parts = [tile_triangles(array_reader(points), grid, t, halo, lines=lines)
             for t in range(len(grid))]
    assert_same(np.concatenate([p.triangles for p in parts]),
                np.concatenate([p.xyz for p in parts]), expected, z_of)


@pytest.mark.parametrize("crossing_z,merge_z", [("max", "first"), ("last", "mean")])
def test_the_z_rules_are_the_single_runs(crossing_z, merge_z):
    """Points on the lines and duplicates meet the lines' own z: the rules pick the
    same value in every tile (claims in the single run's order)."""
    hard, soft = lines_over_1000_m()
    lines = geotri.tin.line_rows(hard, soft)
    # Two points exactly at crossings: the vertex is the point's, with the lines' z too.
    at = np.column_stack([lines.prepared.crossing_xy[:2], [7.0, 8.0]])
    points = np.concatenate([duplicate_rich(2000, seed=9), on_the_lines(hard, 60, 8), at])
    rules = {"crossing_z": crossing_z, "merge_z": merge_z}
    tin, expected, z_of = single_run(points, hard, soft, **rules)
    assert len(tin.crossings) > 0
    ids = tiled.source_ids(tin, len(points))
    assert {len(points) - 2, len(points) - 1} <= set(ids.tolist())
    at_points = {tuple(p) for p in points[:, :2].tolist()}
    assert len(ids[ids >= CROSSING_ID_BASE]) == sum(
        tuple(c) not in at_points for c in lines.prepared.crossing_xy.tolist())
    grid = grid_of(points, lines, 200.0)
    parts = [tile_triangles(array_reader(points), grid, t, 30.0, lines=lines, **rules)
             for t in range(len(grid))]
    assert_same(np.concatenate([p.triangles for p in parts]),
                np.concatenate([p.xyz for p in parts]), expected, z_of)


@pytest.mark.parametrize("tile_size", [17.0, 10.0])
def test_tiles_of_a_grid_with_breaklines(tile_size):
    """A 1 m grid (cocircular everywhere): lines along a grid row (through every
    point), along the diagonals, across cells, crossing on grid points and seams."""
    points = gridded(2500)
    hard = [line([(0, 10, 5), (49, 10, 5)]), line([(3.5, 0, 1), (40.5, 49, 2)]),
            line([(20, 2, 0), (20, 47, 3)])]
    soft = [line([(0, 0), (49, 49)]), line([(10.25, 40), (45, 5.5)]),
            line([(34, 30), (34, 40)])]
    tin, expected, z_of = single_run(points, hard, soft)
    lines = geotri.tin.line_rows(hard, soft)
    grid = grid_of(points, lines, tile_size)
    parts = [tile_triangles(array_reader(points), grid, t, 2.0, lines=lines)
             for t in range(len(grid))]
    assert_same(np.concatenate([p.triangles for p in parts]),
                np.concatenate([p.xyz for p in parts]), expected, z_of)


def test_a_tile_with_line_vertices_but_no_points_owns_their_triangles():
    """A line's end in a tile without points (and beyond the points' box)."""
    points = uniform(800, seed=3)
    hard = [line([(-150, 500, 7), (400, 520, 8)])]
    soft = [line([(600, 1100), (700, 400)])]
    tin, expected, z_of = single_run(points, hard, soft)
    lines = geotri.tin.line_rows(hard, soft)
    grid = grid_of(points, lines, 250.0)
    alone = int(grid.owner_of(ORIGIN[None] + [[-150, 500]])[0])
    assert not grid.inside_owned(alone, points[:, :2]).any()
    parts = [tile_triangles(array_reader(points), grid, t, 30.0, lines=lines)
             for t in range(len(grid))]
    assert len(parts[alone].triangles)
    assert_same(np.concatenate([p.triangles for p in parts]),
                np.concatenate([p.xyz for p in parts]), expected, z_of)


# --- on a cluster -----------------------------------------------------------------------------

@pytest.fixture(scope="module", params=[1, 3], ids=["1worker", "3workers"])
def client(request):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=request.param, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as c:
        yield c


def check_dataset(path, job, expected, z_of, single):
    """The expected triangles once each, the single run's z and breakline edges."""
    import pyarrow.dataset as ds

    triangles = tiled.read_triangles(path)
    got = {frozenset(t) for t in triangles.tolist()}
    assert len(got) == len(triangles) == job.triangles
    assert got == expected
    table = ds.dataset(os.fspath(path), format="parquet", ignore_prefixes=["_"]).to_table()
    tris = np.column_stack([table.column(f"v{k}").to_numpy() for k in range(3)])
    kinds = np.column_stack([table.column(f"k{k}").to_numpy() for k in range(3)])
    tin, n_points = single
    ids = tiled.source_ids(tin, n_points)
    expected_edges = breakline_edges(ids[tin.triangles], tin.edge_kind)
    assert breakline_edges(tris, kinds) == expected_edges
    assert {k for _, k in expected_edges} == {geotri.tin.HARD, geotri.tin.SOFT}
    union = tiled.read_triangulation(path).validate()
    assert dict(zip(union.source_index.tolist(), union.z.tolist())) == \
        {i: z_of[i] for i in union.source_index.tolist()}


@pytest.mark.parametrize("name,tile_size", [("uniform", 250.0), ("duplicates", 180.0)])
def test_cluster_result_with_breaklines_equals_the_single_run(client, tmp_path, name,
                                                               tile_size):
    hard, soft = lines_over_1000_m()
    points = np.concatenate([SETS[name](3000), on_the_lines(hard + soft, 30, 5)])
    tin, expected, z_of = single_run(points, hard, soft)
    job = tiled.build_tin(points, tile_size=tile_size, output=tmp_path / "b", client=client,
                          breaklines=hard, soft_breaklines=soft)
    check_dataset(tmp_path / "b", job, expected, z_of, (tin, len(points)))


def test_cluster_result_of_a_grid_with_breaklines(client, tmp_path):
    points = gridded(3600)
    hard = [line([(0, 30, 5), (59, 30, 5)]), line([(2.5, 0, 1), (50.5, 59, 2)])]
    soft = [line([(0, 59), (59, 0)]), line([(12.25, 3), (12.25, 55)])]
    tin, expected, z_of = single_run(points, hard, soft)
    job = tiled.build_tin(points, tile_size=23.0, output=tmp_path / "g", client=client,
                          breaklines=hard, soft_breaklines=soft)
    check_dataset(tmp_path / "g", job, expected, z_of, (tin, len(points)))


def test_bad_breaklines_are_refused_before_the_job(tmp_path):
    bad = [shapely.Point(500_100, 5_000_100)]
    with pytest.raises(geotri.InputError, match="layer 'breaklines', feature 0: geometry is "
                                                "Point"):
        tiled.build_tin(uniform(200), tile_size=300.0, output=tmp_path / "x", workers=1,
                        processes=False, breaklines=bad)
    assert not os.listdir(tmp_path)


# --- the command line -------------------------------------------------------------------------

from test_tiled import las_tiles  # noqa: E402,F401  (the fixture: four LAS/LAZ tiles)


def write_lines(path, lines):
    import fiona

    schema = {"geometry": "3D LineString" if lines[0].has_z else "LineString",
              "properties": {}}
    with fiona.open(path, "w", driver="GPKG", crs="EPSG:32632", schema=schema) as dst:
        dst.writerecords({"geometry": shapely.geometry.mapping(g), "properties": {}}
                         for g in lines)
    return str(path)


def test_tin_command_with_tile_size_and_breaklines(las_tiles, tmp_path, capsys):
    from geotri.cli import main
    from geotri.io import read_points
    from geotri.io.tin import read_breaklines

    hard, soft = lines_over_1000_m()
    hard_path = write_lines(tmp_path / "hard.gpkg", hard)
    soft_path = write_lines(tmp_path / "soft.gpkg", soft)
    layers = [read_points(p, classes=[2]) for p in las_tiles]
    point_ids = np.concatenate([(np.int64(k) << tiled.FILE_ID_SHIFT) + layer.fid
                                for k, layer in enumerate(layers)])
    points = np.concatenate([np.column_stack([layer.xy, layer.z]) for layer in layers])
    read_hard, read_soft = read_breaklines([hard_path], [soft_path], "EPSG:32632")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tin = geotri.tin.build_tin(points, breaklines=read_hard,
                                   soft_breaklines=read_soft).validate()
    ids = tiled.source_ids(tin, len(points), point_ids)
    expected = {frozenset(t) for t in ids[tin.triangles].tolist()}
    pattern = os.path.join(os.path.dirname(las_tiles[0]), "tile*.la[sz]")
    out = tmp_path / "tin_parts"
    assert main(["tin", pattern, "--classes", "2", "--workers", "1", "--tile-size", "300",
                 "-o", f"{out}/", "--breaklines", hard_path,
                 "--soft-breaklines", soft_path]) == 0
    assert f"{len(tin):,} triangles from 4 file(s)" in capsys.readouterr().out
    triangles = tiled.read_triangles(out)
    assert {frozenset(t) for t in triangles.tolist()} == expected and \
        len(triangles) == len(expected)
    tiled.read_triangulation(out).validate()


@pytest.mark.parametrize("name,tile_size,cell_size", [("uniform", 250.0, 2.5),
                                                      ("duplicates", 180.0, 1.5)])
def test_the_dem_with_breaklines_crossing_seams_is_the_single_runs_cell_for_cell(
        client, tmp_path, name, tile_size, cell_size):
    from test_tiled_raster import check_dem

    hard, soft = lines_over_1000_m()
    points = np.concatenate([SETS[name](3000), on_the_lines(hard + soft, 30, 5)])
    tin, expected, z_of = single_run(points, hard, soft)
    job = tiled.build_tin(points, tile_size=tile_size, output=tmp_path / "b", client=client,
                          breaklines=hard, soft_breaklines=soft, raster=tmp_path / "dem.vrt",
                          cell_size=cell_size)
    check_dataset(tmp_path / "b", job, expected, z_of, (tin, len(points)))
    check_dem(job, tin.to_raster(cell_size))
