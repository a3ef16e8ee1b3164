"""geotri.tiled: the tiled TIN on a real Dask LocalCluster equals the single run.

Equal means: the same triangles as sets of source ids (the row of each
vertex's first point), each owned by exactly one tile, with the single run's
z at every vertex; the union of the tiles is a valid triangulation.
"""
import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import geotri
from geotri import InputError, tiled
from geotri.tiled import FILE_ID_SHIFT, TileGrid, array_reader, tile_triangles

ROOT = Path(__file__).resolve().parents[1]


# --- point sets --------------------------------------------------------------------------

def uniform(n, seed=1):
    rng = np.random.default_rng(seed)
    return rng.random((n, 3)) * [1000, 1000, 50] + [500_000, 5_000_000, 0]


def blobs(n, seed=2):
    """Gaussian clusters of different spread: dense cores, empty gaps between."""
    rng = np.random.default_rng(seed)
    centres = rng.random((5, 2)) * 1000
    xy = np.concatenate([rng.normal(centres[k], 20 + 25 * k, size=(n // 5, 2))
                         for k in range(5)])
    return np.column_stack([xy + [500_000, 5_000_000], rng.random(len(xy)) * 10])


def duplicate_rich(n, seed=3):
    """30 % more rows repeating an xy with another z (LiDAR's later returns), shuffled."""
    rng = np.random.default_rng(seed)
    base = uniform(n, seed)
    rows = rng.integers(0, n, int(0.3 * n))
    again = base[rows].copy()
    again[:, 2] = rng.random(len(rows)) * 50
    points = np.concatenate([base, again])
    return points[rng.permutation(len(points))]


def gridded(n, seed=4):
    """A regular 1 m grid (every cell's four corners cocircular), shuffled."""
    side = int(np.sqrt(n))
    x, y = np.meshgrid(np.arange(side, dtype=float), np.arange(side, dtype=float))
    rng = np.random.default_rng(seed)
    points = np.column_stack([x.ravel() + 500_000, y.ravel() + 5_000_000,
                              rng.random(side * side)])
    return points[rng.permutation(len(points))]


SETS = {"uniform": uniform, "clustered": blobs, "duplicates": duplicate_rich}


def single_run(points):
    """The single run's triangles as a set of frozensets of rows, and z by row."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tin = geotri.tin.build_tin(points).validate()
    triples = tin.source_index[tin.triangles]
    return tin, {frozenset(t) for t in triples.tolist()}, dict(zip(tin.source_index.tolist(),
                                                                 tin.z.tolist()))


def assert_equal_to_single(triangles, single_set, count=None):
    got = {frozenset(t) for t in np.asarray(triangles).tolist()}
    assert len(got) == len(triangles), "a triangle was owned twice"
    assert got == single_set, (f"{len(got - single_set)} extra, "
                               f"{len(single_set - got)} missing triangles")
    if count is not None:
        assert len(triangles) == count


# --- the tile function alone (no cluster) ---------------------------------------------------

@pytest.mark.parametrize("name", sorted(SETS))
@pytest.mark.parametrize("tile_size,halo", [(400.0, 60.0), (170.0, 5.0), (90.0, 30.0)])
def test_tiles_give_the_single_runs_triangles_and_z(name, tile_size, halo):
    points = SETS[name](4000)
    tin, expected, z_of = single_run(points)
    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)),
                             tile_size)
    reader = array_reader(points)
    parts = [tile_triangles(reader, grid, t, halo) for t in range(len(grid))]
    triangles = np.concatenate([p.triangles for p in parts])
    assert_equal_to_single(triangles, expected, len(tin))
    xyz = np.concatenate([p.xyz for p in parts])
    assert [z_of[i] for i in triangles.ravel().tolist()] == xyz[:, :, 2].ravel().tolist()
    # A halo of 5 m (under one point spacing) cannot suffice: windows grew.
    if halo == 5.0:
        assert sum(p.retries for p in parts) > 0


@pytest.mark.parametrize("merge_z", ["mean", "first", "last"])
def test_a_reader_in_another_order_keeps_the_first_row_and_the_merged_z(merge_z):
    """Copies of one xy are merged as the single run merges them: the vertex is
    the first row by source id, its z the rule's over the rows in that order,
    whatever order a window's points come in (files read in another order)."""
    points = duplicate_rich(3000, seed=8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tin = geotri.tin.build_tin(points, merge_z=merge_z).validate()
    expected = {frozenset(t) for t in tin.source_index[tin.triangles].tolist()}
    z_of = dict(zip(tin.source_index.tolist(), tin.z.tolist()))
    forward = array_reader(points)

    def backward(box):
        xy, z, ids = forward(box)
        return xy[::-1], z[::-1], ids[::-1]

    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)), 300.0)
    parts = [tile_triangles(backward, grid, t, 150.0, merge_z=merge_z) for t in range(len(grid))]
    assert any(p.attempts == 1 for p in parts)             # read once: in its order
    triangles = np.concatenate([p.triangles for p in parts])
    assert_equal_to_single(triangles, expected, len(tin))
    xyz = np.concatenate([p.xyz for p in parts])
    assert [z_of[i] for i in triangles.ravel().tolist()] == xyz[:, :, 2].ravel().tolist()


def test_a_tile_that_sees_too_few_points_grows_its_window():
    """Three points alone in a tile's window are collinear: not an error, a wider window."""
    points = np.array([[0, 0, 1], [1, 0, 1], [2, 0, 1], [1, 50, 3], [60, 60, 2], [0, 60, 4]],
                      float)
    _, expected, _ = single_run(points)
    grid = TileGrid.covering((0, 0, 60, 60), 10.0)
    parts = [tile_triangles(array_reader(points), grid, t, 1.0) for t in range(len(grid))]
    assert_equal_to_single(np.concatenate([p.triangles for p in parts]), expected)
    assert parts[0].retries >= 1


def test_corner_tiles_read_thin_boxes_along_the_hull_not_the_whole_box():
    """The triangles on the convex hull of uniform points are long slivers whose
    circles reach along the whole border: a tile reads their thin lenses (and the
    wedges beyond its hull edges) as boxes of their own, not the strip of B
    around them (which, at a corner, was all of B)."""
    points = uniform(40000, seed=5)
    _, expected, _ = single_run(points)
    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)), 250.0)
    parts = [tile_triangles(array_reader(points), grid, t, 50.0) for t in range(len(grid))]
    assert_equal_to_single(np.concatenate([p.triangles for p in parts]), expected)
    assert max(p.points_read for p in parts) < 0.2 * len(points)
    assert any(len(p.windows) > 2 for p in parts)          # some did need more boxes


def test_border_tiles_triangulate_once_with_the_default_halo():
    """The strips along the sides of B read with a border tile's first window
    hold the lenses of the hull triangles' circles: no tile triangulates twice."""
    points = uniform(40000, seed=5)
    _, expected, _ = single_run(points)
    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)), 250.0)
    halo = 8 * np.sqrt(1000 * 1000 / len(points))           # build_tin's default
    parts = [tile_triangles(array_reader(points), grid, t, halo) for t in range(len(grid))]
    assert_equal_to_single(np.concatenate([p.triangles for p in parts]), expected)
    assert [p.attempts for p in parts] == [1] * len(grid)
    assert max(p.points_read for p in parts) < 0.12 * len(points)


def exact_circle(a, b, c):
    """Centre and squared radius of the circle through three points, exactly."""
    from fractions import Fraction as F

    (ax, ay), (bx, by), (cx, cy) = [(F(float(p[0])), F(float(p[1]))) for p in (a, b, c)]
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    ux = ((ax * ax + ay * ay) * (by - cy) + (bx * bx + by * by) * (cy - ay)
          + (cx * cx + cy * cy) * (ay - by)) / d
    uy = ((ax * ax + ay * ay) * (cx - bx) + (bx * bx + by * by) * (ax - cx)
          + (cx * cx + cy * cy) * (bx - ax)) / d
    return ux, uy, (ux - ax) ** 2 + (uy - ay) ** 2


def test_circumcircles_bound_their_rounding_error():
    """Far from the origin (UTM), with needles and nearly collinear triples, the
    exact centre lies within the bound of the computed one and the exact
    radius within the bound of the computed radius; collinear: unbounded."""
    from fractions import Fraction as F

    rng = np.random.default_rng(11)
    base = rng.random((300, 2)) * 10 + [500_000.0, 5_000_000.0]
    points = np.concatenate([base, base + rng.normal(0, 1e-7, base.shape),
                             base + [3.0, 1e-9]])
    n = len(base)
    tris = np.concatenate([rng.integers(0, n, (300, 3)),
                           np.column_stack([np.arange(n), np.arange(n) + n,
                                            np.arange(n) + 2 * n])])
    tris = tris[[len(set(t)) == 3 for t in tris.tolist()]]
    centre, radius, error = tiled._circumcircles(points, tris)
    checked = 0
    for t, (i, j, k) in enumerate(tris.tolist()):
        a, b, c = points[i], points[j], points[k]
        cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if cross == 0 or not np.isfinite(error[t]):
            assert not np.isfinite(radius[t] + error[t])
            continue
        ux, uy, r2 = exact_circle(a, b, c)
        e = F(float(error[t]))
        assert (F(float(centre[t, 0])) - ux) ** 2 + (F(float(centre[t, 1])) - uy) ** 2 <= e * e
        r = F(float(radius[t]))
        assert (r - e) ** 2 <= r2 <= (r + e) ** 2 or r < e
        checked += 1
    assert checked > 400
    collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    c, r, e = tiled._circumcircles(collinear, np.array([[0, 1, 2]]))
    assert np.isinf(r[0]) and np.isinf(e[0])
    assert not tiled._disks_clear(c, r + e, [(5.0, 5.0, 6.0, 6.0)])[0]


def test_disks_clear_as_the_distance_to_each_piece_says():
    rng = np.random.default_rng(12)
    centre = rng.random((500, 2)) * 100
    reach = rng.random(500) * 20
    pieces = [(0.0, 0.0, 10.0, 100.0), (60.0, 40.0, 70.0, 45.0)]
    clear = tiled._disks_clear(centre, reach, pieces)
    expected = np.ones(500, bool)
    for x0, y0, x1, y1 in pieces:
        nearest = np.column_stack([np.clip(centre[:, 0], x0, x1), np.clip(centre[:, 1], y0, y1)])
        expected &= np.hypot(*(centre - nearest).T) > reach
    assert clear.tolist() == expected.tolist()
    assert 0 < clear.sum() < 500


class WindowSource:
    """A source of the caller's: points made on demand (here: from an array)."""

    def __init__(self, points):
        self.points = points
        self.bounds = (*points[:, :2].min(axis=0), *points[:, :2].max(axis=0))
        self.count = len(points)

    def read_window(self, box):
        return array_reader(self.points)(box)


def test_a_window_source_of_the_callers(thread_client, tmp_path):
    points = blobs(5000)
    tin, expected, _ = single_run(points)
    job = tiled.build_tin(WindowSource(points), tile_size=200.0, output=tmp_path / "w",
                          client=thread_client)
    check_dataset(tmp_path / "w", job, expected, len(tin))


def test_a_tile_job_runs_without_the_huge_page_advice(tmp_path):
    """Reading, triangulating and writing a tile fill fresh arrays once:
    the whole task runs with numpy's huge-page advice off, and the caller's
    setting is back afterwards (the task as a worker runs it)."""
    import importlib
    name = "numpy._core.multiarray" if np.__version__ >= "2" else "numpy.core.multiarray"
    toggle = importlib.import_module(name)._set_madvise_hugepage
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        pytest.skip("the variable decides")

    def advice_now():
        state = toggle(False)
        toggle(state)
        return state

    class Recording(WindowSource):
        def read_window(self, box):
            self.advice.append(advice_now())
            return super().read_window(box)

    points = uniform(3000, seed=9)
    source = Recording(points)
    source.advice = []
    before = toggle(True)
    try:
        grid = TileGrid.covering(source.bounds, 400.0)
        rules = {"merge_z": "mean", "crossing_z": "min", "z_tolerance": 0.0}
        stats = tiled._tile_job(("custom", source), grid, 0, 50.0, rules, str(tmp_path), None)
        assert stats["triangles"] > 0 and os.path.exists(stats["path"])
        assert source.advice and not any(source.advice)
        assert advice_now() is True
    finally:
        toggle(before)


@pytest.mark.parametrize("tile_size", [17.0, 40.0])
def test_tiles_of_a_grid_give_the_single_runs_triangles(tile_size):
    points = gridded(3600)
    _, expected, _ = single_run(points)
    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)),
                             tile_size)
    parts = [tile_triangles(array_reader(points), grid, t, 3.0) for t in range(len(grid))]
    assert_equal_to_single(np.concatenate([p.triangles for p in parts]), expected)


# --- on a cluster -----------------------------------------------------------------------------

@pytest.fixture(scope="module", params=[1, 3], ids=["1worker", "3workers"])
def thread_client(request):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=request.param, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


@pytest.fixture(scope="module")
def process_client():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


def check_dataset(path, job, expected, count):
    """The dataset holds the expected triangles once each, and adds up everywhere."""
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    # Only the parts and _metadata (a killed worker's half-written part is gone).
    parts = sorted(p for p in os.listdir(path) if p != "_metadata")
    assert all(p.startswith("part-") and p.endswith(".parquet") for p in parts), parts
    assert len(parts) == sum(1 for t in job.tiles if t["triangles"])
    triangles = tiled.read_triangles(path)
    assert_equal_to_single(triangles, expected, count)
    assert job.triangles == count == sum(t["triangles"] for t in job.tiles)
    assert ds.parquet_dataset(os.path.join(path, "_metadata")).to_table().num_rows == count
    geo = json.loads(pq.read_schema(os.path.join(path, parts[0])).metadata[b"geo"])
    assert geo["columns"]["geometry"]["geometry_types"] == ["Polygon Z"]
    union = tiled.read_triangulation(path).validate()
    assert len(union) == count


@pytest.mark.parametrize("name,tile_size", [("uniform", 300.0), ("clustered", 130.0),
                                            ("duplicates", 220.0)])
def test_cluster_result_equals_the_single_run(thread_client, tmp_path, name, tile_size):
    points = SETS[name](6000)
    tin, expected, _ = single_run(points)
    out = tmp_path / "tin_parts"
    seen = []
    job = tiled.build_tin(points, tile_size=tile_size, output=out, client=thread_client,
                          progress=lambda f, m: seen.append(f))
    check_dataset(out, job, expected, len(tin))
    assert seen[-1] == 1.0 and len(seen) == len(job.tiles)
    assert os.listdir(tmp_path) == ["tin_parts"]          # no staging folder left


def test_parts_are_written_a_row_group_at_a_time(thread_client, tmp_path, monkeypatch):
    """A tile's part file is made in row groups of _PART_ROWS triangles (its
    WKB never whole in memory); the dataset and each file's geo bbox are
    those of the whole tile."""
    import pyarrow.parquet as pq

    monkeypatch.setattr(tiled, "_PART_ROWS", 500)
    points = uniform(6000, seed=6)
    tin, expected, _ = single_run(points)
    out = tmp_path / "rg"
    job = tiled.build_tin(points, tile_size=400.0, output=out, client=thread_client)
    check_dataset(out, job, expected, len(tin))
    for t in job.tiles:
        if not t["triangles"]:
            continue
        part = out / os.path.basename(t["path"])
        meta = pq.read_metadata(part)
        assert meta.num_row_groups == -(-t["triangles"] // 500)
        geo = json.loads(meta.metadata[b"geo"])["columns"]["geometry"]
        corners = pq.read_table(part, columns=["bbox"]).column("bbox").combine_chunks()
        assert geo["bbox"] == [min(corners.field("xmin").to_numpy()),
                               min(corners.field("ymin").to_numpy()),
                               max(corners.field("xmax").to_numpy()),
                               max(corners.field("ymax").to_numpy())]


def test_one_progress_report_per_tile_and_the_dashboard_where_one_is_served(tmp_path):
    """With a cluster of its own and a DEM, the job reports each tile once as
    it finishes, rising to 1.0 (one bar for the whole job), and names the
    dashboard exactly when Dask serves one (it needs bokeh)."""
    import importlib.util

    points = uniform(3000, seed=10)
    seen, links = [], []
    job = tiled.build_tin(points, tile_size=300.0, output=tmp_path / "p", workers=1,
                          processes=False, progress=lambda f, m: seen.append((f, m)),
                          on_dashboard=links.append, raster=tmp_path / "dem.vrt",
                          cell_size=5.0)
    fractions = [f for f, _ in seen]
    assert len(seen) == len(job.tiles) and fractions == sorted(fractions)
    assert fractions[-1] == 1.0 and seen[-1][1] == f"tile {len(job.tiles)}/{len(job.tiles)}"
    if importlib.util.find_spec("bokeh") is None:
        assert links == [] and job.dashboard is None
    else:
        assert links == [job.dashboard] and job.dashboard.startswith("http")


def test_cluster_result_of_a_grid_equals_the_single_run(thread_client, tmp_path):
    points = gridded(4900)
    tin, expected, _ = single_run(points)
    job = tiled.build_tin(points, tile_size=23.0, output=tmp_path / "g", client=thread_client)
    check_dataset(tmp_path / "g", job, expected, len(tin))


def test_worker_processes_give_the_same_result(process_client, tmp_path):
    points = duplicate_rich(8000)
    tin, expected, _ = single_run(points)
    job = tiled.build_tin(points, tile_size=250.0, output=tmp_path / "p", client=process_client)
    check_dataset(tmp_path / "p", job, expected, len(tin))
    pids = set(process_client.run(os.getpid).values())
    assert os.getpid() not in pids and len(pids) == 2


def killing_one_worker(client):
    """``(progress, killed, pid)``: a progress callback that kills (SIGKILL)
    one of the client's workers at the first report, the fractions it did
    so at, and that worker's pid."""
    pid = list(client.run(os.getpid).values())[0]
    killed = []

    def progress(fraction, message):
        if not killed:
            os.kill(pid, signal.SIGKILL)
            killed.append(fraction)

    return progress, killed, pid


def test_a_worker_killed_mid_job_changes_nothing(process_client, tmp_path):
    """A worker killed (SIGKILL) while writing its part leaves that part's
    temporary behind; the job reruns the task elsewhere and removes it."""
    points = uniform(30000, seed=7)
    tin, expected, _ = single_run(points)
    kill_one_worker, killed, victim = killing_one_worker(process_client)
    job = tiled.build_tin(points, tile_size=100.0, output=tmp_path / "k", client=process_client,
                          progress=kill_one_worker)
    assert killed and killed[0] < 0.5
    check_dataset(tmp_path / "k", job, expected, len(tin))
    process_client.wait_for_workers(2, timeout=60)
    assert victim not in set(process_client.run(os.getpid).values())


def test_a_local_cluster_is_started_and_closed_when_no_client_is_given(tmp_path):
    points = uniform(3000)
    tin, expected, _ = single_run(points)
    job = tiled.build_tin(points, tile_size=400.0, output=tmp_path / "own", workers=1,
                          processes=False)
    check_dataset(tmp_path / "own", job, expected, len(tin))


# --- files ------------------------------------------------------------------------------------

@pytest.fixture
def las_tiles(tmp_path, write_cloud):
    """Four LAS/LAZ tiles of one area (2 x 2), ground (class 2) and other points,
    with later returns repeating some ground xy with other z."""
    rng = np.random.default_rng(11)
    xyz = duplicate_rich(12000, seed=11)
    classes = np.where(rng.random(len(xyz)) < 0.7, 2, 1)
    quadrant = (xyz[:, 0] >= 500_500).astype(int) + 2 * (xyz[:, 1] >= 5_000_500)
    paths = []
    for q in range(4):
        rows = np.flatnonzero(quadrant == q)
        paths.append(write_cloud(tmp_path / f"tile{q}.{'laz' if q % 2 else 'las'}",
                                 xyz[rows], classes[rows]))
    return paths


def single_run_of_files(paths, classes):
    """The single run on the files' points in file order; rows become source ids."""
    from geotri.io import read_points

    layers = [read_points(p, classes=classes) for p in paths]
    # A LAS point's row is its index in the file; a vector point's, its place in the layer.
    ids = np.concatenate([(np.int64(k) << FILE_ID_SHIFT) + (
        layer.fid if layer.kind == "las" else np.arange(len(layer)))
                          for k, layer in enumerate(layers)])
    points = np.concatenate([np.column_stack([layer.xy, layer.z]) for layer in layers])
    tin, rows, _ = single_run(points)
    return tin, {frozenset(ids[list(t)].tolist()) for t in rows}


def test_las_and_laz_tiles_read_by_the_workers(thread_client, las_tiles, tmp_path):
    tin, expected = single_run_of_files(las_tiles, [2])
    out = tmp_path / "las_parts"
    job = tiled.build_tin(las_tiles, tile_size=300.0, output=out, client=thread_client,
                          classes=[2])
    check_dataset(out, job, expected, len(tin))
    assert job.crs.to_epsg() == 32632


def test_vector_point_layers_read_by_the_workers(thread_client, tmp_path):
    import fiona

    points = duplicate_rich(3000, seed=12)
    paths = []
    for k, rows in enumerate(np.array_split(np.arange(len(points)), 2)):
        path = str(tmp_path / f"spots{k}.gpkg")
        schema = {"geometry": "3D Point", "properties": {}}
        with fiona.open(path, "w", driver="GPKG", crs="EPSG:32632", schema=schema) as dst:
            dst.writerecords({"geometry": {"type": "Point", "coordinates": tuple(p)},
                              "properties": {}} for p in points[rows].tolist())
        paths.append(path)
    tin, expected = single_run_of_files(paths, None)
    job = tiled.build_tin(paths, tile_size=300.0, output=tmp_path / "v", client=thread_client)
    check_dataset(tmp_path / "v", job, expected, len(tin))


def test_an_unreadable_file_among_several_names_it_and_leaves_nothing(las_tiles, tmp_path):
    bad = tmp_path / "broken.laz"
    bad.write_bytes(b"LASF" + b"\0" * 50)
    out = tmp_path / "never"
    with pytest.raises(InputError, match=r"broken\.laz"):
        tiled.build_tin([*las_tiles, str(bad)], tile_size=300.0, output=out, workers=1,
                        processes=False)
    assert not out.exists() and not [p for p in os.listdir(tmp_path) if "never" in p]


def test_mixed_crs_names_the_file(las_tiles, tmp_path, write_cloud):
    other = write_cloud(tmp_path / "other.las", uniform(50), np.full(50, 2), crs="EPSG:32633")
    with pytest.raises(InputError, match=r"other\.las: its CRS .*32633.* differs from "
                                         r"that of .*tile0\.las"):
        tiled.build_tin([*las_tiles, other], tile_size=300.0, output=tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_a_failure_inside_a_task_leaves_nothing(thread_client, las_tiles, tmp_path):
    """A header whose bounds leave out some points is found by the task that reads
    them; the job stops with the file named and no dataset."""
    path = Path(las_tiles[0])
    raw = bytearray(path.read_bytes())
    max_x = np.frombuffer(bytes(raw[179:187]), "<f8")[0]
    raw[179:187] = np.float64(max_x - 200).tobytes()      # Max X of LAS 1.2
    path.write_bytes(bytes(raw))
    out = tmp_path / "failed"
    with pytest.raises(InputError, match=r"tile0\.las: point \d+ .* outside the bounds"):
        tiled.build_tin(las_tiles, tile_size=300.0, output=out, client=thread_client,
                        classes=[2])
    assert not [p for p in os.listdir(tmp_path) if "failed" in p]


def test_an_existing_output_is_kept_unless_overwrite(thread_client, tmp_path):
    points = uniform(2000)
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(InputError, match="already exists"):
        tiled.build_tin(points, tile_size=500.0, output=out, client=thread_client)
    assert (out / "keep.txt").read_text() == "mine"
    tiled.build_tin(points, tile_size=500.0, output=out, client=thread_client, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "_metadata").exists()


def test_import_geotri_does_not_import_dask():
    code = "import geotri, sys, json; print(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    loaded = set(json.loads(done.stdout))
    assert not {m for m in loaded if m.split(".")[0] in {"dask", "distributed"}}


# --- the command line -------------------------------------------------------------------------

def test_tin_command_with_tile_size_writes_the_dataset(las_tiles, tmp_path, capsys):
    from geotri.cli import main

    tin, expected = single_run_of_files(las_tiles, [2])
    pattern = os.path.join(os.path.dirname(las_tiles[0]), "tile*.la[sz]")
    out = tmp_path / "tin_parts"
    assert main(["tin", pattern, "--classes", "2", "--workers", "1", "--tile-size", "300",
                 "-o", f"{out}/"]) == 0
    said = capsys.readouterr().out
    assert f"{len(tin):,} triangles from 4 file(s)" in said and "tin_parts" in said
    assert_equal_to_single(tiled.read_triangles(out), expected, len(tin))


def test_tin_command_refuses_what_tiles_cannot_do_yet(las_tiles, tmp_path, capsys):
    from geotri.cli import main

    assert main(["tin", las_tiles[0], "--tile-size", "300", "--max-edge", "5",
                 "-o", str(tmp_path / "t")]) == 2
    assert capsys.readouterr().err.strip() == ("geotri: error: --max-edge is not available "
                                               "with --tile-size/--workers yet")
    assert not (tmp_path / "t").exists()


def sorted_halves(folder, write_cloud):
    """Two LAZ files of two 50,000-point chunks each, sorted by x (the chunks
    are strips)."""
    xyz = uniform(120_000, seed=21)
    paths = []
    for k, rows in enumerate([xyz[:, 0] < 500_500, xyz[:, 0] >= 500_500]):
        part = xyz[rows][np.argsort(xyz[rows][:, 0], kind="stable")]
        paths.append(write_cloud(folder / f"half{k}.laz", part, np.full(len(part), 2)))
    return paths


def test_laz_files_of_several_chunks_are_indexed_once_and_read_by_window(
        thread_client, tmp_path, write_cloud):
    """One index task per file, and the tiles, reading only the chunks their
    windows meet, give the single run."""
    from dask.distributed import get_task_stream

    paths = sorted_halves(tmp_path, write_cloud)
    tin, expected = single_run_of_files(paths, None)
    with get_task_stream(thread_client) as stream:
        job = tiled.build_tin(paths, tile_size=300.0, output=tmp_path / "p",
                              client=thread_client)
    check_dataset(tmp_path / "p", job, expected, len(tin))
    indexed = [t["key"] for t in stream.data if str(t["key"]).startswith("geotri-index-")]
    assert len(indexed) == 2 and len(set(indexed)) == 2


def test_a_worker_killed_in_a_job_on_indexed_files_changes_nothing(process_client, tmp_path,
                                                                  write_cloud):
    """The chunk indexes the killed worker held are made again by Dask."""
    paths = sorted_halves(tmp_path, write_cloud)
    tin, expected = single_run_of_files(paths, None)
    kill_one_worker, killed, _ = killing_one_worker(process_client)
    job = tiled.build_tin(paths, tile_size=150.0, output=tmp_path / "k", client=process_client,
                          progress=kill_one_worker)
    assert killed and killed[0] < 0.5
    check_dataset(tmp_path / "k", job, expected, len(tin))
    process_client.wait_for_workers(2, timeout=60)
