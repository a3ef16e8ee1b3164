"""geotri.io: reading, reprojecting and writing real files through fiona.

Every fixture is a real file written with fiona into tmp_path; nothing is
mocked except, in one test, a fiona method made to fail half-way.
"""
import contextlib
import math
import os
import re
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import fiona
import numpy as np
import pyproj
import pytest
import shapely

import geotri
from geotri.errors import GeotriError, GeotriWarning, InputError
from geotri.io import (check_output, layer_info, output_set, plot_mesh, project_layer,
                       read_features, read_points, reproject, working_crs, write_2dm,
                       write_points, write_raster, write_tin, write_triangles)
from geotri.io.outputs import _HOST

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
RHINE_POINTS = SAMPLE / "rhine_basin" / "elevation_points.gpkg"

FORMATS = {".gpkg": "GPKG", ".shp": "ESRI Shapefile", ".geojson": "GeoJSON",
           ".fgb": "FlatGeobuf"}


# --- fixtures: small real files ---------------------------------------------

def point(x, y, z=None):
    return {"type": "Point", "coordinates": (x, y) if z is None else (x, y, z)}


def write_layer(path, features, geometry="Point", properties=None,
                crs="EPSG:4326", layer=None, **options):
    """Write (geometry, properties) pairs with fiona; return the path."""
    schema = {"geometry": geometry, "properties": properties or {}}
    driver = FORMATS[Path(path).suffix]
    with fiona.open(path, "w", driver=driver, schema=schema, crs=crs,
                    layer=layer, **options) as dst:
        dst.writerecords([{"geometry": g, "properties": p} for g, p in features])
    return path


def fids_in(path, layer=None):
    with fiona.open(path, layer=layer) as src:
        return [int(f.id) for f in src]


def coordinates_by_fid(path):
    with fiona.open(path) as src:
        return {int(f.id): f.geometry.coordinates for f in src}


XYZ = [(7.1, 50.2, 101.5), (7.3, 50.1, 99.0), (7.2, 50.4, 120.25), (7.5, 50.3, 80.0)]


def xyz_layer(path, **kwargs):
    features = [(point(*p), {"elev": p[2] * 2, "label": f"p{i}"})
                for i, p in enumerate(XYZ)]
    return write_layer(path, features, geometry="3D Point",
                       properties={"elev": "float", "label": "str"}, **kwargs)


def random_triangulation(n=60, seed=1, with_z=True, offset=(500_000.0, 5_500_000.0)):
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2)) * 1000.0 + offset
    points = np.column_stack([xy, rng.random(n) * 50]) if with_z else xy
    tri = geotri.delaunay(points)
    tri.validate()
    return tri


def listing(folder):
    return sorted(os.listdir(folder))


# --- reading ----------------------------------------------------------------

@pytest.mark.parametrize("ext", sorted(FORMATS))
def test_read_points_reads_every_format(tmp_path, ext):
    path = xyz_layer(tmp_path / f"pts{ext}")
    pts = read_points(path)
    assert pts.xy.dtype == np.float64 and pts.xy.shape == (4, 2)
    assert pts.fid.dtype == np.int64 and pts.fid.tolist() == fids_in(path)
    # FlatGeobuf's spatial index reorders features, so compare through fids.
    expected = coordinates_by_fid(path)
    xyz = np.column_stack([pts.xy, pts.z])
    for row, fid in enumerate(pts.fid):
        assert xyz[row].tolist() == list(expected[fid])
    assert sorted(map(tuple, xyz.tolist())) == sorted(XYZ)
    assert pts.crs.to_epsg() == 4326
    assert pts.name == fiona.listlayers(path)[0]
    assert pts.path == os.fspath(path)


def test_read_points_2d_has_no_z(tmp_path):
    path = write_layer(tmp_path / "flat.gpkg", [(point(1.0, 2.0), {}), (point(3.0, 4.0), {})])
    pts = read_points(path)
    assert pts.z is None
    assert pts.xy.tolist() == [[1.0, 2.0], [3.0, 4.0]]


@pytest.mark.parametrize("ext", [".gpkg", ".shp"])
def test_z_field_takes_precedence_over_geometry_z(tmp_path, ext):
    pts = read_points(xyz_layer(tmp_path / f"pts{ext}"), z_field="elev")
    np.testing.assert_allclose(pts.z, np.array(XYZ)[:, 2] * 2)


def test_z_field_of_integer_type(tmp_path):
    path = write_layer(tmp_path / "int.gpkg",
                       [(point(0.0, 0.0), {"h": 3}), (point(1.0, 0.0), {"h": -2})],
                       properties={"h": "int"})
    assert read_points(path, z_field="h").z.tolist() == [3.0, -2.0]


def test_multipoint_parts_share_their_feature_id(tmp_path):
    features = [({"type": "MultiPoint", "coordinates": [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]}, {}),
                (point(5.0, 5.0), {})]
    path = write_layer(tmp_path / "multi.geojson", features, geometry="Unknown")
    pts = read_points(path)
    first, second = fids_in(path)
    assert pts.fid.tolist() == [first, first, first, second]
    assert pts.xy.tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]]


@pytest.mark.parametrize("ext", sorted(FORMATS))
def test_read_features_agrees_with_fiona_feature_by_feature(tmp_path, ext):
    rng = np.random.default_rng(3)
    lines = [({"type": "LineString", "coordinates": [tuple(p) for p in rng.random((k, 3))]},
              {"elev": float(i)}) for i, k in enumerate((2, 5, 3, 9))]
    path = write_layer(tmp_path / f"lines{ext}", lines, geometry="3D LineString",
                       properties={"elev": "float"})
    layer = read_features(path, z_field="elev")
    with fiona.open(path) as src:
        expected = {int(f.id): (np.array(f.geometry.coordinates), f.properties["elev"])
                    for f in src}
    assert sorted(layer.fid.tolist()) == sorted(expected) and layer.has_z
    for geometry, fid, z in zip(layer.geometries, layer.fid, layer.z):
        coords, elev = expected[fid]
        assert np.array_equal(shapely.get_coordinates(geometry, include_z=True), coords)
        assert z == elev


def test_null_z_field_of_a_line_names_the_feature(tmp_path):
    line = {"type": "LineString", "coordinates": [(0.0, 0.0), (1.0, 1.0)]}
    path = write_layer(tmp_path / "l.gpkg", [(line, {"h": 1.0}), (line, {"h": None})],
                       geometry="LineString", properties={"h": "float"})
    with pytest.raises(InputError, match=r"l.gpkg, layer 'l', feature 2: z field 'h' is null"):
        read_features(path, z_field="h")


def test_null_geometries_are_skipped_with_a_warning_naming_them(tmp_path):
    features = [(point(0.0, 0.0), {}), (None, {}), (point(1.0, 1.0), {}), (None, {})]
    path = write_layer(tmp_path / "holes.geojson", features)
    with pytest.warns(GeotriWarning, match=r"skipped 2 feature.*fid 1, 3"):
        pts = read_points(path)
    assert pts.fid.tolist() == [0, 2]


def test_layer_chosen_by_name_in_a_multi_layer_file(tmp_path):
    path = tmp_path / "two.gpkg"
    write_layer(path, [(point(0.0, 0.0), {})], layer="a")
    write_layer(path, [(point(9.0, 9.0), {}), (point(8.0, 8.0), {})], layer="b")
    assert read_points(path, layer="b").xy.tolist() == [[9.0, 9.0], [8.0, 8.0]]
    assert read_points(path, layer=0).name == "a"


def test_layer_info_lists_every_layer(tmp_path):
    path = tmp_path / "two.gpkg"
    write_layer(path, [(point(0.0, 0.0), {})], layer="a")
    write_layer(path, [(point(9.0, 9.0), {"h": 1.0}), (point(8.0, 8.0), {"h": 2.0})],
                layer="b", properties={"h": "float"})
    info = {i.name: i for i in layer_info(path)}
    assert sorted(info) == ["a", "b"]
    assert (info["b"].geometry, info["b"].count, info["b"].crs.to_epsg()) == ("Point", 2, 4326)
    assert info["b"].fields == {"h": "float"}


def test_sample_points_read_as_documented():
    pts = read_points(RHINE_POINTS)
    assert pts.xy.shape == (38851, 2) and pts.crs.to_epsg() == 4326
    assert 0.0 <= pts.z.min() and pts.z.max() == pytest.approx(3370.5, abs=0.1)


# --- reading: every error names file, layer, feature and problem -------------

def test_missing_file(tmp_path):
    missing = tmp_path / "nowhere.gpkg"
    with pytest.raises(InputError, match="nowhere.gpkg: file not found"):
        read_points(missing)


def test_corrupt_file(tmp_path):
    path = tmp_path / "garbage.gpkg"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(InputError, match=r"garbage.gpkg: cannot read it as a vector file"):
        read_points(path)


def test_a_geopackage_locked_by_a_writer_is_named_busy_not_damaged(tmp_path,
                                                                    locked_by_another_program):
    path = xyz_layer(tmp_path / "pts.gpkg")
    before = read_points(path)
    with locked_by_another_program(path):
        for read in (read_points, layer_info):
            with pytest.raises(InputError) as info:
                read(path)
            message = str(info.value)
            assert message.startswith(f"{path}: cannot read it now: another program holds a "
                                      "lock on the file"), message
            assert "damaged" not in message
    after = read_points(path)                      # readable again once the lock is gone
    assert np.array_equal(after.xy, before.xy) and np.array_equal(after.z, before.z)


def test_wrong_layer_lists_the_available_ones(tmp_path):
    path = xyz_layer(tmp_path / "pts.gpkg", layer="spots")
    with pytest.raises(InputError, match=r"layer 'nope' not found; available layers: 'spots'"):
        read_points(path, layer="nope")


def test_several_layers_need_a_choice(tmp_path):
    path = tmp_path / "two.gpkg"
    write_layer(path, [(point(0.0, 0.0), {})], layer="a")
    write_layer(path, [(point(1.0, 1.0), {})], layer="b")
    with pytest.raises(InputError, match=r"has 2 layers \('a', 'b'\)"):
        read_points(path)


def test_wrong_geometry_type_names_the_feature(tmp_path):
    line = {"type": "LineString", "coordinates": [(0.0, 0.0), (1.0, 1.0)]}
    path = write_layer(tmp_path / "lines.gpkg", [(line, {})], geometry="LineString",
                       layer="roads")
    with pytest.raises(InputError, match=r"lines.gpkg, layer 'roads', feature 1: "
                                         r"geometry is LineString; expected Point"):
        read_points(path)


def test_empty_layer(tmp_path):
    path = write_layer(tmp_path / "empty.gpkg", [], layer="nothing")
    with pytest.raises(InputError, match=r"layer 'nothing': no points to read \(it has no features\)"):
        read_points(path)


def test_layer_of_only_null_geometries(tmp_path):
    path = write_layer(tmp_path / "nulls.geojson", [(None, {}), (None, {})])
    with pytest.warns(GeotriWarning), \
            pytest.raises(InputError, match=r"all 2 features have no geometry"):
        read_points(path)


def test_nan_coordinates_name_the_feature(tmp_path):
    features = [(point(0.0, 0.0), {}), (point(float("nan"), 1.0), {}), (point(2.0, 2.0), {})]
    # FlatGeobuf without its index is one of the few formats that keeps NaN.
    path = write_layer(tmp_path / "nan.fgb", features, SPATIAL_INDEX="NO")
    with pytest.raises(InputError, match=r"nan.fgb, layer 'nan', feature 1: coordinates NaN"):
        read_points(path)


def test_missing_z_field_lists_the_fields(tmp_path):
    path = xyz_layer(tmp_path / "pts.gpkg")
    with pytest.raises(InputError, match=r"z field 'height' not found; fields: 'elev', 'label'"):
        read_points(path, z_field="height")


def test_non_numeric_z_field(tmp_path):
    path = xyz_layer(tmp_path / "pts.gpkg")
    with pytest.raises(InputError, match=r"z field 'label' has type 'str', not a number"):
        read_points(path, z_field="label")


def test_null_z_value_names_the_feature(tmp_path):
    path = write_layer(tmp_path / "z.gpkg", [(point(0.0, 0.0), {"h": 1.0}),
                                             (point(1.0, 0.0), {"h": None})],
                       properties={"h": "float"})
    with pytest.raises(InputError, match=r"feature 2: z field 'h' is null"):
        read_points(path, z_field="h")


def test_mixed_2d_and_3d_points(tmp_path):
    path = write_layer(tmp_path / "mixed.geojson",
                       [(point(0.0, 0.0, 5.0), {}), (point(1.0, 0.0), {})], geometry="Unknown")
    with pytest.raises(InputError, match=r"feature 1: point has no z"):
        read_points(path)


def test_mixed_2d_and_3d_points_are_fine_with_a_z_field(tmp_path):
    path = write_layer(tmp_path / "mixed.geojson",
                       [(point(0.0, 0.0, 5.0), {"h": 1.0}), (point(1.0, 0.0), {"h": 2.0})],
                       geometry="Unknown", properties={"h": "float"})
    pts = read_points(path, z_field="h")
    assert pts.xy.tolist() == [[0.0, 0.0], [1.0, 0.0]] and pts.z.tolist() == [1.0, 2.0]


def test_virtual_paths_are_left_to_gdal(tmp_path):
    path = xyz_layer(tmp_path / "pts.gpkg")
    archive = tmp_path / "pts.zip"
    with zipfile.ZipFile(archive, "w") as zipped:
        zipped.write(path, "pts.gpkg")
    assert read_points(f"/vsizip/{archive}/pts.gpkg").xy.shape == (4, 2)
    with pytest.raises(InputError, match="cannot read it as a vector file"):
        read_points(f"/vsizip/{archive}/other.gpkg")


# --- working CRS and reprojection --------------------------------------------

def test_rhine_points_work_in_utm_32n():
    pts = read_points(RHINE_POINTS)
    assert working_crs(pts.crs, pts.xy).to_epsg() == 32632


@pytest.mark.parametrize("lon, lat, epsg", [
    (151.2, -33.9, 32756),   # Sydney: southern hemisphere
    (-74.0, 40.7, 32618),    # New York
    (0.5, 0.5, 32631),
    (179.99, 10.0, 32660),
    (10.0, 86.0, 5041),      # beyond UTM: UPS north
    (10.0, -85.0, 5042),
])
def test_utm_zone_of_the_centre(lon, lat, epsg):
    xy = np.array([[lon - 0.01, lat - 0.01], [lon + 0.01, lat + 0.01], [lon, lat]])
    assert working_crs(pyproj.CRS("EPSG:4326"), xy).to_epsg() == epsg


def test_utm_zone_across_the_antimeridian():
    fiji = np.array([[177.0, -17.0], [-178.5, -18.0]])  # centre near 179.25 E
    assert working_crs(pyproj.CRS("EPSG:4326"), fiji).to_epsg() == 32760


def test_projected_crs_is_kept():
    crs = pyproj.CRS("EPSG:25832")
    assert working_crs(crs, [[500000.0, 5500000.0]]) == crs


def test_working_crs_without_crs_says_how_to_fix_it():
    with pytest.raises(InputError, match=r"layer 'x' has no CRS; pass --crs / assume_crs="):
        working_crs(None, [[0.0, 0.0]], name="layer 'x'")


def test_degrees_out_of_range_mean_a_wrong_crs():
    with pytest.raises(InputError, match="not longitude/latitude degrees"):
        working_crs(pyproj.CRS("EPSG:4326"), [[500000.0, 5500000.0]])


def test_a_very_wide_area_warns():
    with pytest.warns(GeotriWarning, match="spans 40 degrees"):
        working_crs(pyproj.CRS("EPSG:4326"), [[0.0, 45.0], [40.0, 46.0]])


def test_reprojection_round_trip():
    pts = read_points(RHINE_POINTS)
    utm = reproject(pts.xy, pts.crs, "EPSG:32632")
    assert np.isfinite(utm).all() and utm[:, 0].min() > 100_000
    back = reproject(utm, "EPSG:32632", pts.crs)
    np.testing.assert_allclose(back, pts.xy, rtol=0, atol=1e-9)


def test_reproject_known_point():
    xy = reproject([[9.0, 0.0], [9.0, 45.0]], "EPSG:4326", "EPSG:32632")
    np.testing.assert_allclose(xy[0], [500000.0, 0.0], atol=1e-6)
    assert xy[1, 0] == pytest.approx(500000.0, abs=1e-6)


def test_reproject_to_the_same_crs_returns_a_copy():
    xy = np.array([[1.0, 2.0]])
    out = reproject(xy, "EPSG:32632", "EPSG:32632")
    assert out.tolist() == xy.tolist() and out is not xy


def test_reproject_non_finite_result_names_the_feature():
    # The far side of the globe has no image in an orthographic view.
    ortho = "+proj=ortho +lat_0=0 +lon_0=0 +datum=WGS84"
    with pytest.raises(InputError, match=r"1 point\(s\) cannot be transformed.*feature 42"):
        reproject([[0.0, 10.0], [170.0, 0.0]], "EPSG:4326", ortho, fid=[41, 42])


def test_project_layer_assumes_a_crs_for_crs_less_input(tmp_path):
    path = write_layer(tmp_path / "local.gpkg", [(point(500000.0, 5500000.0), {}),
                                                 (point(500100.0, 5500050.0), {})], crs=None)
    layer = read_points(path)
    assert layer.crs is None
    with pytest.raises(InputError, match=r"local.gpkg, layer 'local' has no CRS; pass --crs"):
        project_layer(layer)
    projected = project_layer(layer, assume_crs="EPSG:25832")
    assert projected.crs.to_epsg() == 25832
    assert projected.xy.tolist() == layer.xy.tolist()


def test_project_layer_refuses_a_conflicting_assumed_crs():
    layer = read_points(RHINE_POINTS)
    with pytest.raises(InputError, match="already declares CRS 'WGS 84'"):
        project_layer(layer, assume_crs="EPSG:3857")


def test_project_layer_refuses_a_geographic_working_crs():
    with pytest.raises(InputError, match="is not projected"):
        project_layer(read_points(RHINE_POINTS), working="EPSG:4258")


# --- writing ------------------------------------------------------------------

def read_back(path):
    with fiona.open(path) as src:
        return src.schema, src.crs, [(f.geometry, dict(f.properties)) for f in src]


@pytest.mark.parametrize("ext", sorted(FORMATS))
def test_write_triangles_round_trip(tmp_path, ext):
    tri = random_triangulation()
    path = tmp_path / f"mesh{ext}"
    assert write_triangles(path, tri, "EPSG:32632") == os.fspath(path)
    schema, crs, features = read_back(path)
    assert schema["geometry"] == "3D Polygon"
    assert crs.to_epsg() == 32632
    assert len(features) == len(tri.triangles)
    for geometry, props in features:
        t = props["id"]
        ring = np.array(geometry.coordinates[0])
        expected = np.column_stack([tri.points, tri.z])[tri.triangles[t]]
        # Shapefiles store outer rings clockwise, so compare vertex sets.
        np.testing.assert_allclose(np.sort(ring[:3], axis=0), np.sort(expected, axis=0),
                                   rtol=1e-15, atol=1e-9)
        assert ring[3].tolist() == ring[0].tolist()
        assert [props["v0"], props["v1"], props["v2"]] == tri.source_index[tri.triangles[t]].tolist()
        assert 0.0 < props["min_angle"] <= 60.0 + 1e-9 and props["area"] > 0.0
    total = sum(p["area"] for _, p in features)
    hull = shapely.MultiPoint(tri.points).convex_hull.area
    assert total == pytest.approx(hull, rel=1e-9)
    assert listing(tmp_path) == sorted(n for n in listing(tmp_path) if n.startswith("mesh"))


def test_write_triangles_2d_gives_plain_polygons(tmp_path):
    tri = random_triangulation(with_z=False)
    schema, _, features = read_back(write_triangles(tmp_path / "flat.gpkg", tri, None))
    assert schema["geometry"] == "Polygon" and len(features) == len(tri.triangles)
    assert len(features[0][0].coordinates[0][0]) == 2


def test_area_and_min_angle_of_a_known_triangle(tmp_path):
    tri = geotri.delaunay([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    tri.validate()
    _, _, [(_, props)] = read_back(write_triangles(tmp_path / "one.gpkg", tri, "EPSG:32632"))
    assert props["area"] == pytest.approx(2.0, rel=1e-15)
    assert props["min_angle"] == pytest.approx(45.0, rel=1e-12)


def test_existing_output_is_untouched_without_overwrite(tmp_path):
    path = tmp_path / "mesh.gpkg"
    write_triangles(path, random_triangulation(seed=1), "EPSG:32632")
    before = path.read_bytes()
    with pytest.raises(InputError, match=r"mesh.gpkg already exists; pass overwrite=True"):
        write_triangles(path, random_triangulation(seed=2), "EPSG:32632")
    assert path.read_bytes() == before
    assert listing(tmp_path) == ["mesh.gpkg"]


def test_overwrite_replaces_the_output(tmp_path):
    path = tmp_path / "mesh.gpkg"
    write_triangles(path, random_triangulation(n=10), "EPSG:32632")
    bigger = random_triangulation(n=80)
    write_triangles(path, bigger, "EPSG:32632", overwrite=True)
    assert len(read_back(path)[2]) == len(bigger.triangles)
    assert listing(tmp_path) == ["mesh.gpkg"]


@pytest.mark.parametrize("existing", [False, True])
@pytest.mark.parametrize("ext", sorted(FORMATS))
def test_failure_mid_write_leaves_nothing_behind(tmp_path, monkeypatch, ext, existing):
    path = tmp_path / f"mesh{ext}"
    if existing:
        write_triangles(path, random_triangulation(n=10), "EPSG:32632")
    before = {name: (tmp_path / name).read_bytes() for name in listing(tmp_path)}
    real_writerecords = fiona.Collection.writerecords

    def write_some_then_fail(self, records):
        real_writerecords(self, records[:5])
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(fiona.Collection, "writerecords", write_some_then_fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_triangles(path, random_triangulation(), "EPSG:32632", overwrite=True)
    after = {name: (tmp_path / name).read_bytes() for name in listing(tmp_path)}
    assert after == before


def test_shapefile_overwrite_drops_stale_sidecar_files(tmp_path):
    path = tmp_path / "mesh.shp"
    write_triangles(path, random_triangulation(n=10), "EPSG:32632")
    (tmp_path / "mesh.qix").write_bytes(b"old spatial index")
    write_triangles(path, random_triangulation(n=30), "EPSG:32632", overwrite=True)
    names = listing(tmp_path)
    assert "mesh.qix" not in names and {"mesh.shp", "mesh.shx", "mesh.dbf"} <= set(names)
    assert fiona.listlayers(path) == ["mesh"]


def test_write_into_a_missing_folder_fails_before_writing(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        write_triangles(tmp_path / "no" / "mesh.gpkg", random_triangulation(), None)
    assert listing(tmp_path) == []


def test_unknown_extension_needs_a_driver(tmp_path):
    tri = random_triangulation()
    with pytest.raises(InputError, match=r"cannot tell the format from the extension '.xyz'"):
        write_triangles(tmp_path / "mesh.xyz", tri, None)
    write_triangles(tmp_path / "mesh.json", tri, None, driver="GeoJSON")
    assert len(read_back(tmp_path / "mesh.json")[2]) == len(tri.triangles)


def test_check_output(tmp_path):
    check_output(tmp_path / "fresh.fgb")
    (tmp_path / "taken.fgb").write_bytes(b"")
    with pytest.raises(InputError, match="already exists"):
        check_output(tmp_path / "taken.fgb")
    check_output(tmp_path / "taken.fgb", overwrite=True)


def test_write_points_carries_source_rows_and_fids(tmp_path):
    layer = read_points(xyz_layer(tmp_path / "pts.gpkg"))
    projected = project_layer(layer)
    tri = geotri.delaunay(np.column_stack([projected.xy, projected.z]))
    tri.validate()
    path = write_points(tmp_path / "nodes.gpkg", tri, projected.crs, fid=layer.fid)
    schema, crs, features = read_back(path)
    assert schema["geometry"] == "3D Point" and crs.to_epsg() == 32632
    rows = [p["src_row"] for _, p in features]
    assert rows == tri.source_index.tolist()
    assert [p["src_fid"] for _, p in features] == layer.fid[rows].tolist()
    assert [g.coordinates[2] for g, _ in features] == pytest.approx(tri.z.tolist())


# --- pictures -----------------------------------------------------------------

@pytest.mark.parametrize("with_z", [True, False])
def test_plot_mesh_writes_a_png(tmp_path, with_z):
    path = tmp_path / "mesh.png"
    assert plot_mesh(random_triangulation(with_z=with_z), path, title="test") == os.fspath(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert listing(tmp_path) == ["mesh.png"]


def test_plot_mesh_keeps_an_existing_picture_without_overwrite(tmp_path):
    path = tmp_path / "mesh.png"
    path.write_bytes(b"mine")
    with pytest.raises(InputError, match="already exists"):
        plot_mesh(random_triangulation(), path)
    assert path.read_bytes() == b"mine"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plot_mesh(random_triangulation(), path, overwrite=True)
    assert path.read_bytes()[:4] == b"\x89PNG"


# --- output sets: files committed together, temporaries, system errors --------

def tiny_tin():
    from geotri.tin import build_tin

    tin = build_tin([[0, 0, 1], [10, 0, 2], [0, 10, 3], [10, 10, 4]])
    tin.validate()
    return tin


def test_an_interrupt_inside_mkdtemp_leaves_no_temporary(tmp_path, monkeypatch):
    """Ctrl+C can land after mkdtemp made the staging folder but before it
    returned (a loaded machine: the CLI test that interrupts as soon as the
    folder appears hit it); the folder is still removed."""
    import tempfile
    real = tempfile.mkdtemp

    def made_then_interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(tempfile, "mkdtemp", made_then_interrupted)
    (tmp_path / "a.2dm").write_text("old a")
    with pytest.raises(KeyboardInterrupt):
        write_2dm(tmp_path / "a.2dm", tiny_tin(), overwrite=True)
    assert listing(tmp_path) == ["a.2dm"] and (tmp_path / "a.2dm").read_text() == "old a"


def test_output_set_puts_back_what_it_replaced_when_a_later_file_fails(tmp_path):
    first, second = tmp_path / "a.2dm", tmp_path / "b.2dm"
    first.write_text("old a")
    second.write_text("old b")
    tin = tiny_tin()
    with pytest.raises(GeotriError, match="b.2dm.* is a directory"):
        with output_set():
            write_2dm(first, tin, overwrite=True)
            write_2dm(second, tin, overwrite=True)
            second.unlink()
            second.mkdir()          # in the way only when the set commits
    assert first.read_text() == "old a"
    assert second.is_dir() and listing(tmp_path) == ["a.2dm", "b.2dm"]


def test_output_set_removes_its_new_files_when_a_name_is_taken_meanwhile(tmp_path):
    first, second = tmp_path / "a.2dm", tmp_path / "b.2dm"
    tin = tiny_tin()
    with pytest.raises(InputError, match="b.2dm already exists"):
        with output_set():
            write_2dm(first, tin)
            write_2dm(second, tin)
            second.write_text("another run's")    # claimed after the checks
    assert listing(tmp_path) == ["b.2dm"] and second.read_text() == "another run's"


def test_output_set_commits_only_at_its_end_and_nothing_on_failure(tmp_path):
    tin = tiny_tin()
    with output_set() as outputs:
        write_2dm(tmp_path / "a.2dm", tin)
        write_tin(tmp_path / "t.shp", tin, crs="EPSG:32632", layers=("nodes",))
        staged = listing(tmp_path)
    # Staged in temporaries named after the output, this host and this process.
    assert len(staged) == 2 and all(
        re.fullmatch(rf"\.(a\.2dm|t_nodes\.shp)\.geotri-{_HOST}-{os.getpid()}-\w+\.tmp", n)
        for n in staged)
    assert [os.path.basename(p) for p in outputs.committed] == ["a.2dm", "t_nodes.shp"]
    assert listing(tmp_path) == ["a.2dm", "t_nodes.cpg", "t_nodes.dbf", "t_nodes.prj",
                                 "t_nodes.shp", "t_nodes.shx"]
    with pytest.raises(RuntimeError):
        with output_set():
            write_2dm(tmp_path / "b.2dm", tin)
            raise RuntimeError("later step failed")
    assert "b.2dm" not in listing(tmp_path) and len(listing(tmp_path)) == 6


@pytest.mark.parametrize("sidecar", [".dbf", ".prj", ".cpg", ".qix", ".shp.xml", ".DBF"])
def test_any_member_of_a_shapefile_counts_as_existing(tmp_path, sidecar):
    other = tmp_path / f"out{sidecar}"
    other.write_bytes(b"unrelated")
    tri = random_triangulation()
    with pytest.raises(InputError, match=re.escape(f"out{sidecar} already exists")):
        check_output(tmp_path / "out.shp")
    with pytest.raises(InputError, match=re.escape(f"out{sidecar} already exists")):
        write_triangles(tmp_path / "out.shp", tri, "EPSG:32632")
    assert listing(tmp_path) == [f"out{sidecar}"] and other.read_bytes() == b"unrelated"
    write_triangles(tmp_path / "out.shp", tri, "EPSG:32632", overwrite=True)
    # Replaced as a whole: no stale member (an old .qix index) survives.
    assert listing(tmp_path) == ["out.cpg", "out.dbf", "out.prj", "out.shp", "out.shx"]
    assert len(fids_in(tmp_path / "out.shp")) == len(tri.triangles)


# Dies inside a write transaction on argv[1]: SQLite leaves a hot journal.
_DIES_WRITING = """
import os, sqlite3, sys
db = sqlite3.connect(sys.argv[1], isolation_level=None)
db.execute("PRAGMA cache_size=1")
db.execute("BEGIN")
db.execute("CREATE TABLE junk(x)")
db.executemany("INSERT INTO junk VALUES (?)", [(os.urandom(500),) for _ in range(2000)])
os._exit(1)
"""


def test_an_old_journal_and_statistics_do_not_outlive_the_file_they_belong_to(tmp_path):
    """SQLite would roll the old file's hot journal back into the new file."""
    path = tmp_path / "mesh.gpkg"
    write_triangles(path, random_triangulation(30), "EPSG:32632")
    subprocess.run([sys.executable, "-c", _DIES_WRITING, os.fspath(path)])
    assert (tmp_path / "mesh.gpkg-journal").stat().st_size > 0
    (tmp_path / "mesh.gpkg.aux.xml").write_text("<PAMDataset>old statistics</PAMDataset>")
    new = random_triangulation(200, seed=2)
    write_triangles(path, new, "EPSG:32632", overwrite=True)
    import sqlite3
    with contextlib.closing(sqlite3.connect(path)) as db:      # "malformed" before
        assert db.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
    assert listing(tmp_path) == ["mesh.gpkg"]
    with fiona.open(path) as src:
        assert len(src) == len(new.triangles)


def test_every_file_a_writer_leaves_moves_when_asked(tmp_path):
    """What the QGIS plugin asks for: QGIS writes companions (an .asc's .prj)
    that geotri does not know; the old main file is replaced, the rest kept."""
    from geotri.io.outputs import OutputSet
    (tmp_path / "dem.asc").write_text("old grid")
    (tmp_path / "other.prj").write_text("not dem's")
    files = OutputSet()
    staged = files.stage(os.fspath(tmp_path / "dem.asc"), overwrite=True, every_file=True)
    Path(staged).write_text("new grid")
    Path(staged).with_suffix(".prj").write_text("new projection")
    files.finish()
    assert listing(tmp_path) == ["dem.asc", "dem.prj", "other.prj"]
    assert (tmp_path / "dem.asc").read_text() == "new grid"
    assert (tmp_path / "dem.prj").read_text() == "new projection"


def test_temporaries_of_dead_processes_are_removed(tmp_path):
    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    dead = int(ended.stdout)
    names = {"dead": f".x.gpkg.geotri-{_HOST}-{dead}-abcd1234.tmp",
             "alive": f".x.gpkg.geotri-{_HOST}-{os.getppid()}-abcd1234.tmp",
             "other host": f".x.gpkg.geotri-not-{_HOST}-{dead}-abcd1234.tmp",
             "not geotri's": ".x.gpkg.abcd1234.tmp"}
    for name in names.values():
        (tmp_path / name).mkdir()
        (tmp_path / name / "x.gpkg").write_bytes(b"partial")
    write_2dm(tmp_path / "m.2dm", tiny_tin())
    kept = sorted(["m.2dm", names["alive"], names["other host"], names["not geotri's"]])
    assert listing(tmp_path) == kept


@pytest.mark.parametrize("writer", ["triangles", "tin", "2dm", "raster", "png"])
def test_a_full_disk_is_a_clear_error_and_keeps_the_old_file(tiny_disk, writer):
    from geotri.tin import build_tin

    rng = np.random.default_rng(5)
    big = build_tin(np.column_stack([rng.random((30_000, 2)) * 1000, rng.random(30_000)]))
    big.validate()
    ext = {"triangles": ".gpkg", "tin": ".gpkg", "2dm": ".2dm", "raster": ".tif",
           "png": ".png"}[writer]
    path = tiny_disk / f"out{ext}"
    path.write_bytes(b"the previous output")

    def write():
        if writer == "triangles":
            write_triangles(path, big, "EPSG:32632", overwrite=True)
        elif writer == "tin":
            write_tin(path, big, "EPSG:32632", overwrite=True)
        elif writer == "2dm":
            write_2dm(path, big, overwrite=True)
        elif writer == "raster":
            write_raster(path, big.to_raster(0.5), "EPSG:32632", overwrite=True)
        else:
            plot_mesh(big, path, overwrite=True, dpi=600)

    with pytest.raises(GeotriError, match=r"^cannot write .*out\.\w+: the disk is full"):
        write()
    assert path.read_bytes() == b"the previous output"
    assert listing(tiny_disk) == [path.name]


# --- curve geometries -------------------------------------------------------------

GDAL_PYTHON = "/usr/bin/python3"      # Debian's python3-gdal: writes real curve geometries


def write_curves(path):
    """A GeoPackage with curve geometries written by GDAL itself (osgeo.ogr)."""
    import subprocess
    script = f"""
from osgeo import ogr, osr
ds = ogr.GetDriverByName("GPKG").CreateDataSource({os.fspath(path)!r})
srs = osr.SpatialReference(); srs.ImportFromEPSG(32632)
for name, wkts in [("areas", ["CURVEPOLYGON(CIRCULARSTRING(10 0,20 10,10 20,0 10,10 0))",
                              "MULTISURFACE(CURVEPOLYGON(COMPOUNDCURVE("
                              "CIRCULARSTRING(30 0,40 10,50 0),(50 0,30 0))))"]),
                   ("lines", ["CIRCULARSTRING(0 30,10 40,20 30)",
                              "COMPOUNDCURVE((0 50,10 50),CIRCULARSTRING(10 50,15 55,20 50))"])]:
    layer = ds.CreateLayer(name, srs, ogr.wkbUnknown)
    for wkt in wkts:
        f = ogr.Feature(layer.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        layer.CreateFeature(f)
ds = None
"""
    done = subprocess.run([GDAL_PYTHON, "-c", script], capture_output=True, text=True)
    if done.returncode != 0 and "No module named 'osgeo'" in done.stderr:
        pytest.skip("needs GDAL's Python bindings (python3-gdal) to write curves")
    assert done.returncode == 0, done.stderr
    return path


def test_curve_geometries_are_read_as_their_linear_approximation(tmp_path):
    # GDAL (through pyogrio) replaces arcs by chords; what comes out is plain
    # polygons and lines that triangulate like any other.
    path = write_curves(tmp_path / "curves.gpkg")
    areas = read_features(path, "areas", kinds=("Polygon", "MultiPolygon"), role="areas")
    lines = read_features(path, "lines", role="lines")
    assert list(shapely.get_type_id(areas.geometries)) == [3, 6]
    assert list(shapely.get_type_id(lines.geometries)) == [1, 1]
    circle, half = shapely.area(areas.geometries)
    assert circle == pytest.approx(math.pi * 100, rel=2e-3)
    assert half == pytest.approx(math.pi * 100 / 2, rel=2e-3)
    tri = geotri.triangulate(np.concatenate([areas.geometries, lines.geometries])).validate()
    assert math.fsum(shapely.area(tri.to_shapely())) == pytest.approx(circle + half, rel=1e-12)
