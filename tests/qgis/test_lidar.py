"""LAS/LAZ files as INPUT of the geotri algorithms (a path in the INPUT parameter:
QGIS 3.22 has no point-cloud parameter this plugin can use), in a real QGIS,
against the library's own reading and triangulation (validated)."""
import json
from pathlib import Path

import numpy as np
import pytest

from test_algorithms import run, shapes
from test_qgis_process import env, qgis_process  # noqa: F401  (its fixture, helper)

pytestmark = pytest.mark.usefixtures("qgis_app")

DATA = Path(__file__).resolve().parents[1] / "data" / "lidar"


def library_points(name, **filters):
    from geotri.io.las import read_las_arrays

    xy, z, fid, _, _ = read_las_arrays(DATA / name, **filters)
    return np.column_stack([xy, z]), fid


def test_delaunay_of_the_ground_points_of_a_las_file(recording_feedback):
    import geotri

    feedback = recording_feedback()
    res = run("delaunay", {"INPUT": str(DATA / "4_6_crop.las"), "CLASSES": "2",
                           "OUTPUT": "memory:"}, feedback)
    xyz, fid = library_points("4_6_crop.las", classes=[2])
    tri = geotri.delaunay(xyz).validate()
    assert res["TRIANGLES"] == len(tri.triangles) and res["VERTICES"] == len(tri.points)
    layer = res["OUTPUT"]
    assert layer.crs().authid() == "EPSG:2903"
    geoms, attrs = shapes(layer)
    corners = {a[k] for a in attrs for k in ("fid_a", "fid_b", "fid_c")}
    assert corners == set(fid[tri.source_index].tolist())     # file indices of class 2 points
    expected = {tuple(sorted(t)) for t in fid[tri.source_index][tri.triangles].tolist()}
    assert {tuple(sorted((a["fid_a"], a["fid_b"], a["fid_c"]))) for a in attrs} == expected


def test_build_tin_from_a_laz_without_crs_takes_the_working_crs(recording_feedback):
    from geotri.tin import build_tin

    feedback = recording_feedback()
    res = run("buildtin", {"INPUT": str(DATA / "simple.laz"), "RETURNS": "last",
                           "WORKING_CRS": "EPSG:2994", "OUTPUT": "memory:"}, feedback)
    xyz, _ = library_points("simple.laz", returns="last")
    tin = build_tin(xyz).validate()
    assert res["TRIANGLES"] == len(tin) and res["VERTICES"] == len(tin.points)
    assert res["OUTPUT"].crs().authid() == "EPSG:2994"
    assert any("INPUT has no CRS" in w for w in feedback.warnings)


def test_a_geographic_las_file_goes_to_its_utm_zone():
    import geotri

    res = run("delaunay", {"INPUT": str(DATA / "epsg_4326.las"), "OUTPUT": "memory:"})
    assert res["OUTPUT"].crs().authid() == "EPSG:32615"
    xyz, _ = library_points("epsg_4326.las")
    import pyproj
    x, y = pyproj.Transformer.from_crs(4326, 32615, always_xy=True).transform(*xyz[:, :2].T)
    tri = geotri.delaunay(np.column_stack([x, y])).validate()
    assert res["TRIANGLES"] == len(tri.triangles)


@pytest.mark.parametrize("params, message", [
    ({"INPUT": str(DATA / "garbage_nVariableLength.las")}, "declares 1,069,128,089 VLRs"),
    ({"INPUT": str(DATA / "4_6_crop.las"), "CLASSES": "ground"},
     "CLASSES must be whole numbers separated by commas"),
    ({"INPUT": str(DATA / "4_6_crop.las"), "RETURNS": "middle"}, "RETURNS must be"),
    ({"INPUT": str(DATA / "4_6_crop.las"), "CLASSES": "7"}, "none of its 23,875 points is left"),
    ({"INPUT": str(DATA / "4_6_crop.las"), "Z_FIELD": "intensity"},
     "a LAS/LAZ file has its own z"),
])
def test_bad_las_inputs_are_processing_errors(params, message):
    from qgis.core import QgsProcessingException

    with pytest.raises(QgsProcessingException, match=message):
        run("delaunay", {**params, "OUTPUT": "memory:"})


def test_qgis_process_runs_on_a_laz_and_exits_cleanly(env, tmp_path):  # noqa: F811
    out = tmp_path / "tin.gpkg"
    done = qgis_process(env, "--json", "run", "geotri:buildtin", "--",
                        f"INPUT={DATA / 'simple.laz'}", "WORKING_CRS=EPSG:2994",
                        "CLASSES=1,2", f"OUTPUT={out}")
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout)["results"]
    from geotri.tin import build_tin

    xyz, _ = library_points("simple.laz", classes=[1, 2])
    tin = build_tin(xyz).validate()
    assert (results["VERTICES"], results["TRIANGLES"]) == (len(tin.points), len(tin))
    assert out.exists()
