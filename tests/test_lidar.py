"""LAS/LAZ point clouds in: geotri.io.read_points / geotri.io.las against laspy
reading the whole file (the oracle), damaged files, and the commands on them."""
import math
import re
import subprocess
import sys
from pathlib import Path

import fiona
import laspy
import numpy as np
import pyproj
import pytest

import geotri
from geotri.cli import main
from geotri.errors import InputError
from geotri.io import build_tin_from_files, project_layer, read_points
from geotri.io.las import las_info, read_las

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "lidar"
AUTZEN = ROOT / "sample_data" / "autzen" / "autzen_trim.laz"


def run(*argv):
    return main([str(a) for a in argv])


def oracle(path):
    """The whole file read by laspy at once."""
    return laspy.read(path)


def assert_same_points(layer, las, rows):
    assert np.array_equal(layer.fid, rows)
    assert np.array_equal(layer.xy, np.column_stack([las.x, las.y])[rows])
    assert np.array_equal(layer.z, np.asarray(las.z)[rows])
    assert layer.xy.dtype == np.float64 and layer.z.dtype == np.float64


# --- reading: formats, versions, attributes, CRS ------------------------------------------

@pytest.mark.parametrize("name, version, point_format, count", [
    ("1.2-with-color.las", "1.2", 3, 1065),
    ("simple.laz", "1.2", 3, 1065),
    ("test1_4.las", "1.4", 6, 1000),
    ("epsg_4326.las", "1.2", 0, 5380),
])
def test_every_point_and_attribute_as_laspy_reads_them(name, version, point_format, count):
    las = oracle(DATA / name)
    layer = read_points(DATA / name)
    assert (len(layer), layer.kind, layer.name) == (count, "las", name)
    assert_same_points(layer, las, np.arange(count))
    for attribute in ("classification", "return_number", "number_of_returns", "intensity"):
        assert np.array_equal(layer.attributes[attribute], np.asarray(las[attribute]))
    assert ("gps_time" in layer.attributes) == (point_format != 0)
    if point_format != 0:
        assert np.array_equal(layer.attributes["gps_time"], np.asarray(las.gps_time))
    info = las_info(DATA / name)
    assert (info.version, info.point_format, info.count) == (version, point_format, count)


def test_laz_and_las_of_the_same_points_read_the_same():
    las, laz = read_points(DATA / "1.2-with-color.las"), read_points(DATA / "simple.laz")
    assert np.array_equal(las.xy, laz.xy) and np.array_equal(las.z, laz.z)


@pytest.mark.parametrize("name, epsg, projected", [
    ("4_6_crop.las", 2903, True),      # GeoTIFF keys
    ("epsg_4326.las", 4326, False),    # GeoTIFF keys, geographic
    ("test1_4.las", 2903, True),       # WKT
])
def test_crs_from_geotiff_keys_and_from_wkt(name, epsg, projected):
    crs = read_points(DATA / name).crs
    assert crs.is_projected == projected
    if crs.is_bound:     # test1_4.las's WKT carries a TOWGS84 clause: kept, as GDAL does
        crs = crs.source_crs
    assert crs.equals(pyproj.CRS.from_epsg(epsg), ignore_axis_order=True)


def test_crs_from_wkt_of_the_real_tile_is_in_feet():
    crs = read_points(AUTZEN, classes=[2]).crs
    assert crs.is_projected and crs.axis_info[0].unit_name == "foot"
    assert "HARN" in crs.name


def test_a_file_without_crs_needs_one_named():
    layer = read_points(DATA / "simple.laz")
    assert layer.crs is None
    with pytest.raises(InputError, match=r"simple\.laz has no CRS; pass --crs"):
        project_layer(layer)
    moved = project_layer(layer, assume_crs="EPSG:2994")
    assert moved.crs.to_epsg() == 2994 and np.array_equal(moved.xy, layer.xy)
    assert moved.attributes is layer.attributes


def test_geographic_cloud_is_moved_to_its_utm_zone():
    layer = project_layer(read_points(DATA / "epsg_4326.las"))
    assert layer.crs.to_epsg() == 32615      # 94.7 W, 31 N
    expected = pyproj.Transformer.from_crs(4326, 32615, always_xy=True).transform(
        *read_points(DATA / "epsg_4326.las").xy.T)
    assert np.allclose(layer.xy, np.column_stack(expected), rtol=0, atol=1e-6)


# --- filters ---------------------------------------------------------------------------------

@pytest.mark.parametrize("classes", [[2], [1], [1, 2], [2, 9]])
def test_class_filter_keeps_exactly_those_classes(classes):
    las = oracle(AUTZEN)
    layer = read_points(AUTZEN, classes=classes)
    rows = np.flatnonzero(np.isin(np.asarray(las.classification), classes))
    assert len(rows) > 0
    assert_same_points(layer, las, rows)
    assert set(layer.attributes["classification"].tolist()) <= set(classes)


@pytest.mark.parametrize("returns", ["first", "last", "single", [2], [2, 3]])
def test_return_filter_against_laspy(returns):
    las = oracle(AUTZEN)
    number, count = np.asarray(las.return_number), np.asarray(las.number_of_returns)
    wanted = {"first": number == 1, "last": number == count, "single": count == 1}
    mask = wanted[returns] if isinstance(returns, str) else np.isin(number, returns)
    layer = read_points(AUTZEN, returns=returns)
    assert 0 < len(layer) < len(las)
    assert_same_points(layer, las, np.flatnonzero(mask))


def test_class_return_and_bounds_filters_together():
    las = oracle(AUTZEN)
    x, y = np.asarray(las.x), np.asarray(las.y)
    box = (636500.0, 849000.0, 636900.0, 849300.0)
    mask = (np.asarray(las.classification) == 2) \
        & (np.asarray(las.return_number) == np.asarray(las.number_of_returns)) \
        & (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])
    layer = read_points(AUTZEN, classes=[2], returns="last", bounds=box)
    assert 0 < len(layer) < (np.asarray(las.classification) == 2).sum()
    assert_same_points(layer, las, np.flatnonzero(mask))


def test_bounds_edges_are_inside():
    las = oracle(DATA / "simple.laz")
    x, y = np.asarray(las.x), np.asarray(las.y)
    corner = read_points(DATA / "simple.laz", bounds=(x[5], y[5], x[5], y[5]))
    assert np.array_equal(corner.xy, np.column_stack([x, y])[(x == x[5]) & (y == y[5])])


def test_filtered_read_goes_chunk_by_chunk_and_equals_the_whole_read():
    """A small chunk size: one progress call per chunk, the same result as one chunk."""
    calls = []
    small = read_las(AUTZEN, classes=[2], chunk_size=7_000,
                     progress=lambda fraction, message: calls.append(fraction))
    whole = read_las(AUTZEN, classes=[2], chunk_size=10**9)
    assert len(calls) == math.ceil(110_000 / 7_000) and calls[-1] == 1.0
    assert calls == sorted(calls)
    assert np.array_equal(small.xy, whole.xy) and np.array_equal(small.z, whole.z)
    assert np.array_equal(small.fid, whole.fid)
    for name, values in whole.attributes.items():
        assert np.array_equal(small.attributes[name], values)


@pytest.mark.parametrize("options, message", [
    ({"classes": [256]}, "class codes 0..255"),
    ({"classes": []}, "at least one class"),
    ({"classes": ["2"]}, "class codes"),
    ({"returns": "second"}, "first, last, single"),
    ({"returns": [0]}, "return numbers 1..15"),
    ({"bounds": (1, 2, 0, 3)}, "min <= max"),
    ({"bounds": (1, 2, 3)}, r"\(xmin, ymin, xmax, ymax\)"),
])
def test_bad_filters_are_refused(options, message):
    with pytest.raises(InputError, match=message):
        read_points(DATA / "simple.laz", **options)


def test_a_filter_that_leaves_nothing_says_so():
    with pytest.raises(InputError, match=r"simple\.laz: none of its 1,065 points is left by "
                                         r"the filter \(classes 7; returns last\)"):
        read_points(DATA / "simple.laz", classes=[7], returns="last")


def test_vector_options_and_cloud_options_do_not_mix():
    with pytest.raises(InputError, match="layer= does not apply"):
        read_points(DATA / "simple.laz", layer="points")
    with pytest.raises(InputError, match="z_field= does not apply"):
        read_points(DATA / "simple.laz", z_field="intensity")
    gpkg = ROOT / "sample_data" / "rhine_basin" / "elevation_points.gpkg"
    with pytest.raises(InputError, match="classes= applies to LAS/LAZ point clouds only"):
        read_points(gpkg, classes=[2])


def test_bounds_filter_on_a_vector_layer_too():
    gpkg = ROOT / "sample_data" / "rhine_basin" / "elevation_points.gpkg"
    every = read_points(gpkg)
    box = (7.0, 47.0, 8.0, 48.0)
    inside = read_points(gpkg, bounds=box)
    x, y = every.xy.T
    mask = (x >= 7) & (x <= 8) & (y >= 47) & (y <= 48)
    assert 0 < len(inside) == mask.sum()
    assert np.array_equal(inside.fid, every.fid[mask]) and np.array_equal(inside.z, every.z[mask])


# --- empty, damaged and truncated files ------------------------------------------------------

def test_empty_cloud_is_an_input_error():
    with pytest.raises(InputError, match=r"no-points\.las: no points to read \(the file holds"):
        read_points(DATA / "no-points.las")
    assert las_info(DATA / "no-points.las").count == 0


def test_header_declaring_more_vlrs_than_fit():
    with pytest.raises(InputError, match=r"bad_vlr_count\.las: not a readable LAS/LAZ file: "
                                         r"the header declares 3 VLRs, but only 2 fit"):
        read_points(DATA / "bad_vlr_count.las")


def test_garbage_vlr_count_is_refused_at_once_not_read_for_ever():
    """laspy.open alone had not returned after 20 s on this file."""
    code = ("from geotri.io import read_points\n"
            f"read_points({str(DATA / 'garbage_nVariableLength.las')!r})")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 1
    assert "InputError" in done.stderr and "declares 1,069,128,089 VLRs" in done.stderr


def patched(tmp_path, offset, data, source="1.2-with-color.las"):
    target = tmp_path / "damaged.las"
    raw = bytearray((DATA / source).read_bytes())
    raw[offset:offset + len(data)] = data
    target.write_bytes(bytes(raw))
    return target


@pytest.mark.parametrize("offset, data, message", [
    (0, b"LASG", "no LAS header"),
    (24, bytes([2, 0]), "LAS version 2.0"),
    (25, bytes([7]), "LAS version 1.7"),
    (94, (100).to_bytes(2, "little"), "header size 100 bytes, but LAS 1.2 needs 227"),
    (96, (10**8).to_bytes(4, "little"), "point data starts at byte 100000000, outside"),
    (104, bytes([11]), "unknown point format 11"),
    (105, (20).to_bytes(2, "little"), "point records of 20 bytes, but point format 3 needs 34"),
    (131, bytes(8), "scale factors"),
    (107, (2000).to_bytes(4, "little"), "truncated: the header declares 2,000 points"),
])
def test_damaged_headers_name_the_file_and_the_problem(tmp_path, offset, data, message):
    target = patched(tmp_path, offset, data)
    with pytest.raises(InputError, match=f"damaged.las: not a readable LAS/LAZ file: .*{message}"):
        read_points(target)


def test_a_file_cut_inside_its_header(tmp_path):
    target = tmp_path / "cut.las"
    target.write_bytes((DATA / "test1_4.las").read_bytes()[:300])
    with pytest.raises(InputError, match="cut.las: not a readable LAS/LAZ file: the file ends "
                                         "inside its header"):
        read_points(target)


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.999])
def test_truncated_laz_is_an_input_error(tmp_path, keep):
    raw = (DATA / "simple.laz").read_bytes()
    target = tmp_path / "cut.laz"
    target.write_bytes(raw[:int(len(raw) * keep)])
    with pytest.raises(InputError, match=r"cut\.laz: not a readable LAS/LAZ file: "):
        read_points(target)


def test_truncated_las_points(tmp_path):
    raw = (DATA / "1.2-with-color.las").read_bytes()
    target = tmp_path / "cut.las"
    target.write_bytes(raw[:-100])
    with pytest.raises(InputError, match=r"cut\.las: .*truncated: the header declares 1,065 "
                                         r"points \(36,210 bytes\) but the file holds 36,110"):
        read_points(target)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(InputError, match=r"nowhere\.laz: file not found"):
        read_points(tmp_path / "nowhere.laz")
    (tmp_path / "folder.las").mkdir()
    with pytest.raises(InputError, match=r"folder\.las: is a folder"):
        read_points(tmp_path / "folder.las")


# --- duplicates with different z (multiple returns) ------------------------------------------

@pytest.fixture
def returns_cloud(tmp_path, write_cloud):
    """60 ground points, 5 of them twice more with other z (later returns)."""
    rng = np.random.default_rng(3)
    xyz = np.column_stack([400_000 + np.round(rng.random((60, 2)) * 100, 2),
                           np.round(100 + rng.random(60), 2)])
    again = np.column_stack([np.repeat(xyz[:5, :2], 2, axis=0),
                             np.repeat(xyz[:5, 2], 2) + [3, 6] * 5])
    return write_cloud(tmp_path / "returns.las", np.vstack([xyz, again])), xyz


def test_duplicates_with_other_z_keep_the_first_in_delaunay(returns_cloud):
    path, xyz = returns_cloud
    layer = read_points(path)
    with pytest.warns(geotri.ZConflictWarning, match="5 duplicate point"):
        tri = geotri.delaunay(np.column_stack([layer.xy, layer.z]))
    tri.validate()
    assert len(tri.points) == 60
    first = tri.vertex_of_input[:5]
    assert np.allclose(tri.z[first], xyz[:5, 2])


def test_delaunay_command_on_returns_warns_and_keeps_the_first_z(returns_cloud, tmp_path, capsys):
    path, xyz = returns_cloud
    out = tmp_path / "d.gpkg"
    assert run("delaunay", path, "-o", out) == 0
    err = capsys.readouterr().err
    assert "5 duplicate point(s) with different z; each vertex keeps the first row's z" in err
    with fiona.open(out) as src:
        corners = np.array([c for f in src for c in f.geometry.coordinates[0][:3]])
    at = {tuple(p[:2]): p[2] for p in corners}
    for x, y, z in xyz[:5]:
        assert at[(x, y)] == pytest.approx(z)


def test_tin_command_on_returns_notes_the_merged_z(returns_cloud, tmp_path, capsys):
    path, xyz = returns_cloud
    assert run("tin", path, "-o", tmp_path / "t.gpkg", "--merge-z", "max") == 0
    err = capsys.readouterr().err
    assert "note: 5 duplicate point(s) with different z (z chosen by merge-z)" in err
    tin = build_tin_from_files(path, merge_z="max").validate()
    assert len(tin.merges) == 5
    assert sorted(m.z for m in tin.merges) == sorted((xyz[:5, 2] + 6).tolist())


# --- the commands ---------------------------------------------------------------------------

def test_info_on_a_point_cloud(capsys):
    assert run("info", AUTZEN) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("autzen_trim.laz (LAZ 1.2, point format 3)")
    assert out[1].split() == ["points", "110,000"]
    assert out[2] == "  bounds  x 636001.760 .. 637179.220, y 848935.200 .. 849497.900, " \
                     "z 406.260 .. 520.510"
    assert out[3].startswith("  CRS     NAD_1983_HARN_Lambert_Conformal_Conic")
    assert out[5].split() == ["1", "unclassified", "83,893"]
    assert out[6].split() == ["2", "ground", "26,107"]


def test_info_on_a_damaged_cloud_exits_2(capsys):
    assert run("info", DATA / "bad_vlr_count.las") == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("geotri: error: ") and "bad_vlr_count.las" in line


def test_raster_of_ground_points_equals_the_library_tin(tmp_path, capsys):
    import rasterio

    out = tmp_path / "dem.tif"
    assert run("raster", DATA / "4_6_crop.las", "--classes", "2", "--cell-size", 5,
               "-o", out) == 0, capsys.readouterr().err
    tin = build_tin_from_files(DATA / "4_6_crop.las", classes=[2]).validate()
    assert len(tin.points) == (oracle(DATA / "4_6_crop.las").classification == 2).sum()
    grid = tin.to_raster(5.0)
    with rasterio.open(out) as src:
        assert src.crs.to_epsg() == 2903
        assert np.array_equal(src.read(1), grid.values.astype(src.dtypes[0]), equal_nan=True)


def test_tin_and_contours_of_a_laz_with_filters(tmp_path, capsys):
    args = ["--crs", "EPSG:2994", "--classes", "1,2", "--returns", "last"]
    assert run("tin", DATA / "simple.laz", *args, "-o", tmp_path / "tin.gpkg",
               "--mesh", tmp_path / "tin.2dm") == 0, capsys.readouterr().err
    tin = build_tin_from_files(DATA / "simple.laz", assume_crs="EPSG:2994", classes=[1, 2],
                               returns="last").validate()
    las = oracle(DATA / "simple.laz")
    last = (np.asarray(las.return_number) == np.asarray(las.number_of_returns)).sum()
    assert len(tin.vertex_fid) == last
    with fiona.open(tmp_path / "tin.gpkg", layer="triangles") as src:
        assert len(src) == len(tin) and src.crs.to_epsg() == 2994
    assert run("contours", DATA / "simple.laz", *args, "--interval", 20,
               "-o", tmp_path / "c.gpkg") == 0
    with fiona.open(tmp_path / "c.gpkg") as src:
        assert {f.properties["level"] for f in src} == \
            {float(z) for z in range(420, 581, 20)}


def test_delaunay_of_a_geographic_cloud_is_in_utm(tmp_path, capsys):
    out = tmp_path / "d.gpkg"
    assert run("delaunay", DATA / "epsg_4326.las", "-o", out) == 0
    assert "EPSG:32615" in capsys.readouterr().out
    layer = project_layer(read_points(DATA / "epsg_4326.las"))
    tri = geotri.delaunay(np.column_stack([layer.xy, layer.z])).validate()
    with fiona.open(out) as src:
        assert len(src) == len(tri.triangles) and src.crs.to_epsg() == 32615


def test_command_errors_on_clouds_exit_2(tmp_path, capsys):
    out = tmp_path / "x.gpkg"
    cases = [(["delaunay", DATA / "simple.laz", "-o", out], "simple.laz has no CRS; pass --crs"),
             (["delaunay", DATA / "simple.laz", "--crs", "EPSG:2994", "--classes", "9",
               "-o", out], "none of its 1,065 points is left by the filter (classes 9)"),
             (["tin", DATA / "no-points.las", "-o", out], "no-points.las: no points to read"),
             (["raster", DATA / "garbage_nVariableLength.las", "--cell-size", 1, "-o",
               tmp_path / "r.tif"], "declares 1,069,128,089 VLRs"),
             (["delaunay", ROOT / "sample_data" / "rhine_basin" / "elevation_points.gpkg",
               "--classes", "2", "-o", out], "classes= applies to LAS/LAZ point clouds only")]
    for argv, message in cases:
        assert run(*argv) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert line.startswith("geotri: error: ") and message in line, line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option, value, message", [
    ("--classes", "2,x", "class codes separated by commas"),
    ("--classes", "300", "class codes go from 0 to 255"),
    ("--returns", "middle", "first, last, single or return numbers"),
    ("--returns", "0", "return numbers go from 1 to 15"),
])
def test_bad_filter_arguments_exit_2(tmp_path, capsys, option, value, message):
    assert run("delaunay", DATA / "simple.laz", option, value, "-o", tmp_path / "x.gpkg") == 2
    assert message in capsys.readouterr().err


def test_inputs_are_never_modified(tmp_path):
    before = {p.name: p.read_bytes() for p in DATA.iterdir() if p.is_file()}
    run("delaunay", DATA / "simple.laz", "--crs", "EPSG:2994", "-o", tmp_path / "d.gpkg")
    assert before == {p.name: p.read_bytes() for p in DATA.iterdir() if p.is_file()}


def test_the_readme_lidar_example(tmp_path, capsys):
    """The README's second example, on the real tile: ground TIN and a 3 ft DEM."""
    import rasterio

    out = tmp_path / "sample"
    assert run("tin", AUTZEN, "--classes", "2", "-o", out / "autzen_tin.gpkg", "--raster",
               out / "autzen_dem.tif", "--cell-size", 3, "--quiet") == 0, \
        capsys.readouterr().err
    tin = build_tin_from_files(AUTZEN, classes=[2]).validate()
    with fiona.open(out / "autzen_tin.gpkg", layer="nodes") as src:
        assert len(src) == len(tin.points)
    with fiona.open(out / "autzen_tin.gpkg", layer="triangles") as src:
        assert len(src) == len(tin)
    with rasterio.open(out / "autzen_dem.tif") as src:
        values = src.read(1)
    grid = tin.to_raster(3.0)
    assert np.array_equal(values, grid.values.astype(values.dtype), equal_nan=True)
    assert np.nanmin(values) >= 406.26 - 1e-3 and np.nanmax(values) <= 520.51 + 1e-3
    assert np.isfinite(values).mean() > 0.8        # the ground's hull covers most of the tile


def test_xyz_only_reading_of_a_layered_laz_keeps_the_filters_right(tmp_path):
    """attributes=False decompresses only xyz, returns and classes of a LAS 1.4
    LAZ (the layered point formats 6-10): the same points come out as with
    every field decoded, filtered by class and return alike, and the TIN
    inputs (read so) build the same TIN."""
    las = laspy.read(DATA / "test1_4.las")
    rng = np.random.default_rng(2)
    las.classification = rng.integers(1, 4, len(las.points))
    las.intensity = rng.integers(0, 60000, len(las.points))
    las.write(tmp_path / "layered.laz")
    path = tmp_path / "layered.laz"
    for options in ({}, {"classes": [2]}, {"returns": "last"}, {"classes": [1, 3],
                                                                 "returns": [1]}):
        whole = read_points(path, **options)
        lean = read_points(path, attributes=False, **options)
        assert lean.attributes == {} and len(lean) > 0
        assert np.array_equal(lean.xy, whole.xy) and np.array_equal(lean.z, whole.z)
        assert np.array_equal(lean.fid, whole.fid)
    ground = read_points(path, classes=[2])
    assert set(ground.attributes["classification"].tolist()) == {2}
    tin = build_tin_from_files(str(path), classes=[2]).validate()
    assert len(tin.points) == len(np.unique(ground.xy, axis=0))


@pytest.mark.parametrize("version, point_format", [("1.0", 1), ("1.0", 0), ("1.1", 0), ("1.3", 3),
                                                   ("1.4", 6), ("1.4", 8)])
@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_every_las_version_as_las_and_laz(tmp_path, version, point_format, suffix):
    """Files laspy writes in each version (and compressed by lazrs), read back."""
    rng = np.random.default_rng(5)
    header = laspy.LasHeader(point_format=point_format,
                             version="1.1" if version == "1.0" else version)
    header.scales, header.offsets = [0.001] * 3, [500_000.0, 5_000_000.0, 0.0]
    header.add_crs(pyproj.CRS("EPSG:32632"))
    las = laspy.LasData(header)
    las.x = 500_000 + rng.random(300) * 100
    las.y = 5_000_000 + rng.random(300) * 100
    las.z = rng.random(300) * 10
    las.classification = rng.integers(1, 3, 300)
    path = tmp_path / f"cloud{suffix}"
    if version == "1.0":
        # laspy writes no 1.0: a 1.1 file with the version byte set to 1.0 (the layouts
        # are the same), compared with laspy's reading of the 1.1 file.
        las.write(tmp_path / f"v11{suffix}")
        back = oracle(tmp_path / f"v11{suffix}")
        raw = bytearray((tmp_path / f"v11{suffix}").read_bytes())
        raw[25] = 0
        path.write_bytes(bytes(raw))
    else:
        las.write(path)
        back = oracle(path)
    layer = read_points(path, classes=[2])
    rows = np.flatnonzero(np.asarray(back.classification) == 2)
    assert_same_points(layer, back, rows)
    assert layer.crs.to_epsg() == 32632
    info = las_info(path)
    assert (info.version, info.point_format, info.compressed) == (version, point_format,
                                                                  suffix == ".laz")


def terminal_output(argv, cwd):
    """What ``geotri ARGV`` draws on a terminal (its stderr is a pty), and its exit code."""
    import os
    import pty

    master, slave = pty.openpty()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [os.fspath(ROOT), os.environ.get("PYTHONPATH")]))}
    run = subprocess.Popen([sys.executable, "-m", "geotri", *map(os.fspath, argv)], cwd=cwd,
                           env=env, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:            # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return run.wait(timeout=600), b"".join(chunks).decode()


def drawn_bars(drawn):
    """(step, fraction drawn) of every progress bar drawn, in order."""
    return [(step, bar.count("#") / len(bar))
            for bar, step in re.findall(r"\[([#.]+)\] ([^\r\n]*?) *(?=[\r\n]|$)", drawn)]


@pytest.mark.parametrize("command, output, last", [
    ("raster", ["-o", "dem.tif", "--cell-size", "10"], ["raster"]),
    ("delaunay", ["-o", "t.gpkg"], []),
    ("tin", ["-o", "t.parquet", "--mesh", "t.2dm"], ["writing"]),
])
def test_a_terminal_shows_each_step_reading_triangulating_writing(tmp_path, command, output,
                                                                  last):
    code, drawn = terminal_output([command, AUTZEN, "--classes", "2", *output], tmp_path)
    assert code == 0, drawn
    bars = drawn_bars(drawn)
    steps = list(dict.fromkeys(step for step, _ in bars))
    assert steps == ["reading points", "Delaunay sweep"] + last, drawn
    assert all(fraction == 1.0 for fraction in dict(bars).values()), drawn   # each step ends full
    quiet = terminal_output([command, AUTZEN, "--classes", "2", *output, "--overwrite",
                             "--quiet"], tmp_path)
    assert quiet == (0, "")


def test_build_tin_takes_read_points_arrays_as_it_takes_their_shapely_points(returns_cloud):
    # The arrays path must give what the geometry path gives, vertex by vertex:
    # the same mesh, z (merged), and each vertex's feature id (its point's index).
    import shapely

    from geotri.tin import Layer, build_tin

    path, _ = returns_cloud
    layer = read_points(path, bounds=(400_000, 400_000, 400_080, 400_100))
    from_arrays = build_tin(layer, merge_z="max").validate()
    geometries = Layer(shapely.points(np.column_stack([layer.xy, layer.z])), fid=layer.fid,
                       name=layer.name)
    from_points = build_tin(geometries, merge_z="max").validate()
    for name in ("points", "z", "triangles", "vertex_fid", "vertex_layer", "source_index"):
        assert np.array_equal(getattr(from_arrays, name), getattr(from_points, name)), name
    assert from_arrays.layers == from_points.layers == [layer.name]
    assert [(m.x, m.y, m.z) for m in from_arrays.merges] == \
        [(m.x, m.y, m.z) for m in from_points.merges] and from_arrays.merges
    assert not np.array_equal(layer.fid, np.arange(len(layer.fid)))   # ids are not row numbers


def test_copc_reads_as_the_laz_it_is_and_triangulates(tmp_path, capsys):
    """A COPC file (laspy's test file: LAS 1.4, point format 7, octree order)
    is read by the LAZ path: every point and attribute as laspy reads it,
    the filters, and a TIN of its ground."""
    path = DATA / "simple.copc.laz"
    las = oracle(path)
    layer = read_points(path)
    assert_same_points(layer, las, np.arange(1065))
    assert np.array_equal(layer.attributes["gps_time"], np.asarray(las.gps_time))
    assert pyproj.CRS(layer.crs).to_epsg() is None and "Oregon" in pyproj.CRS(layer.crs).name
    ground = np.flatnonzero(np.asarray(las.classification) == 2)
    assert_same_points(read_points(path, classes=[2]), las, ground)
    assert run("tin", path, "--classes", "2", "-o", tmp_path / "tin.gpkg") == 0
    with fiona.open(tmp_path / "tin.gpkg", layer="nodes") as nodes:
        fids = sorted(f.properties["src_fid"] for f in nodes)
    assert fids == ground.tolist()             # the file index of each point
    tin = build_tin_from_files(str(path), classes=[2]).validate()
    assert len(tin.points) == len(ground)


@pytest.mark.parametrize("point_format, version, suffix", [(3, "1.2", ".las"),
                                                           (6, "1.4", ".laz")])
def test_withheld_points_are_left_out_unless_asked_for(tmp_path, capsys, point_format, version,
                                                       suffix):
    """Points flagged withheld ("to be considered deleted") are left out by
    every read, the xyz-only one of a layered LAZ included; withheld=True
    keeps them, and info counts them."""
    rng = np.random.default_rng(5)
    xyz = np.column_stack([rng.random((3000, 2)) * 100 + 500_000, rng.random(3000)]).round(2)
    header = laspy.LasHeader(point_format=point_format, version=version)
    header.scales, header.offsets = [0.01] * 3, [500_000.0, 0.0, 0.0]
    header.add_crs(pyproj.CRS("EPSG:32632"))
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz.T
    las.classification = np.where(np.arange(3000) % 2 == 0, 2, 1)
    withheld = rng.random(3000) < 0.1
    las.withheld = withheld
    path = tmp_path / f"cloud{suffix}"
    las.write(path)
    kept = np.flatnonzero(~withheld)
    assert np.array_equal(read_points(path).fid, kept)
    assert np.array_equal(read_points(path, withheld=True).fid, np.arange(3000))
    ground = kept[kept % 2 == 0]
    assert np.array_equal(read_points(path, classes=[2], attributes=False).fid, ground)
    tin = build_tin_from_files(str(path), classes=[2]).validate()
    assert len(tin.points) == len(ground)
    assert las_info(path).withheld == int(withheld.sum())
    assert run("info", path) == 0
    assert f"({int(withheld.sum()):,} withheld: left out when read)" in capsys.readouterr().out
    with pytest.raises(InputError, match=rf"\(bounds .*; {int(withheld.sum())} withheld points "
                                         r"left out\)"):
        read_points(path, bounds=tuple(xyz[np.flatnonzero(withheld)[0], :2]) * 2)
