"""geotri.triangulate_each: one call, the results of triangulate on each geometry."""
import warnings

import numpy as np
import pytest
import shapely

import geotri

ARRAYS = ("points", "triangles", "halfedges", "region", "source_index", "vertex_of_input",
          "segments", "constrained", "edge_segment")


def mixed_layer():
    """Polygons with holes, multi-parts, lines, a 3D polygon, a collection, empties."""
    return [
        shapely.box(0, 0, 1, 1),
        shapely.Polygon([(0, 0), (6, 0), (8, 3), (6, 6), (0, 6), (-2, 3)],
                        [[(2, 2), (2, 4), (4, 4), (4, 2)]]),
        None,
        shapely.MultiPolygon([shapely.box(10, 0, 11, 1), shapely.box(13, 3, 14, 5)]),
        shapely.LineString([(0, 0), (1, 1), (0, 2), (3, 0)]),       # crosses itself
        shapely.Polygon([(0, 0, 1), (1, 0, 2), (0, 1, 3)]),
        shapely.GeometryCollection([shapely.Point(9, 9), shapely.box(0, 0, 2, 2)]),
        shapely.Polygon(),
        shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(4, 4), (2, 3), (3, 2)]]),
    ]


def quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        return fn(*args, **kwargs)


def assert_same(a, b):
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.z is None) == (b.z is None)
    if a.z is not None:
        np.testing.assert_array_equal(a.z, b.z)


@pytest.mark.parametrize("options", [{}, {"exterior": "keep"}, {"min_angle": 25},
                                     {"max_area": {0: 0.5}}, {"tolerance": 1e-9}])
def test_each_result_is_what_triangulate_gives_for_that_geometry(options):
    layer = mixed_layer()
    if "max_area" in options:          # a region bound needs polygons in every geometry
        layer = [g for g in layer if g is None or shapely.get_type_id(g) in (3, 6, 7)]
    each = quiet(geotri.triangulate_each, layer, **options)
    assert len(each) == len(layer)
    for geometry, tri in zip(layer, each):
        tri.validate()
        if geometry is None or geometry.is_empty:
            assert len(tri) == 0
            continue
        alone = quiet(geotri.triangulate, geometry, **options)
        alone.validate()
        assert_same(tri, alone)


def test_regions_are_each_geometrys_own_and_identities_are_local():
    layer = [shapely.box(0, 0, 1, 1), shapely.box(100, 0, 102, 1)]
    first, second = geotri.triangulate_each(layer)
    for tri in (first, second):
        tri.validate()
        assert tri.region.tolist() == [0, 0]
        assert sorted(tri.source_index.tolist()) == [0, 1, 2, 3]
    assert second.points.min(axis=0).tolist() == [100.0, 0.0]
    geotri.testing.assert_covers(second, layer[1])


def test_hole_seeds_apply_to_every_geometry():
    ring = [shapely.box(0, 0, 3, 3).difference(shapely.box(1, 1, 2, 2))]
    lines = [shapely.MultiLineString([[(0, 0), (3, 0), (3, 3), (0, 3), (0, 0)],
                                      [(1, 1), (2, 1), (2, 2), (1, 2), (1, 1)]])]
    (tri,) = geotri.triangulate_each(lines, holes=[(1.5, 1.5)])
    tri.validate()
    assert tri.areas.sum() == pytest.approx(8.0)
    (tri,) = geotri.triangulate_each(ring)
    assert tri.validate().areas.sum() == pytest.approx(8.0)


def test_bad_geometry_is_named_by_its_index_in_the_batch():
    layer = [shapely.box(0, 0, 1, 1), shapely.box(0, 0, 2, 2),
             shapely.Polygon([(0, 0), (1, np.nan), (1, 1)])]
    with pytest.raises(geotri.InputError, match="feature 2"):
        geotri.triangulate_each(layer)
    with pytest.raises(geotri.InputError, match="feature 1 is a str"):
        geotri.triangulate_each([shapely.box(0, 0, 1, 1), "box"])
    with pytest.raises(geotri.InputError, match="geometries"):
        geotri.triangulate_each(np.zeros((4, 2)))
    with pytest.raises(geotri.InputError, match="feature 1: max_area: region 0 is not"):
        geotri.triangulate_each([layer[0], shapely.LineString([(0, 0), (1, 1), (2, 0)])],
                                max_area={0: 1.0})
    with pytest.raises(geotri.InputError, match="exterior"):
        geotri.triangulate_each(layer[:1], exterior="inside")


def test_missing_and_empty_geometries_warn_once_naming_them():
    with pytest.warns(geotri.GeotriWarning, match=r"feature 1, 3\)"):
        out = geotri.triangulate_each([shapely.box(0, 0, 1, 1), None, shapely.box(0, 0, 1, 1),
                                       shapely.Polygon()])
    assert [len(t.validate()) for t in out] == [2, 0, 2, 0]
    assert geotri.triangulate_each([]) == []


def test_progress_is_told_after_each_geometry():
    calls = []
    out = geotri.triangulate_each([shapely.box(0, 0, 1, 1)] * 4,
                                  progress=lambda f, m: calls.append((f, m)))
    assert [len(t.validate()) for t in out] == [2] * 4
    # (also within each geometry: tests/test_cancel_polygon.py)
    assert [(f, m) for f, m in calls if m.startswith("triangulated")] == [
        (k / 4, f"triangulated {k} of 4") for k in range(1, 5)]


def test_inputs_are_not_modified():
    layer = np.array([shapely.box(0, 0, 1, 1), shapely.box(5, 5, 6, 7)], dtype=object)
    before = shapely.to_wkb(layer)
    for tri in geotri.triangulate_each(layer, min_angle=20):
        tri.validate()
    assert (shapely.to_wkb(layer) == before).all()
