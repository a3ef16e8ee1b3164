"""Invariant checks of a triangulation, reported as (code, index).

The codes are turned into messages by ``geotri.triangulation``.
"""
import numpy as np
from numba import njit

from .halfedge import next_edge
from .predicates import incircle, incircle_sos, orient2d

OK = 0
BAD_VERTEX_INDEX = 1
BAD_TWIN = 2
NOT_CCW = 3
NOT_DELAUNAY = 4
HULL_BRANCHES = 5
HULL_NOT_ONE_CYCLE = 6
HULL_NOT_CONVEX = 7
UNUSED_VERTEX = 8
EULER = 9
FIXED_MISMATCH = 10
TIE_AGAINST_RULE = 11


@njit(cache=True)
def check_topology(tri, half, fixed, n):
    """Vertex indices in range, twins consistent and symmetric in flags."""
    ne = tri.size
    for e in range(ne):
        if tri[e] < 0 or tri[e] >= n:
            return BAD_VERTEX_INDEX, e
    for e in range(ne):
        h = half[e]
        if h == -1:
            continue
        if h < 0 or h >= ne or h == e or half[h] != e:
            return BAD_TWIN, e
        if tri[h] != tri[next_edge(e)] or tri[next_edge(h)] != tri[e]:
            return BAD_TWIN, e
        if fixed[h] != fixed[e]:
            return FIXED_MISMATCH, e
    return OK, -1


@njit(cache=True)
def check_orientation(x, y, tri):
    for t in range(tri.size // 3):
        a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        if orient2d(x[a], y[a], x[b], y[b], x[c], y[c]) <= 0:
            return NOT_CCW, t
    return OK, -1


@njit(cache=True)
def check_locally_delaunay(x, y, tri, half, fixed, segment):
    """Every unconstrained interior edge passes the kernels' incircle test.

    That is ``incircle_sos``: an edge of a cocircular quadrilateral must be
    the diagonal that geotri's tie rule chooses (``TIE_AGAINST_RULE``
    otherwise), so only the unique triangulation of the kernels passes.
    Exempt: an edge from a vertex p where one input segment continues on
    both sides (``segment``: the input segment of each constrained
    half-edge).  Its flip would be the segment itself; p, a Steiner point
    rounded a few ulps off the segment, is only not on it by rounding.
    """
    for e in range(tri.size):
        h = half[e]
        if h < e or fixed[e]:
            continue
        t = e - e % 3
        a, b, c = tri[t], tri[t + 1], tri[t + 2]
        d = tri[next_edge(next_edge(h))]
        if incircle_sos(x[a], y[a], x[b], y[b], x[c], y[c], x[d], y[d]) > 0 \
                and not splits_one_segment(half, fixed, segment, e):
            if incircle(x[a], y[a], x[b], y[b], x[c], y[c], x[d], y[d]) == 0:
                return TIE_AGAINST_RULE, e
            return NOT_DELAUNAY, e
    return OK, -1


@njit(cache=True)
def splits_one_segment(half, fixed, segment, e):
    """Whether an end of edge e has the same segment on both of e's sides."""
    h = half[e]
    before_e, after_e = e + 2 if e % 3 == 0 else e - 1, e - 2 if e % 3 == 2 else e + 1
    before_h, after_h = h + 2 if h % 3 == 0 else h - 1, h - 2 if h % 3 == 2 else h + 1
    # At the start of e: the edge into it in e's triangle and out of it in h's.
    for f, g in ((before_e, after_h), (after_e, before_h)):
        if fixed[f] and fixed[g] and segment[f] >= 0 and segment[f] == segment[g]:
            return True
    return False


@njit(cache=True)
def check_hull(x, y, tri, half, n, convex):
    """The hull edges form one closed cycle (convex if asked).

    Returns (code, index, number of hull edges).
    """
    out = np.full(n, -1, np.int64)
    h = 0
    for e in range(tri.size):
        if half[e] == -1:
            v = tri[e]
            if out[v] >= 0:
                return HULL_BRANCHES, v, h
            out[v] = e
            h += 1
    if h == 0:
        return (HULL_NOT_ONE_CYCLE, -1, 0) if tri.size > 0 else (OK, -1, 0)
    e = -1
    for v in range(n):
        if out[v] >= 0:
            e = out[v]
            break
    start = e
    for i in range(h):
        w = tri[next_edge(e)]
        f = out[w]
        if f < 0:
            return HULL_NOT_ONE_CYCLE, w, h
        if convex:
            u, v, z = tri[e], w, tri[next_edge(f)]
            if orient2d(x[u], y[u], x[v], y[v], x[z], y[z]) < 0:
                return HULL_NOT_CONVEX, v, h
        e = f
        if e == start and i != h - 1:
            return HULL_NOT_ONE_CYCLE, tri[e], h
    if e != start:
        return HULL_NOT_ONE_CYCLE, tri[e], h
    return OK, -1, h


@njit(cache=True)
def find_unused_vertex(tri, n):
    used = np.zeros(n, np.bool_)
    for e in range(tri.size):
        used[tri[e]] = True
    for v in range(n):
        if not used[v]:
            return v
    return -1
