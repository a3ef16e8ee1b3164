"""DEM GeoTIFFs (#15.4): tiled 512 x 512, DEFLATE with the floating-point
predictor, overviews, written window by window from the TIN (never the
whole grid in memory), `--cog` for a Cloud Optimized GeoTIFF; the cells are
exactly those of the whole-grid raster."""
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import fiona
import numpy as np
import pyproj
import pytest

from geotri.cli import main
from geotri.errors import GeotriError, GeotriWarning
from geotri.io import raster_in_crs, raster_plan_in_crs, write_raster
from geotri.tin import build_tin

rasterio = pytest.importorskip("rasterio")

ROOT = Path(__file__).resolve().parents[1]
UTM = pyproj.CRS("EPSG:32632")
ORIGIN = np.array([400_000.0, 5_600_000.0])


def run(*argv):
    return main([str(a) for a in argv])


def site_points(n=300, seed=15, size=100.0):
    rng = np.random.default_rng(seed)
    xy = ORIGIN + rng.random((n, 2)) * size
    return np.column_stack([xy, 100 + 10 * np.sin(xy[:, 0] / 20) + rng.random(n)])


@pytest.fixture(scope="module")
def tin():
    made = build_tin(site_points()).validate()
    made.crs = UTM
    return made


def listing(folder):
    return sorted(os.listdir(folder))


# --- the layout -----------------------------------------------------------------------

def test_geotiff_is_tiled_compressed_with_the_float_predictor_and_overviews(tin, tmp_path):
    plan = tin.raster_plan(0.07)                          # 1,429 x 1,429 cells
    assert min(plan.shape) > 1024
    path = write_raster(tmp_path / "dem.tif", plan)
    with rasterio.open(path) as src:
        assert src.profile["tiled"] and src.block_shapes == [(512, 512)]
        structure = src.tags(ns="IMAGE_STRUCTURE")
        assert structure["COMPRESSION"] == "DEFLATE" and structure["PREDICTOR"] == "3"
        assert src.overviews(1) == [2, 4]                 # the 4x one fits one tile
        assert np.isnan(src.nodata) and src.dtypes == ("float32",)
        assert src.crs.to_epsg() == 32632
        full = src.read(1)
    for level, factor in enumerate([2, 4]):
        with rasterio.open(path, overview_level=level) as overview:
            assert overview.shape == tuple(-(-n // factor) for n in plan.shape)
            assert overview.block_shapes == [(512, 512)]
            assert overview.tags(ns="IMAGE_STRUCTURE")["PREDICTOR"] == "3"
            cells = overview.read(1)
            # An average of the full-resolution cells under it.
            block = full[:factor, :factor]
            if np.isfinite(block).all():
                assert cells[0, 0] == pytest.approx(block.mean(), rel=1e-6)


def test_a_one_tile_raster_has_no_overviews(tin, tmp_path):
    path = write_raster(tmp_path / "small.tif", tin.raster_plan(1.0))
    with rasterio.open(path) as src:
        assert max(src.shape) <= 512
        assert src.overviews(1) == [] and src.block_shapes == [(512, 512)]


def test_windowed_cells_equal_the_whole_grid_exactly(tin, tmp_path):
    """Sampled window by window or as one grid, the file has the same cells:
    float64 ones equal to Tin.to_raster and Tin.interpolate bit for bit, NaN
    (nodata) outside the TIN."""
    whole = tin.to_raster(0.09)
    plan = tin.raster_plan(0.09)
    assert plan.shape == whole.values.shape and plan.transform == whole.transform
    cx, cy = whole.cell_centres()
    expected = tin.interpolate(cx, cy)
    assert np.array_equal(whole.values, expected, equal_nan=True)
    written = {}
    for name, source, dtype in [("plan64", plan, "float64"), ("whole64", whole, "float64"),
                                ("plan32", plan, "float32"), ("whole32", whole, "float32")]:
        with rasterio.open(write_raster(tmp_path / f"{name}.tif", source, dtype=dtype)) as src:
            written[name] = src.read(1)
            assert src.transform == rasterio.transform.Affine.from_gdal(*whole.transform)
    assert np.array_equal(written["plan64"], expected, equal_nan=True)
    assert np.array_equal(written["whole64"], expected, equal_nan=True)
    assert np.array_equal(written["plan32"], expected.astype(np.float32), equal_nan=True)
    assert np.array_equal(written["whole32"], written["plan32"], equal_nan=True)
    outside = np.isnan(expected)
    assert outside.any() and (~outside).sum() > 1000
    assert np.array_equal(np.isnan(written["plan32"]), outside)


def test_windowed_raster_in_another_crs_equals_the_whole_grid(tin, tmp_path):
    whole = raster_in_crs(tin, 1e-5, "EPSG:4326")
    plan = raster_plan_in_crs(tin, 1e-5, "EPSG:4326")
    assert plan.shape == whole.values.shape and plan.crs == whole.crs
    assert np.array_equal(plan.window(0, plan.rows), whole.values, equal_nan=True)
    with rasterio.open(write_raster(tmp_path / "wgs.tif", plan, dtype="float64")) as src:
        assert np.array_equal(src.read(1), whole.values, equal_nan=True)
        assert src.crs.to_epsg() == 4326


# --- COG --------------------------------------------------------------------------------

def cog_validator():
    spec = importlib.util.find_spec("osgeo_utils.samples.validate_cloud_optimized_geotiff")
    return None if spec is None else spec.origin


def test_cog_is_a_valid_cloud_optimized_geotiff(tin, tmp_path):
    plan = tin.raster_plan(0.07)
    path = write_raster(tmp_path / "dem.tif", plan, cog=True)
    assert listing(tmp_path) == ["dem.tif"]                 # the tiled temporary is gone
    with rasterio.open(path) as src:
        structure = src.tags(ns="IMAGE_STRUCTURE")
        assert structure["LAYOUT"] == "COG"
        assert structure["COMPRESSION"] == "DEFLATE" and structure["PREDICTOR"] == "3"
        assert src.block_shapes == [(512, 512)] and src.overviews(1) == [2, 4]
        values = src.read(1)
    assert np.array_equal(values, tin.to_raster(0.07).values.astype(np.float32),
                          equal_nan=True)
    # The ghost header GDAL writes after the TIFF header: IFDs before the data.
    head = Path(path).read_bytes()[:200]
    assert b"LAYOUT=IFDS_BEFORE_DATA" in head and b"BLOCK_ORDER=ROW_MAJOR" in head
    # A plain tiled GeoTIFF is not one (the check below can tell them apart).
    plain = write_raster(tmp_path / "plain.tif", plan)
    assert b"LAYOUT=IFDS_BEFORE_DATA" not in Path(plain).read_bytes()[:200]
    validator = cog_validator()
    if validator is None:
        pytest.skip("GDAL's validate_cloud_optimized_geotiff.py is not installed")
    # In a child process: osgeo's GDAL is another library than rasterio's.
    checked = subprocess.run([sys.executable, validator, path], capture_output=True, text=True)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "is a valid cloud optimized GeoTIFF" in checked.stdout
    refused = subprocess.run([sys.executable, validator, plain], capture_output=True, text=True)
    assert refused.returncode != 0


# --- progress, cancel, failure ----------------------------------------------------------

def test_progress_is_called_per_window_and_a_cancel_leaves_nothing(tin, tmp_path, stop_at):
    plan = tin.raster_plan(0.07)                         # 3 x 2 windows of 512 x 1024
    every = stop_at(0)
    write_raster(tmp_path / "dem.tif", plan, progress=every)
    assert every.calls == 3 * 2 + 1                      # each window, then done (1.0)
    for cog in (False, True):
        stop = stop_at(3)
        with pytest.raises(stop_at.Canceled):
            write_raster(tmp_path / "canceled.tif", plan, progress=stop, cog=cog)
        assert stop.calls == 3
        assert listing(tmp_path) == ["dem.tif"]


def test_a_full_disk_is_a_clear_error_and_leaves_nothing(tiny_disk):
    rng = np.random.default_rng(5)
    big = build_tin(np.column_stack([rng.random((3000, 2)) * 1000, rng.random(3000)]))
    big.validate()
    for cog in (False, True):
        with pytest.raises(GeotriError, match=r"cannot write .*dem\.tif: the disk is full"):
            write_raster(tiny_disk / "dem.tif", big.raster_plan(0.5), "EPSG:32632", cog=cog)
        assert listing(tiny_disk) == []


def test_z_beyond_float32_is_written_as_float64_from_a_plan(tmp_path):
    pts = site_points(50)
    pts[:, 2] = 1e39
    huge = build_tin(pts).validate()
    with pytest.warns(GeotriWarning, match="does not fit float32; the raster is written as "
                                         "float64"):
        path = write_raster(tmp_path / "huge.tif", huge.raster_plan(5.0), UTM)
    with rasterio.open(path) as src:
        assert src.dtypes == ("float64",)
        values = src.read(1)
    assert np.nanmax(values) == pytest.approx(1e39)


# --- memory ---------------------------------------------------------------------------

# A child process: the peak RSS of `geotri raster` on a grid of 5,000 x 5,000
# cells (float64 grid: 200 MB, float32: 100 MB) above the peak of the same
# command on a small grid (everything imported, kernels compiled).
BIG_RASTER_RUN = """
import resource, sys
from geotri.cli import main
def peak():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
points, out = sys.argv[1], sys.argv[2]
assert main(["raster", points, "-o", out + "/small.tif", "--cell-size", "1", "--quiet"]) == 0
before = peak()
assert main(["raster", points, "-o", out + "/big.tif", "--cell-size", sys.argv[3],
             "--quiet"]) == 0
print(peak() - before)
"""


def test_a_big_dem_is_written_without_the_whole_grid_in_memory(tmp_path):
    points = tmp_path / "points.gpkg"
    with fiona.open(points, "w", driver="GPKG", crs="EPSG:32632",
                    schema={"geometry": "3D Point", "properties": {}}) as dst:
        dst.writerecords({"geometry": {"type": "Point", "coordinates": p}, "properties": {}}
                         for p in site_points(size=600.0).tolist())
    done = subprocess.run([sys.executable, "-c", BIG_RASTER_RUN, points, tmp_path, "0.12"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    grown = int(done.stdout.split()[-1])
    with rasterio.open(tmp_path / "big.tif") as src:
        rows, cols = src.shape
        assert rows * cols >= 24_000_000 and src.overviews(1) == [2, 4, 8, 16]
        assert np.isfinite(src.read(1, window=((rows // 2, rows // 2 + 1),
                                               (cols // 2, cols // 2 + 1)))).all()
    float32_grid = rows * cols * 4
    assert grown < float32_grid / 2, f"peak RSS grew by {grown / 1e6:.0f} MB"


# --- the commands ------------------------------------------------------------------------

@pytest.fixture
def points_file(tmp_path):
    path = tmp_path / "points.gpkg"
    with fiona.open(path, "w", driver="GPKG", crs="EPSG:32632",
                    schema={"geometry": "3D Point", "properties": {}}) as dst:
        dst.writerecords({"geometry": {"type": "Point", "coordinates": p}, "properties": {}}
                         for p in site_points().tolist())
    return path


def test_raster_and_tin_commands_write_cogs(points_file, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    assert run("raster", points_file, "--cell-size", 0.1, "-o", out / "r.tif", "--cog") == 0
    assert run("tin", points_file, "-o", out / "t.gpkg", "--raster", out / "t.tif",
               "--cell-size", 0.1, "--cog", "--quiet") == 0
    assert run("raster", points_file, "--cell-size", 0.1, "-o", out / "plain.tif") == 0
    tin = build_tin(site_points()).validate()
    expected = tin.to_raster(0.1).values.astype(np.float32)
    for name, layout in (("r.tif", "COG"), ("t.tif", "COG"), ("plain.tif", None)):
        with rasterio.open(out / name) as src:
            assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == layout
            assert src.overviews(1) == [2] and src.block_shapes == [(512, 512)]
            assert np.array_equal(src.read(1), expected, equal_nan=True)
    assert sorted(os.listdir(out)) == ["plain.tif", "r.tif", "t.gpkg", "t.tif"]
    capsys.readouterr()
    assert run("tin", points_file, "-o", out / "u.gpkg", "--cog") == 2
    assert capsys.readouterr().err.strip() == "geotri: error: --cog needs --raster"
