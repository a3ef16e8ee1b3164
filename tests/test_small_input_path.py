"""The one-call kernels of the small-input path of geotri.triangulate (issue #14, item 15)
give what the numpy steps they replace gave."""
import math
import warnings

import numpy as np
import pytest
import shapely

import geotri
from geotri import constrained
from geotri._kernels import delaunay_sweep, parity


def first_row_vertices(xy):
    """Reference: each distinct row a vertex, numbered in order of its first row."""
    _, first, inverse = np.unique(xy, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    number = np.empty(len(first), np.int64)
    number[order] = np.arange(len(first))
    return number[inverse.ravel()], np.sort(first)


@pytest.mark.parametrize("seed", range(5))
def test_duplicate_rows_become_vertices_named_by_their_first_row(seed):
    rng = np.random.default_rng(seed)
    xy = rng.integers(0, 6, size=(60, 2)).astype(float)        # many duplicates
    tri, half, count, vertex_of_row, first_row, status = delaunay_sweep.delaunay_sweep_room(
        xy[:, 0].copy(), xy[:, 1].copy(), 0)
    assert status == 0
    want_vertex, want_first = first_row_vertices(xy)
    assert vertex_of_row.tolist() == want_vertex.tolist()
    assert first_row.tolist() == want_first.tolist()
    # The triangles name vertices: every distinct point is a corner once.
    assert np.array_equal(np.unique(tri[:3 * count]), np.arange(len(first_row)))


def overlapping_squares(n, seed):
    rng = np.random.default_rng(seed)
    corners = rng.integers(0, 10, size=(n, 2))
    sizes = rng.integers(2, 6, size=n)
    return [shapely.box(x, y, x + s, y + s) for (x, y), s in zip(corners, sizes)]


@pytest.mark.parametrize("n", [3, constrained.FEW_PARTS, constrained.FEW_PARTS + 5])
def test_region_is_the_first_polygon_holding_the_triangle(n):
    """Without the tree of part bounds (few parts) and with it, each triangle's
    region is the lowest-index input polygon containing its centroid."""
    squares = overlapping_squares(n, seed=n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", geotri.GeotriWarning)
        tri = geotri.triangulate(squares, exterior="keep").validate()
    centroids = tri.points[tri.triangles].mean(axis=1)
    for t, (cx, cy) in enumerate(centroids):
        point = shapely.Point(cx, cy)
        holders = [i for i, s in enumerate(squares) if s.contains(point)]
        assert tri.region[t] == (holders[0] if holders else -1), t


def test_ring_segments_grouped_by_part_in_input_order():
    segments = np.array([[0, 1], [1, 2], [5, 6], [2, 0], [3, 4]], np.int64)
    part = np.array([1, 1, -1, 1, 0], np.int64)
    x = np.arange(7, dtype=float)
    y = 10 * x
    vertex_of_row = np.array([0, 1, 2, 3, 4, 5, 6], np.int64)
    start, x1, y1, x2, y2 = parity.ring_segments(segments, part, 2, x, y, vertex_of_row)
    assert start.tolist() == [0, 1, 4]
    assert x1.tolist() == [3, 0, 1, 2] and x2.tolist() == [4, 1, 2, 0]
    assert y1.tolist() == [30, 0, 10, 20]



# --- one kernel call for the whole triangulation (geotri._kernels.cdt_whole) -------------

FIELDS = ("points", "triangles", "halfedges", "source_index", "vertex_of_input", "region",
          "edge_segment", "segments", "constrained")


def general_driver(source, segments=None, holes=None, exterior="auto"):
    """The general driver's result, with its warnings (the oracle of the one-call path)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pslg = geotri._pslg.from_input(source, segments)
        tri = constrained._constrained(pslg, geotri._pslg.as_seeds(holes), exterior, 0.0, None)
    return tri, [str(w.message) for w in caught]


def one_call(source, segments=None, holes=None, exterior="auto"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tri = constrained._in_one_call(source, segments, holes, exterior)
    return tri, [str(w.message) for w in caught]


def assert_same(a, b):
    for field in FIELDS:
        x, y = getattr(a, field), getattr(b, field)
        assert x.shape == y.shape and np.array_equal(x, y), field
    assert (a.z is None) == (b.z is None)
    if a.z is not None:
        assert np.array_equal(a.z, b.z, equal_nan=True)
    assert a.clipped == b.clipped
    a.validate()
    b.validate()


def grid(n):
    """Cocircular everywhere: the Delaunay triangulation is not unique, so the
    sweep's tie order decides, and both drivers must break ties alike."""
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    return np.column_stack([x.ravel(), y.ravel()])


def crossing_lines():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 100, size=(40, 2))
    return xy, rng.integers(0, 40, size=(25, 2))


SQUARE_WITH_HOLE = shapely.Polygon([(0, 0), (6, 0), (8, 3), (6, 6), (0, 6), (-2, 3)],
                                   [[(2, 2), (2, 4), (4, 4), (4, 2)]])
HOLE_TOUCHING_SHELL = shapely.Polygon([(0, 0), (10, 0), (10, 10), (0, 10)],
                                      [[(0, 5), (3, 3), (3, 7)]])
POLYGON_Z = shapely.Polygon([(0, 0, 1), (9, 0, 2), (9, 9, 3), (0, 9, 4)],
                            [[(3, 3, 9), (3, 6, 9), (6, 6, 9), (6, 3, 9)]])
BOW_TIE = shapely.Polygon([(0, 0), (10, 10), (10, 0), (0, 10)])
OVERLAPPING_PARTS = shapely.MultiPolygon([SQUARE_WITH_HOLE, shapely.box(3, 3, 12, 5),
                                          shapely.box(20, 0, 22, 2)])

ONE_CALL_CASES = {
    "polygon with a hole": (SQUARE_WITH_HOLE, None, None),
    "hole touching the shell": (HOLE_TOUCHING_SHELL, None, None),
    "polygon with z": (POLYGON_Z, None, None),
    "bow-tie (warns)": (BOW_TIE, None, None),
    "polygon and a seed on an edge": (SQUARE_WITH_HOLE, None, np.array([[3.0, 2.0]])),
    "multipolygon, overlapping parts": (OVERLAPPING_PARTS, None, None),
    "grid of points": (grid(12), np.zeros((0, 2), np.int64), None),
    "grid with a square ring": (grid(9), np.array([[10, 16], [16, 70], [70, 64], [64, 10]]),
                                np.array([[4.0, 4.0]])),
    "crossing segments": (*crossing_lines(), None),
    "duplicate rows": (np.array([[0.0, 0], [4, 0], [4, 4], [0, 4], [4, 0], [2, 2]]),
                       np.array([[0, 4], [4, 2], [2, 3], [3, 0]]), None),
}


@pytest.mark.parametrize("exterior", ["auto", "keep", "remove"])
@pytest.mark.parametrize("case", ONE_CALL_CASES)
def test_one_call_gives_the_general_drivers_triangulation(case, exterior):
    source, segments, holes = ONE_CALL_CASES[case]
    fast, fast_warnings = one_call(source, segments, holes, exterior)
    assert fast is not None, "the one-call path declined"
    slow, slow_warnings = general_driver(source, segments, holes, exterior)
    assert_same(fast, slow)
    assert fast_warnings == slow_warnings
    if case.startswith("bow-tie"):
        assert any("intersect themselves" in w for w in fast_warnings)


FALLBACK_CASES = {
    "zero-length segment": (np.array([[0.0, 0], [1, 0], [1, 0], [0, 1]]), np.array([[1, 2]])),
    "not finite": (np.array([[0.0, 0], [1, 0], [np.nan, 1]]), np.zeros((0, 2), np.int64)),
    "collinear": (np.array([[0.0, 0], [1, 1], [2, 2]]), np.array([[0, 2]])),
    "huge": (np.array([[0.0, 0], [1e300, 0], [0, 1e300]]), np.zeros((0, 2), np.int64)),
    "index out of range": (np.array([[0.0, 0], [1, 0], [0, 1]]), np.array([[0, 3]])),
    "unsigned index that wraps": (np.array([[0.0, 0], [1, 0], [0, 1]]),
                                  np.array([[0, 2 ** 63 + 1]], np.uint64)),
    "z in arrays": (np.array([[0.0, 0, 1], [1, 0, 2], [0, 1, 3]]), np.zeros((0, 2), np.int64)),
    "list input": ([[0.0, 0], [1, 0], [0, 1]], [[0, 1]]),
    "empty polygon": (shapely.Polygon(), None),
    "multipolygon of many parts": (shapely.MultiPolygon(
        [shapely.box(3 * i, 0, 3 * i + 2, 2) for i in range(constrained.FEW_PARTS + 1)]), None),
    "collection": (shapely.GeometryCollection([shapely.box(0, 0, 1, 1)]), None),
}


@pytest.mark.parametrize("case", FALLBACK_CASES)
def test_one_call_leaves_the_unusual_to_the_general_driver(case):
    """What needs a message, a warning or the general door is declined (None),
    so that triangulate says what the general driver says."""
    source, segments = FALLBACK_CASES[case]
    assert one_call(source, segments)[0] is None


def test_each_geometry_in_one_call_as_alone():
    """triangulate_each takes the one-call path per geometry (and the general
    one for many parts) and gives what triangulate gives for each alone."""
    many_parts = shapely.MultiPolygon([shapely.box(3 * i, 0, 3 * i + 2, 2)
                                       for i in range(constrained.FEW_PARTS + 2)])
    geoms = [SQUARE_WITH_HOLE, POLYGON_Z, many_parts, HOLE_TOUCHING_SHELL, OVERLAPPING_PARTS,
             shapely.LineString([(0, 0), (5, 5), (5, 0)])]
    for geom, tri in zip(geoms, geotri.triangulate_each(geoms)):
        alone = geotri.triangulate(geom, progress=lambda *a: None)   # the general driver
        assert_same(tri, alone)
        assert len(tri) > 0
        if geom.area > 0 and geom.is_valid:
            area = shapely.area(shapely.polygons(tri.points[tri.triangles])).sum()
            assert math.isclose(area, geom.area, rel_tol=1e-12)


def test_each_names_a_self_intersecting_geometry_by_its_index():
    """The one-call path of triangulate_each names geometry i as "feature i"."""
    with pytest.warns(geotri.GeotriWarning, match=r"intersect themselves .* in feature 1;"):
        tris = geotri.triangulate_each([SQUARE_WITH_HOLE, BOW_TIE])
    for tri in tris:
        tri.validate()
