"""Constraint insertion: from a Delaunay to a constrained Delaunay triangulation.

Each segment a-b is inserted by walking from a towards b through the
triangles it crosses, removing them, and filling the two pseudo-polygons on
either side of a-b with Anglada's algorithm ("An improved incremental
algorithm for constructing restricted Delaunay triangulations", Computers &
Graphics 21, 1997): the chain vertex whose circle through the base edge
holds no other chain vertex is the apex, recursively (by ``incircle_sos``,
so cocircular chain vertices are decided by the tie rule of the sweep).  The
new triangles are constrained Delaunay as made, so no flips follow.

Messy input is resolved as it is met, never dropped:

- the segment passes exactly through a vertex v: it is inserted as a-v and
  v-b (this also merges collinear overlapping segments, which end up
  sharing edges);
- the segment crosses an already inserted constraint u-w: the crossing
  point is computed once and inserted by point location, so the mesh stays
  valid whatever the rounding did to it; u-w loses its flag, and both
  constraints are queued again as pieces through the new (or coincident
  existing) vertex.

``fixed[e]`` holds 1 + the id of the constraint along half-edge e (0: none).
The queue holds (a, b, id) rows still to insert; the last row goes first.
"""
import math

import numpy as np

from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .mesh import (INSIDE, LINK_LATER, ON_EDGE, ON_VERTEX, OUTSIDE, insert_in_triangle,
                   insert_vertex, locate, place, restore_delaunay, split_edge)
from .predicates import incircle_sos, orient2d

# Results of the start search around a and of the walk.
EDGE, ALONG, WEDGE, FAIL = 0, 1, 2, 3
DONE, THROUGH_VERTEX, CROSSING = 0, 1, 2
# Results of insert_constraints (LOST: the walk left the mesh, a bug).
FINISHED, NEED_ROOM, BUDGET_SPENT, CROSSING_OUTSIDE, LOST = 0, 1, 2, 3, 4
QUEUE_FULL = 5  # internal: the queue must grow first
SNAP = 1e-12    # crossings this close to a vertex, relative to the extent, use it

# Rows of the work array: removed triangles, then per side the chain
# vertices and the twin / flag of each boundary edge; the flip stack;
# vertices left inside the cavity; the chain position of each vertex.
(SLOTS, LEFT_V, LEFT_TWIN, LEFT_FLAG, RIGHT_V, RIGHT_TWIN, RIGHT_FLAG, FLIPS,
 INTERIOR, POSITION, FLOOD) = range(11)
IS_INTERIOR = -2  # POSITION of a vertex set aside to be inserted again
KEPT_V, KEPT_TWIN, KEPT_FLAG = 0, 1, 2


@kernel
def vertex_edges(tri, n_vertices):
    """For every vertex, one half-edge starting at it (-1 if none)."""
    vert_edge = np.full(n_vertices, -1, np.int64)
    for e in range(tri.size):
        vert_edge[tri[e]] = e
    return vert_edge


@kernel
def spatial_order(x, y, segments):
    """An insertion order of the segments along a Z-order (Morton) curve.

    Input order (random roads, say) makes every insertion a cache miss;
    in curve order consecutive segments mostly lie in nearby parts of the
    mesh.  A stable counting sort by the curve cell of each midpoint, on a
    grid of about one cell per four segments: O(k), and segments in one
    cell keep their input order (a ring stays a ring).  Input that is
    mostly in chain order already (rings, lines: consecutive segments
    close together) is kept as it is.  Any order gives the same
    triangulation.
    """
    k = segments.shape[0]
    order = np.arange(k)
    if k < 64 or chained(x, y, segments):
        return order
    bits = 1
    while bits < 15 and 4 ** (bits + 1) * 4 <= k:
        bits += 1
    mx = np.empty(k)
    my = np.empty(k)
    for i in range(k):
        mx[i] = x[segments[i, 0]] + x[segments[i, 1]]
        my[i] = y[segments[i, 0]] + y[segments[i, 1]]
    cell = np.empty(k, np.int64)
    side = 2 ** bits
    x0, y0 = mx.min(), my.min()
    sx = side / max(mx.max() - x0, 1e-300)
    sy = side / max(my.max() - y0, 1e-300)
    for i in range(k):
        cx = min(int((mx[i] - x0) * sx), side - 1)
        cy = min(int((my[i] - y0) * sy), side - 1)
        cell[i] = interleave(cx, cy, bits)
    start = np.zeros(side * side + 1, np.int64)
    for i in range(k):
        start[cell[i] + 1] += 1
    for c in range(side * side):
        start[c + 1] += start[c]
    for i in range(k):
        order[start[cell[i]]] = i
        start[cell[i]] += 1
    return order


@kernel
def initial_queue(segments, segment_ids, order):
    """The queue of (a, b, id) rows, ``order[0]`` last (it is popped first),
    with room for the pieces that crossings add."""
    k = segments.shape[0]
    queue = np.empty((max(2 * k, 16), 3), np.int64)
    for i in range(k):
        s = order[k - 1 - i]
        queue[i, 0] = segments[s, 0]
        queue[i, 1] = segments[s, 1]
        queue[i, 2] = segment_ids[s]
    return queue


@noalloc
def chained(x, y, segments):
    """Whether at least 3/4 of consecutive segments are near each other
    (their midpoints closer than the sum of their lengths, in L1)."""
    close = 0
    for i in range(1, segments.shape[0]):
        a, b = segments[i - 1, 0], segments[i - 1, 1]
        c, d = segments[i, 0], segments[i, 1]
        gap = (abs(x[a] + x[b] - x[c] - x[d]) + abs(y[a] + y[b] - y[c] - y[d])) * 0.5
        reach = (abs(x[a] - x[b]) + abs(y[a] - y[b]) + abs(x[c] - x[d])
                 + abs(y[c] - y[d]))
        if gap <= reach:
            close += 1
    return 4 * close >= 3 * (segments.shape[0] - 1)


@noalloc
def interleave(cx, cy, bits):
    """The Morton index of cell (cx, cy): bits of cx and cy alternating."""
    key = 0
    for b in range(bits):
        key |= ((cx >> b) & 1) << (2 * b)
        key |= ((cy >> b) & 1) << (2 * b + 1)
    return key


@kernel
def new_state(x0, y0, tri0, half0, count, room):
    """The arrays of a constraint insertion into the Delaunay triangulation
    ``tri0[:3 * count]`` of the points ``(x0, y0)``, with room for ``room``
    created vertices: ``(x, y, tri, half, fixed, hull_tri, vert_edge,
    created)`` as ``insert_constraints`` takes them (``tri0`` and ``half0``
    are used as they are when they have the room), and the extent of the
    points (the larger of their x and y spans)."""
    n = x0.size
    cap_v = n + room
    cap_t = 2 * cap_v
    m3 = 3 * count
    x, y = np.zeros(cap_v), np.zeros(cap_v)
    x[:n] = x0
    y[:n] = y0
    tri, half = tri0, half0
    if tri0.size < 3 * cap_t:
        tri = np.empty(3 * cap_t, np.int64)
        tri[:m3] = tri0[:m3]
    if half0.size < 3 * cap_t:
        half = np.empty(3 * cap_t, np.int64)
        half[:m3] = half0[:m3]
    fixed = np.zeros(3 * cap_t, np.int64)
    hull_tri = np.full(cap_v, -1, np.int64)
    vert_edge = np.full(cap_v, -1, np.int64)
    for e in range(m3):
        vert_edge[tri[e]] = e
    created = np.full((room, 2), -1, np.int64)
    extent = 0.0
    if n:
        extent = max(x0.max() - x0.min(), y0.max() - y0.min())
    return x, y, tri, half, fixed, hull_tri, vert_edge, created, extent


@kernel
def start_insertion(x0, y0, tri0, half0, count, room, segments, segment_ids):
    """``new_state``, ``new_workspace`` and the ``initial_queue`` in
    ``spatial_order`` in one call (for a small input, each call into
    compiled code costs more than its work).  Returns the nine results of
    ``new_state``, then the queue and the three workspace arrays."""
    x, y, tri, half, fixed, hull_tri, vert_edge, created, extent = new_state(
        x0, y0, tri0, half0, count, room)
    queue = initial_queue(segments, segment_ids, spatial_order(x, y, segments))
    work, sub, mark = new_workspace(x.size, 2 * (x0.size + room))
    return (x, y, tri, half, fixed, hull_tri, vert_edge, created, extent, queue,
            work, sub, mark)


@kernel
def new_workspace(vertex_room, triangle_room):
    """Scratch arrays for insert_constraints: (work, sub, mark)."""
    work = np.empty((11, 2 * vertex_room + 16), np.int64)
    work[POSITION, :] = -1
    return work, np.empty((vertex_room + 16, 3), np.int64), np.zeros(triangle_room, np.int64)


@kernel
def insert_constraints(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                       queue, qn, created, n_input, budget, work, sub, mark, stamp, snap2):
    """Insert queued constraints until the queue is empty or ``budget`` is spent.

    ``nv`` and ``count`` (1-element arrays) hold the vertices and triangles
    in use; the arrays have room beyond them.  ``work``, ``sub`` and
    ``mark`` come from ``new_workspace`` for the same room; ``stamp`` (1
    element) numbers the segments inserted so far, to mark cavities.  A
    crossing within sqrt(snap2) of a vertex uses that vertex.
    Returns (queue, status): the queue may have been grown; status
    NEED_ROOM asks the caller for larger arrays before calling again.
    """
    done = 0
    while True:
        # One segment queues at most 4 pieces plus one per cavity edge.
        if qn[0] + x.size + 16 > queue.shape[0]:
            queue = np.concatenate((queue, np.empty((queue.shape[0] + x.size + 16, 3),
                                                    np.int64)))
        status, done = insert_queued(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                                     queue, qn, created, n_input, budget, done, work, sub,
                                     mark, stamp, snap2)
        if status != QUEUE_FULL:
            return queue, status


@noalloc
def insert_queued(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                  queue, qn, created, n_input, budget, done, work, sub, mark, stamp, snap2):
    """The loop of ``insert_constraints``; returns (status, segments done).

    Apart from the kernel that may grow the queue: numba counts references
    to every array argument of every call made from a function that may
    allocate, which cost more than finding most segments in the mesh.
    """
    while qn[0] > 0:
        if done >= budget:
            return BUDGET_SPENT, done
        if nv[0] >= x.size or 3 * (count[0] + 2) > tri.size:
            return NEED_ROOM, done
        if qn[0] + x.size + 16 > queue.shape[0]:
            return QUEUE_FULL, done
        qn[0] -= 1
        a, b, cid = queue[qn[0], 0], queue[qn[0], 1], queue[qn[0], 2]
        done += 1
        stamp[0] += 1
        if a == b or is_edge_already(tri, half, fixed, count, vert_edge, a, b, cid):
            continue
        status = insert_segment(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                                queue, qn, created, n_input, a, b, cid, work, sub,
                                mark, stamp[0], snap2)
        if status != FINISHED:
            return status, done
    return FINISHED, done


@noalloc
def is_edge_already(tri, half, fixed, count, vert_edge, a, b, cid):
    """If a-b is an edge (found by topology from a's recorded half-edge),
    flag it and return True.  Most segments of real data (dense polygon
    rings) are Delaunay edges already; checked here, before the call of
    insert_segment, whose many array arguments are copied on every call."""
    e = vert_edge[a]
    if e < 0 or e >= 3 * count[0] or tri[e] != a:
        return False
    f = edge_around(tri, half, e, b)
    if f < 0:
        return False
    mark_fixed(half, fixed, f, cid)
    return True


@noalloc
def insert_segment(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                   queue, qn, created, n_input, a, b, cid, work, sub, mark, stamp, snap2):
    e = edge_from_vertex(x, y, tri, half, count, vert_edge, a)
    if e < 0:
        return LOST
    # Most segments of real data (dense polygon rings) are Delaunay edges
    # already: find those by topology alone, before any orientation test.
    f = edge_around(tri, half, e, b)
    if f >= 0:
        mark_fixed(half, fixed, f, cid)
        return FINISHED
    kind, e = start_wedge(x, y, tri, half, a, b, e)
    if kind == FAIL:
        return LOST
    if kind == EDGE or kind == ALONG:
        mark_fixed(half, fixed, e, cid)
        v = tri[e] if tri[e] != a else tri[next_edge(e)]
        if v != b:
            push(queue, qn, v, b, cid)
        return FINISHED
    status, info, ns, nl, nr = walk_cavity(x, y, tri, half, fixed, a, b, e, work)
    for i in range(ns):
        mark[work[SLOTS, i]] = stamp
    if status == LOST:
        return LOST
    if status == CROSSING:
        # A vertex exactly on a-b splits it first: once split at a rounded
        # crossing, the rest of a-b no longer runs exactly through it.
        v = first_vertex_on(x, y, tri, half, a, b, e)
        if v >= 0:
            push(queue, qn, v, b, cid)
            push(queue, qn, a, v, cid)
            return FINISHED
        return split_at_crossing(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                                 queue, qn, created, n_input, a, b, cid, info, work, snap2)
    c = info  # the far end of the cavity: b, or a vertex on the segment
    ni = 0
    nl, ni, ns = drop_loops(tri, half, fixed, work, sub, mark, stamp, LEFT_V, LEFT_TWIN,
                            LEFT_FLAG, nl, a, c, ni, ns, queue, qn)
    nr, ni, ns = drop_loops(tri, half, fixed, work, sub, mark, stamp, RIGHT_V, RIGHT_TWIN,
                            RIGHT_FLAG, nr, a, c, ni, ns, queue, qn)
    for i in range(ni):
        work[POSITION, work[INTERIOR, i]] = -1
    used = fill_cavity(x, y, tri, half, fixed, hull_tri, vert_edge, a, c, cid, work, sub,
                       nl, nr)
    for i in range(ni):
        if insert_vertex(x, y, tri, half, fixed, hull_tri, count, work[INTERIOR, i],
                         work[SLOTS, 0], work[FLIPS]) != -1:
            return LOST
    # The re-inserted vertices made as many triangles at the end as the
    # cavity left unused: move them into those slots.
    for i in range(used, ns):
        count[0] -= 1
        move_triangle(tri, half, fixed, hull_tri, count[0], work[SLOTS, i])
    if c != b:
        push(queue, qn, c, b, cid)
    return FINISHED


@noalloc
def drop_loops(tri, half, fixed, work, kept, mark, stamp, row_v, row_twin, row_flag,
               nchain, a, c, ni, ns, queue, qn):
    """Cut the loops out of one side of a cavity.

    A straight segment can pass on both sides of a vertex's star, or around
    triangles it does not cross, so a chain can come back to a vertex v
    (l1, v, w, .., v, l2).  The part enclosed by such a loop joins the
    cavity: its triangles are freed (appended to SLOTS), its vertices other
    than v are set aside (INTERIOR) to be inserted again once the cavity is
    filled, and constraints along its edges are queued again.  Returns the
    new chain length, interior count and slot count.
    """
    n = 0  # rows of ``kept``: (vertex, twin, flag) of the edge back to the previous one
    for j in range(nchain + 1):
        v = work[row_v, j] if j < nchain else c
        p = work[POSITION, v] if j < nchain else -1
        if p < 0:
            kept[n, KEPT_V], kept[n, KEPT_TWIN], kept[n, KEPT_FLAG] = (
                v, work[row_twin, j], work[row_flag, j])
            if j < nchain:
                work[POSITION, v] = n
            n += 1
            continue
        # The loop back to row p: its edges, and all it encloses, go.
        ni, ns = swallow(tri, half, fixed, work, mark, stamp, v, work[row_twin, j],
                         work[row_flag, j], kept[n - 1, KEPT_V], ni, ns, queue, qn)
        while n - 1 > p:
            n -= 1
            u = kept[n, KEPT_V]
            ni, ns = swallow(tri, half, fixed, work, mark, stamp, u, kept[n, KEPT_TWIN],
                             kept[n, KEPT_FLAG], kept[n - 1, KEPT_V], ni, ns, queue, qn)
            work[POSITION, u] = -1
            ni = set_aside(work, u, ni)
    for i in range(n - 1):
        work[POSITION, kept[i, KEPT_V]] = -1
    for i in range(n):
        if i < n - 1:
            work[row_v, i] = kept[i, KEPT_V]
        work[row_twin, i] = kept[i, KEPT_TWIN]
        work[row_flag, i] = kept[i, KEPT_FLAG]
    return n - 1, ni, ns


@noalloc
def set_aside(work, v, ni):
    """Put v on the INTERIOR list unless it is on a chain or listed already."""
    if work[POSITION, v] == -1:
        work[POSITION, v] = IS_INTERIOR
        work[INTERIOR, ni] = v
        ni += 1
    return ni


@noalloc
def swallow(tri, half, fixed, work, mark, stamp, u, twin, flag, w, ni, ns, queue, qn):
    """Loop edge u-w leaves the cavity side: requeue its constraint and free
    whatever lies beyond it (a region enclosed by the loop)."""
    requeue(queue, qn, u, w, flag)
    if twin < 0 or mark[twin // 3] == stamp:
        return ni, ns
    top = 0
    work[FLOOD, top] = twin // 3
    mark[twin // 3] = stamp
    top = 1
    while top > 0:
        top -= 1
        t = work[FLOOD, top]
        work[SLOTS, ns] = t
        ns += 1
        for k in range(3):
            e = 3 * t + k
            if fixed[e] and (half[e] > e or half[e] < 0):
                requeue(queue, qn, tri[e], tri[next_edge(e)], fixed[e])
            ni = set_aside(work, tri[e], ni)
            h = half[e]
            if h >= 0 and mark[h // 3] != stamp:
                mark[h // 3] = stamp
                work[FLOOD, top] = h // 3
                top += 1
    return ni, ns


@noalloc
def requeue(queue, qn, u, v, flag):
    """Queue again a constraint edge u-v that a cavity swallowed."""
    if flag != 0:
        push(queue, qn, u, v, flag - 1)


@noalloc
def push(queue, qn, a, b, cid):
    queue[qn[0], 0] = a
    queue[qn[0], 1] = b
    queue[qn[0], 2] = cid
    qn[0] += 1


@noalloc
def mark_fixed(half, fixed, e, cid):
    """Flag edge e (and its twin) as a constraint; of overlapping segments
    the lowest id names it (whatever the insertion order)."""
    if fixed[e] == 0 or cid + 1 < fixed[e]:
        fixed[e] = cid + 1
        if half[e] >= 0:
            fixed[half[e]] = cid + 1


@noalloc
def edge_from_vertex(x, y, tri, half, count, vert_edge, v):
    """A half-edge starting at v; repairs a stale entry of vert_edge by a walk."""
    e = vert_edge[v]
    if 0 <= e < 3 * count[0] and tri[e] == v:
        return e
    kind, e = locate(x, y, tri, half, count, x[v], y[v], max(e, 0) // 3 % max(count[0], 1))
    if kind != ON_VERTEX:
        return -1
    vert_edge[v] = e
    return e


@noalloc
def ahead(x, y, a, b, v):
    """Whether v, collinear with a-b, lies on the side of a towards b."""
    return (x[v] - x[a]) * (x[b] - x[a]) + (y[v] - y[a]) * (y[b] - y[a]) > 0


@noalloc
def classify_wedge(x, y, tri, a, b, e):
    """How segment a-b leaves a through triangle (a, u, w) of half-edge e = a->u."""
    u = tri[next_edge(e)]
    w = tri[prev_edge(e)]
    if u == b:
        return EDGE, e
    if w == b:
        return EDGE, prev_edge(e)
    ou = orient2d(x[a], y[a], x[b], y[b], x[u], y[u])
    if ou == 0 and ahead(x, y, a, b, u):
        return ALONG, e
    ow = orient2d(x[a], y[a], x[b], y[b], x[w], y[w])
    if ow == 0 and ahead(x, y, a, b, w):
        return ALONG, prev_edge(e)
    if ou < 0 < ow:
        return WEDGE, e
    return -1, -1


@noalloc
def start_wedge(x, y, tri, half, a, b, e0):
    """Turn around a (counter-clockwise, then clockwise from the hull) to find
    the triangle or edge through which a-b leaves a."""
    e = e0
    while True:
        kind, f = classify_wedge(x, y, tri, a, b, e)
        if kind >= 0:
            return kind, f
        e = half[prev_edge(e)]
        if e == e0:
            return FAIL, -1
        if e < 0:
            break
    e = e0
    while half[e] >= 0:
        e = next_edge(half[e])
        if e == e0:
            break
        kind, f = classify_wedge(x, y, tri, a, b, e)
        if kind >= 0:
            return kind, f
    return FAIL, -1


@noalloc
def walk_cavity(x, y, tri, half, fixed, a, b, e, work):
    """Collect the triangles a-b crosses, from the wedge of e = a->u.

    Each crossed edge runs from its vertex right of a->b to its vertex left
    of it.  Returns (status, info, slots, left, right): DONE or
    THROUGH_VERTEX with info = the far end c of the cavity (b, or a vertex
    on the segment), or CROSSING with info = the constrained edge crossed.
    """
    ns, nl, nr = 1, 1, 1
    work[SLOTS, 0] = e // 3
    record(work, RIGHT_V, RIGHT_TWIN, RIGHT_FLAG, 0, tri[next_edge(e)], half, fixed, e)
    record(work, LEFT_V, LEFT_TWIN, LEFT_FLAG, 0, tri[prev_edge(e)], half, fixed, prev_edge(e))
    f = next_edge(e)
    while True:
        if fixed[f]:
            return CROSSING, f, ns, nl, nr
        g = half[f]
        if g < 0:
            return LOST, f, ns, nl, nr
        work[SLOTS, ns] = g // 3
        ns += 1
        v = tri[prev_edge(g)]
        side = 0 if v == b else orient2d(x[a], y[a], x[b], y[b], x[v], y[v])
        if side == 0:
            record(work, RIGHT_V, RIGHT_TWIN, RIGHT_FLAG, nr, v, half, fixed, next_edge(g))
            record(work, LEFT_V, LEFT_TWIN, LEFT_FLAG, nl, v, half, fixed, prev_edge(g))
            return (DONE if v == b else THROUGH_VERTEX), v, ns, nl, nr
        if side > 0:
            record(work, LEFT_V, LEFT_TWIN, LEFT_FLAG, nl, v, half, fixed, prev_edge(g))
            nl += 1
            f = next_edge(g)
        else:
            record(work, RIGHT_V, RIGHT_TWIN, RIGHT_FLAG, nr, v, half, fixed, next_edge(g))
            nr += 1
            f = prev_edge(g)


@noalloc
def first_vertex_on(x, y, tri, half, a, b, e):
    """The first vertex strictly inside segment a-b, walking from the wedge
    of e = a->u through constraints too; -1 if there is none."""
    f = next_edge(e)
    while True:
        g = half[f]
        if g < 0:
            return -1
        v = tri[prev_edge(g)]
        if v == b:
            return -1
        side = orient2d(x[a], y[a], x[b], y[b], x[v], y[v])
        if side == 0:
            return v
        f = next_edge(g) if side > 0 else prev_edge(g)


@noalloc
def record(work, row_v, row_twin, row_flag, i, v, half, fixed, e):
    """Note chain vertex i and the outside twin and flag of boundary edge e."""
    work[row_v, i] = v
    work[row_twin, i] = half[e]
    work[row_flag, i] = fixed[e]


@noalloc
def fill_cavity(x, y, tri, half, fixed, hull_tri, vert_edge, a, c, cid, work, sub, nl, nr):
    """Triangulate both sides of the new constraint a-c in the freed slots.

    Left side: polygon a, c, l[nl-1] .. l[0]; its boundary edge j runs
    V[j+1] -> V[j] for V = (a, l[0], .., l[nl-1], c), which is the order the
    walk recorded them in.  Right side: V = (c, r[nr-1], .., r[0], a), the
    recorded order reversed.
    """
    used = 0
    lbase, used = fill_side(x, y, tri, half, fixed, hull_tri, work, sub, used,
                            a, c, LEFT_V, LEFT_TWIN, LEFT_FLAG, nl, False)
    rbase, used = fill_side(x, y, tri, half, fixed, hull_tri, work, sub, used,
                            c, a, RIGHT_V, RIGHT_TWIN, RIGHT_FLAG, nr, True)
    half[lbase] = rbase
    half[rbase] = lbase
    fixed[lbase] = cid + 1
    fixed[rbase] = cid + 1
    vert_edge[a] = lbase
    vert_edge[c] = rbase
    return used


@noalloc
def move_triangle(tri, half, fixed, hull_tri, src, dst):
    """Move triangle src into the free slot dst, keeping every link."""
    for k in range(3):
        e, f = 3 * src + k, 3 * dst + k
        twin = half[e]
        place(tri, half, fixed, hull_tri, f, tri[e], twin, fixed[e])


@noalloc
def chain_vertex(work, row, s, t, nchain, reverse, j):
    """V[j] of a side: s, the chain (reversed for the right side), t."""
    if j == 0:
        return s
    if j == nchain + 1:
        return t
    return work[row, nchain - j] if reverse else work[row, j - 1]


@noalloc
def fill_side(x, y, tri, half, fixed, hull_tri, work, sub, used,
              s, t, row_v, row_twin, row_flag, nchain, reverse):
    """Anglada's pseudo-polygon triangulation of one side; returns (slot of
    the base edge s->t, slots used so far)."""
    last = nchain + 1
    sub[0, 0], sub[0, 1], sub[0, 2] = 0, last, -1
    top = 1
    base = -1
    while top > 0:
        top -= 1
        i, j, parent = sub[top, 0], sub[top, 1], sub[top, 2]
        vi = chain_vertex(work, row_v, s, t, nchain, reverse, i)
        vj = chain_vertex(work, row_v, s, t, nchain, reverse, j)
        k = i + 1
        vk = chain_vertex(work, row_v, s, t, nchain, reverse, k)
        for m in range(i + 2, j):
            vm = chain_vertex(work, row_v, s, t, nchain, reverse, m)
            if incircle_sos(x[vi], y[vi], x[vj], y[vj], x[vk], y[vk], x[vm], y[vm]) > 0:
                k, vk = m, vm
        e = 3 * work[SLOTS, used]
        used += 1
        if parent < 0:
            base = e
            place(tri, half, fixed, hull_tri, e, vi, LINK_LATER, 0)
        else:
            place(tri, half, fixed, hull_tri, e, vi, parent, 0)
        # Edge vj -> vk: boundary edge k (V[k+1] -> V[k]) when k = j - 1.
        if k == j - 1:
            b = boundary_index(nchain, reverse, k)
            place(tri, half, fixed, hull_tri, e + 1, vj, work[row_twin, b], work[row_flag, b])
        else:
            place(tri, half, fixed, hull_tri, e + 1, vj, LINK_LATER, 0)
            sub[top, 0], sub[top, 1], sub[top, 2] = k, j, e + 1
            top += 1
        # Edge vk -> vi: boundary edge i when k = i + 1.
        if k == i + 1:
            b = boundary_index(nchain, reverse, i)
            place(tri, half, fixed, hull_tri, e + 2, vk, work[row_twin, b], work[row_flag, b])
        else:
            place(tri, half, fixed, hull_tri, e + 2, vk, LINK_LATER, 0)
            sub[top, 0], sub[top, 1], sub[top, 2] = i, k, e + 2
            top += 1
    return base, used


@noalloc
def boundary_index(nchain, reverse, j):
    """Where boundary edge j of a side (V[j+1] -> V[j]) was recorded."""
    return nchain - j if reverse else j


@noalloc
def split_at_crossing(x, y, nv, tri, half, fixed, hull_tri, count, vert_edge,
                      queue, qn, created, n_input, a, b, cid, f, work, snap2):
    """a-b crosses constraint u-w (half-edge f): meet at one vertex q.

    q is inserted while u-w is still a constraint, so the mesh stays a
    constrained Delaunay triangulation; then u-w (if it still exists: q may
    have split it exactly) loses its flag and is made Delaunay by flips,
    and all four pieces through q are queued.
    """
    u, w = tri[f], tri[next_edge(f)]
    other = fixed[f] - 1
    px, py = intersection(x, y, a, b, u, w)
    q = nv[0]
    x[q], y[q] = px, py
    kind, index = locate(x, y, tri, half, count, px, py, f // 3)
    if kind == OUTSIDE:
        # Both segments pass within rounding of the hull there: nudge the
        # point a hair towards the inside of the triangle of f.
        kind, index, px, py = nudge_inside(x, y, tri, half, count, f, px, py)
        x[q], y[q] = px, py
    near = vertex_near(x, y, tri, half, kind, index, px, py, snap2)
    if near >= 0:
        status = near  # on, or within rounding of, an existing vertex
    elif kind == INSIDE:
        status = -1
        insert_in_triangle(x, y, tri, half, fixed, hull_tri, count, index, q, work[FLIPS])
    elif kind == ON_EDGE:
        status = -1
        split_edge(x, y, tri, half, fixed, hull_tri, count, index, q, work[FLIPS])
    else:
        return CROSSING_OUTSIDE
    if status >= 0:
        q = status
    else:
        nv[0] += 1
        created[q - n_input, 0] = cid
        created[q - n_input, 1] = other
        vert_edge[q] = 3 * (count[0] - 1)  # a hint near q; repaired when used
    e = find_edge(x, y, tri, half, count, vert_edge, u, w)
    if e >= 0:
        fixed[e] = 0
        if half[e] >= 0:
            fixed[half[e]] = 0
        if not restore_delaunay(x, y, tri, half, fixed, hull_tri, e, work[FLIPS]):
            return LOST
    for s, t, i in ((u, q, other), (q, w, other), (q, b, cid), (a, q, cid)):
        if s != t:
            push(queue, qn, s, t, i)
    return FINISHED


@noalloc
def nudge_inside(x, y, tri, half, count, f, px, py):
    """Move p towards the centroid of f's triangle by growing fractions
    (2^-40 .. 2^-16 of the way) until it lies in the mesh."""
    t = 3 * (f // 3)
    cx = (x[tri[t]] + x[tri[t + 1]] + x[tri[t + 2]]) / 3.0
    cy = (y[tri[t]] + y[tri[t + 1]] + y[tri[t + 2]]) / 3.0
    kind, index = OUTSIDE, -1
    for k in range(40, 14, -4):
        s = math.ldexp(1.0, -k)
        qx, qy = px + s * (cx - px), py + s * (cy - py)
        kind, index = locate(x, y, tri, half, count, qx, qy, f // 3)
        if kind != OUTSIDE:
            return kind, index, qx, qy
    return kind, index, px, py


@noalloc
def vertex_near(x, y, tri, half, kind, index, px, py, snap2):
    """A vertex of the triangle (or edge) where p lies, closer to p than
    sqrt(snap2); -1 if none.

    Several constraints crossing at one point meet pairwise at points a few
    ulps apart; snapping to the first one found stops an endless cascade of
    ever smaller crossings.
    """
    if kind == ON_VERTEX:
        return tri[index]
    if kind == INSIDE:
        e = 3 * index
    else:
        e = index - index % 3
    best, best_d = -1, snap2
    for k in range(3):
        v = tri[e + k]
        d = (x[v] - px) ** 2 + (y[v] - py) ** 2
        if d <= best_d:
            best, best_d = v, d
    if kind == ON_EDGE and half[index] >= 0:
        v = tri[prev_edge(half[index])]
        d = (x[v] - px) ** 2 + (y[v] - py) ** 2
        if d <= best_d:
            best = v
    return best


@noalloc
def find_edge(x, y, tri, half, count, vert_edge, u, w):
    """A half-edge between u and w (either direction), or -1."""
    e0 = edge_from_vertex(x, y, tri, half, count, vert_edge, u)
    if e0 < 0:
        return -1
    return edge_around(tri, half, e0, w)


@noalloc
def edge_around(tri, half, e0, w):
    """A half-edge between u = tri[e0] and w (either direction), or -1:
    a walk around u from e0, counter-clockwise then clockwise."""
    e = e0
    while True:  # counter-clockwise around u
        if tri[next_edge(e)] == w:
            return e
        if tri[prev_edge(e)] == w:
            return prev_edge(e)
        e = half[prev_edge(e)]
        if e < 0 or e == e0:
            break
    e = e0
    while half[e] >= 0:  # clockwise, from a hull vertex
        e = next_edge(half[e])
        if e == e0:
            break
        if tri[next_edge(e)] == w:
            return e
    return -1


@noalloc
def intersection(x, y, a, b, u, w):
    """The crossing point of segments a-b and u-w (rounded).

    The parameter along a-b is a ratio of two cross products; both are
    computed on differences scaled by a power of two (exact) so that tiny
    coordinates cannot underflow them to zero.
    """
    dx, dy = x[b] - x[a], y[b] - y[a]
    ex, ey = x[w] - x[u], y[w] - y[u]
    fx, fy = x[u] - x[a], y[u] - y[a]
    big = max(abs(dx), abs(dy), abs(ex), abs(ey), abs(fx), abs(fy))
    scale = math.ldexp(1.0, -math.frexp(big)[1])
    dx, dy, ex, ey, fx, fy = (dx * scale, dy * scale, ex * scale, ey * scale,
                              fx * scale, fy * scale)
    den = dx * ey - dy * ex
    t = (fx * ey - fy * ex) / den if den != 0.0 else 0.5
    t = min(max(t, 0.0), 1.0)
    return x[a] + t * (x[b] - x[a]), y[a] + t * (y[b] - y[a])
