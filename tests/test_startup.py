"""Start-up: ``import geotri`` loads no compiled kernels; the public names still all work."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import geotri

ROOT = Path(__file__).resolve().parents[1]


def fresh_python(code):
    """Run ``code`` in a new interpreter importing this checkout's geotri; its stdout."""
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    return done.stdout


def modules_after(code):
    return set(json.loads(fresh_python(code + "\nimport json, sys\n"
                                       "print(json.dumps(sorted(sys.modules)))")))


def test_import_geotri_loads_no_kernels_nor_heavy_modules():
    loaded = modules_after("import geotri")
    heavy = {m for m in loaded if m.split(".")[0] in {"numba", "llvmlite", "scipy", "fiona",
                                                      "rasterio", "pyproj", "pyogrio"}}
    assert heavy == set()
    assert {m for m in loaded if m.startswith("geotri._kernels.")} == set()
    assert "geotri.tin" not in loaded and "geotri.polygon" not in loaded


def test_the_output_sets_load_no_gdal_binding():
    """The QGIS plugin stages its files with geotri.io.outputs: importing it must
    not bring fiona's, pyogrio's or rasterio's GDAL into QGIS."""
    loaded = modules_after("import geotri.io.outputs")
    # Nor pyproj: its PROJ beside QGIS's crashes qgis_process at exit.
    assert {m for m in loaded if m.split(".")[0] in {"fiona", "pyogrio", "rasterio",
                                                     "osgeo", "pyproj"}} == set()
    assert "geotri.io.read" not in loaded and "geotri.io.write" not in loaded


def test_geotri_io_names_load_with_their_module():
    import geotri.io
    names = json.loads(fresh_python("from geotri.io import *\nimport json\n"
                                    "print(json.dumps(sorted(k for k in dir() if k[0] != '_')))"))
    assert set(geotri.io.__all__) <= set(names)
    assert callable(geotri.io.reproject) and callable(geotri.io.write_tin)
    # The function, also after its submodule was loaded on another way.
    assert json.loads(fresh_python("import geotri.io.tin, geotri.io, json\n"
                                   "print(json.dumps(callable(geotri.io.reproject)))"))


def test_a_first_call_loads_only_the_kernels_it_needs():
    loaded = modules_after("import geotri\ngeotri.delaunay([[0, 0], [1, 0], [0, 1]]).validate()")
    assert "numba" in loaded and "geotri._kernels.delaunay_sweep" in loaded
    assert "geotri._kernels.ruppert" not in loaded and "geotri._kernels.seidel" not in loaded


def test_every_public_name_is_reachable_and_listed():
    assert set(geotri.__all__) <= set(dir(geotri))
    for name in geotri.__all__:
        assert getattr(geotri, name) is not None
    names = json.loads(fresh_python("from geotri import *\nimport json\n"
                                    "print(json.dumps(sorted(k for k in dir() if k[0] != '_')))"))
    assert set(geotri.__all__) <= set(names)
    assert geotri.tin.build_tin is not None and callable(geotri.delaunay)
    assert callable(geotri.refine)     # not shadowed by the submodule of the same name


def test_lazy_submodules_are_the_real_modules():
    import importlib
    for name in ("polygon", "predicates", "testing", "tin"):
        assert getattr(geotri, name) is importlib.import_module(f"geotri.{name}")


def test_unknown_attribute_is_an_attribute_error():
    try:
        geotri.no_such_thing
    except AttributeError as error:
        assert "no_such_thing" in str(error)
    else:
        raise AssertionError("geotri.no_such_thing did not raise")


def test_deferred_kernels_work_from_a_fresh_interpreter():
    out = fresh_python(
        "import geotri, numpy as np\n"
        "tri = geotri.triangulate(np.array([[0, 0], [4, 0], [4, 4], [0, 4.]]),"
        " segments=[[0, 1], [1, 2], [2, 3], [3, 0]], min_angle=25)\n"
        "tri.validate()\n"
        "print(len(tri.triangles), geotri.predicates.orient2d([0, 0], [1, 0], [0, 1]) > 0)")
    count, positive = out.split()
    assert int(count) >= 2 and positive == "True"
    tri = geotri.delaunay(np.random.default_rng(1).random((30, 2)))
    tri.validate()


def test_warmup_runs_every_step_and_reports_progress():
    seen = []
    geotri.warmup(lambda fraction, message: seen.append((fraction, message)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[0] == 0 and fractions[-1] == 1.0
    from geotri._warmup import STEPS
    assert [m for _, m in seen] == [*STEPS, "done"]


def test_qgis_install_compiles_into_the_cache_the_plugin_reads(monkeypatch, tmp_path):
    from geotri import qgis_install
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert qgis_install.kernel_cache(config_path=tmp_path) == \
        tmp_path / "profiles" / "default" / "geotri" / "numba-cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert qgis_install.kernel_cache(config_path=tmp_path) == tmp_path / "elsewhere"


def test_the_point_cloud_reader_loads_no_gdal_binding_nor_pyproj():
    """The QGIS plugin reads LAS/LAZ files with geotri.io.las (the CRS as text for
    QGIS's PROJ): importing it must bring neither GDAL bindings nor pyproj."""
    loaded = modules_after("import geotri.io.las")
    assert {m for m in loaded if m.split(".")[0] in {"fiona", "pyogrio", "rasterio", "osgeo",
                                                     "pyproj", "laspy"}} == set()


def test_a_cloud_reads_without_pyproj_as_the_qgis_plugin_reads_it():
    """The plugin imports laspy with pyproj kept out (bridge._import_laspy_without_pyproj);
    reading then, and the CRS as text, must not need it."""
    loaded = modules_after(
        "import sys\nsys.modules['pyproj'] = None\nimport laspy\ndel sys.modules['pyproj']\n"
        "from geotri.io.las import crs_text, read_las_arrays\n"
        "xy, z, fid, attributes, crs = read_las_arrays('sample_data/autzen/autzen_trim.laz', "
        "classes=[2], with_crs=False)\n"
        "assert len(xy) == 26107 and crs is None\n"
        "assert crs_text('tests/data/lidar/4_6_crop.las') == 'EPSG:2903'")
    assert "laspy" in loaded and "pyproj" not in loaded
