"""geotri:* in the graphical modeler and in batch mode (issue 6: "works in the
modeler and in batch mode"), in a headless QGIS 3.22.

The model is built the way the modeler builds one (a model input feeding a
child algorithm whose sink is a model output), validated, saved to a .model3
and loaded back, then run. Batch mode is reproduced the way QGIS 3.22's
BatchAlgorithmDialog.runAlgorithm runs rows: one fresh context per row, the
algorithm's preprocessParameters, algorithm.run with a multi-step feedback
(QGIS 3.22 has no QgsProcessingBatchFeedback; the dialog's BatchFeedback is a
QgsProcessingMultiStepFeedback that records errors, copied below).

Oracle for every output: a Delaunay triangulation of n points in general
position with h of them on the convex hull (shapely) has 2n - 2 - h triangles.
"""
import numpy as np
import pytest
import shapely

from test_algorithms import point_layer, random_points, shapes

pytestmark = pytest.mark.usefixtures("qgis_app")


def expected_triangles(xy):
    hull = shapely.MultiPoint([tuple(p) for p in xy]).convex_hull
    h = len(hull.exterior.coords) - 1
    return 2 * len(xy) - 2 - h


def projected_points(n, seed, x0=500_000.0, y0=5_500_000.0, span=2_000.0):
    rng = np.random.default_rng(seed)
    return np.column_stack([x0 + span * rng.random(n), y0 + span * rng.random(n)])


def delaunay_model():
    """Model: vector layer input 'points' -> geotri:delaunay -> output 'triangles'."""
    from qgis.core import (QgsProcessing, QgsProcessingModelAlgorithm,
                           QgsProcessingModelChildAlgorithm,
                           QgsProcessingModelChildParameterSource, QgsProcessingModelOutput,
                           QgsProcessingModelParameter, QgsProcessingParameterVectorLayer)
    model = QgsProcessingModelAlgorithm("geotri delaunay model", "geotri tests")
    model.addModelParameter(
        QgsProcessingParameterVectorLayer("points", "Points", [QgsProcessing.TypeVectorPoint]),
        QgsProcessingModelParameter("points"))
    child = QgsProcessingModelChildAlgorithm("geotri:delaunay")
    child.setChildId("delaunay_1")
    child.setDescription("Delaunay triangulation")
    child.addParameterSources(
        "INPUT", [QgsProcessingModelChildParameterSource.fromModelParameter("points")])
    out = QgsProcessingModelOutput("triangles", "Triangles")
    out.setChildId("delaunay_1")
    out.setChildOutputName("OUTPUT")
    child.setModelOutputs({"triangles": out})
    model.addChildAlgorithm(child)
    return model


def test_model_with_delaunay_child_runs_and_round_trips(tmp_path):
    import processing
    from qgis.core import (QgsProcessingContext, QgsProcessingFeedback,
                           QgsProcessingModelAlgorithm, QgsVectorLayer)
    model = delaunay_model()
    assert model.childAlgorithm("delaunay_1").algorithm() is not None, \
        "geotri:delaunay not resolved by the model"
    ok, issues = model.validate()
    assert ok, issues
    # The model exposes the child's sink as its own destination parameter.
    out_param = "delaunay_1:triangles"
    assert model.parameterDefinition(out_param) is not None
    # Save and reload as the modeler does (.model3), then run the reloaded one.
    path = str(tmp_path / "geotri.model3")
    assert model.toFile(path)
    loaded = QgsProcessingModelAlgorithm()
    assert loaded.fromFile(path)
    assert loaded.childAlgorithm("delaunay_1").algorithmId() == "geotri:delaunay"

    xy = projected_points(40, seed=3)
    layer = point_layer(xy, crs="EPSG:32632")
    for i, alg in enumerate((model, loaded)):
        dest = str(tmp_path / f"model_{i}.gpkg")
        res = processing.run(alg, {"points": layer, out_param: dest},
                             context=QgsProcessingContext(),
                             feedback=QgsProcessingFeedback())
        out = QgsVectorLayer(res[out_param], "t", "ogr")
        assert out.isValid(), res
        assert out.featureCount() == expected_triangles(xy)
        assert out.crs().authid() == "EPSG:32632"
        tris, attrs = shapes(out)
        # Every corner is an input point (fid_* are 1-based memory fids).
        fids = np.array([[a["fid_a"], a["fid_b"], a["fid_c"]] for a in attrs])
        corners = np.array([shapely.get_coordinates(t)[:3] for t in tris])
        assert np.allclose(corners, xy[fids - 1])
        assert shapely.union_all(tris).area == pytest.approx(
            shapely.MultiPoint([tuple(p) for p in xy]).convex_hull.area, rel=1e-9)


def test_batch_rows_each_with_fresh_context(tmp_path):
    from qgis.core import (QgsApplication, QgsProcessingContext, QgsProcessingFeedback,
                           QgsProcessingMultiStepFeedback, QgsVectorLayer)

    class BatchFeedback(QgsProcessingMultiStepFeedback):   # as in BatchAlgorithmDialog.py
        def __init__(self, steps, feedback):
            super().__init__(steps, feedback)
            self.errors = []

        def reportError(self, error, fatalError=False):
            self.errors.append(error)
            super().reportError(error, fatalError)

    alg = QgsApplication.processingRegistry().algorithmById("geotri:delaunay")
    assert alg is not None
    # Rows: projected input (CRS kept), geographic input (-> UTM 32N), and an
    # explicit working CRS; then one bad row (collinear) that must fail alone.
    xy_geo, _ = random_points(30, seed=5)
    rows = [
        (projected_points(25, seed=1), "EPSG:32632", None, "EPSG:32632"),
        (xy_geo, "EPSG:4326", None, "EPSG:32632"),
        (projected_points(35, seed=2, x0=4_000_000.0, y0=3_000_000.0), "EPSG:3035",
         "EPSG:3035", "EPSG:3035"),
    ]
    layers, params = [], []
    for i, (xy, crs, working, _) in enumerate(rows):
        layers.append(point_layer(xy, crs=crs))
        p = {"INPUT": layers[-1], "OUTPUT": str(tmp_path / f"batch_{i}.gpkg")}
        if working:
            p["WORKING_CRS"] = working
        params.append(p)
    bad = point_layer(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), crs="EPSG:3857")
    params.append({"INPUT": bad, "OUTPUT": str(tmp_path / "batch_bad.gpkg")})

    parent = QgsProcessingFeedback()
    progress = []       # QgsFeedback.setProgress is not virtual: listen to the signal
    parent.progressChanged.connect(progress.append)
    multi = BatchFeedback(len(params), parent)
    results, oks, errors = [], [], []
    for count, p in enumerate(params):
        multi.setCurrentStep(count)
        context = QgsProcessingContext()           # a fresh context per row
        multi.errors = []
        res, ok = alg.run(alg.preprocessParameters(p), context, multi)
        results.append(res)
        oks.append(ok)
        errors.append(list(multi.errors))

    assert oks == [True, True, True, False]
    assert any("collinear" in e for e in errors[3]), errors[3]
    for (xy, _, _, out_crs), res, errs in zip(rows, results, errors):
        assert not errs
        out = QgsVectorLayer(res["OUTPUT"], "t", "ogr")
        assert out.isValid()
        assert out.crs().authid() == out_crs
        # The hull is counted on the output's (working-CRS) vertices: the
        # geographic row is reprojected before triangulating.
        tris, _ = shapes(out)
        verts = np.unique(np.concatenate([shapely.get_coordinates(t)[:3] for t in tris]),
                          axis=0)
        assert len(verts) == res["VERTICES"] == len(xy)
        assert out.featureCount() == res["TRIANGLES"] == expected_triangles(verts)
    # Overall progress moves forward across rows, as the batch dialog shows it.
    assert progress and max(progress) >= 75      # the 4th row starts at 75 %
    assert all(b >= a - 1e-9 for a, b in zip(progress, progress[1:]))
