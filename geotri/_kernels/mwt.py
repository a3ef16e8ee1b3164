"""Optimal triangulations of a simple polygon by dynamic programming.

Klincsek, "Minimal triangulations of polygonal domains" (Annals of
Discrete Mathematics 9, 1980): for vertices i < k < j (counter-clockwise),
the best triangulation of the sub-polygon i..j closed by the diagonal ij
is the best over apexes k of triangle (i, k, j) plus the best
triangulations of i..k and k..j.  Only valid diagonals (``valid[i, j]``,
exact, see ``polygon_common.diagonal_matrix``) close sub-polygons, so every
triangle is inside the polygon.  O(n^3) time, O(n^2) space; ``fill_gaps``
does it a band of gaps j - i at a time, so a caller can report progress.

Objectives (decomposable, so the DP is exact for them):

* 0 ``weight``: minimise the total length of the diagonals (the ring edges
  are in every triangulation);
* 1 ``max_min_angle``: maximise the smallest angle (bottleneck: min);
* 2 ``min_max_angle``: minimise the largest angle (bottleneck: max).

Ties keep the smallest apex k, so results are deterministic.  Lengths and
angles are floating point (the objective values, not the validity, are
rounded).
"""
import math

import numpy as np

from .jit import kernel
from .polygon_common import orient

WEIGHT, MAX_MIN_ANGLE, MIN_MAX_ANGLE = 0, 1, 2


@kernel
def angle_at(x, y, a, b, c):
    """Interior angle at b of triangle abc, in radians."""
    ux, uy = x[a] - x[b], y[a] - y[b]
    vx, vy = x[c] - x[b], y[c] - y[b]
    return abs(math.atan2(ux * vy - uy * vx, ux * vx + uy * vy))


@kernel
def triangle_angles(x, y, a, b, c):
    """(smallest, largest) angle of triangle abc."""
    p = angle_at(x, y, c, a, b)
    q = angle_at(x, y, a, b, c)
    r = math.pi - p - q
    return min(p, q, r), max(p, q, r)


@kernel
def _combine(objective, left, right, x, y, i, k, j):
    if objective == WEIGHT:
        return left + right
    lo, hi = triangle_angles(x, y, i, k, j)
    if objective == MAX_MIN_ANGLE:
        return min(left, right, lo)
    return max(left, right, hi)


@kernel
def _better(objective, a, b):
    """Whether value a is strictly better than b."""
    if objective == MAX_MIN_ANGLE:
        return a > b
    return a < b


@kernel
def new_tables(n, objective):
    """The DP tables value[i, j] and apex[i, j] (-1: no triangulation yet),
    with the ring edges (gap 1) filled in."""
    value = np.zeros((n, n))
    apex = np.full((n, n), -1, np.int64)
    empty = math.inf if objective == MAX_MIN_ANGLE else 0.0
    for i in range(n - 1):
        value[i, i + 1] = empty
    return value, apex


@kernel
def fill_gaps(x, y, valid, objective, value, apex, gap_from, gap_to):
    """Fill the tables for the sub-polygons i..j with ``gap_from <= j - i <
    gap_to`` (the smaller gaps must be done): a bounded share of the
    O(n^3) work, so the caller can report progress between calls."""
    n = len(x)
    worst = -math.inf if objective == MAX_MIN_ANGLE else math.inf
    for gap in range(gap_from, min(gap_to, n)):
        for i in range(n - gap):
            j = i + gap
            if not (valid[i, j] or (i == 0 and j == n - 1)):
                continue
            best, best_k = worst, -1
            for k in range(i + 1, j):
                if k > i + 1 and apex[i, k] < 0:
                    continue
                if j > k + 1 and apex[k, j] < 0:
                    continue
                if orient(x, y, i, k, j) <= 0:
                    continue
                v = _combine(objective, value[i, k], value[k, j], x, y, i, k, j)
                if best_k < 0 or _better(objective, v, best):
                    best, best_k = v, k
            if best_k < 0:
                continue
            if objective == WEIGHT and valid[i, j]:
                best += math.hypot(x[j] - x[i], y[j] - y[i])
            value[i, j] = best
            apex[i, j] = best_k


@kernel
def optimal_split(x, y, valid, objective):
    """The DP tables: value[i, j] and apex[i, j] (-1: no triangulation)."""
    n = len(x)
    value, apex = new_tables(n, objective)
    fill_gaps(x, y, valid, objective, value, apex, 2, n)
    return value, apex


@kernel
def triangles_of(apex, n):
    """Triangles (n - 2, 3) of the DP solution, by an explicit stack."""
    out = np.empty((n - 2, 3), np.int64)
    stack = np.empty((n, 2), np.int64)
    stack[0, 0], stack[0, 1] = 0, n - 1
    top, m = 1, 0
    while top > 0:
        top -= 1
        i, j = stack[top, 0], stack[top, 1]
        k = apex[i, j]
        out[m, 0], out[m, 1], out[m, 2] = i, k, j
        m += 1
        if k > i + 1:
            stack[top, 0], stack[top, 1] = i, k
            top += 1
        if j > k + 1:
            stack[top, 0], stack[top, 1] = k, j
            top += 1
    return out


@kernel
def optimal(x, y, valid, objective):
    """((n - 2, 3) triangles, objective value, ok)."""
    n = len(x)
    value, apex = optimal_split(x, y, valid, objective)
    return solution(value, apex, n)


@kernel
def solution(value, apex, n):
    """((n - 2, 3) triangles, objective value, ok) of filled tables."""
    if apex[0, n - 1] < 0:
        return np.empty((0, 3), np.int64), 0.0, False
    return triangles_of(apex, n), value[0, n - 1], True
