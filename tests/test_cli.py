"""The geotri command line: exit codes, messages, and real outputs."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import fiona
import numpy as np
import pytest
import shapely

import geotri
from geotri.cli import main
from geotri.io import project_layer, read_points

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
RHINE_POINTS = SAMPLE / "rhine_basin" / "elevation_points.gpkg"
RHINE_RIVERS = SAMPLE / "rhine_basin" / "rivers.gpkg"
RHINE_BOUNDARY = SAMPLE / "rhine_basin" / "boundary.gpkg"


def run(*argv):
    return main([os.fspath(a) for a in argv])


def write_points_file(path, xy, crs=None, z_field=None):
    properties = {"h": "float"} if z_field else {}
    schema = {"geometry": "Point", "properties": properties}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.writerecords([{"geometry": {"type": "Point", "coordinates": tuple(p)},
                           "properties": {"h": float(i)} if z_field else {}}
                          for i, p in enumerate(xy)])
    return path


def local_points(n=40, seed=3):
    rng = np.random.default_rng(seed)
    return rng.random((n, 2)) * 500.0 + (400_000.0, 5_600_000.0)


# --- the sample, end to end ---------------------------------------------------

@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    """Run `geotri delaunay` once on the Rhine points; share the outputs."""
    folder = tmp_path_factory.mktemp("sample")
    output, picture = folder / "out" / "delaunay.gpkg", folder / "out" / "delaunay.png"
    code = run("delaunay", RHINE_POINTS, "-o", output, "--png", picture)
    return code, output, picture


@pytest.fixture(scope="module")
def sample_triangulation():
    layer = project_layer(read_points(RHINE_POINTS))
    tri = geotri.delaunay(np.column_stack([layer.xy, layer.z]))
    tri.validate()
    return layer, tri


def test_delaunay_on_the_sample_succeeds(sample_run):
    code, output, picture = sample_run
    assert code == 0
    assert output.exists() and picture.read_bytes()[:4] == b"\x89PNG"
    assert sorted(os.listdir(output.parent)) == ["delaunay.gpkg", "delaunay.png"]


def test_sample_output_matches_the_triangulation(sample_run, sample_triangulation):
    _, output, _ = sample_run
    layer, tri = sample_triangulation
    with fiona.open(output) as src:
        assert src.crs.to_epsg() == 32632  # UTM, never degrees
        assert src.schema["geometry"] == "3D Polygon"
        geometries = [shapely.geometry.shape(f.geometry) for f in src]
    assert len(geometries) == len(tri.triangles)
    hull = shapely.MultiPoint(layer.xy).convex_hull.area
    areas = shapely.area(geometries)
    assert areas.min() > 0.0
    assert areas.sum() == pytest.approx(hull, rel=1e-9)
    covered = shapely.coverage_union_all(geometries).area
    assert covered == pytest.approx(hull, rel=1e-9)


def test_sample_summary_line(tmp_path, capsys):
    out = tmp_path / "mesh.fgb"
    assert run("delaunay", RHINE_POINTS, "-o", out) == 0
    printed = capsys.readouterr()
    line, = printed.out.strip().splitlines()
    assert "38,851 vertices" in line and "triangles" in line
    assert "EPSG:32632" in line and os.fspath(out) in line and line.endswith(" s)")
    assert printed.err == ""


# --- other inputs -------------------------------------------------------------

def test_crs_less_input_needs_crs(tmp_path, capsys):
    source = write_points_file(tmp_path / "local.gpkg", local_points())
    out = tmp_path / "mesh.gpkg"
    assert run("delaunay", source, "-o", out) == 2
    assert "has no CRS; pass --crs" in capsys.readouterr().err
    assert not out.exists()
    assert run("delaunay", source, "-o", out, "--crs", "EPSG:25832") == 0
    with fiona.open(out) as src:
        assert src.crs.to_epsg() == 25832 and src.schema["geometry"] == "Polygon"


def test_z_field_and_working_crs(tmp_path):
    xy = local_points()
    source = write_points_file(tmp_path / "pts.gpkg", xy, crs="EPSG:32632", z_field=True)
    out = tmp_path / "mesh.shp"
    assert run("delaunay", source, "-o", out, "--z-field", "h",
               "--working-crs", "EPSG:25832") == 0
    with fiona.open(out) as src:
        assert src.crs.to_epsg() == 25832 and src.schema["geometry"] == "3D Polygon"
        zs = {c[2] for f in src for c in f.geometry.coordinates[0]}
    assert zs <= set(map(float, range(len(xy))))


def test_overwrite_replaces_outputs(tmp_path):
    source = write_points_file(tmp_path / "pts.gpkg", local_points(), crs="EPSG:32632")
    out, picture = tmp_path / "mesh.gpkg", tmp_path / "mesh.png"
    out.write_bytes(b"old")
    picture.write_bytes(b"old")
    assert run("delaunay", source, "-o", out, "--png", picture, "--overwrite") == 0
    assert out.read_bytes()[:4] != b"old" and picture.read_bytes()[:4] == b"\x89PNG"


def test_warnings_are_one_line_messages(tmp_path, capsys):
    source = tmp_path / "holes.geojson"
    schema = {"geometry": "Point", "properties": {}}
    xy = local_points(10)
    with fiona.open(source, "w", driver="GeoJSON", schema=schema, crs="EPSG:32632") as dst:
        dst.writerecords([{"geometry": {"type": "Point", "coordinates": tuple(p)},
                           "properties": {}} for p in xy] + [{"geometry": None, "properties": {}}])
    assert run("delaunay", source, "-o", tmp_path / "mesh.gpkg") == 0
    err = capsys.readouterr().err
    assert err.startswith("geotri: warning: ") and "skipped 1 feature" in err


# --- info ---------------------------------------------------------------------

def test_info_lists_layers(capsys):
    assert run("info", RHINE_BOUNDARY) == 0
    out = capsys.readouterr().out
    assert "2 layers" in out
    assert "basin_outline" in out and "MultiPolygon" in out
    assert "raster_extent" in out and "EPSG:4326" in out and "1 feature" in out


def test_info_counts_features(capsys):
    assert run("info", RHINE_POINTS) == 0
    out = capsys.readouterr().out
    assert "38,851 features" in out and "elev_m (float)" in out


# --- bad input: exit 2, one line, nothing written ------------------------------

BAD_DELAUNAY = {
    "missing input": (["delaunay", "{tmp}/nothing.gpkg", "-o", "{tmp}/out.gpkg"], "file not found"),
    "lines, not points": (["delaunay", RHINE_RIVERS, "-o", "{tmp}/out.gpkg"], "geometry is LineString"),
    "several layers": (["delaunay", RHINE_BOUNDARY, "-o", "{tmp}/out.gpkg"], "has 2 layers"),
    "no such layer": (["delaunay", RHINE_BOUNDARY, "--layer", "x", "-o", "{tmp}/out.gpkg"],
                      "available layers: 'basin_outline', 'raster_extent'"),
    "missing z field": (["delaunay", RHINE_POINTS, "--z-field", "h", "-o", "{tmp}/out.gpkg"],
                        "z field 'h' not found"),
    "unknown format": (["delaunay", RHINE_POINTS, "-o", "{tmp}/out.xyz"], "cannot tell the format"),
    "degrees as working crs": (["delaunay", RHINE_POINTS, "--working-crs", "EPSG:4326",
                                "-o", "{tmp}/out.gpkg"], "is not projected"),
    "nonsense crs": (["delaunay", RHINE_POINTS, "--working-crs", "EPSG:0", "-o",
                      "{tmp}/out.gpkg"], "--working-crs: 'EPSG:0' is not a CRS"),
    "conflicting --crs": (["delaunay", RHINE_POINTS, "--crs", "EPSG:3857", "-o",
                           "{tmp}/out.gpkg"], "already declares CRS"),
    "picture not png": (["delaunay", RHINE_POINTS, "-o", "{tmp}/out.gpkg", "--png",
                         "{tmp}/out.jpg"], "must be a .png"),
    "no output given": (["delaunay", RHINE_POINTS], "required: -o/--output"),
    "unknown command": (["frobnicate"], "invalid choice"),
}


@pytest.mark.parametrize("case", sorted(BAD_DELAUNAY))
def test_bad_input_exits_2_with_a_message_and_writes_nothing(tmp_path, capsys, case):
    argv, message = BAD_DELAUNAY[case]
    argv = [os.fspath(a).format(tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert err.splitlines()[-1].startswith(("geotri: error: ", "geotri delaunay: error: "))
    assert os.listdir(tmp_path) == []


def test_existing_output_without_overwrite_is_left_alone(tmp_path, capsys):
    source = write_points_file(tmp_path / "pts.gpkg", local_points(), crs="EPSG:32632")
    out = tmp_path / "mesh.gpkg"
    out.write_bytes(b"precious")
    assert run("delaunay", source, "-o", out, "--png", tmp_path / "mesh.png") == 2
    err = capsys.readouterr().err
    assert err == f"geotri: error: {out} already exists; pass overwrite=True (--overwrite) to replace it\n"
    assert out.read_bytes() == b"precious"
    assert sorted(os.listdir(tmp_path)) == ["mesh.gpkg", "pts.gpkg"]


def test_output_may_not_replace_the_input(tmp_path, capsys):
    source = write_points_file(tmp_path / "pts.gpkg", local_points(), crs="EPSG:32632")
    before = source.read_bytes()
    assert run("delaunay", source, "-o", source, "--overwrite") == 2
    assert "is the input file" in capsys.readouterr().err
    assert source.read_bytes() == before


def test_degenerate_input_exits_2(tmp_path, capsys):
    source = write_points_file(tmp_path / "line.gpkg", [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)],
                               crs="EPSG:32632")
    assert run("delaunay", source, "-o", tmp_path / "mesh.gpkg") == 2
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith("geotri: error: ") and "collinear" in last
    assert sorted(os.listdir(tmp_path)) == ["line.gpkg"]


def test_internal_error_exits_1_and_asks_for_a_report(tmp_path, capsys, monkeypatch):
    def broken(points, **options):
        raise ZeroDivisionError("oops")

    monkeypatch.setattr(geotri, "delaunay", broken)
    monkeypatch.delenv("GEOTRI_DEBUG", raising=False)
    assert run("delaunay", RHINE_POINTS, "-o", tmp_path / "mesh.gpkg") == 1
    err = capsys.readouterr().err
    assert "geotri: internal error: ZeroDivisionError: oops" in err
    assert "please report it" in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []


# --- the installed command, as a user runs it ---------------------------------

REPO = Path(__file__).resolve().parents[1]


def geotri_process(*argv, cwd):
    # PYTHONPATH makes this checkout importable even where it is not installed.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [os.fspath(REPO), os.environ.get("PYTHONPATH")]))}
    return subprocess.run([sys.executable, "-m", "geotri.cli", *map(os.fspath, argv)],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_command_bad_input_prints_one_line_and_no_traceback(tmp_path):
    done = geotri_process("delaunay", "missing.gpkg", "-o", "out.gpkg", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr == "geotri: error: missing.gpkg: file not found\n"
    assert done.stdout == "" and os.listdir(tmp_path) == []


def test_command_help_has_examples(tmp_path):
    done = geotri_process("--help", cwd=tmp_path)
    assert done.returncode == 0 and "examples:" in done.stdout and "delaunay" in done.stdout
    done = geotri_process("delaunay", "--help", cwd=tmp_path)
    assert done.returncode == 0 and "--working-crs" in done.stdout and "examples:" in done.stdout


# --- outputs of a run: all or nothing, and only one run per new name -----------

def geotri_popen(*argv, cwd):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [os.fspath(REPO), os.environ.get("PYTHONPATH")]))}
    return subprocess.Popen([sys.executable, "-m", "geotri", *map(os.fspath, argv)], cwd=cwd,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def temporaries(folder):
    return [n for n in os.listdir(folder) if n.endswith(".tmp")]


def wait_for_temporary(folder, prefix, process, timeout=300):
    """Wait until `process` has staged an output whose temporary starts with `prefix`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(n.startswith(prefix) for n in temporaries(folder)):
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.002)
    raise AssertionError(f"no temporary {prefix}* appeared")


def test_two_runs_to_one_new_output_one_wins_the_other_exits_2(tmp_path):
    runs = [geotri_popen("delaunay", RHINE_POINTS, "-o", "out.gpkg", cwd=tmp_path)
            for _ in range(2)]
    results = [(run.wait(timeout=600), run.communicate()[1]) for run in runs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    loser = next(err for code, err in results if code == 2)
    assert loser == f"geotri: error: {tmp_path / 'out.gpkg'} already exists; pass " \
                    "overwrite=True (--overwrite) to replace it\n" or \
        loser == "geotri: error: out.gpkg already exists; pass overwrite=True " \
                 "(--overwrite) to replace it\n"
    assert os.listdir(tmp_path) == ["out.gpkg"]
    with fiona.open(tmp_path / "out.gpkg") as src:
        assert len(src) == 77_676


def tin_products(folder):
    return ["-o", folder / "t.gpkg", "--mesh", folder / "t.2dm", "--raster", folder / "t.tif",
            "--cell-size", "300", "--overwrite"]


def old_products(folder):
    for name in ("t.gpkg", "t.2dm", "t.tif"):
        (folder / name).write_bytes(b"old " + name.encode())
    return {name: (folder / name).read_bytes() for name in os.listdir(folder)}


def contents(folder):
    return {name: (folder / name).read_bytes() for name in os.listdir(folder)
            if (folder / name).is_file()}


def test_interrupt_after_one_output_is_staged_keeps_all_old_outputs(tmp_path):
    before = old_products(tmp_path)
    run = geotri_popen("tin", RHINE_POINTS, *tin_products(tmp_path), cwd=tmp_path)
    wait_for_temporary(tmp_path, ".t.2dm.geotri-", run)     # t.gpkg is complete by now
    run.send_signal(signal.SIGINT)
    assert run.wait(timeout=300) == 130
    assert run.communicate()[1].endswith("geotri: interrupted\n")
    assert contents(tmp_path) == before and temporaries(tmp_path) == []


def test_a_failed_commit_of_the_second_output_puts_the_first_back(tmp_path):
    before = old_products(tmp_path)
    run = geotri_popen("tin", RHINE_POINTS, *tin_products(tmp_path), cwd=tmp_path)
    wait_for_temporary(tmp_path, ".t.2dm.geotri-", run)
    (tmp_path / "t.2dm").unlink()
    (tmp_path / "t.2dm").mkdir()          # in the way when the run commits
    assert run.wait(timeout=300) == 2
    err = run.communicate()[1]
    assert err.splitlines() == [f"geotri: error: cannot write {tmp_path / 't.2dm'}: "
                                f"{tmp_path / 't.2dm'} is a directory"]
    del before["t.2dm"]
    assert contents(tmp_path) == before and temporaries(tmp_path) == []


# The geotri command, stopped where it would give its finished output its name:
# killing it there leaves a temporary whatever the machine's load (a kill sent
# when a temporary is seen may come after the rename).
STOPPED_AT_THE_RENAME = """
import os, sys, time
from geotri.cli import main

def stopped_at_the_output(real):
    def link_or_replace(source, target, *args, **kwargs):
        if os.fspath(target).endswith("mesh.gpkg"):
            open(os.environ["GEOTRI_TEST_MARKER"], "w").close()
            time.sleep(600)
        return real(source, target, *args, **kwargs)
    return link_or_replace

os.link, os.replace = stopped_at_the_output(os.link), stopped_at_the_output(os.replace)
sys.exit(main(sys.argv[1:]))
"""


def test_temporaries_of_a_killed_run_are_removed_by_the_next_run(tmp_path, tmp_path_factory):
    marker = tmp_path_factory.mktemp("marker") / "at-the-rename"
    env = {**os.environ, "GEOTRI_TEST_MARKER": os.fspath(marker), "PYTHONPATH": os.pathsep.join(
        filter(None, [os.fspath(REPO), os.environ.get("PYTHONPATH")]))}
    run = subprocess.Popen([sys.executable, "-c", STOPPED_AT_THE_RENAME, "delaunay",
                            os.fspath(RHINE_POINTS), "-o", "mesh.gpkg"], cwd=tmp_path, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not marker.exists():
        assert run.poll() is None and time.monotonic() < deadline, run.communicate()
        time.sleep(0.01)
    run.kill()
    run.wait(timeout=60)
    left, = temporaries(tmp_path)
    assert f"-{run.pid}-" in left
    source = write_points_file(tmp_path / "pts.gpkg", local_points(), crs="EPSG:32632")
    assert run_in_process("delaunay", source, "-o", tmp_path / "other.gpkg") == 0
    assert sorted(os.listdir(tmp_path)) == ["other.gpkg", "pts.gpkg"]


def run_in_process(*argv):
    return main([os.fspath(a) for a in argv])


# --- every option and every output place is checked before any work ------------

BAD_LATE_OPTIONS = {
    "cell size 0": (["--raster", "{tmp}/d.tif", "--cell-size", "0"], "--cell-size: expected a number above 0"),
    "cell size -1": (["--raster", "{tmp}/d.tif", "--cell-size=-1"], "--cell-size: expected a number above 0"),
    "cell size nan": (["--raster", "{tmp}/d.tif", "--cell-size", "nan"], "--cell-size: expected a finite number"),
    "cell size inf": (["--raster", "{tmp}/d.tif", "--cell-size", "inf"], "--cell-size: expected a finite number"),
    "interval 0": (["--contours", "{tmp}/c.gpkg", "--interval", "0"], "--interval: expected a number above 0"),
    "mesh in a read-only folder": (["--mesh", "{ro}/t.2dm"], "Read-only file system"),
    "mesh under a file": (["--mesh", "{tmp}/old.gpkg/t.2dm"], "old.gpkg is not a folder"),
    "mesh under a file, deeper": (["--mesh", "{tmp}/old.gpkg/sub/t.2dm"], "cannot create folder"),
    "raster without a cell size": (["--raster", "{tmp}/d.tif"], "--raster needs --cell-size"),
}


@pytest.mark.parametrize("overwrite", [False, True])
@pytest.mark.parametrize("case", sorted(BAD_LATE_OPTIONS))
def test_a_bad_later_option_writes_nothing(tmp_path, read_only_folder, capsys, case, overwrite):
    extra, message = BAD_LATE_OPTIONS[case]
    (tmp_path / "old.gpkg").write_bytes(b"old")
    if overwrite:
        (tmp_path / "t.gpkg").write_bytes(b"old tin")
    before = contents(tmp_path)
    argv = ["tin", RHINE_POINTS, "-o", tmp_path / "t.gpkg", *extra] + \
        (["--overwrite"] if overwrite else [])
    argv = [os.fspath(a).format(tmp=tmp_path, ro=read_only_folder) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("geotri: error: ") and message in err[-1]
    assert len(err) == (2 if err[0].startswith("usage: ") else 1)
    assert contents(tmp_path) == before
    assert sorted(os.listdir(tmp_path)) == sorted([*before, "locked"])


def test_argument_errors_are_one_usage_line_and_one_error_line(tmp_path):
    done = geotri_process("tin", "pts.gpkg", "-o", "t.gpkg", "--cell-size", "x", cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines() == [
        "usage: geotri tin POINTS -o OUTPUT [options]  ('geotri tin --help' for more)",
        "geotri: error: argument --cell-size: expected a number, got 'x'"]
    done = geotri_process(cwd=tmp_path)
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 2
    assert done.stderr.splitlines()[1].startswith("geotri: error: name a command: tin, ")


def test_a_failed_run_removes_the_folders_it_made(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "t.gpkg"
    assert run_in_process("tin", RHINE_POINTS, "--breaklines", tmp_path / "missing.gpkg",
                          "-o", out) == 2
    assert "missing.gpkg: file not found" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_a_full_disk_exits_2_keeps_the_old_output_and_the_folder_it_had(tiny_disk):
    (tiny_disk / "mesh.gpkg").write_bytes(b"previous")
    done = geotri_process("delaunay", RHINE_POINTS, "-o", "mesh.gpkg", "--overwrite",
                          cwd=tiny_disk)
    assert done.returncode == 2
    assert done.stderr.startswith("geotri: error: cannot write mesh.gpkg: the disk is full")
    assert len(done.stderr.splitlines()) == 1
    assert os.listdir(tiny_disk) == ["mesh.gpkg"]
    assert (tiny_disk / "mesh.gpkg").read_bytes() == b"previous"
    done = geotri_process("tin", RHINE_POINTS, "-o", "new/t.gpkg", cwd=tiny_disk)
    assert done.returncode == 2 and "the disk is full" in done.stderr
    assert os.listdir(tiny_disk) == ["mesh.gpkg"]


def test_z_beyond_float32_gives_a_geotri_warning_not_a_numpy_one(tmp_path):
    rng = np.random.default_rng(2)
    xy = local_points(50)
    source = tmp_path / "huge.gpkg"
    with fiona.open(source, "w", driver="GPKG", crs="EPSG:32632",
                    schema={"geometry": "3D Point", "properties": {}}) as dst:
        dst.writerecords([{"geometry": {"type": "Point", "coordinates": (x, y, z)},
                           "properties": {}} for (x, y), z in zip(xy, rng.random(50) * 1e300)])
    done = geotri_process("raster", source, "-o", "dem.tif", "--cell-size", "20", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "RuntimeWarning" not in done.stderr
    assert "does not fit float32; the raster is written as float64" in done.stderr
    import rasterio
    with rasterio.open(tmp_path / "dem.tif") as dem:
        assert dem.dtypes == ("float64",) and np.nanmax(dem.read(1)) > 1e299


# --- a quick --help ------------------------------------------------------------

HEAVY = ("numba", "fiona", "rasterio", "pyogrio", "shapely", "pyproj", "numpy")


def loaded_after(code):
    done = subprocess.run([sys.executable, "-c", f"import sys\n{code}\n"
                           f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"],
                          cwd=REPO, capture_output=True, text=True, check=True)
    return set(done.stdout.split())


def test_the_parser_loads_nothing_heavy_beyond_import_geotri():
    package = loaded_after("import geotri")
    parser = loaded_after("import geotri.cli; geotri.cli.build_parser()"
                          ".parse_args(['tin', 'p.gpkg', '-o', 't.gpkg'])")
    assert parser <= package


def test_help_loads_no_kernels_once_import_geotri_is_light():
    if loaded_after("import geotri"):
        pytest.skip("import geotri itself loads the kernels here")
    assert loaded_after("import geotri.cli; geotri.cli.build_parser()") == set()


def test_python_m_geotri_is_the_command(tmp_path):
    done = subprocess.run([sys.executable, "-m", "geotri", "--help"], cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and done.stdout.startswith("usage: geotri ")
    assert "examples:" in done.stdout


def test_an_output_locked_by_another_program_is_replaced_whole(tmp_path, capsys):
    import sqlite3

    first = write_points_file(tmp_path / "a.gpkg", local_points(20), crs="EPSG:32632")
    second = write_points_file(tmp_path / "b.gpkg", local_points(60), crs="EPSG:32632")
    out = tmp_path / "mesh.gpkg"
    assert run_in_process("delaunay", first, "-o", out) == 0
    holder = sqlite3.connect(out, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")      # as a program writing to it would
    try:
        # The new file is written beside it and renamed over it: the lock
        # holder keeps its old file, the name gets the complete new one
        # (Windows refuses to rename over an open file: exit 2, one line).
        code = run_in_process("delaunay", second, "-o", out, "--overwrite")
        err = capsys.readouterr().err
        if os.name == "nt":
            assert code == 2 and err.startswith("geotri: error: cannot write")
        else:
            assert code == 0 and err == ""
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    expected = geotri.delaunay(local_points(20 if os.name == "nt" else 60))
    expected.validate()
    with fiona.open(out) as src:
        assert len(src) == len(expected.triangles)


def test_an_input_locked_by_another_program_exits_2_naming_it(tmp_path, capsys,
                                                              locked_by_another_program):
    points = write_points_file(tmp_path / "a.gpkg", local_points(20), crs="EPSG:32632")
    out = tmp_path / "mesh.gpkg"
    with locked_by_another_program(points):
        assert run_in_process("delaunay", points, "-o", out) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"geotri: error: {points}: cannot read it now: another program holds a lock"), err
    assert not out.exists()


def write_lines_file(path, lines, crs="EPSG:32632"):
    schema = {"geometry": "LineString", "properties": {}}
    with fiona.open(path, "w", driver="GPKG", schema=schema, crs=crs) as dst:
        dst.writerecords([{"geometry": shapely.geometry.mapping(g), "properties": {}}
                          for g in lines])
    return path


@pytest.mark.parametrize("ends, code", [
    ([(500000, 6e6), (500010, 6e6), (500000, 6e6 + 10)], 0),   # three distinct points
    ([(500000, 6e6), (500010, 6e6), (500020, 6e6)], 2),        # collinear: nothing left
])
def test_triangulate_a_layer_of_zero_length_lines(tmp_path, capsys, ends, code):
    # Used to end in an IndexError (exit 1).
    lines = [shapely.LineString([p, p]) for p in ends]
    src = write_lines_file(tmp_path / "lines.gpkg", lines)
    assert run("triangulate", src, "-o", tmp_path / "out.gpkg") == code
    err = capsys.readouterr().err
    assert err.count("zero length") == 1 and "feature 0, 1, 2:" in err, err
    assert (tmp_path / "out.gpkg").exists() == (code == 0)
    if code == 0:
        with fiona.open(tmp_path / "out.gpkg") as out:
            assert len(out) == 1
    else:
        assert err.count("geotri: error:") == 1


def test_a_command_turns_off_numpys_huge_page_advice(monkeypatch):
    """Under Linux's default defrag=madvise, numpy's huge-page advice made the
    page faults of a 10**7-point TIN compact memory (4-5 s of system time);
    a command turns it off, on numpy 1 and 2, unless the variable decides."""
    import importlib
    name = "numpy._core.multiarray" if np.__version__ >= "2" else "numpy.core.multiarray"
    multiarray = importlib.import_module(name)
    before = multiarray._set_madvise_hugepage(True)
    try:
        monkeypatch.setenv("NUMPY_MADVISE_HUGEPAGE", "1")
        assert main(["info", str(RHINE_POINTS)]) == 0
        assert multiarray._set_madvise_hugepage(True) is True       # the variable decided
        monkeypatch.delenv("NUMPY_MADVISE_HUGEPAGE")
        assert main(["info", str(RHINE_POINTS)]) == 0
        assert multiarray._set_madvise_hugepage(True) is False      # it was off
    finally:
        multiarray._set_madvise_hugepage(before)


def test_library_builds_drop_the_huge_page_advice_only_while_they_run(monkeypatch):
    """build_tin (and the delaunay inside it) turn the advice off while they
    run and give the caller's setting back, also after an error; the
    variable, if set, decides."""
    import importlib
    from geotri.tin import build_tin
    name = "numpy._core.multiarray" if np.__version__ >= "2" else "numpy.core.multiarray"
    toggle = importlib.import_module(name)._set_madvise_hugepage

    def advice_now():
        state = toggle(False)
        toggle(state)
        return state

    seen = []
    points = np.random.default_rng(3).random((2000, 3))
    before = toggle(True)
    try:
        build_tin(points, progress=lambda *_: seen.append(advice_now())).validate()
        assert seen and not any(seen)
        assert advice_now() is True
        with pytest.raises(geotri.GeotriError):
            build_tin(points[:2])
        assert advice_now() is True
        monkeypatch.setenv("NUMPY_MADVISE_HUGEPAGE", "1")
        seen.clear()
        build_tin(points, progress=lambda *_: seen.append(advice_now()))
        assert seen and all(seen)
    finally:
        toggle(before)

