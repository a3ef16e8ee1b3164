"""Seidel's randomized incremental trapezoidation, then monotone pieces.

R. Seidel, "A simple and fast incremental randomized algorithm for
computing trapezoidal decompositions and for triangulating polygons",
Computational Geometry 1 (1991) 51-64:

1. the ring edges are inserted in random order into a trapezoidal map
   with a search structure (a DAG of point nodes, "is the query before or
   after this vertex in the sweep", and segment nodes, "is the query
   segment east or west of this edge");
2. every trapezoid inside the polygon whose top or bottom vertex is a cusp
   (a merge or split vertex: it touches the trapezoid inside its top or
   bottom side, not at a corner) gets the diagonal between its two
   defining vertices; that removes every cusp, so the pieces are monotone;
3. each piece is triangulated by the linear-time stack method
   (``monotone.triangulate_pieces``).  Holes need nothing special: their
   edges are simply inserted too.

Frame: the map is the textbook one (de Berg et al., ch. 6) turned by a
quarter: the sweep order (``monotone.below``: larger y first, ties smaller
x, a symbolic rotation so no two vertices share a "height") plays the role
of x, and east plays the role of "above" (a rotation keeps orient2d's
sign: point v is east of edge s iff ``orient(first(s), last(s), v) > 0``).
Every decision is such an exact sign or an exact comparison.

Simplification (stated in docs/polygon_algorithms.md): the trapezoids
crossed by a new segment are found by one DAG query each (from the wall
point where the segment leaves the previous one) instead of neighbour
pointers, and the log* phases of the paper (re-locating the remaining
endpoints by walking the polygon) are not used: expected O(n log n) time,
O(n) expected space.  What stands in for them: each vertex remembers the
DAG node of the region just after it when it enters the map, and queries
near that vertex start there (the DAG keeps its history, so that node's
region still holds the query point).
"""
import numpy as np

from .jit import kernel, noalloc
from .monotone import below, triangulate_pieces
from .polygon_check import prepare_rings, to_input_numbers
from .polygon_common import orient, ring_links

LEAF, POINT, SEGMENT = 0, 1, 2
# Columns of a DAG node.  BEFORE / AFTER: the child for queries before /
# after a point node's vertex, or east / west of a segment node's edge.
KIND, KEY, BEFORE, AFTER = 0, 1, 2, 3


@noalloc
def _before(x, y, p, q):
    """Whether vertex p comes before q in the sweep (the map's "left of")."""
    return below(x, y, q, p)


@noalloc
def _segment_east(x, y, first, last, p, q, t):
    """Whether segment p -> q lies east of segment t over their common sweep
    range (they do not cross; they may share an endpoint)."""
    a, b = first[t], last[t]
    if a == p:
        return orient(x, y, a, b, q) > 0
    if b == q:
        return orient(x, y, a, b, p) > 0
    if _before(x, y, a, p) and _before(x, y, p, b):
        return orient(x, y, a, b, p) > 0
    if _before(x, y, a, q) and _before(x, y, q, b):
        return orient(x, y, a, b, q) > 0
    # t lies within the range of s: s is east of t iff t's end is west of s.
    return orient(x, y, p, q, a) < 0


@noalloc
def _locate(x, y, first, last, dag, p, q, ref, node):
    """The trapezoid holding the point of segment p -> q just after vertex
    ref in the sweep (ref = p, or a wall vertex the segment passes), by a
    query from DAG node ``node`` (whose region must hold that point)."""
    rx, ry = x[ref], y[ref]
    while True:
        kind, k = dag[node, KIND], dag[node, KEY]
        if kind == LEAF:
            return k
        if kind == POINT:
            after = k == ref or y[k] > ry or (y[k] == ry and x[k] < rx)
        else:
            after = not _segment_east(x, y, first, last, p, q, k)
        node = dag[node, AFTER] if after else dag[node, BEFORE]


@kernel
def _grow(dag, size):
    out = np.empty((size, 4), np.int64)
    out[:len(dag)] = dag
    return out


@kernel
def trapezoids(x, y, ring_start, order):
    """Trapezoidal map of the ring edges inserted in ``order``.

    Returns (east, west, lo, hi, first, last): trapezoid t lies between edge
    west[t] and edge east[t] (-1: unbounded), from the horizontal line
    (symbolically tilted) through vertex hi[t] down to the one through
    lo[t] (-1: unbounded).  Edge e runs from vertex e to its ring
    successor; first[e], last[e] are its ends in sweep order.
    """
    first, last, east, west, hi, lo, leaf, after_node, scratch, dag, state = \
        trapezoid_setup(x, y, ring_start)
    insert_steps(x, y, order, first, last, east, west, hi, lo, leaf, after_node, scratch,
                 dag, state, 1 << 62)
    traps = state[2]
    return (east[:traps].copy(), west[:traps].copy(), lo[:traps].copy(), hi[:traps].copy(),
            first, last)


@kernel
def trapezoid_setup(x, y, ring_start):
    """The empty map, and everything :func:`insert_steps` works on: (first,
    last, east, west, hi, lo, leaf, after_node, scratch, dag, state);
    ``state`` = [segments inserted, DAG nodes, trapezoids]."""
    n = len(x)
    nxt, _ = ring_links(ring_start)
    first = np.empty(n, np.int64)
    last = np.empty(n, np.int64)
    for e in range(n):
        if _before(x, y, e, nxt[e]):
            first[e], last[e] = e, nxt[e]
        else:
            first[e], last[e] = nxt[e], e
    cap_t = 3 * n + 4
    east = np.full(cap_t, -1, np.int64)     # the textbook's "top" segment
    west = np.full(cap_t, -1, np.int64)     # its "bottom" segment
    hi = np.full(cap_t, -1, np.int64)       # its left point
    lo = np.full(cap_t, -1, np.int64)       # its right point
    leaf = np.zeros(cap_t, np.int64)
    cap = 8 * n + 16
    dag = np.zeros((cap, 4), np.int64)      # one row per node (one cache line)
    # A node whose region holds the points just after vertex v (recorded
    # when v enters the map; the root before).  The DAG keeps its history,
    # so queries near v can start there instead of at the root: most
    # queries are near a vertex (a segment's first end, the wall vertices).
    after_node = np.zeros(n, np.int64)
    scratch = np.empty((8, cap_t), np.int64)    # the trapezoids one segment crosses
    return (first, last, east, west, hi, lo, leaf, after_node, scratch, dag,
            np.array([0, 1, 1], np.int64))


@kernel
def insert_steps(x, y, order, first, last, east, west, hi, lo, leaf, after_node, scratch,
                 dag, state, budget):
    """Insert the segments ``order[state[0]:]`` into the map until about
    ``budget`` trapezoids have been crossed (a bounded call, so that a
    caller can report progress; ``state`` is updated).  Returns the DAG,
    a new array when it had to grow."""
    crossed, c_east, c_west, c_hi = scratch[0], scratch[1], scratch[2], scratch[3]
    c_lo, c_leaf, up, down = scratch[4], scratch[5], scratch[6], scratch[7]
    done, nodes, traps = state[0], state[1], state[2]
    cap = len(dag)
    work = 0
    while done < len(order) and work < budget:
        s = order[done]
        done += 1
        p, q = first[s], last[s]
        # 1. the trapezoids crossed by s, in sweep order
        k = 0
        d = _locate(x, y, first, last, dag, p, q, p, after_node[p])
        while True:
            crossed[k] = d
            c_east[k], c_west[k], c_hi[k], c_lo[k] = east[d], west[d], hi[d], lo[d]
            c_leaf[k] = leaf[d]
            k += 1
            r = lo[d]
            if r < 0 or r == q or _before(x, y, q, r):
                break
            d = _locate(x, y, first, last, dag, p, q, r, after_node[r])
        if nodes + 3 * k + 8 > cap:
            cap = 2 * cap + 3 * k + 8
            dag = _grow(dag, cap)
        # 2. new trapezoids: the old ids are reused, at most 3 fresh ones
        # pieces east of s (merged while the wall vertex lies west of s)
        # and west of s (merged while it lies east)
        pieces = 0
        cur_e = -1
        cur_w = -1
        for i in range(k):
            w = c_hi[i]
            if i == 0 or orient(x, y, p, q, w) > 0:
                if i > 0:
                    lo[cur_e] = w
                cur_e = crossed[pieces] if pieces < k else traps
                if pieces >= k:
                    traps += 1
                pieces += 1
                east[cur_e], west[cur_e], hi[cur_e] = c_east[i], s, (p if i == 0 else w)
            up[i] = cur_e
            if i == 0 or orient(x, y, p, q, w) < 0:
                if i > 0:
                    lo[cur_w] = w
                cur_w = crossed[pieces] if pieces < k else traps
                if pieces >= k:
                    traps += 1
                pieces += 1
                east[cur_w], west[cur_w], hi[cur_w] = s, c_west[i], (p if i == 0 else w)
            down[i] = cur_w
        lo[cur_e] = q
        lo[cur_w] = q
        tA = -1
        if c_hi[0] != p:
            tA = traps
            traps += 1
            east[tA], west[tA], hi[tA], lo[tA] = c_east[0], c_west[0], c_hi[0], p
        tB = -1
        if c_lo[k - 1] != q:
            tB = traps
            traps += 1
            east[tB], west[tB], hi[tB], lo[tB] = c_east[k - 1], c_west[k - 1], q, c_lo[k - 1]
        # 3. leaves for the new trapezoids
        for i in range(k):
            for t in (up[i], down[i]):
                if i == 0 or (t != up[i - 1] and t != down[i - 1]):
                    dag[nodes, KIND], dag[nodes, KEY] = LEAF, t
                    leaf[t] = nodes
                    nodes += 1
        for t in (tA, tB):
            if t >= 0:
                dag[nodes, KIND], dag[nodes, KEY] = LEAF, t
                leaf[t] = nodes
                nodes += 1
        if tB >= 0:
            after_node[q] = leaf[tB]
        # 4. the old leaves become inner nodes (their parents keep pointing here)
        for i in range(k):
            node = c_leaf[i]
            seg = node
            if i == 0 and tA >= 0:
                dag[node, KIND], dag[node, KEY], dag[node, BEFORE] = POINT, p, leaf[tA]
                dag[node, AFTER] = nodes
                after_node[p] = nodes
                seg = nodes
                nodes += 1
            if i == k - 1 and tB >= 0:
                dag[seg, KIND], dag[seg, KEY], dag[seg, AFTER] = POINT, q, leaf[tB]
                dag[seg, BEFORE] = nodes
                seg = nodes
                nodes += 1
            dag[seg, KIND], dag[seg, KEY] = SEGMENT, s
            dag[seg, BEFORE], dag[seg, AFTER] = leaf[up[i]], leaf[down[i]]
        work += k + 1
    state[0], state[1], state[2] = done, nodes, traps
    return dag


@noalloc
def _corner(first, last, e, w, v):
    """Whether vertex v is an end of edge e or edge w."""
    return first[e] == v or last[e] == v or first[w] == v or last[w] == v


@kernel
def diagonals(x, y, ring_start, order):
    """Diagonals splitting the polygon into monotone pieces (step 2): one
    across each inside trapezoid whose top or bottom vertex is a cusp (lies
    inside the trapezoid's top or bottom side, not at a corner: a merge or a
    split vertex)."""
    east, west, lo, hi, first, last = trapezoids(x, y, ring_start, order)
    return cusp_diagonals(east, west, lo, hi, first, last)


@kernel
def cusp_diagonals(east, west, lo, hi, first, last):
    """The diagonals of :func:`diagonals`, from the map (what
    :func:`trapezoids` returns)."""
    diag = np.empty((len(east), 2), np.int64)
    nd = 0
    for t in range(len(east)):
        e, w = east[t], west[t]
        # Inside: the interior is on the left of edge v -> nxt(v), which for
        # an edge walked in sweep order (first = v) is its east side.
        if w < 0 or e < 0 or first[w] != w:
            continue
        a, b = hi[t], lo[t]
        if _corner(first, last, e, w, a) and _corner(first, last, e, w, b):
            continue
        diag[nd, 0], diag[nd, 1] = a, b
        nd += 1
    return diag[:nd].copy()


@kernel
def triangulate(x, y, ring_start, order):
    """Seidel triangulation: ((m, 3) rows, ok); ``order`` the edge insertion order."""
    n = len(x)
    h = len(ring_start) - 2
    nxt, _ = ring_links(ring_start)
    diag = diagonals(x, y, ring_start, order)
    out = np.empty((2 * n + 2 * h, 3), np.int64)
    m = triangulate_pieces(x, y, nxt, diag, out)
    if m != n + 2 * h - 2:
        return out[:0].copy(), False
    return out[:m].copy(), True


@noalloc
def _xorshift(state):
    """Next state of Marsaglia's xorshift32 (states 1 .. 2**32 - 1; plain
    int64 arithmetic, so it also runs uncompiled without overflow)."""
    state ^= (state << 13) & 0xFFFFFFFF
    state ^= state >> 17
    state ^= (state << 5) & 0xFFFFFFFF
    return state


@kernel
def random_order(n, seed):
    """A random permutation of 0..n-1 (Fisher-Yates) from ``seed`` in
    1 .. 2**32 - 1."""
    order = np.arange(n)
    state = seed
    for i in range(n - 1, 0, -1):
        state = _xorshift(state)
        j = state % (i + 1)
        order[i], order[j] = order[j], order[i]
    return order


@kernel
def triangulate_rings(coords, ring_len, strip, seed):
    """The door and the Seidel triangulation (edges inserted in the order
    ``random_order(n, seed)``) in one call; returns what
    ``earclip.triangulate_rings`` does."""
    _, order, ring_start, kx, ky, code, _, _ = prepare_rings(coords, ring_len, strip)
    if code != 0:
        return code, np.empty((0, 3), np.int64), False
    tri, ok = triangulate(kx, ky, ring_start, random_order(len(kx), seed))
    return code, to_input_numbers(tri, order), ok
