"""Hostile inputs and outputs: invalid and curved geometries, clashing, unwritable
and half-written outputs (issue #20, items 1, 5-8 and 16)."""
import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.usefixtures("qgis_app")

BOW_TIE = "POLYGON((0 0,100 100,100 0,0 100,0 0))"


def memory_layer(kind, wkts, name="layer", crs="EPSG:32632"):
    from qgis.core import QgsFeature, QgsGeometry, QgsVectorLayer
    layer = QgsVectorLayer(f"{kind}?crs={crs}", name, "memory")
    feats = []
    for wkt in wkts:
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromWkt(wkt))
        feats.append(f)
    assert layer.dataProvider().addFeatures(feats)[0]
    return layer


def run(alg, params, check=None, feedback=None):
    """processing.run with a context whose invalid-feature setting is ``check``."""
    import processing
    from qgis.core import QgsProcessingContext, QgsProcessingFeedback
    context = QgsProcessingContext()
    if check is not None:
        context.setInvalidGeometryCheck(check)
    return processing.run(f"geotri:{alg}", params, context=context,
                          feedback=feedback or QgsProcessingFeedback())


def tin_points(n, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2)) * 1000 + [400_000, 5_500_000]
    return [f"POINT Z ({x!r} {y!r} {0.01 * x + 0.02 * y!r})" for x, y in xy]


def write_gpkg(path, kind, wkts):
    """A GeoPackage of ``wkts`` written by QGIS; returns its bytes' digest."""
    from qgis.core import QgsVectorFileWriter, QgsCoordinateTransformContext
    layer = memory_layer(kind, wkts)
    options = QgsVectorFileWriter.SaveVectorOptions()
    options.driverName = "GPKG"
    err = QgsVectorFileWriter.writeAsVectorFormatV2(layer, str(path),
                                                    QgsCoordinateTransformContext(), options)
    assert err[0] == QgsVectorFileWriter.NoError, err
    return digest(path)


def digest(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def gpkg_count(path):
    from qgis.core import QgsVectorLayer
    layer = QgsVectorLayer(str(path), "check", "ogr")
    assert layer.isValid(), path
    return layer.featureCount()


def triangles_of(layer):
    return np.array([shapely.from_wkb(bytes(f.geometry().asWkb()))
                     for f in layer.getFeatures()], dtype=object)


# --- 1. invalid geometries ------------------------------------------------------

# Each case: a run that meets an invalid geometry under QGIS's default "stop",
# as processing.run without a context (and the desktop dialog) does.
INVALID_RUNS = {
    "INPUT": ("constraineddelaunay", "{'INPUT': layer('Polygon', [BOW_TIE], 'bow'), "
              "'OUTPUT': 'memory:'}"),
    "BOUNDARY": ("buildtin", "{'INPUT': layer('PointZ', POINTS, 'pts'), "
                 "'BOUNDARY': layer('Polygon', [BOW_TIE], 'bow'), 'OUTPUT': 'memory:'}"),
    "HOLES": ("buildtin", "{'INPUT': layer('PointZ', POINTS, 'pts'), "
              "'HOLES': [layer('Polygon', [BOW_TIE], 'bow')], 'OUTPUT': 'memory:'}"),
    "BREAKLINES": ("constraineddelaunay", "{'INPUT': layer('Polygon', [SQUARE], 'sq'), "
                   "'BREAKLINES': [layer('LineString', ['LINESTRING(5 5,5 5)'], 'bow')], "
                   "'OUTPUT': 'memory:'}"),
}

SOUNDNESS_SCRIPT = """
import os, sys
sys.path.insert(0, "/usr/share/qgis/python/plugins")
sys.path.insert(0, {plugins!r})
from qgis.core import (QgsApplication, QgsFeature, QgsGeometry, QgsProcessingException,
                       QgsVectorLayer)
QgsApplication.setPrefixPath("/usr", True)
app = QgsApplication([], False)
app.initQgis()
from processing.core.Processing import Processing
Processing.initialize()
from geotri_processing.provider import GeotriProvider
provider = GeotriProvider()
QgsApplication.processingRegistry().addProvider(provider)
import processing

BOW_TIE = {bow_tie!r}
SQUARE = "POLYGON((0 0,100 0,100 100,0 100,0 0))"
POINTS = {points!r}

def layer(kind, wkts, name):
    lay = QgsVectorLayer(kind + "?crs=EPSG:32632", name, "memory")
    feats = []
    for wkt in wkts:
        f = QgsFeature()
        f.setGeometry(QgsGeometry.fromWkt(wkt))
        feats.append(f)
    lay.dataProvider().addFeatures(feats)
    return lay

try:
    processing.run("geotri:{alg}", {params})
    error = None
except QgsProcessingException as exc:
    error = str(exc)
# The interpreter must still work: imports of modules not loaded yet, and a run.
import json, decimal, fractions, email.mime.text, xml.dom.minidom
text = json.dumps({{"error": error, "sum": str(sum(decimal.Decimal(i) for i in range(10)))}})
ok = processing.run("geotri:constraineddelaunay", {{"INPUT": layer("Polygon", [SQUARE], "sq"),
                                                   "OUTPUT": "memory:"}})
areas = [f.geometry().area() for f in ok["OUTPUT"].getFeatures()]
print("RESULT " + json.dumps({{"first": json.loads(text), "triangles": ok["TRIANGLES"],
                              "area": sum(areas)}}))
sys.stdout.flush()
os._exit(0)
"""


@pytest.mark.parametrize("parameter", sorted(INVALID_RUNS))
def test_an_invalid_geometry_leaves_the_interpreter_sound(parameter, plugins_dir, tmp_path):
    """A fresh interpreter: the failing run, then imports and a second run work."""
    alg, params = INVALID_RUNS[parameter]
    script = tmp_path / "run.py"
    script.write_text(SOUNDNESS_SCRIPT.format(plugins=str(plugins_dir), bow_tie=BOW_TIE,
                                              points=tin_points(30), alg=alg, params=params))
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          env=env, timeout=600, cwd=str(REPO))
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, (proc.returncode, proc.stdout, proc.stderr[-3000:])
    result = json.loads(lines[0][len("RESULT "):])
    error = result["first"]["error"]
    assert error is not None and parameter in error and "'bow'" in error and \
        "feature 1" in error and "\n" not in error, error
    assert result["first"]["sum"] == "45"
    assert result["triangles"] == 2 and result["area"] == pytest.approx(10_000)


def test_skip_invalid_drops_the_feature_with_a_warning(recording_feedback):
    from qgis.core import QgsFeatureRequest
    square = "POLYGON((200 0,300 0,300 100,200 100,200 0))"
    layer = memory_layer("Polygon", [square, BOW_TIE], "mixed")
    fb = recording_feedback()
    res = run("constraineddelaunay", {"INPUT": layer, "OUTPUT": "memory:"},
              QgsFeatureRequest.GeometrySkipInvalid, fb)
    tris = triangles_of(res["OUTPUT"])
    assert shapely.union_all(tris).symmetric_difference(shapely.from_wkt(square)).area < 1e-6
    assert {f["region_fid"] for f in res["OUTPUT"].getFeatures()} == {1}
    assert any("INPUT 'mixed'" in w and "invalid" in w and "ids 2" in w for w in fb.warnings), \
        fb.warnings


def test_no_check_hands_the_geometry_to_geotri(recording_feedback):
    """"Do not check": geotri's own validation decides, not the bridge."""
    from qgis.core import QgsFeatureRequest, QgsProcessingException
    layer = memory_layer("Polygon", [BOW_TIE], "bow")
    with pytest.raises(QgsProcessingException,
                       match=r"^INPUT feature 1: exterior is not simple"):
        run("triangulatepolygons", {"INPUT": layer, "OUTPUT": "memory:"},
            QgsFeatureRequest.GeometryNoCheck)
    fb = recording_feedback()
    res = run("constraineddelaunay", {"INPUT": layer, "OUTPUT": "memory:"},
              QgsFeatureRequest.GeometryNoCheck, fb)
    # The bow-tie's two triangles, by the even-odd rule geotri warns about.
    assert shapely.area(triangles_of(res["OUTPUT"])).sum() == pytest.approx(5000)
    assert any("even-odd" in w for w in fb.warnings), fb.warnings


def test_triangulatepolygons_delaunay_follows_the_invalid_feature_setting(recording_feedback):
    """The bridge alone decides validity: under "do not check" the constrained
    Delaunay method triangulates a bow-tie by the even-odd rule, as the library
    does; under the default, "stop", it is refused naming the layer and fid."""
    from qgis.core import QgsFeatureRequest, QgsProcessingException
    square = "POLYGON((200 0,300 0,300 100,200 100,200 0))"
    layer = memory_layer("Polygon", [square, BOW_TIE], "bow")
    params = {"INPUT": layer, "METHOD": 5, "OUTPUT": "memory:"}
    fb = recording_feedback()
    res = run("triangulatepolygons", params, QgsFeatureRequest.GeometryNoCheck, fb)
    tris = triangles_of(res["OUTPUT"])
    by_fid = {}
    for f, tri in zip(res["OUTPUT"].getFeatures(), tris):
        by_fid.setdefault(f["src_fid"], []).append(tri)
    even_odd = shapely.make_valid(shapely.from_wkt(BOW_TIE))      # its two triangles
    assert len(by_fid[2]) == 2 and res["TRIANGLES"] == 4
    assert shapely.union_all(by_fid[2]).symmetric_difference(even_odd).area < 1e-9
    assert any("even-odd" in w and "INPUT fid 2" in w for w in fb.warnings), fb.warnings
    # Overlapping invalid parts cannot be merged (GEOS refuses): each is triangulated.
    ties = memory_layer("MultiPolygon", ["MULTIPOLYGON(((0 0,100 100,100 0,0 100,0 0)),"
                                         "((50 0,150 100,150 0,50 100,50 0)))"])
    res = run("triangulatepolygons", dict(params, INPUT=ties), QgsFeatureRequest.GeometryNoCheck)
    assert res["TRIANGLES"] == 4
    assert sorted(f["part"] for f in res["OUTPUT"].getFeatures()) == [0, 0, 1, 1]
    with pytest.raises(QgsProcessingException) as info:      # QGIS's default setting
        run("triangulatepolygons", params, QgsFeatureRequest.GeometryAbortOnInvalid)
    assert re.search(r"INPUT 'bow'.*invalid geometry \(ids 2\).*feature 2: Self-intersection",
                     str(info.value)), str(info.value)


def test_a_source_parameters_own_setting_wins_over_the_context():
    from qgis.core import (QgsFeatureRequest, QgsProcessingFeatureSourceDefinition,
                           QgsProject)
    square = "POLYGON((200 0,300 0,300 100,200 100,200 0))"
    layer = memory_layer("Polygon", [square, BOW_TIE], "mixed")
    QgsProject.instance().addMapLayer(layer)
    try:
        import processing
        from qgis.core import QgsProcessingContext, QgsProcessingFeedback
        context = QgsProcessingContext()
        context.setProject(QgsProject.instance())
        context.setInvalidGeometryCheck(QgsFeatureRequest.GeometryAbortOnInvalid)
        source = QgsProcessingFeatureSourceDefinition(
            layer.id(), False, -1,
            QgsProcessingFeatureSourceDefinition.FlagOverrideDefaultGeometryCheck,
            QgsFeatureRequest.GeometrySkipInvalid)
        res = processing.run("geotri:constraineddelaunay", {"INPUT": source, "OUTPUT": "memory:"},
                             context=context, feedback=QgsProcessingFeedback())
        assert {f["region_fid"] for f in res["OUTPUT"].getFeatures()} == {1}
    finally:
        QgsProject.instance().removeMapLayer(layer.id())


# --- 8. curves -------------------------------------------------------------------

CIRCLE = "CURVEPOLYGON(CIRCULARSTRING(0 0,100 0,0 0))"          # a circle of radius 50


@pytest.mark.parametrize("wkt", [CIRCLE, f"MULTISURFACE({CIRCLE})"])
def test_curved_polygons_are_segmentized_with_a_message(wkt, recording_feedback):
    layer = memory_layer("Polygon", [wkt], "round")
    fb = recording_feedback()
    res = run("constraineddelaunay", {"INPUT": layer, "OUTPUT": "memory:"}, feedback=fb)
    tris = triangles_of(res["OUTPUT"])
    area = float(shapely.area(tris).sum())
    # At most 1 degree of arc per segment: within 0.01 % of the circle's area.
    assert area == pytest.approx(np.pi * 50 ** 2, rel=1e-4) and area < np.pi * 50 ** 2
    assert shapely.union_all(tris).buffer(1e-6).contains(
        shapely.Point(50, 0).buffer(49.9, quad_segs=64))
    assert any("INPUT" in m and "1 curved feature(s) segmentized" in m for m in fb.warnings), \
        fb.warnings


def test_curved_breaklines_are_segmentized(recording_feedback):
    square = "POLYGON((0 0,100 0,100 100,0 100,0 0))"
    lines = memory_layer("LineString", ["CIRCULARSTRING(10 50,50 90,90 50)"], "arc")
    fb = recording_feedback()
    res = run("constraineddelaunay", {"INPUT": memory_layer("Polygon", [square]),
                                      "BREAKLINES": [lines], "OUTPUT": "memory:"}, feedback=fb)
    tris = triangles_of(res["OUTPUT"])
    assert float(shapely.area(tris).sum()) == pytest.approx(10_000)
    corners = shapely.get_coordinates(tris)
    on_arc = np.abs(np.hypot(corners[:, 0] - 50, corners[:, 1] - 50) - 40) < 1e-6
    assert len(np.unique(corners[on_arc], axis=0)) > 20         # the arc's segment ends
    assert any("BREAKLINES 'arc'" in m and "segmentized" in m for m in fb.warnings), fb.warnings


# --- 5. a failed run leaves the existing output -----------------------------------

def test_a_failed_run_leaves_the_existing_geopackage(tmp_path):
    from qgis.core import QgsFeatureRequest, QgsProcessingException
    out = tmp_path / "out.gpkg"
    squares = [f"POLYGON(({i} 0,{i + 1} 0,{i + 1} 1,{i} 1,{i} 0))" for i in range(9)]
    before = write_gpkg(out, "Polygon", squares)
    layer = memory_layer("Polygon", [BOW_TIE], "bow")
    # "Do not check": the run gets as far as geotri, which refuses the bow-tie.
    with pytest.raises(QgsProcessingException):
        run("triangulatepolygons", {"INPUT": layer, "OUTPUT": str(out)},
            QgsFeatureRequest.GeometryNoCheck)
    assert digest(out) == before and gpkg_count(out) == 9
    assert sorted(os.listdir(tmp_path)) == ["out.gpkg"]


def test_a_successful_run_replaces_the_output_and_names_it(tmp_path):
    out = tmp_path / "out.gpkg"
    write_gpkg(out, "Polygon", ["POLYGON((0 0,1 0,1 1,0 0))"] * 9)
    square = "POLYGON((0 0,100 0,100 100,0 100,0 0))"
    res = run("triangulatepolygons", {"INPUT": memory_layer("Polygon", [square]),
                                      "OUTPUT": str(out)})
    assert res["OUTPUT"].split("|")[0] == str(out)
    assert gpkg_count(out) == 2 and sorted(os.listdir(tmp_path)) == ["out.gpkg"]
    from qgis.core import QgsVectorLayer
    layer = QgsVectorLayer(str(out), "x", "ogr")
    tables = [s.split("!!::!!")[1] for s in layer.dataProvider().subLayers()]
    assert tables == ["out"]                           # the table keeps the file's name


# --- 6. one output over another ---------------------------------------------------

def test_an_output_naming_another_outputs_file_is_refused(tmp_path):
    from qgis.core import QgsProcessingException
    out = tmp_path / "tin.gpkg"
    points = memory_layer("PointZ", tin_points(50), "pts")
    with pytest.raises(QgsProcessingException, match=r"OUTPUT and RASTER name the same file"):
        run("buildtin", {"INPUT": points, "OUTPUT": str(out), "RASTER": str(out)})
    with pytest.raises(QgsProcessingException, match=r"OUTPUT and EDGES name the same file"):
        run("buildtin", {"INPUT": points, "OUTPUT": str(out),
                         "EDGES": str(tmp_path / "x" / ".." / "tin.gpkg")})
    assert os.listdir(tmp_path) == []


def test_an_output_naming_an_input_file_is_refused(tmp_path):
    from qgis.core import QgsProcessingException
    src = tmp_path / "points.gpkg"
    before = write_gpkg(src, "PointZ", tin_points(50))
    with pytest.raises(QgsProcessingException, match=r"NODES would overwrite the input INPUT"):
        run("buildtin", {"INPUT": str(src), "OUTPUT": "memory:", "NODES": str(src)})
    assert digest(src) == before and sorted(os.listdir(tmp_path)) == ["points.gpkg"]


# --- 7. partial outputs -------------------------------------------------------------

@pytest.mark.parametrize("where", ["missing", "file"])
def test_an_unwritable_mesh_fails_first_and_leaves_nothing(tmp_path, where, recording_feedback):
    from qgis.core import QgsProcessingException
    if where == "file":
        (tmp_path / "plain").write_text("not a folder")
        mesh, problem = tmp_path / "plain" / "m.2dm", "is not a folder"
    else:
        mesh, problem = tmp_path / "missing" / "m.2dm", "does not exist"
    before = sorted(os.listdir(tmp_path))
    fb = recording_feedback()
    with pytest.raises(QgsProcessingException) as err:
        run("buildtin", {"INPUT": memory_layer("PointZ", tin_points(50)),
                         "OUTPUT": str(tmp_path / "tin.gpkg"),
                         "NODES": str(tmp_path / "nodes.gpkg"), "MESH": str(mesh)},
            feedback=fb)
    message = str(err.value)
    assert message.startswith("MESH:") and problem in message and "\n" not in message
    assert sorted(os.listdir(tmp_path)) == before
    assert fb.values == [] or max(fb.values) == 0           # refused before any work


@pytest.mark.parametrize("name, value, expected", [
    ("RASTER", "dem.png", r"RASTER: cannot write a \.png file; use \.tif, \.tiff"),
    ("MESH", "mesh.txt", r"MESH: cannot write a \.txt file; use \.2dm"),
])
def test_an_output_with_a_wrong_extension_is_refused(tmp_path, name, value, expected):
    from qgis.core import QgsProcessingException
    with pytest.raises(QgsProcessingException, match=expected):
        run("buildtin", {"INPUT": memory_layer("PointZ", tin_points(50)),
                         "OUTPUT": str(tmp_path / "tin.gpkg"), name: str(tmp_path / value)})
    assert os.listdir(tmp_path) == []


def test_a_cancel_while_writing_a_geopackage_leaves_the_old_file(tmp_path, recording_feedback):
    from qgis.core import QgsProcessingException
    out = tmp_path / "tin.gpkg"
    before = write_gpkg(out, "Polygon", ["POLYGON((0 0,1 0,1 1,0 0))"] * 9)
    # The value that ends the TIN's phase (8 of 17 parts; 8 of 16 before
    # issue #20): cancel at the next one, after the first chunk of OUTPUT.
    ends = (100 * 8 / 17, 100 * 8 / 16)
    state = {"built": None}

    def cancel_when(value):
        if state["built"] is None and any(abs(value - e) < 1e-9 for e in ends):
            state["built"] = value
            return False
        return state["built"] is not None and value > state["built"]

    fb = recording_feedback(cancel_when)
    points = memory_layer("PointZ", tin_points(12_000, seed=1))
    with pytest.raises(QgsProcessingException, match="Canceled"):
        run("buildtin", {"INPUT": points, "OUTPUT": str(out),
                         "EDGES": str(tmp_path / "edges.gpkg")}, feedback=fb)
    assert digest(out) == before and gpkg_count(out) == 9
    assert sorted(os.listdir(tmp_path)) == ["tin.gpkg"]     # no -journal, no staging


# --- 16. progress while writing ---------------------------------------------------------

def test_progress_is_reported_while_edges_and_nodes_are_written(recording_feedback):
    points = tin_points(8000, seed=2)
    plain, full = recording_feedback(), recording_feedback()
    res = run("buildtin", {"INPUT": memory_layer("PointZ", points), "OUTPUT": "memory:"},
              feedback=plain)
    res2 = run("buildtin", {"INPUT": memory_layer("PointZ", points), "OUTPUT": "memory:",
                            "EDGES": "memory:", "NODES": "memory:"}, feedback=full)
    assert res["TRIANGLES"] == res2["TRIANGLES"] > 10_000
    assert res2["EDGES"].featureCount() > 20_000
    # The values only the run that writes EDGES and NODES reports: one per chunk.
    extra = sorted(set(full.values) - set(plain.values))
    assert len(extra) >= 3, (extra, sorted(set(full.values)))
    assert full.values == sorted(full.values)


def test_the_dialogs_open_output_loads_the_final_file(tmp_path):
    """A destination with a project (the dialog's "Open output file") names the final file."""
    import processing
    from qgis.core import (QgsProcessingContext, QgsProcessingFeedback,
                           QgsProcessingOutputLayerDefinition, QgsProject)
    out = tmp_path / "tri.gpkg"
    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    square = "POLYGON((0 0,100 0,100 100,0 100,0 0))"
    res = processing.run("geotri:constraineddelaunay", {
        "INPUT": memory_layer("Polygon", [square]),
        "OUTPUT": QgsProcessingOutputLayerDefinition(str(out), QgsProject.instance())},
        context=context, feedback=QgsProcessingFeedback())
    to_load = context.layersToLoadOnCompletion()
    assert list(to_load) == [res["OUTPUT"]] and res["OUTPUT"].startswith(str(out))
    assert to_load[res["OUTPUT"]].project is QgsProject.instance() or \
        to_load[res["OUTPUT"]].project == QgsProject.instance()
    assert gpkg_count(out) == 2 and sorted(os.listdir(tmp_path)) == ["tri.gpkg"]


def test_a_shapefile_output_moves_with_its_parts_and_drops_stale_ones(tmp_path):
    """Every part of the new shapefile replaces the old; the old spatial index goes."""
    square = "POLYGON((0 0,100 0,100 100,0 100,0 0))"
    first = run("constraineddelaunay", {"INPUT": memory_layer("Polygon", [square]),
                                        "OUTPUT": str(tmp_path / "tri.shp")})
    assert first["TRIANGLES"] == 2
    (tmp_path / "tri.qix").write_bytes(b"stale index")
    (tmp_path / "tri.gpkg").write_bytes(b"not part of the shapefile")
    fine = run("constraineddelaunay", {"INPUT": memory_layer("Polygon", [square]),
                                       "MAX_AREA": 100.0, "OUTPUT": str(tmp_path / "tri.shp")})
    from qgis.core import QgsVectorLayer
    layer = QgsVectorLayer(str(tmp_path / "tri.shp"), "tri", "ogr")
    assert layer.featureCount() == fine["TRIANGLES"] > 100
    assert layer.crs().authid() == "EPSG:32632"
    names = sorted(os.listdir(tmp_path))
    assert "tri.qix" not in names and "tri.gpkg" in names
    assert {"tri.shp", "tri.shx", "tri.dbf", "tri.prj"} <= set(names)
    assert not [n for n in names if ".geotri-" in n]


def test_a_killed_runs_temporaries_are_removed_by_the_next_run(tmp_path):
    """The provider stages with geotri.io's output sets: temporaries named by
    host and pid, those of a dead process removed when a run writes there."""
    from geotri.io.outputs import _HOST
    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    dead = tmp_path / f".tri.gpkg.geotri-{_HOST}-{int(ended.stdout)}-abcd1234.tmp"
    alive = tmp_path / f".tri.gpkg.geotri-{_HOST}-{os.getppid()}-abcd1234.tmp"
    for folder in (dead, alive):
        folder.mkdir()
        (folder / "tri.gpkg").write_bytes(b"partial")
    square = "POLYGON((0 0,100 0,100 100,0 100,0 0))"
    res = run("constraineddelaunay", {"INPUT": memory_layer("Polygon", [square]),
                                      "OUTPUT": str(tmp_path / "tri.gpkg")})
    assert res["TRIANGLES"] == 2 and gpkg_count(tmp_path / "tri.gpkg") == 2
    assert sorted(os.listdir(tmp_path)) == sorted([alive.name, "tri.gpkg"])


def test_when_one_output_cannot_be_moved_into_place_the_others_are_put_back(
        tmp_path, recording_feedback):
    """All outputs of a run or none: EDGES meets a folder at its name (made
    after the checks), so the OUTPUT that replaced its old file goes back."""
    from qgis.core import QgsProcessingException
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    out, edges = tmp_path / "a" / "tin.gpkg", tmp_path / "b" / "edges.gpkg"
    before = write_gpkg(out, "Polygon", ["POLYGON((0 0,1 0,1 1,0 0))"] * 3)

    def block_edges(value):
        if not edges.exists():
            edges.mkdir()                   # the run has started: checks are done
        return False

    with pytest.raises(QgsProcessingException,
                       match=r"cannot write .*edges\.gpkg: .*[Ii]s a directory"):
        run("buildtin", {"INPUT": memory_layer("PointZ", tin_points(200)),
                         "OUTPUT": str(out), "EDGES": str(edges)},
            feedback=recording_feedback(block_edges))
    assert digest(out) == before and gpkg_count(out) == 3
    assert os.listdir(tmp_path / "a") == ["tin.gpkg"]
    assert os.listdir(tmp_path / "b") == ["edges.gpkg"]         # the folder in the way
