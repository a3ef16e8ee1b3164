"""Delaunay triangulation by a radial sweep-hull, with exact predicates.

After Sinclair's S-hull (2010) and the sweep of mapbox/delaunator: points
are added in order of distance from the circumcentre of a small seed
triangle.  Each new point then (almost always) lies outside the current
convex hull, so it is connected to the hull edges it sees and the new
edges are legalised by flips (Lawson).  A hash of hull vertices by
pseudo-angle finds a visible edge in O(1) expected time.

Duplicates: equal points have equal distances from the centre, so after
the sort the copies of a point lie in one run of equal distance; they are
found there, once, and only distinct points are swept.

Robustness: orient2d and incircle are exact, so every visibility and flip
decision is correct.  Flips go by ``incircle_sos``, which breaks the ties
of cocircular points by a rule of their coordinates alone (a symbolic
perturbation, see ``predicates.incircle_sos``).  Rounding in the distance order (or an unlucky seed)
can put a point inside or on the hull; such a point is located by a walk
and inserted into its triangle or edge.  No point is ever skipped.

Guarantees: for distinct input points, not all collinear, the result is a
Delaunay triangulation of all of them whose boundary is their convex hull
(collinear hull points included).  It is the unique one whose every edge is
locally Delaunay by ``incircle_sos``: on cocircular points (grids) the same
triangles whatever the order of the points (and so whatever the sweep's
centre), and a triangle whose closed circumcircle holds only points of a
subset is in the subset's triangulation exactly when it is in the whole
set's.
"""
import numpy as np

from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .mesh import insert_vertex, new_mesh, new_stack, new_triangle, place
from .predicates import incircle_sos, orient2d

@kernel
def choose_seed(x, y):
    """Three non-collinear points with a small circumcircle, counter-clockwise.

    Returns (i0, i1, i2); i1 == -1 when all points coincide and i2 == -1 when
    they are all collinear.
    """
    n = x.size
    mx = 0.5 * (x.min() + x.max())
    my = 0.5 * (y.min() + y.max())
    i0 = np.argmin((x - mx) ** 2 + (y - my) ** 2)
    x0, y0 = x[i0], y[i0]
    i1 = -1
    best = np.inf
    for i in range(n):
        d = (x[i] - x0) ** 2 + (y[i] - y0) ** 2
        if d < best and (x[i] != x0 or y[i] != y0):
            best, i1 = d, i
    if i1 < 0:
        return i0, -1, -1
    x1, y1 = x[i1], y[i1]
    i2 = -1
    any_off_line = -1
    best = np.inf
    for i in range(n):
        if orient2d(x0, y0, x1, y1, x[i], y[i]) == 0:
            continue
        any_off_line = i
        r = circumradius2(x0, y0, x1, y1, x[i], y[i])
        if r < best:
            best, i2 = r, i
    if i2 < 0:
        i2 = any_off_line
    if i2 < 0:
        return i0, i1, -1
    if orient2d(x0, y0, x1, y1, x[i2], y[i2]) < 0:
        i1, i2 = i2, i1
    return i0, i1, i2


@kernel
def circumradius2(ax, ay, bx, by, cx, cy):
    ux, uy = circumcentre(ax, ay, bx, by, cx, cy)
    return (ux - ax) ** 2 + (uy - ay) ** 2


@kernel
def circumcentre(ax, ay, bx, by, cx, cy):
    bx -= ax
    by -= ay
    cx -= ax
    cy -= ay
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    d = 2.0 * (bx * cy - by * cx)
    if d == 0.0:
        return np.inf, np.inf
    return ax + (cy * b2 - by * c2) / d, ay + (bx * c2 - cx * b2) / d


@noalloc
def pseudo_angle(dx, dy):
    """A monotone stand-in for atan2, in [0, 1)."""
    s = np.abs(dx) + np.abs(dy)
    if s == 0.0:
        return 0.0
    p = dx / s
    a = (3.0 - p) if dy > 0 else (1.0 + p)
    return (a / 4.0) % 1.0


@noalloc
def hash_key(dx, dy, size):
    return int(pseudo_angle(dx, dy) * size) % size


# Points inserted per kernel call when a progress callback is given: about
# 0.1 s a call on a loaded machine, so a cancel (an exception from
# ``progress``) acts well within a second.  Without a callback, one call.
POINTS_PER_CALL = 1 << 17
STABLE_ORDER_ROWS = 1 << 16


def delaunay_sweep(x, y, progress=None):
    """Delaunay-triangulate the points (x, y) (float64 arrays, any strides).

    Returns (triangles, halfedges, vertex_of_row, status): the vertices are
    the distinct points, numbered in order of their first input rows;
    ``vertex_of_row[i]`` is the vertex of input row i (None when the rows
    are all distinct: then vertex i is row i).  The first rows are not
    returned: kept through the sweep they would cost 8 bytes a point at its
    peak (``first_rows`` makes them from ``vertex_of_row``).
    status is 0 on success, 1 when all points coincide, 2 when they are all
    collinear (no triangles), 3 on an internal error.
    ``progress(fraction, message)``, if given, is called between chunks of
    ``POINTS_PER_CALL`` insertions; an exception from it stops the sweep.
    """
    if 3 * x.size >= 2 ** 30:                # half-edge ids might not fit in int32
        tri, half, count, vertex_of_row, _, status = delaunay_sweep_room(x, y, 0, progress)
        return tri[:3 * count], half[:3 * count], vertex_of_row, status
    seeds, cx, cy, status, swept = sorted_distinct(x, y)
    vertex_of_row = swept["vertex_of_row"]
    del swept["first_row"]
    if status != 0:
        empty = np.empty(0, np.int64)
        return empty, empty, vertex_of_row, status
    tri, half, ok = lean_sweep(x, y, swept, cx, cy, progress)
    return tri, half, vertex_of_row, 0 if ok else 3


@kernel
def first_rows(vertex_of_row, m):
    """The first row of each of the ``m`` vertices that ``vertex_of_row``
    numbers in order of their first rows."""
    out = np.empty(m, np.int64)
    v = 0
    for r in range(vertex_of_row.size):
        if vertex_of_row[r] == v:
            out[v] = r
            v += 1
    return out


@kernel
def keep_first_rows(values, vertex_of_row):
    """Move the first row of each vertex to position (vertex) in place, as
    ``values[first_rows(...)]`` without the index array: vertex v's first
    row is at or after v, and every row below it is already moved."""
    v = 0
    for r in range(vertex_of_row.size):
        if vertex_of_row[r] == v:
            values[v] = values[r]
            v += 1
    return v


def sorted_distinct(x, y):
    """The seeds, centre and status of ``sweep_centre``, and the distinct
    points in order of distance from the centre (``distinct_points``)."""
    seeds, cx, cy, status = sweep_centre(x, y)
    # Any centre serves to find the duplicates: equal points, equal distances.
    distance = (x - cx) ** 2 + (y - cy) ** 2
    # Up to STABLE_ORDER_ROWS points, equal distances go by row, as in the
    # one-call driver for small inputs (cdt_whole): the two then number the
    # triangles alike (the triangles themselves are the same in any order).
    # Above, numpy's quicksort (a fifth faster at 10**7 points).
    order = np.argsort(distance, kind="stable" if x.size <= STABLE_ORDER_ROWS else None)
    swept = distinct_points(x, y, distance, order, seeds)
    return seeds, cx, cy, status, dict(zip(("rows", "vertex_at", "vertex_of_row", "first_row",
                                            "seeds"), swept))


def delaunay_sweep_room(x, y, spare, progress=None):
    """As ``delaunay_sweep``, in arrays with room for ``spare`` more triangles.

    Returns (triangles, halfedges, count, vertex_of_row, first_row, status):
    the first ``3 * count`` entries of the two arrays are the triangulation,
    the rest is uninitialised room (the constrained triangulation grows into
    it instead of copying).

    Exact duplicates are found once, in the distance order of the sweep
    (``distinct_points``), and only distinct points are swept; the
    triangles then name vertices directly, so no pass over them looks up
    the rows again (such passes jump through memory, and cost more than the
    sweep on large files in storage order).  Kernels around numpy's argsort
    (about three times as fast as numba's, which took a tenth of the whole
    sweep).
    """
    seeds, cx, cy, status, swept = sorted_distinct(x, y)
    rows, vertex_at, vertex_of_row, first_row, seed_at = swept.values()
    if status != 0:
        empty = np.empty(0, np.int64)
        return empty, empty, 0, vertex_of_row, first_row, status
    tri, half, count, ok = sweep_in_order(x, y, rows, seed_at, cx, cy, spare, progress)
    name_vertices(tri, count, vertex_at)
    return tri, half, count, vertex_of_row, first_row, 0 if ok else 3


def lean_sweep(x, y, swept, cx, cy, progress):
    """The sweep of ``sweep_in_order`` in the memory of its result only.

    The triangles and half-edges are built as int32 in the lower halves of
    their int64 result arrays; the upper halves hold the sweep's own arrays
    (coordinates in sweep order, the hull, ``vertex_at``).  At the end each
    array is widened in place, from its last entry down (entry i as int64
    covers int32 entries 2i and 2i + 1, both already read), renaming the
    corners to vertices.  ``swept`` is the dict of ``sorted_distinct``;
    its ``rows`` and ``vertex_at`` are taken out of it, so that they are
    freed as soon as they are copied.  Returns (tri, half, ok), trimmed to
    the triangles.
    """
    rows, vertex_at, seeds = swept.pop("rows"), swept.pop("vertex_at"), swept["seeds"]
    m = rows.size
    tri_wide = np.empty(6 * m, np.int64)
    half_wide = np.empty(6 * m, np.int64)
    narrow_tri = tri_wide.view(np.int32)
    tri, hull_next, hull_prev, hull_tri = (narrow_tri[:6 * m], narrow_tri[6 * m:7 * m],
                                           narrow_tri[7 * m:8 * m], narrow_tri[8 * m:9 * m])
    half = half_wide.view(np.int32)[:6 * m]
    xs, ys = half_wide.view(np.float64)[3 * m:4 * m], half_wide.view(np.float64)[4 * m:5 * m]
    names = half_wide[5 * m:]
    names[:] = vertex_at
    del vertex_at
    fixed = np.zeros(6 * m, np.bool_)          # never written: no memory is touched
    count = np.zeros(1, np.int64)
    hull_hash = np.full(max(int(np.ceil(np.sqrt(m))), 1), -1, np.int64)
    stack = new_stack(m)
    state = (xs, ys, seeds.copy(), tri, half, fixed, hull_tri, count, hull_next, hull_prev,
             hull_hash, stack)
    begin_in_place(x, y, rows, cx, cy, *state)
    del rows
    ok = sweep_chunks(state, cx, cy, m, progress)
    size = 3 * count[0]
    del state, xs, ys, hull_next, hull_prev, hull_tri, fixed, stack
    widen_named(tri_wide, tri, size, names)
    del names
    widen(half_wide, half, size)
    return tri_wide[:size], half_wide[:size], ok


@kernel
def begin_in_place(x, y, rows, cx, cy, xs, ys, seeds, tri, half, fixed, hull_tri, count,
                   hull_next, hull_prev, hull_hash, stack):
    """``sweep_begin`` into arrays the caller made."""
    for k in range(rows.size):
        xs[k] = x[rows[k]]
        ys[k] = y[rows[k]]
    hull_next[:] = -1
    hull_prev[:] = -1
    hull_tri[:] = -1
    seed_hull(xs, ys, seeds, cx, cy, tri, half, fixed, hull_tri, count,
              hull_next, hull_prev, hull_hash)


@kernel
def widen_named(wide, narrow, size, names):
    """wide[i] = names[narrow[i]] for i < size, where narrow is the int32
    view of wide's memory: from the top down, so nothing is overwritten
    before it is read."""
    for i in range(size - 1, -1, -1):
        wide[i] = names[narrow[i]]


@kernel
def widen(wide, narrow, size):
    """wide[i] = narrow[i] in place, as ``widen_named``."""
    for i in range(size - 1, -1, -1):
        wide[i] = narrow[i]


def distinct_points(x, y, distance, order, seed_rows):
    """The distinct points in sweep order: ``(rows, vertex_at, vertex_of_row,
    first_row, seeds)``.

    ``rows[j]`` is the input row of the j-th distinct point in ``order``
    (its first copy there), ``vertex_at[j]`` its vertex; ``seeds`` are the
    positions j of the points of ``seed_rows``.  ``vertex_of_row`` and
    ``first_row`` as for ``delaunay_sweep`` (None without duplicates).
    """
    leader, m = copies_in_order(x, y, distance, order)
    if m == order.size:                        # all distinct: vertex i is row i
        seeds = np.full(3, -1, np.int64)
        if seed_rows[0] >= 0:
            seeds = seed_positions(order, seed_rows)
        return order, order, None, None, seeds
    return number_vertices(order, leader, m, seed_rows)


@kernel
def copies_in_order(x, y, distance, order):
    """For each position k of ``order``, the position of the first copy of
    its point (k itself for a first copy), and the number of distinct points.

    Equal points have equal distances, so the copies of a point lie in one
    run of equal distance; only such runs are searched.
    """
    n = order.size
    leader = np.empty(n, np.int64)
    m = 0
    a = 0
    while a < n:
        d = distance[order[a]]
        b = a + 1
        while b < n and distance[order[b]] == d:
            b += 1
        if b - a == 1:
            leader[a] = a
        else:
            mark_copies(x, y, order, a, b, leader)
        for k in range(a, b):
            m += leader[k] == k
        a = b
    return leader, m


# Runs of equal distance up to this long are searched pair by pair.
SHORT_RUN = 16


@kernel
def mark_copies(x, y, order, a, b, leader):
    """``leader`` over the run a .. b - 1 of equal distance.

    A long run (cocircular points) is ordered by x first (stably, so the
    first copy comes first); points of one distance and one x are few, and
    each is compared only with the first copies among them.
    """
    size = b - a
    if size <= SHORT_RUN:
        by_x = np.arange(size)
    else:
        run_x = np.empty(size)
        for i in range(size):
            run_x[i] = x[order[a + i]]
        by_x = np.argsort(run_x, kind="mergesort")
    firsts = np.empty(size, np.int64)
    s = 0
    while s < size:
        t = s + 1
        if size > SHORT_RUN:
            while t < size and x[order[a + by_x[t]]] == x[order[a + by_x[s]]]:
                t += 1
        else:
            t = size
        count = 0
        for i in range(s, t):
            k = a + by_x[i]
            r = order[k]
            leader[k] = k
            for f in range(count):
                q = order[firsts[f]]
                if x[q] == x[r] and y[q] == y[r]:
                    leader[k] = firsts[f]
                    break
            if leader[k] == k:
                firsts[count] = k
                count += 1
        s = t


@kernel
def seed_positions(order, seed_rows):
    seeds = np.full(3, -1, np.int64)
    for k in range(order.size):
        for j in range(3):
            if order[k] == seed_rows[j]:
                seeds[j] = k
    return seeds


@kernel
def number_vertices(order, leader, m, seed_rows):
    """``distinct_points`` from the first copies: each group of copies is
    one vertex, named by its smallest row and numbered in row order."""
    n = order.size
    least = np.empty(n, np.int64)           # at a first copy: its group's smallest row
    for k in range(n):
        if leader[k] == k:
            least[k] = order[k]
    for k in range(n):
        f = leader[k]
        if f != k and order[k] < least[f]:
            least[f] = order[k]
    # By row: the vertex a first row names.  The same array becomes
    # vertex_of_row below: a row is written there after it was read (its
    # own group's vertex, the same value at a first row).
    vertex = np.full(n, -1, np.int64)
    for k in range(n):
        if leader[k] == k:
            vertex[least[k]] = 0
    first_row = np.empty(m, np.int64)
    v = 0
    for r in range(n):
        if vertex[r] == 0:
            vertex[r] = v
            first_row[v] = r
            v += 1
    rows = np.empty(m, np.int64)
    vertex_at = np.empty(m, np.int64)
    vertex_of_row = vertex
    j = 0
    for k in range(n):
        if leader[k] == k:
            rows[j] = order[k]
            vertex_at[j] = vertex[least[k]]
            least[k] = j                    # now: the position of the group
            j += 1
        vertex_of_row[order[k]] = vertex_at[least[leader[k]]]
    seeds = np.full(3, -1, np.int64)
    for k in range(n):
        for s in range(3):
            if order[k] == seed_rows[s]:
                seeds[s] = least[leader[k]]
    return rows, vertex_at, vertex_of_row, first_row, seeds


@kernel
def name_vertices(tri, count, vertex_at):
    """Renumber the triangles' corners from sweep positions to vertices, in place."""
    for e in range(3 * count):
        tri[e] = vertex_at[tri[e]]


@kernel
def sweep_centre(x, y):
    """The seed triangle (i0, i1, i2) and the centre (cx, cy) of the sweep.

    Returns (seeds, cx, cy, status), status as for ``delaunay_sweep``.
    """
    seeds = np.full(3, -1, np.int64)
    if x.size < 3:
        return seeds, 0.0, 0.0, 1
    i0, i1, i2 = choose_seed(x, y)
    if i1 < 0 or i2 < 0:
        return seeds, 0.0, 0.0, 1 if i1 < 0 else 2
    seeds[0], seeds[1], seeds[2] = i0, i1, i2
    cx, cy = circumcentre(x[i0], y[i0], x[i1], y[i1], x[i2], y[i2])
    if not (np.isfinite(cx) and np.isfinite(cy)):
        cx = (x[i0] + x[i1] + x[i2]) / 3.0
        cy = (y[i0] + y[i1] + y[i2]) / 3.0
    return seeds, cx, cy, 0


def sweep_chunks(state, cx, cy, m, progress):
    """Insert the m points of ``state`` (a sweep begun by ``sweep_begin`` or
    ``begin_in_place``), in chunks between calls of ``progress`` when one
    is given; False if one failed (see ``sweep_chunk``)."""
    step = m if progress is None else POINTS_PER_CALL
    ok = True
    for k0 in range(0, m, step):
        k1 = min(k0 + step, m)
        ok &= sweep_chunk(*state, cx, cy, k0, k1)
        if progress is not None:
            progress(k1 / m, "Delaunay sweep")
    return ok


def sweep_in_order(x, y, rows, seeds, cx, cy, spare, progress=None):
    """The sweep over the distinct points ``rows`` (in order of distance
    from (cx, cy)), in chunks of points between calls of ``progress`` when
    one is given; ``seeds`` are the positions in ``rows`` of the seed
    triangle.  Returns (tri, half, count, ok), the corners numbered by
    position in ``rows``.

    The kernels keep all their state in the arrays of ``state`` (the mesh
    so far, the hull and its hash), so a chunk resumes exactly where the
    last one stopped: the result does not depend on the chunk size.
    """
    m = rows.size
    state = sweep_begin(x, y, rows, seeds, cx, cy, spare)
    ok = sweep_chunks(state, cx, cy, m, progress)
    tri, half, count = state[3], state[4], state[7]
    return tri, half, count[0], ok


@kernel
def sweep_begin(x, y, rows, seeds, cx, cy, spare):
    """The state of a sweep that has placed its seed triangle.

    Returns (xs, ys, seeds, tri, half, fixed, hull_tri, count, hull_next,
    hull_prev, hull_hash, stack); the mesh arrays have room for ``spare``
    triangles beyond the sweep's.
    """
    n = rows.size
    # Work on coordinates stored in sweep order: consecutive insertions then
    # touch nearby memory.
    xs = np.empty(n)
    ys = np.empty(n)
    for k in range(n):
        xs[k] = x[rows[k]]
        ys[k] = y[rows[k]]
    tri, half, fixed, hull_tri, count = new_mesh(n, 2 * n + spare)
    hull_next = np.full(n, -1, np.int64)
    hull_prev = np.full(n, -1, np.int64)
    hull_hash = np.full(max(int(np.ceil(np.sqrt(n))), 1), -1, np.int64)
    stack = new_stack(n)
    seed_hull(xs, ys, seeds, cx, cy, tri, half, fixed, hull_tri, count,
              hull_next, hull_prev, hull_hash)
    return (xs, ys, seeds.copy(), tri, half, fixed, hull_tri, count, hull_next, hull_prev,
            hull_hash, stack)


@kernel
def sweep_chunk(xs, ys, seeds, tri, half, fixed, hull_tri, count, hull_next, hull_prev,
                hull_hash, stack, cx, cy, k0, k1):
    """Insert the points k0 .. k1 - 1 (in sweep order); False if one fell
    outside the hull or on a vertex (an internal error: the points are
    distinct)."""
    return sweep_loop(xs, ys, seeds, cx, cy, tri, half, fixed, hull_tri, count,
                      hull_next, hull_prev, hull_hash, stack, k0, k1)


@noalloc
def seed_hull(xs, ys, seeds, cx, cy, tri, half, fixed, hull_tri, count,
              hull_next, hull_prev, hull_hash):
    """The seed triangle, as the first hull."""
    s0, s1, s2 = seeds[0], seeds[1], seeds[2]
    new_triangle(count)
    for e, s in enumerate((s0, s1, s2)):
        place(tri, half, fixed, hull_tri, e, s, -1, False)
        hull_hash[hash_key(xs[s] - cx, ys[s] - cy, hull_hash.size)] = s
    hull_next[s0], hull_next[s1], hull_next[s2] = s1, s2, s0
    hull_prev[s0], hull_prev[s1], hull_prev[s2] = s2, s0, s1


@noalloc
def sweep_loop(xs, ys, seeds, cx, cy, tri, half, fixed, hull_tri, count,
               hull_next, hull_prev, hull_hash, stack, k0, k1):
    s0, s1, s2 = seeds[0], seeds[1], seeds[2]
    ok = True
    for k in range(k0, k1):
        if k == s0 or k == s1 or k == s2:
            continue
        px, py = xs[k], ys[k]
        key = hash_key(px - cx, py - cy, hull_hash.size)
        start = hull_vertex_near(hull_hash, hull_next, key)
        e = find_visible_edge(xs, ys, hull_next, hull_prev, start, px, py, cx, cy)
        if e >= 0:
            e = add_to_hull(xs, ys, tri, half, fixed, hull_tri, count,
                            hull_next, hull_prev, e, k, stack)
            hull_hash[key] = k
            hull_hash[hash_key(xs[e] - cx, ys[e] - cy, hull_hash.size)] = e
            continue
        # Not outside the hull after all: insert it where it lies.
        status = insert_vertex(xs, ys, tri, half, fixed, hull_tri, count, k,
                               hull_tri[start] // 3, stack)
        if status >= 0 or status == -2:
            ok = False
        elif hull_tri[k] >= 0:
            link_into_hull(tri, hull_tri, hull_next, hull_prev, k)
            hull_hash[key] = k
    return ok


@noalloc
def hull_vertex_near(hull_hash, hull_next, key):
    """A live hull vertex at about the pseudo-angle ``key``."""
    size = hull_hash.size
    for j in range(size):
        s = hull_hash[(key + j) % size]
        if s >= 0 and hull_next[s] >= 0:
            return s
    return -1


@noalloc
def find_visible_edge(xs, ys, hull_next, hull_prev, start, px, py, cx, cy):
    """A hull vertex e whose edge e -> next(e) has p strictly outside; -1 if none.

    The walk goes from ``start`` towards p's side of the ray centre -> start:
    the hash vertex is only near p in angle, and with clustered input
    (borders of a map) a one-way walk often went round the hull.  Either
    way the walk covers the whole hull before it gives up.
    """
    if orient2d(cx, cy, xs[start], ys[start], px, py) >= 0:
        e = start
        while True:
            q = hull_next[e]
            if orient2d(xs[e], ys[e], xs[q], ys[q], px, py) < 0:
                return e
            e = q
            if e == start:
                return -1
    e = start
    while True:
        r = hull_prev[e]
        if orient2d(xs[r], ys[r], xs[e], ys[e], px, py) < 0:
            return r
        e = r
        if e == start:
            return -1


@noalloc
def add_to_hull(xs, ys, tri, half, fixed, hull_tri, count, hull_next, hull_prev,
                e, k, stack):
    """Connect p = k to every hull edge it sees, starting from e -> next(e).

    Returns the hull vertex before k afterwards.
    """
    px, py = xs[k], ys[k]
    # (place() on a hull edge updates hull_tri, so it is read first.)
    q = hull_next[e]
    add_triangle(xs, ys, tri, half, fixed, hull_tri, count, e, k, q,
                 -1, -1, hull_tri[e], stack)
    while True:
        r = hull_next[q]
        if orient2d(xs[q], ys[q], xs[r], ys[r], px, py) >= 0:
            break
        add_triangle(xs, ys, tri, half, fixed, hull_tri, count, q, k, r,
                     hull_tri[k], -1, hull_tri[q], stack)
        hull_next[q] = -1
        q = r
    while True:
        r = hull_prev[e]
        if orient2d(xs[r], ys[r], xs[e], ys[e], px, py) >= 0:
            break
        add_triangle(xs, ys, tri, half, fixed, hull_tri, count, r, k, e,
                     -1, hull_tri[e], hull_tri[r], stack)
        hull_next[e] = -1
        e = r
    hull_next[e] = k
    hull_prev[k] = e
    hull_next[k] = q
    hull_prev[q] = k
    return e


@noalloc
def add_triangle(x, y, tri, half, fixed, hull_tri, count, a, p, b, h0, h1, h2, stack):
    """Add triangle (a, p, b) with edge twins h0, h1, h2; legalise b -> a."""
    e = 3 * new_triangle(count)
    link(tri, half, hull_tri, e, a, h0)
    link(tri, half, hull_tri, e + 1, p, h1)
    link(tri, half, hull_tri, e + 2, b, h2)
    stack[0] = e + 2
    legalize_unconstrained(x, y, tri, half, hull_tri, stack, 1)


# The sweep has no constraints yet: the three functions below are
# mesh.place / flip / legalize_stacked without the constraint flags, whose
# reads and writes cost a memory stream of their own on every flip.
# (``fixed`` stays all False for the rare insert_vertex fallback.)


@noalloc
def link(tri, half, hull_tri, e, v, twin):
    """Write half-edge e, starting at v, with its twin (-1: on the hull)."""
    tri[e] = v
    half[e] = twin
    if twin >= 0:
        half[twin] = e
    elif twin == -1:
        hull_tri[v] = e


@noalloc
def legalize_unconstrained(x, y, tri, half, hull_tri, stack, sp):
    """Flip the edges ``stack[sp - 1]``, ..., ``stack[0]`` (and those the
    flips bring opposite the new vertex) until all are locally Delaunay;
    the drawing of a flip is at ``mesh.flip``."""
    while sp > 0:
        sp -= 1
        a = stack[sp]
        b = half[a]
        if b < 0:
            continue
        ar = prev_edge(a)
        bl = prev_edge(b)
        p0, pr, pl, p1 = tri[ar], tri[a], tri[next_edge(a)], tri[bl]
        if incircle_sos(x[pr], y[pr], x[pl], y[pl], x[p0], y[p0], x[p1], y[p1]) <= 0:
            continue
        h_bl = half[bl]
        h_ar = half[ar]
        link(tri, half, hull_tri, a, p1, h_bl)
        link(tri, half, hull_tri, b, p0, h_ar)
        link(tri, half, hull_tri, ar, p0, bl)
        stack[sp] = a
        stack[sp + 1] = next_edge(b)
        sp += 2


@noalloc
def link_into_hull(tri, hull_tri, hull_next, hull_prev, k):
    """Vertex k was inserted on a hull edge a -> b: make the hull a -> k -> b."""
    b = tri[next_edge(hull_tri[k])]
    a = hull_prev[b]
    hull_next[a] = k
    hull_prev[k] = a
    hull_next[k] = b
    hull_prev[b] = k
