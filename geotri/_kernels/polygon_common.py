"""Exact building blocks shared by the polygon-triangulation kernels.

Conventions (all kernels in ``earclip``, ``monotone``, ``seidel``, ``mwt``,
``greedy``, ``diagonal``, ``graham``, ``fan``): vertices are ``x``, ``y``
float64 arrays; rings are consecutive runs described by ``ring_start``
(r + 1 offsets), the outer ring counter-clockwise and holes clockwise, so
the interior is always on the left of ``v -> nxt[v]``.  Every decision is an
exact ``orient2d`` sign or an exact coordinate comparison; no tolerances.

Assumed: the rings are simple, pairwise disjoint and have no repeated
vertex (the public module checks this before any kernel runs).
"""
import numpy as np

from .jit import kernel, noalloc
from .predicates import orient2d


@kernel
def ring_links(ring_start):
    """``nxt``, ``prv`` arrays of the cyclic rings described by ``ring_start``."""
    n = ring_start[-1]
    nxt = np.empty(n, np.int64)
    prv = np.empty(n, np.int64)
    for r in range(len(ring_start) - 1):
        a, b = ring_start[r], ring_start[r + 1]
        for v in range(a, b):
            nxt[v] = v + 1 if v + 1 < b else a
            prv[v] = v - 1 if v > a else b - 1
    return nxt, prv


@noalloc
def orient(x, y, a, b, c):
    """Exact orientation of vertices a, b, c (> 0 counter-clockwise)."""
    return orient2d(x[a], y[a], x[b], y[b], x[c], y[c])


@kernel
def in_cone(x, y, p, v, q, w):
    """Whether w lies strictly inside the interior wedge at v (prev p, next q).

    The interior is on the left of p -> v -> q.  Convex vertex: both open
    left half-planes; reflex: the complement of the closed exterior wedge
    (the intersection of the two closed right half-planes); flat: the open
    left half-plane of p -> q.
    """
    turn = orient(x, y, p, v, q)
    left_in = orient(x, y, p, v, w)
    left_out = orient(x, y, v, q, w)
    if turn > 0:
        return left_in > 0 and left_out > 0
    if turn < 0:
        return not (left_in <= 0 and left_out <= 0)
    return left_in > 0


@kernel
def _between(a, b, c):
    """Whether c lies in the closed interval spanned by a and b."""
    return min(a, b) <= c <= max(a, b)


@kernel
def segments_touch(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether the closed segments ab and cd share at least one point (exact)."""
    if max(ax, bx) < min(cx, dx) or max(cx, dx) < min(ax, bx):
        return False
    if max(ay, by) < min(cy, dy) or max(cy, dy) < min(ay, by):
        return False
    o1 = orient2d(ax, ay, bx, by, cx, cy)
    o2 = orient2d(ax, ay, bx, by, dx, dy)
    if (o1 > 0 and o2 > 0) or (o1 < 0 and o2 < 0):
        return False
    o3 = orient2d(cx, cy, dx, dy, ax, ay)
    o4 = orient2d(cx, cy, dx, dy, bx, by)
    if (o3 > 0 and o4 > 0) or (o3 < 0 and o4 < 0):
        return False
    if o1 == 0 and o2 == 0:
        # Collinear: the bounding boxes overlap on both axes, and for
        # collinear segments that means they overlap.
        return True
    return True


@kernel
def segments_cross_inside(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether ab and cd share a point that is not a common endpoint.

    For candidate edges that may share endpoints (greedy): sharing only an
    endpoint is compatible, anything else (a proper crossing, an endpoint on
    the other's interior, a collinear overlap) is a conflict.
    """
    shared_a = (ax == cx and ay == cy) or (ax == dx and ay == dy)
    shared_b = (bx == cx and by == cy) or (bx == dx and by == dy)
    if not (shared_a or shared_b):
        return segments_touch(ax, ay, bx, by, cx, cy, dx, dy)
    if shared_a and shared_b:
        return True                     # the same segment
    # One shared endpoint s: a conflict only if the two are collinear and
    # point the same way from s (then one lies along the other).
    if shared_a:
        sx, sy, ux, uy = ax, ay, bx, by
    else:
        sx, sy, ux, uy = bx, by, ax, ay
    if cx == sx and cy == sy:
        wx, wy = dx, dy
    else:
        wx, wy = cx, cy
    if orient2d(sx, sy, ux, uy, wx, wy) != 0:
        return False
    same_x = (ux - sx > 0) == (wx - sx > 0) and (ux - sx < 0) == (wx - sx < 0)
    same_y = (uy - sy > 0) == (wy - sy > 0) and (uy - sy < 0) == (wy - sy < 0)
    return same_x and same_y


@kernel
def diagonal_is_valid(x, y, nxt, prv, i, j):
    """Whether segment ij is a diagonal: strictly interior except its ends.

    Open cones at both ends, and no ring edge not incident to i or j touches
    the closed segment (edges incident to i or j can only lie along ij if a
    neighbour lies on it, which the cone test excludes).  O(n).
    """
    if i == j or nxt[i] == j or prv[i] == j:
        return False
    if not in_cone(x, y, prv[i], i, nxt[i], j) or not in_cone(x, y, prv[j], j, nxt[j], i):
        return False
    return not edge_touches_segment(x, y, nxt, i, j)


@kernel
def edge_touches_segment(x, y, nxt, i, j):
    """Whether some ring edge not incident to i or j touches segment ij."""
    ax, ay, bx, by = x[i], y[i], x[j], y[j]
    lox, hix = min(ax, bx), max(ax, bx)
    loy, hiy = min(ay, by), max(ay, by)
    for k in range(len(x)):
        m = nxt[k]
        if k == i or k == j or m == i or m == j:
            continue
        if max(x[k], x[m]) < lox or min(x[k], x[m]) > hix:
            continue
        if max(y[k], y[m]) < loy or min(y[k], y[m]) > hiy:
            continue
        if segments_touch(ax, ay, bx, by, x[k], y[k], x[m], y[m]):
            return True
    return False


@kernel
def diagonal_matrix(x, y, nxt, prv):
    """(n, n) bool matrix of valid diagonals; O(n^3) worst, bbox-filtered."""
    n = len(x)
    valid = np.zeros((n, n), np.bool_)
    diagonal_rows(x, y, nxt, prv, valid, 0, n)
    return valid


@kernel
def diagonal_rows(x, y, nxt, prv, valid, row_from, row_to):
    """Rows ``row_from .. row_to - 1`` of ``diagonal_matrix`` (and their
    mirror entries), into ``valid``: O(n^2) work per row at most, so a
    caller can report progress between bands of rows."""
    n = len(x)
    for i in range(row_from, min(row_to, n)):
        for j in range(i + 1, n):
            if diagonal_is_valid(x, y, nxt, prv, i, j):
                valid[i, j] = True
                valid[j, i] = True


# ---------------------------------------------------------------- faces


@kernel
def _angle_half(x, y, v, w):
    """0 for directions v->w in [0, pi), 1 for [pi, 2 pi) (exact)."""
    if y[w] > y[v] or (y[w] == y[v] and x[w] > x[v]):
        return 0
    return 1


@kernel
def _angle_before(x, y, v, a, b):
    """Whether direction v->a comes before v->b counter-clockwise from +x."""
    ha, hb = _angle_half(x, y, v, a), _angle_half(x, y, v, b)
    if ha != hb:
        return ha < hb
    return orient(x, y, v, a, b) > 0


@kernel
def sorted_adjacency(x, y, edges):
    """CSR adjacency (start, nbr) of undirected edges (k, 2), each vertex's
    neighbours sorted counter-clockwise (insertion sort: degrees are small)."""
    n = len(x)
    deg = np.zeros(n, np.int64)
    for d in range(len(edges)):
        deg[edges[d, 0]] += 1
        deg[edges[d, 1]] += 1
    start = np.zeros(n + 1, np.int64)
    for v in range(n):
        start[v + 1] = start[v] + deg[v]
    fill = start[:-1].copy()
    nbr = np.empty(start[-1], np.int64)
    for d in range(len(edges)):
        a, b = edges[d, 0], edges[d, 1]
        nbr[fill[a]] = b
        fill[a] += 1
        nbr[fill[b]] = a
        fill[b] += 1
    for v in range(n):
        for k in range(start[v] + 1, start[v + 1]):
            w = nbr[k]
            m = k - 1
            while m >= start[v] and _angle_before(x, y, v, w, nbr[m]):
                nbr[m + 1] = nbr[m]
                m -= 1
            nbr[m + 1] = w
    return start, nbr


@kernel
def trace_faces(start, nbr, used):
    """Faces of a plane graph as CSR cycles, skipping half-edges already used.

    Half-edge u->v is followed by v->w with w the first neighbour of v
    clockwise after u: this walks the face on the left of u->v, so bounded
    faces come out counter-clockwise.
    """
    n = len(start) - 1
    face_start = np.empty(len(nbr) + 1, np.int64)
    face_vertex = np.empty(len(nbr), np.int64)
    face_start[0] = 0
    faces, size = 0, 0
    for v in range(n):
        for k in range(start[v], start[v + 1]):
            if used[k]:
                continue
            u, e = v, k
            while not used[e]:
                used[e] = True
                face_vertex[size] = u
                size += 1
                w = nbr[e]
                p = start[w]
                while nbr[p] != u:
                    p += 1
                p = p - 1 if p > start[w] else start[w + 1] - 1
                u, e = w, p
            faces += 1
            face_start[faces] = size
    return face_start[:faces + 1].copy(), face_vertex[:size].copy()


@kernel
def faces_of(x, y, nxt, diagonals):
    """The interior faces of rings + non-crossing diagonals, as CSR cycles.

    Returns (face_start, face_vertex): face f is the counter-clockwise cycle
    face_vertex[face_start[f]:face_start[f + 1]].  The reversed ring edges
    (exterior side) are marked used before tracing.
    """
    n = len(x)
    edges = np.empty((n + len(diagonals), 2), np.int64)
    for v in range(n):
        edges[v, 0], edges[v, 1] = v, nxt[v]
    edges[n:] = diagonals
    start, nbr = sorted_adjacency(x, y, edges)
    used = np.zeros(len(nbr), np.bool_)
    for v in range(n):
        for k in range(start[v], start[v + 1]):
            if nxt[nbr[k]] == v:
                used[k] = True
    return trace_faces(start, nbr, used)


@kernel
def bounded_triangles(x, y, edges):
    """The triangles of a triangulated plane graph: its counter-clockwise
    3-cycle faces (the unbounded face is traced clockwise and left out)."""
    start, nbr = sorted_adjacency(x, y, edges)
    face_start, face_vertex = trace_faces(start, nbr, np.zeros(len(nbr), np.bool_))
    out = np.empty((len(face_start), 3), np.int64)
    m = 0
    for f in range(len(face_start) - 1):
        if face_start[f + 1] - face_start[f] != 3:
            continue
        a, b, c = face_vertex[face_start[f]:face_start[f] + 3]
        if orient(x, y, a, b, c) > 0:
            out[m, 0], out[m, 1], out[m, 2] = a, b, c
            m += 1
    return out[:m].copy()
