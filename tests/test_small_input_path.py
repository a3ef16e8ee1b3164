"""The one-call kernels of the small-input path of geotri.triangulate (issue #14, item 15)
give what the numpy steps they replace gave."""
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
    tri, half, count, duplicate_of, status = delaunay_sweep.delaunay_sweep_room(
        xy[:, 0].copy(), xy[:, 1].copy(), 0)
    assert status == 0
    rows_of_tri = tri[:3 * count].copy()
    vertex_of_row, first_row = delaunay_sweep.vertices_of_rows(duplicate_of, tri, 3 * count)
    want_vertex, want_first = first_row_vertices(xy)
    assert vertex_of_row.tolist() == want_vertex.tolist()
    assert first_row.tolist() == want_first.tolist()
    # The triangles now name vertices, at the same coordinates as before.
    assert (xy[first_row][tri[:3 * count]] == xy[rows_of_tri]).all()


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

