"""geotri.tiled: the DEM of a tiled run (tile GeoTIFFs and their VRT) equals the single run's.

Equal means: the same grid (corner, cell size, rows and columns, CRS) and
the same float32 cells, NaN where the single run has NaN, with every cell
written by exactly one tile.
"""
import os
import warnings

import numpy as np
import pytest

import geotri
from geotri import InputError, tiled
from geotri.tiled import TileGrid, array_reader, tile_triangles

from test_tiled import (WindowSource, blobs, duplicate_rich, gridded,  # noqa: F401
                        killing_one_worker, las_tiles, process_client, single_run_of_files,
                        thread_client, uniform)

rasterio = pytest.importorskip("rasterio")

SETS = {"uniform": uniform, "clustered": blobs, "duplicates": duplicate_rich, "gridded": gridded}


def single_dem(points, cell_size):
    """The single run's TIN (validated) and its DEM as written to GeoTIFF (float32)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tin = geotri.tin.build_tin(points).validate()
    return tin, tin.to_raster(cell_size)


def check_dem(job, expected):
    """The VRT holds the single run's grid and cells; each cell comes from one
    tile file; a tile writes a file when it has cells (and then only)."""
    assert sorted(os.listdir(job.raster[:-len(".vrt")] + "_tiles")) == \
        sorted(t["dem"]["file"] for t in job.tiles if t["dem"])
    return check_vrt(job.raster, expected)


def check_vrt(path, expected):
    with rasterio.open(path) as vrt:
        values = vrt.read(1)
        assert vrt.transform.to_gdal() == expected.transform
        assert vrt.dtypes == ("float32",) and np.isnan(vrt.nodata)
        crs = vrt.crs
    want = expected.values.astype(np.float32)
    assert values.shape == want.shape
    same = (values == want) | (np.isnan(values) & np.isnan(want))
    assert same.all(), f"{(~same).sum()} of {same.size} cells differ"
    assert np.isfinite(want).sum() > 0.5 * want.size
    folder = path[:-len(".vrt")] + "_tiles"
    files = sorted(os.listdir(folder))
    counts = np.zeros(want.shape, np.int64)
    for name in files:
        with rasterio.open(os.path.join(folder, name)) as tile:
            cells = tile.read(1)
            assert tile.block_shapes == [(512, 512)] and tile.compression.name == "deflate"
            assert tile.tags(ns="IMAGE_STRUCTURE")["PREDICTOR"] == "3" and np.isnan(tile.nodata)
            assert tile.crs == crs
            row = round((expected.y0 - tile.transform.f) / expected.cell_size)
            col = round((tile.transform.c - expected.x0) / expected.cell_size)
        inside = np.isfinite(cells)
        assert inside.any(), f"{name} has no cell"
        r, c = np.nonzero(inside)
        counts[r + row, c + col] += 1
        assert (cells[inside] == want[r + row, c + col]).all()
    assert (counts == np.isfinite(want)).all(), "a cell written twice, or by no tile"
    return values


# --- on a cluster ------------------------------------------------------------------------

# Gridded points lie on whole metres: cells of 0.5 put centres on the cells'
# diagonals (which diagonal is the tie rule's), cells of 2 put them on points.
CASES = [("uniform", 3000, 170.0, 2.0), ("uniform", 3000, 400.0, 0.3),
         ("clustered", 3000, 130.0, 1.5), ("duplicates", 3000, 220.0, 2.5),
         ("gridded", 2500, 13.0, 0.5), ("gridded", 2500, 23.0, 2.0),
         ("gridded", 2500, 17.0, 1.0)]


@pytest.mark.parametrize("name,n,tile_size,cell_size", CASES)
def test_tiled_dem_equals_the_single_run_cell_for_cell(thread_client, tmp_path, name, n,
                                                       tile_size, cell_size):
    points = SETS[name](n)
    tin, expected = single_dem(points, cell_size)
    job = tiled.build_tin(points, tile_size=tile_size, output=tmp_path / "parts",
                          client=thread_client, raster=tmp_path / "dem.vrt",
                          cell_size=cell_size)
    assert job.raster == str(tmp_path / "dem.vrt")
    check_dem(job, expected)
    assert len(tiled.read_triangulation(tmp_path / "parts").validate()) == len(tin)
    assert sorted(os.listdir(tmp_path)) == ["dem.vrt", "dem_tiles", "parts"]   # nothing staged


def test_worker_processes_give_the_same_dem(process_client, tmp_path):
    points = duplicate_rich(6000, seed=9)
    tin, expected = single_dem(points, 2.0)
    job = tiled.build_tin(points, tile_size=250.0, output=tmp_path / "p", client=process_client,
                          raster=tmp_path / "dem.vrt", cell_size=2.0)
    check_dem(job, expected)
    tiled.read_triangulation(tmp_path / "p").validate()


def test_a_worker_killed_mid_job_leaves_the_dem_whole(process_client, tmp_path):
    points = uniform(20000, seed=7)
    tin, expected = single_dem(points, 2.0)
    kill_one_worker, killed, _ = killing_one_worker(process_client)
    job = tiled.build_tin(points, tile_size=100.0, output=tmp_path / "k", client=process_client,
                          progress=kill_one_worker, raster=tmp_path / "dem.vrt", cell_size=2.0)
    assert killed and killed[0] < 0.5
    check_dem(job, expected)          # also: no stray file in dem_tiles
    tiled.read_triangulation(tmp_path / "k").validate()
    process_client.wait_for_workers(2, timeout=60)


def test_a_source_with_loose_bounds_gets_the_grid_of_its_points(thread_client, tmp_path):
    """The tiles rasterise on a grid over the bounds the source declares
    (wider than its points); the DEM is laid over the points, as the single
    run's.  With cells of 0.3 the centres of the two grids differ in their
    last bits, so the tiles rasterise again on the points' grid; with cells of
    1 they do not, and the tiles' files are placed in the smaller grid."""
    points = blobs(3000)
    source = WindowSource(points)
    x0, y0, x1, y1 = source.bounds
    source.bounds = (x0 - 7.37, y0 - 3.11, x1 + 5.3, y1 + 9.9)
    for cell_size in (0.3, 1.0):
        tin, expected = single_dem(points, cell_size)
        first = tiled._DemPlan.over(source.bounds, cell_size, "")
        exact = tiled._DemPlan.over((x0, y0, x1, y1), cell_size, "")
        assert first.same_centres(exact) == (cell_size == 1.0)
        out = tmp_path / f"c{cell_size}"
        out.mkdir()
        job = tiled.build_tin(source, tile_size=200.0, output=out / "parts",
                              client=thread_client, raster=out / "dem.vrt", cell_size=cell_size)
        check_dem(job, expected)
        tiled.read_triangulation(out / "parts").validate()


# --- the hull edges a tile's triangles are rasterised with ----------------------------------

@pytest.mark.parametrize("name", ["uniform", "clustered"])
def test_a_tiles_hull_edges_are_those_of_the_global_hull(name):
    """A cell centre on a hull edge belongs to its one triangle, on an inner
    edge to the triangle it is a top or left edge of.  An owned triangle's
    edge on its tile's local hull may be an inner edge of the single run
    (the neighbour across it was not read): the tile reads beyond it to know."""
    points = SETS[name](4000)
    tin, _ = single_dem(points, 10.0)
    start, end = tiled._hull_edges(tin.triangles, tin.halfedges)
    ids = tin.source_index
    hull = set(zip(ids[start].tolist(), ids[end].tolist()))
    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)), 90.0)
    reader = array_reader(points)
    local_wrong = 0
    for t in range(len(grid)):
        part = tile_triangles(reader, grid, t, 30.0)
        if not len(part.triangles):
            continue
        local, owned, _, _ = part.local
        half = tiled._tile_surface(part, reader, grid, t)[3]
        flags = half.reshape(-1, 3) < 0
        local_flags = np.asarray(local.halfedges).reshape(-1, 3)[owned] < 0
        for k in range(3):
            edges = zip(part.triangles[:, k].tolist(), part.triangles[:, (k + 1) % 3].tolist())
            on_hull = np.array([e in hull for e in edges])
            assert (flags[:, k] == on_hull).all()
            local_wrong += int((local_flags[:, k] != on_hull).sum())
    assert local_wrong > 0                  # the local hull alone would not do


# --- files and the command line ---------------------------------------------------------------

def test_tin_command_writes_the_dem_of_las_tiles(las_tiles, tmp_path, capsys):  # noqa: F811
    """LAS/LAZ tiles filtered to ground: the headers' bounds are those of all
    points, the DEM's grid that of the ground points, as a single run's."""
    from geotri.cli import main

    tin, _ = single_run_of_files(las_tiles, [2])
    tin.validate()
    expected = tin.to_raster(2.0)
    pattern = os.path.join(os.path.dirname(las_tiles[0]), "tile*.la[sz]")
    dem = tmp_path / "dem.vrt"
    assert main(["tin", pattern, "--classes", "2", "--workers", "1", "--tile-size", "300",
                 "-o", f"{tmp_path / 'tin_parts'}/", "--raster", str(dem),
                 "--cell-size", "2"]) == 0
    assert str(dem) in capsys.readouterr().out
    check_vrt(str(dem), expected)
    with rasterio.open(dem) as vrt:
        assert vrt.crs.to_epsg() == 32632


@pytest.mark.parametrize("extra,message", [
    (["--raster", "dem.tif", "--cell-size", "1"], "the tiled DEM is a VRT mosaic"),
    (["--raster", "dem.vrt"], "--raster needs --cell-size"),
    (["--raster", "dem.vrt", "--cell-size", "1", "--cog"], "--cog is not available"),
    (["--raster", "dem.vrt", "--cell-size", "1", "--method", "natural"],
     "--method natural is not available"),
])
def test_tin_command_refuses_a_dem_it_cannot_write(las_tiles, tmp_path, capsys,  # noqa: F811
                                                   monkeypatch, extra, message):
    from geotri.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["tin", las_tiles[0], "--tile-size", "300", "-o", "out", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("geotri: error: ") and message in err and err.count("\n") == 1
    assert not [p for p in os.listdir(tmp_path) if "out" in p or "dem" in p]


def test_an_existing_dem_is_kept_unless_overwrite(thread_client, tmp_path):
    points = uniform(2000)
    (tmp_path / "dem.vrt").write_text("mine")
    with pytest.raises(InputError, match=r"dem\.vrt: already exists"):
        tiled.build_tin(points, tile_size=500.0, output=tmp_path / "o", client=thread_client,
                        raster=tmp_path / "dem.vrt", cell_size=5.0)
    assert (tmp_path / "dem.vrt").read_text() == "mine" and not (tmp_path / "o").exists()
    tin, expected = single_dem(points, 5.0)
    job = tiled.build_tin(points, tile_size=500.0, output=tmp_path / "o", client=thread_client,
                          raster=tmp_path / "dem.vrt", cell_size=5.0, overwrite=True)
    check_dem(job, expected)


def test_a_failed_job_leaves_no_dem(thread_client, las_tiles, tmp_path):  # noqa: F811
    from pathlib import Path

    path = Path(las_tiles[0])
    raw = bytearray(path.read_bytes())
    max_x = np.frombuffer(bytes(raw[179:187]), "<f8")[0]
    raw[179:187] = np.float64(max_x - 200).tobytes()      # Max X of LAS 1.2: points lie beyond
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError, match=r"tile0\.las: point \d+ .* outside the bounds"):
        tiled.build_tin(las_tiles, tile_size=300.0, output=tmp_path / "failed",
                        client=thread_client, classes=[2], raster=tmp_path / "dem.vrt",
                        cell_size=2.0)
    assert not [p for p in os.listdir(tmp_path) if "failed" in p or "dem" in p]


def test_cell_size_without_raster_is_an_error(tmp_path):
    with pytest.raises(InputError, match="cell_size: only with raster"):
        tiled.build_tin(uniform(100), tile_size=500.0, output=tmp_path / "o", cell_size=1.0)


# --- contours ---------------------------------------------------------------------------------

def line_set(contours):
    """Contour lines as a set of (level, points); a ring from its smallest point on."""
    out = set()
    for line, level in zip(contours.lines, contours.levels.tolist()):
        coords = [tuple(p) for p in np.asarray(line.coords).tolist()]
        assert all(p[2] == level for p in coords)
        if len(coords) > 2 and coords[0] == coords[-1]:
            ring = coords[:-1]
            k = ring.index(min(ring))
            coords = ring[k:] + ring[:k] + ["ring"]
        out.add((level, tuple(coords)))
    assert len(out) == len(contours.lines)
    return out


@pytest.mark.parametrize("name,n,tile_size,halo,interval", [
    ("uniform", 3000, 170.0, 30.0, 5.0), ("clustered", 3000, 130.0, 5.0, 1.0),
    ("gridded", 2500, 13.0, 3.0, 0.1), ("duplicates", 3000, 90.0, 30.0, 5.0)])
def test_tiles_contour_pieces_join_into_the_single_runs_lines(name, n, tile_size, halo,
                                                              interval):
    """Lines crossing seams are joined at the very points the single run has
    (an edge's crossing is computed from its lexicographically lower vertex,
    in every triangulation that holds the edge)."""
    points = SETS[name](n)
    tin, _ = single_dem(points, 10.0)
    grid = TileGrid.covering((*points[:, :2].min(axis=0), *points[:, :2].max(axis=0)),
                             tile_size)
    reader = array_reader(points)
    pieces = []
    for t in range(len(grid)):
        part = tile_triangles(reader, grid, t, halo)
        if part.local is not None:
            surface = tiled._tile_surface(part, reader, grid, t)
            pieces += tiled._tile_contours(surface, part.triangles, interval, 0.0)
    single = line_set(tin.contours(interval=interval))
    assert line_set(tiled._joined_contours(pieces)) == single
    assert sum(p[1] not in (None, "ring") for p in pieces) > 100     # many seams crossed


def test_contours_of_a_storage_order_are_the_same_bits():
    """The same TIN with its vertices stored in another order traces the
    same points: crossings do not depend on vertex numbers."""
    points = uniform(2000, seed=13)
    tin = geotri.tin.build_tin(points).validate()
    order = np.random.default_rng(0).permutation(len(tin.points))
    back = np.argsort(order)
    other = geotri.tin.Tin(tin.points[order], back[tin.triangles].reshape(-1),
                           tin.halfedges, z=tin.z[order])
    other.validate()
    assert line_set(other.contours(interval=2.0)) == line_set(tin.contours(interval=2.0))


def test_tin_command_writes_the_contours_of_las_tiles(las_tiles, tmp_path):  # noqa: F811
    import fiona

    from geotri.cli import main

    tin, _ = single_run_of_files(las_tiles, [2])
    tin.validate()
    pattern = os.path.join(os.path.dirname(las_tiles[0]), "tile*.la[sz]")
    out = tmp_path / "contours.gpkg"
    assert main(["tin", pattern, "--classes", "2", "--workers", "2", "--tile-size", "300",
                 "-o", f"{tmp_path / 'tin_parts'}/", "--contours", str(out),
                 "--interval", "5", "--quiet"]) == 0
    tiled.read_triangulation(tmp_path / "tin_parts").validate()
    with fiona.open(out) as src:
        assert src.crs.to_epsg() == 32632
        lines = [(f["geometry"]["coordinates"], f["properties"]["level"]) for f in src]
    import shapely

    got = geotri.tin.Contours(np.array([shapely.LineString(c) for c, _ in lines], dtype=object),
                              np.array([lv for _, lv in lines]))
    assert line_set(got) == line_set(tin.contours(interval=5.0))


def test_tiled_contours_on_a_cluster_equal_the_single_run(thread_client, tmp_path):
    import fiona
    import shapely

    points = blobs(4000, seed=5)
    tin, _ = single_dem(points, 10.0)
    job = tiled.build_tin(points, tile_size=150.0, output=tmp_path / "parts",
                          client=thread_client, contours=tmp_path / "c.gpkg", interval=0.5)
    assert job.contours == str(tmp_path / "c.gpkg")
    with fiona.open(job.contours) as src:
        lines = [(f["geometry"]["coordinates"], f["properties"]["level"]) for f in src]
    got = geotri.tin.Contours(np.array([shapely.LineString(c) for c, _ in lines], dtype=object),
                              np.array([lv for _, lv in lines]))
    assert line_set(got) == line_set(tin.contours(interval=0.5))
    tiled.read_triangulation(tmp_path / "parts").validate()
