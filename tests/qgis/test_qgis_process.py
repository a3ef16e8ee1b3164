"""End to end: qgis_process.bin runs geotri:* with the plugin found on
QGIS_PLUGINPATH and enabled in a throwaway profile (QGIS.md section 2)."""
import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
import shapely

REPO = Path(__file__).resolve().parents[2]

QGIS_PROCESS = "qgis_process.bin"   # /usr/bin/qgis_process passes an option 3.22 rejects


def feature_collection(path, geoms, props=None):
    feats = [{"type": "Feature", "properties": (props[i] if props else {}),
              "geometry": json.loads(shapely.to_geojson(g))} for i, g in enumerate(geoms)]
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return str(path)


def tin_sources(folder):
    """GeoJSON files of 200 points near lon 7, lat 50 (z = 100 + 10 lon in field h)
    and of one 3D breakline at z 170 among them."""
    rng = np.random.default_rng(3)
    xy = 0.01 * rng.random((200, 2)) + [7.0, 50.0]
    points = feature_collection(folder / "tin_points.geojson", shapely.points(xy),
                                [{"h": float(100 + 10 * x)} for x, _ in xy])
    line = feature_collection(folder / "tin_line.geojson", [shapely.LineString(
        [(7.002, 50.002, 170.0), (7.008, 50.008, 170.0)])])
    return points, line


@pytest.fixture(scope="module")
def env(tmp_path_factory, plugins_dir):
    """qgis_process environment: throwaway profile, our plugin enabled, geotri importable."""
    tmp = tmp_path_factory.mktemp("qgis_process")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen",
               QGIS_CUSTOM_CONFIG_PATH=str(tmp / "profile"),
               XDG_RUNTIME_DIR=str(tmp), QGIS_PLUGINPATH=str(plugins_dir))
    # qgis_process embeds /usr/bin/python3: give it this venv's packages (numpy<2,
    # numba, shapely) and the repository, in front of the system ones.
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), sysconfig.get_paths()["purelib"]])
    out = subprocess.run([QGIS_PROCESS, "plugins", "enable", "geotri_processing"], env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return env


def qgis_process(env, *args):
    return subprocess.run([QGIS_PROCESS, *args], env=env, capture_output=True, text=True,
                          timeout=600)


def run_json(env, alg, **params):
    out = qgis_process(env, "--json", "run", f"geotri:{alg}", "--",
                       *[f"{k}={v}" for k, v in params.items()])
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_list_shows_every_algorithm(env):
    out = qgis_process(env, "list")
    assert out.returncode == 0
    for alg in ("delaunay", "constraineddelaunay", "buildtin", "tininterpolation",
                "triangulatepolygons", "drape", "surfaceinformation", "cutfill"):
        assert f"geotri:{alg}" in out.stdout, out.stderr


def read_layer(path):
    """Geometries of a GPKG/GeoJSON layer, read with QGIS's OGR through GDAL."""
    from osgeo import ogr
    ds = ogr.Open(path)
    layer = ds.GetLayer(0)
    geoms = [shapely.from_wkb(bytes(f.GetGeometryRef().ExportToIsoWkb())) for f in layer]
    srs = layer.GetSpatialRef()
    return np.array(geoms, dtype=object), f"{srs.GetAuthorityName(None)}:{srs.GetAuthorityCode(None)}"


def test_delaunay_and_constrained_runs(env, tmp_path):
    rng = np.random.default_rng(7)
    pts = shapely.points(7 + 0.3 * rng.random((100, 2)) + [0, 43])
    src = feature_collection(tmp_path / "p.geojson", pts)
    res = run_json(env, "delaunay", INPUT=src, OUTPUT=tmp_path / "d.gpkg")
    tris, crs = read_layer(res["results"]["OUTPUT"])
    assert crs == "EPSG:32632"                      # the UTM zone of lon 7.15
    hull = shapely.MultiPoint(np.concatenate([shapely.get_coordinates(t) for t in tris])).convex_hull
    n_hull = len(shapely.get_coordinates(hull)) - 1
    assert len(tris) == res["results"]["TRIANGLES"] == 2 * 100 - 2 - n_hull
    assert sum(t.area for t in tris) == pytest.approx(hull.area, rel=1e-9)
    assert any("UTM zone" in line for line in res["log"]["info"])

    poly = shapely.Polygon([(0, 0), (50, 0), (50, 50), (0, 50)], [[(10, 10), (20, 10), (20, 20)]])
    src = feature_collection(tmp_path / "poly.geojson", [poly])
    res = run_json(env, "constraineddelaunay", INPUT=src, WORKING_CRS="EPSG:3857",
                   OUTPUT=tmp_path / "c.gpkg")
    tris, crs = read_layer(res["results"]["OUTPUT"])
    # The GeoJSON is read as EPSG:4326 degrees, reprojected to EPSG:3857.
    assert crs == "EPSG:3857" and len(tris) == 4 + 3 + 2 * 1 - 2


def test_buildtin_and_tininterpolation_runs(env, tmp_path):
    from osgeo import gdal
    src, line = tin_sources(tmp_path)
    res = run_json(env, "buildtin", INPUT=src, Z_FIELD="h", BREAKLINES=line,
                   OUTPUT=tmp_path / "t.gpkg", NODES=tmp_path / "n.gpkg",
                   MESH=tmp_path / "t.2dm", RASTER=tmp_path / "t.tif", CELL_SIZE=50)
    r = res["results"]
    tris, crs = read_layer(r["OUTPUT"])
    assert crs == "EPSG:32632" and len(tris) == r["TRIANGLES"]
    nodes, _ = read_layer(r["NODES"])
    assert len(nodes) == r["VERTICES"] == 202             # 200 points + 2 line ends
    assert "EDGES" not in r and "CONTOURS" not in r       # optional outputs not asked for
    mesh = open(r["MESH"]).read().split("\n")
    assert sum(s.startswith("E3T") for s in mesh) == r["TRIANGLES"]
    hull = shapely.MultiPoint(shapely.get_coordinates(nodes)).convex_hull
    assert sum(t.area for t in tris) == pytest.approx(hull.area, rel=1e-9)
    assert gdal.Open(r["RASTER"]).RasterXSize > 0

    res = run_json(env, "tininterpolation", INPUT=src, Z_FIELD="h", CELL_SIZE=100,
                   OUTPUT=tmp_path / "i.tif")
    ds = gdal.Open(res["results"]["OUTPUT"])
    values = ds.GetRasterBand(1).ReadAsArray()
    inside = values != -9999
    assert inside.sum() > 0.5 * values.size
    assert ((values[inside] >= 170) & (values[inside] <= 170.1)).all()   # z = 100 + 10 lon


def test_drape_and_cutfill_run(env, tmp_path):
    src, line = tin_sources(tmp_path)
    res = run_json(env, "drape", INPUT=src, Z_FIELD="h", FEATURES=line,
                   OUTPUT=tmp_path / "draped.gpkg")
    draped, crs = read_layer(res["results"]["OUTPUT"])
    assert crs == "EPSG:32632" and len(draped) == 1 and draped[0].has_z
    # Two planes 5 m apart over the same points: fill 5 per unit of area, no cut.
    rng = np.random.default_rng(4)
    xy = 0.01 * rng.random((100, 2)) + [7.0, 50.0]
    before = feature_collection(tmp_path / "before.geojson",
                                shapely.points(np.column_stack([xy, np.full(100, 10.0)])))
    after = feature_collection(tmp_path / "after.geojson",
                               shapely.points(np.column_stack([xy, np.full(100, 15.0)])))
    res = run_json(env, "cutfill", BEFORE=before, AFTER=after, OUTPUT=tmp_path / "cf.gpkg")
    r = res["results"]
    assert r["CUT"] == 0 and r["CUT_AREA"] == 0
    assert r["FILL"] == pytest.approx(5 * r["FILL_AREA"], rel=1e-12)
    polygons, crs = read_layer(r["OUTPUT"])
    assert crs == "EPSG:32632" and len(polygons) == 1
    assert polygons[0].area == pytest.approx(r["FILL_AREA"], rel=1e-9)


def test_triangulatepolygons_run(env, tmp_path):
    polys = [shapely.Polygon([(0, 0), (40, 0), (40, 40), (20, 10), (0, 40)])]
    src = feature_collection(tmp_path / "p.geojson", polys)
    res = run_json(env, "triangulatepolygons", INPUT=src, METHOD=1,
                   WORKING_CRS="EPSG:3857", OUTPUT=tmp_path / "t.gpkg")
    tris, _ = read_layer(res["results"]["OUTPUT"])
    assert len(tris) == 5 - 2


def test_bad_input_is_an_error_message(env, tmp_path):
    src = feature_collection(tmp_path / "p.geojson", shapely.points([(7, 50), (7.1, 50)]))
    out = qgis_process(env, "run", "geotri:delaunay", "--", f"INPUT={src}",
                       f"OUTPUT={tmp_path / 'd.gpkg'}")
    assert out.returncode == 1
    assert "at least 3" in out.stderr and "Traceback" not in out.stderr


def test_without_geotri_the_message_says_how_to_install(env, tmp_path):
    env = dict(env, PYTHONPATH="", GEOTRI_SITE="")
    src = feature_collection(tmp_path / "p.geojson", shapely.points([(7, 50), (7.1, 50), (7, 51)]))
    assert "geotri:delaunay" in qgis_process(env, "list").stdout
    out = qgis_process(env, "run", "geotri:delaunay", "--", f"INPUT={src}",
                       f"OUTPUT={tmp_path / 'd.gpkg'}")
    assert out.returncode != 0
    assert "geotri qgis-install" in out.stdout + out.stderr


def cache_files(folder):
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())


def test_qgis_install_into_a_profile_then_run(tmp_path):
    """python -m geotri.qgis_install: copy, record this venv, enable, compile the
    kernels into the plugin's cache; then QGIS runs without PYTHONPATH and
    without compiling anything (numba writes no new cache file)."""
    config = tmp_path / "qgis"
    base = {k: v for k, v in os.environ.items()
            if k not in ("PYTHONPATH", "QGIS_PLUGINPATH", "GEOTRI_SITE", "NUMBA_CACHE_DIR")}
    out = subprocess.run([sys.executable, "-m", "geotri.qgis_install", "--config-path",
                          str(config)], capture_output=True, text=True, cwd=tmp_path,
                         env=dict(base, PYTHONPATH=str(REPO)), timeout=1800)
    assert out.returncode == 0, out.stderr
    assert "compiling kernels" in out.stdout
    plugin = config / "profiles" / "default" / "python" / "plugins" / "geotri_processing"
    assert (plugin / "metadata.txt").exists() and (plugin / "geotri_site.txt").exists()
    assert "geotri_processing=true" in (config / "profiles/default/QGIS/QGIS3.ini").read_text()
    cache = config / "profiles" / "default" / "geotri" / "numba-cache"
    compiled = cache_files(cache)
    assert sum(p.suffix == ".nbc" for p in compiled) > 20     # every kernel module's code
    env = dict(base, QT_QPA_PLATFORM="offscreen", QGIS_CUSTOM_CONFIG_PATH=str(config),
               XDG_RUNTIME_DIR=str(tmp_path))
    src = feature_collection(tmp_path / "p.geojson",
                             shapely.points([(7, 50), (7.1, 50), (7, 50.1), (7.1, 50.1)]))
    res = run_json(env, "delaunay", INPUT=src, OUTPUT=tmp_path / "d.gpkg")
    assert res["results"]["TRIANGLES"] == 2
    pts, line = tin_sources(tmp_path)
    res = run_json(env, "buildtin", INPUT=pts, Z_FIELD="h", BREAKLINES=line, MIN_ANGLE=20,
                   OUTPUT=tmp_path / "t.gpkg", RASTER=tmp_path / "t.tif", CELL_SIZE=50,
                   CONTOURS=tmp_path / "k.gpkg", CONTOUR_INTERVAL=0.01,
                   EDGES=tmp_path / "e.gpkg", NODES=tmp_path / "n.gpkg", MESH=tmp_path / "t.2dm")
    assert res["results"]["TRIANGLES"] > 0
    assert not any("compiling kernels" in line for line in res["log"]["info"])
    holed = feature_collection(tmp_path / "h.geojson", [shapely.Polygon(
        [(0, 0), (40, 0), (40, 40), (0, 40)], [[(10, 10), (20, 10), (20, 20)]])])
    square = feature_collection(tmp_path / "s.geojson", [shapely.box(0, 0, 40, 40)])
    for method in range(6):
        res = run_json(env, "triangulatepolygons", INPUT=holed if method != 3 else square,
                       METHOD=method, WORKING_CRS="EPSG:3857", OUTPUT=tmp_path / f"m{method}.gpkg")
        assert res["results"]["TRIANGLES"] == (2 if method == 3 else 7 + 2 - 2)
    res = run_json(env, "tininterpolation", INPUT=pts, Z_FIELD="h", CELL_SIZE=100,
                   OUTPUT=tmp_path / "i.tif")
    res = run_json(env, "constraineddelaunay", INPUT=holed, WORKING_CRS="EPSG:3857",
                   MIN_ANGLE=25, OUTPUT=tmp_path / "c.gpkg")
    assert cache_files(cache) == compiled        # loaded from the cache, none compiled


def test_plugin_zip(tmp_path):
    out = subprocess.run(["bash", str(REPO / "scripts" / "build_plugin_zip.sh"),
                          str(tmp_path / "p.zip")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    names = zipfile.ZipFile(tmp_path / "p.zip").namelist()
    assert "geotri_processing/metadata.txt" in names
    assert "geotri_processing/algorithms/delaunay.py" in names
    assert all(n.startswith("geotri_processing/") and "__pycache__" not in n for n in names)
