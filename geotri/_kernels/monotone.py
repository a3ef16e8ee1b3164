"""Monotone partition by a plane sweep, then stack triangulation of each piece.

Follows de Berg, Cheong, van Kreveld & Overmars, "Computational Geometry",
ch. 3 (after Lee & Preparata 1977 and Garey, Johnson, Preparata & Tarjan
1978):

1. sweep the vertices from top to bottom (``above``: larger y, ties
   smaller x -- a symbolic rotation, so no two vertices share a height);
   classify each as start, end, split, merge or regular; keep the
   left-boundary edges cut by the sweep line with their *helper* vertex;
   split and merge vertices get a diagonal to a helper.  The pieces are
   y-monotone.  Holes need nothing special (interior left of every edge);
2. the pieces are the faces of rings + diagonals (``polygon_common.faces_of``);
3. each piece is triangulated in linear time with a stack of reflex
   vertices (``triangulate_monotone``).

Exact: every left/right decision is an ``orient2d`` sign, every
above/below an exact coordinate comparison.  The sweep status is a flat
list scanned linearly (O(n s) for status size s, small on real polygons;
a balanced tree would give de Berg's O(n log n)); pieces cost O(n).
"""
import numpy as np

from .jit import kernel, noalloc
from .polygon_check import prepare_rings, to_input_numbers
from .polygon_common import faces_of, orient, ring_links

START, END, SPLIT, MERGE, REGULAR = 0, 1, 2, 3, 4


@noalloc
def below(x, y, p, q):
    """Whether p comes after q in the sweep (lower, or as high and to the right)."""
    return y[p] < y[q] or (y[p] == y[q] and x[p] > x[q])


@kernel
def sweep_order(x, y):
    """Vertex indices top to bottom (y descending, ties x ascending)."""
    by_x = np.argsort(x, kind="mergesort")
    return by_x[np.argsort(-y[by_x], kind="mergesort")]


@kernel
def vertex_kind(x, y, nxt, prv, v):
    p, q = prv[v], nxt[v]
    turn = orient(x, y, p, v, q)
    if below(x, y, p, v) and below(x, y, q, v):
        return START if turn > 0 else SPLIT
    if below(x, y, v, p) and below(x, y, v, q):
        return END if turn > 0 else MERGE
    return REGULAR


@kernel
def _ends(x, y, nxt, e):
    """(upper, lower) endpoints of edge e = (e, nxt[e])."""
    f = nxt[e]
    if below(x, y, f, e):
        return e, f
    return f, e


@kernel
def _right_of(x, y, nxt, e1, e2):
    """Whether active edge e2 lies right of active edge e1 (they do not cross)."""
    u1, l1 = _ends(x, y, nxt, e1)
    u2, l2 = _ends(x, y, nxt, e2)
    # The later upper endpoint lies within the other edge's height range.
    if below(x, y, u2, u1):
        s = orient(x, y, u1, l1, u2)
    else:
        s = -orient(x, y, u2, l2, u1)
    if s == 0:            # a shared upper endpoint: compare the lower ends
        if below(x, y, l2, l1):
            s = -orient(x, y, u2, l2, l1)
        else:
            s = orient(x, y, u1, l1, l2)
    # orient(upper, lower, p) > 0: p is east of a downward edge.
    return s > 0


@kernel
def _left_of(x, y, nxt, status, count, v):
    """The status edge directly left of v (-1 if none)."""
    best = -1
    for k in range(count):
        e = status[k]
        u, l = _ends(x, y, nxt, e)
        if orient(x, y, u, l, v) > 0:
            if best < 0 or _right_of(x, y, nxt, best, e):
                best = e
    return best


@kernel
def _remove(status, count, e):
    for k in range(count):
        if status[k] == e:
            status[k] = status[count - 1]
            return count - 1
    return count


@kernel
def sweep_diagonals(x, y, ring_start):
    """Diagonals (k, 2) splitting the polygon into y-monotone pieces."""
    nxt, prv, order, kind, helper, status, diag, state = sweep_setup(x, y, ring_start)
    sweep_steps(x, y, nxt, prv, order, kind, helper, status, diag, state, 1 << 62)
    return diag[:state[2]].copy()


@kernel
def sweep_setup(x, y, ring_start):
    """Everything :func:`sweep_steps` works on: (nxt, prv, order, kind,
    helper, status, diag, state); ``state`` = [vertices swept, status size,
    diagonals found]."""
    n = len(x)
    nxt, prv = ring_links(ring_start)
    order = sweep_order(x, y)
    kind = np.empty(n, np.int64)
    for v in range(n):
        kind[v] = vertex_kind(x, y, nxt, prv, v)
    helper = np.full(n, -1, np.int64)
    status = np.empty(n, np.int64)
    diag = np.empty((n, 2), np.int64)
    return nxt, prv, order, kind, helper, status, diag, np.zeros(3, np.int64)


@kernel
def sweep_steps(x, y, nxt, prv, order, kind, helper, status, diag, state, budget):
    """The sweep from ``state`` on, for about ``budget`` status-edge visits
    (a bounded call, so that a caller can report progress; ``state`` is
    updated).  Returns whether the sweep is done.

    On spiky polygons the status holds thousands of edges, each of them
    visited at every split, merge and regular vertex."""
    t, count, nd = state[0], state[1], state[2]
    work = 0
    while t < len(order) and work < budget:
        v = order[t]
        t += 1
        work += count + 1
        k = kind[v]
        p = prv[v]
        if k == START:
            status[count] = v
            count += 1
            helper[v] = v
        elif k == END:
            if kind[helper[p]] == MERGE:
                diag[nd, 0], diag[nd, 1] = v, helper[p]
                nd += 1
            count = _remove(status, count, p)
        elif k == SPLIT:
            e = _left_of(x, y, nxt, status, count, v)
            diag[nd, 0], diag[nd, 1] = v, helper[e]
            nd += 1
            helper[e] = v
            status[count] = v
            count += 1
            helper[v] = v
        elif k == MERGE:
            if kind[helper[p]] == MERGE:
                diag[nd, 0], diag[nd, 1] = v, helper[p]
                nd += 1
            count = _remove(status, count, p)
            e = _left_of(x, y, nxt, status, count, v)
            if kind[helper[e]] == MERGE:
                diag[nd, 0], diag[nd, 1] = v, helper[e]
                nd += 1
            helper[e] = v
        elif below(x, y, v, p):
            # Regular, walking down: the interior is on the right (east).
            if kind[helper[p]] == MERGE:
                diag[nd, 0], diag[nd, 1] = v, helper[p]
                nd += 1
            count = _remove(status, count, p)
            status[count] = v
            count += 1
            helper[v] = v
        else:
            e = _left_of(x, y, nxt, status, count, v)
            if kind[helper[e]] == MERGE:
                diag[nd, 0], diag[nd, 1] = v, helper[e]
                nd += 1
            helper[e] = v
    state[0], state[1], state[2] = t, count, nd
    return t == len(order)


# ---------------------------------------------------------------- pieces


@noalloc
def _emit(x, y, a, b, c, out, m):
    """Write triangle abc counter-clockwise at out[m]; False if degenerate."""
    s = orient(x, y, a, b, c)
    if s == 0:
        return False
    if s < 0:
        b, c = c, b
    out[m, 0], out[m, 1], out[m, 2] = a, b, c
    return True


@noalloc
def chains_top_down(x, y, face, u, side):
    """Write the face's vertices top to bottom into u[:k], their chain into
    side[:k] (0 left, 1 right)."""
    k = len(face)
    top, bot = 0, 0
    for i in range(1, k):
        if below(x, y, face[top], face[i]):
            top = i
        if below(x, y, face[i], face[bot]):
            bot = i
    # Counter-clockwise from the top walks down the left chain.
    i, j = (top + 1) % k, (top - 1) % k
    u[0], side[0] = face[top], 0
    for t in range(1, k):
        if i == bot and j == bot:
            u[t], side[t] = face[bot], 0
        elif i != bot and (j == bot or below(x, y, face[j], face[i])):
            u[t], side[t] = face[i], 0
            i = (i + 1) % k
        else:
            u[t], side[t] = face[j], 1
            j = (j - 1) % k


@noalloc
def triangulate_monotone(x, y, face, out, m, u, side, stack):
    """Triangulate a y-monotone CCW face into out[m:]; new m, or -1 if
    degenerate.  u, side, stack: work arrays of at least len(face)."""
    k = len(face)
    if k == 3:
        return m + 1 if _emit(x, y, face[0], face[1], face[2], out, m) else -1
    chains_top_down(x, y, face, u, side)
    stack[0], stack[1] = 0, 1
    top = 2
    for j in range(2, k - 1):
        if side[j] != side[stack[top - 1]]:
            # Other chain: u_j sees the whole reflex chain on the stack.
            for s in range(top - 1):
                if not _emit(x, y, u[j], u[stack[s]], u[stack[s + 1]], out, m):
                    return -1
                m += 1
            stack[0], stack[1] = j - 1, j
            top = 2
        else:
            last = stack[top - 1]
            top -= 1
            while top > 0:
                a, b = u[last], u[stack[top - 1]]
                # Left chain: b, a, u_j in boundary order; right chain reversed.
                if side[j] == 0:
                    inside = orient(x, y, b, a, u[j]) > 0
                else:
                    inside = orient(x, y, u[j], a, b) > 0
                if not inside:
                    break
                if not _emit(x, y, u[j], a, b, out, m):
                    return -1
                m += 1
                last = stack[top - 1]
                top -= 1
            stack[top] = last
            stack[top + 1] = j
            top += 2
    for s in range(top - 1):
        if not _emit(x, y, u[k - 1], u[stack[s]], u[stack[s + 1]], out, m):
            return -1
        m += 1
    return m


@kernel
def triangulate_pieces(x, y, nxt, diagonals, triangles):
    """Triangulate every face of rings + diagonals (each y-monotone) into triangles."""
    face_start, face_vertex = faces_of(x, y, nxt, diagonals)
    n = len(face_vertex)
    u = np.empty(n, np.int64)
    side = np.empty(n, np.int64)
    stack = np.empty(n, np.int64)
    m = 0
    for f in range(len(face_start) - 1):
        face = face_vertex[face_start[f]:face_start[f + 1]]
        m = triangulate_monotone(x, y, face, triangles, m, u, side, stack)
        if m < 0:
            return -1
    return m


@kernel
def triangulate(x, y, ring_start):
    """Monotone-sweep triangulation: ((m, 3) rows, ok)."""
    n = len(x)
    h = len(ring_start) - 2
    nxt, prv = ring_links(ring_start)
    diagonals = sweep_diagonals(x, y, ring_start)
    out = np.empty((n + 2 * h - 2 + n, 3), np.int64)
    m = triangulate_pieces(x, y, nxt, diagonals, out)
    if m != n + 2 * h - 2:
        return out[:0].copy(), False
    return out[:m].copy(), True


@kernel
def triangulate_rings(coords, ring_len, strip):
    """The door and the monotone triangulation in one call (the public path);
    returns what ``earclip.triangulate_rings`` does."""
    _, order, ring_start, kx, ky, code, _, _ = prepare_rings(coords, ring_len, strip)
    if code != 0:
        return code, np.empty((0, 3), np.int64), False
    tri, ok = triangulate(kx, ky, ring_start)
    return code, to_input_numbers(tri, order), ok
