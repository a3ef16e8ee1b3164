"""Tests of ``geotri.testing``: the checkers users call in their own tests."""
import numpy as np
import pytest
import shapely

import geotri
from geotri import testing as gt


def hand_made(points, triangles):
    """A Triangulation from raw arrays (no twins: only its triangles matter here)."""
    tri = np.asarray(triangles, np.int64).ravel()
    return geotri.Triangulation(np.asarray(points, float), tri, np.full(tri.size, -1, np.int64))


SQUARE = shapely.box(0, 0, 1, 1)


def test_valid_triangulation_passes_everything():
    ring = shapely.box(0, 0, 3, 3).difference(shapely.box(1, 1, 2, 2))
    tri = geotri.triangulate(ring)
    gt.assert_valid(tri)
    gt.assert_covers(tri, ring)
    assert gt.deviation(tri, ring) == 0.0
    c = gt.coverage(tri, ring)
    assert c["area"] == 8.0 and c["covered"] == pytest.approx(8.0)
    assert c["missing"] == c["outside"] == c["overlap"] == 0.0


def test_assert_valid_raises_assertion_error():
    tri = geotri.triangulate(SQUARE)
    tri._tri[[0, 1]] = tri._tri[[1, 0]]          # flip a triangle
    with pytest.raises(AssertionError, match="invalid triangulation"):
        gt.assert_valid(tri)


def test_deviation_misses_an_overlap_that_cancels_a_gap():
    # Both triangles have area 1/2, so the areas sum to the square's area:
    # deviation 0.  But they overlap in (0,0)-(1,0)-(.5,.5) and leave the
    # gap (0,1)-(.5,.5)-(1,1) uncovered, both of area 1/4.
    tri = hand_made([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 1, 3]])
    assert gt.deviation(tri, SQUARE) == 0.0
    c = gt.coverage(tri, SQUARE)
    assert c["missing"] == pytest.approx(0.25)
    assert c["overlap"] == pytest.approx(0.25)
    with pytest.raises(AssertionError, match="not covered"):
        gt.assert_covers(tri, SQUARE)


def test_assert_covers_catches_pure_overlap():
    # Same union as the square, but one triangle counted twice.
    tri = hand_made([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 2, 3], [0, 1, 2]])
    assert gt.deviation(tri, SQUARE) == pytest.approx(0.5)
    with pytest.raises(AssertionError, match="deviation"):
        gt.assert_covers(tri, SQUARE)
    assert gt.coverage(tri, SQUARE)["overlap"] == pytest.approx(0.5)


def test_assert_covers_catches_gap_and_outside():
    tri = hand_made([[0, 0], [1, 0], [1, 1]], [[0, 1, 2]])
    with pytest.raises(AssertionError, match="deviation"):
        gt.assert_covers(tri, SQUARE)
    shifted = hand_made([[0, 0], [1, 0], [1, 1], [0, 1], [-0.5, 0.5]],
                        [[0, 1, 2], [0, 2, 3], [4, 0, 3]])
    c = gt.coverage(shifted, shapely.box(-0.5, 0, 1, 1))
    assert c["missing"] == pytest.approx(0.25)
    assert c["outside"] == 0.0


def test_coverage_of_several_polygons():
    polys = [shapely.box(0, 0, 1, 1), shapely.box(1, 0, 2, 1)]
    tri = geotri.triangulate(polys)
    gt.assert_covers(tri, polys)
    assert gt.coverage(tri, polys)["area"] == 2.0


def test_empty_triangulation():
    tri = hand_made([[0, 0]], np.zeros((0, 3), np.int64))
    assert gt.deviation(tri, shapely.Polygon()) == 0.0
    assert gt.deviation(tri, SQUARE) == 1.0
