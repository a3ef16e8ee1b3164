"""The polygon door in one compiled pass: numbering, orientation and the exact
validity check of every ring at once.

``prepare_rings(coords, ring_len)`` takes the concatenated input rings
(``ring_len`` rows each, a closing vertex allowed) and returns the input
vertices ``xy`` (closing vertices removed), the kernel's numbering
(``order``, ``ring_start``; consecutive repeats dropped, outer ring
counter-clockwise, holes clockwise), and a status code with details for the
error message (see ``OK`` ... ``NESTED``).

Validity (the contract of :mod:`geotri.polygon`): no two ring edges share a
point except consecutive edges of one ring at their common vertex (which
must not fold back along each other).  That single condition means every
ring is simple and the rings are pairwise disjoint.  It is checked with a
uniform grid hash over all edges of all rings: each edge is listed in every
cell its bounding box covers, and each pair sharing a cell is tested once,
in the lowest-leftmost cell of their bounding-box overlap.  Cell numbers
come from one monotone float formula, so two segments that touch always
share a cell; the tests themselves are exact (``orient2d``).  Then each
hole's first vertex must lie inside the outer ring and outside every other
hole (exact crossing-number test; the rings are disjoint, so one vertex
decides).  Expected O(N) for rings of comparable edge lengths; the grid is
coarsened when long edges would make the cell lists too big.  Spiky rings
(long edges close together, as a star of 150,000 vertices) defeat it:
thousands of edges per cell, about 10^9 pair tests, 10-20 s.  A caller
that reports progress runs the scan in bounded calls (``scan_setup``,
``scan_steps``) between the door's first and last step.

``touch_scan`` is the same scan with the contract relaxed to valid OGC
polygons, whose rings may touch one another at points (see
:mod:`geotri._touching`).
"""
import math

import numpy as np

from .jit import kernel
from .polygon_common import segments_cross_inside, segments_touch
from .predicates import orient2d

OK, NOT_FINITE, FEW, NOT_SIMPLE, TOUCH, OUTSIDE, NESTED = 0, 1, 2, 3, 4, 5, 6


@kernel
def _crossing_point(ax, ay, bx, by, cx, cy, dx, dy):
    """A point where touching segments ab and cd meet (for messages; floats)."""
    for px, py in ((cx, cy), (dx, dy)):
        if orient2d(ax, ay, bx, by, px, py) == 0 and min(ax, bx) <= px <= max(ax, bx) \
                and min(ay, by) <= py <= max(ay, by):
            return px, py
    for px, py in ((ax, ay), (bx, by)):
        if orient2d(cx, cy, dx, dy, px, py) == 0 and min(cx, dx) <= px <= max(cx, dx) \
                and min(cy, dy) <= py <= max(cy, dy):
            return px, py
    den = (bx - ax) * (dy - cy) - (by - ay) * (dx - cx)
    if den == 0:
        return ax, ay
    t = ((cx - ax) * (dy - cy) - (cy - ay) * (dx - cx)) / den
    return ax + t * (bx - ax), ay + t * (by - ay)


@kernel
def _inside_ring(x, y, lo, hi, px, py):
    """Exact crossing-number test: p strictly inside ring lo..hi (p not on it)."""
    inside = False
    for i in range(lo, hi):
        j = i + 1 if i + 1 < hi else lo
        if (y[i] > py) != (y[j] > py):
            s = orient2d(x[i], y[i], x[j], y[j], px, py)
            if (y[i] < y[j]) == (s > 0):
                inside = not inside
    return inside


@kernel
def _cells(lo, hi, origin, scale, count):
    a = int((lo - origin) * scale)
    b = int((hi - origin) * scale)
    return min(max(a, 0), count - 1), min(max(b, 0), count - 1)


@kernel
def _links(ring_start):
    """Ring successor and ring number of every vertex."""
    n = ring_start[-1]
    nxt = np.empty(n, np.int64)
    ring = np.empty(n, np.int64)
    for r in range(len(ring_start) - 1):
        for v in range(ring_start[r], ring_start[r + 1]):
            nxt[v] = v + 1 if v + 1 < ring_start[r + 1] else ring_start[r]
            ring[v] = r
    return nxt, ring


@kernel
def cycles(nxt):
    """The cycles of the permutation ``nxt``: (sequence, start), cycle k being
    ``sequence[start[k]:start[k + 1]]``, each from its lowest element,
    cycles in the order of those elements."""
    n = len(nxt)
    seen = np.zeros(n, np.bool_)
    sequence = np.empty(n, np.int64)
    start = np.zeros(n + 1, np.int64)
    count, k = 0, 0
    for s in range(n):
        if seen[s]:
            continue
        v = s
        while not seen[v]:
            seen[v] = True
            sequence[count] = v
            count += 1
            v = nxt[v]
        k += 1
        start[k] = count
    return sequence, start[:k + 1].copy()


@kernel
def _fold_back(x, y, ring_start, nxt):
    """Consecutive edges (v - 1, v) and (v, v + 1) may only share v: the
    first pair that shares more, or (-1, -1)."""
    for r in range(len(ring_start) - 1):
        for v in range(ring_start[r], ring_start[r + 1]):
            p = v - 1 if v > ring_start[r] else ring_start[r + 1] - 1
            q = nxt[v]
            if segments_cross_inside(x[p], y[p], x[v], y[v], x[v], y[v], x[q], y[q]):
                return min(p, v), max(p, v)
    return -1, -1


@kernel
def _edge_grid(x, y, nxt):
    """The uniform grid over all edges (module docstring).

    Returns the grid width, the cell lists (``start``, ``item``), each
    edge's lowest cell (``ex0``, ``ey0``) and its bounding box.
    """
    n = len(x)
    bx0 = np.empty(n)
    bx1 = np.empty(n)
    by0 = np.empty(n)
    by1 = np.empty(n)
    for e in range(n):
        f = nxt[e]
        bx0[e], bx1[e] = min(x[e], x[f]), max(x[e], x[f])
        by0[e], by1[e] = min(y[e], y[f]), max(y[e], y[f])
    x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    w, h = x1 - x0, y1 - y0
    target = max(2 * n, 1)
    if not (w > 0) and not (h > 0):
        gx, gy = 1, 1
    elif not (h > 0):
        gx, gy = target, 1
    elif not (w > 0):
        gx, gy = 1, target
    else:
        gx = min(max(int(math.sqrt(target * w / h)), 1), target)
        gy = min(max(target // gx, 1), target)
    ex0 = np.empty(n, np.int64)
    ex1 = np.empty(n, np.int64)
    ey0 = np.empty(n, np.int64)
    ey1 = np.empty(n, np.int64)
    while True:
        sx = gx / w if w > 0 else 0.0
        sy = gy / h if h > 0 else 0.0
        total = 0
        for e in range(n):
            ex0[e], ex1[e] = _cells(bx0[e], bx1[e], x0, sx, gx)
            ey0[e], ey1[e] = _cells(by0[e], by1[e], y0, sy, gy)
            total += (ex1[e] - ex0[e] + 1) * (ey1[e] - ey0[e] + 1)
        if total <= 8 * n + 64 or (gx == 1 and gy == 1):
            break
        gx = max(gx // 2, 1)
        gy = max(gy // 2, 1)
    start = np.zeros(gx * gy + 1, np.int64)
    for e in range(n):
        for cy in range(ey0[e], ey1[e] + 1):
            for cx in range(ex0[e], ex1[e] + 1):
                start[cy * gx + cx + 1] += 1
    for c in range(gx * gy):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    item = np.empty(total, np.int64)
    for e in range(n):
        for cy in range(ey0[e], ey1[e] + 1):
            for cx in range(ex0[e], ex1[e] + 1):
                c = cy * gx + cx
                item[fill[c]] = e
                fill[c] += 1
    return gx, start, item, ex0, ey0, bx0, bx1, by0, by1


@kernel
def _scan(x, y, ring_start, points_ok):
    """The grid scan behind :func:`first_conflict` and :func:`touch_scan`.

    Each pair of non-consecutive edges that share a point is tested once.
    Without ``points_ok`` any such pair is a conflict; with it, edges of
    two different rings may share one point that is a vertex of one of
    them (:func:`_point_touch`).  Returns the first conflict (edge a,
    edge b) or (-1, -1), and ``on_edge[v]``: the edge of another ring whose
    interior holds vertex v, or -1.
    """
    a, b, nxt, ring, on_edge, grid, state = scan_setup(x, y, ring_start)
    if a < 0:
        a, b = scan_steps(x, y, nxt, ring, on_edge, grid, points_ok, state, 1 << 62)
    return a, b, on_edge


@kernel
def scan_setup(x, y, ring_start):
    """Everything :func:`scan_steps` works on: (edge a, edge b, nxt, ring,
    on_edge, grid, state).  (a, b) is a fold-back of consecutive edges
    found here, or (-1, -1); ``grid`` is :func:`_edge_grid`'s tuple;
    ``state`` [cell, position in the cell's list, pairs tested] is where
    the scan goes on."""
    n = len(x)
    nxt, ring = _links(ring_start)
    on_edge = np.full(n, -1, np.int64)
    state = np.zeros(3, np.int64)
    a, b = _fold_back(x, y, ring_start, nxt)
    return a, b, nxt, ring, on_edge, _edge_grid(x, y, nxt), state


@kernel
def scan_steps(x, y, nxt, ring, on_edge, grid, points_ok, state, budget):
    """The grid scan of :func:`_scan` from ``state``, for about ``budget``
    pair tests (then ``state`` is updated, so that a caller can report
    progress between calls): the first conflict, or (-1, -1) when the scan
    is done (``state[0]`` past the last cell) or the budget ran out.

    The cells of long spiky rings hold thousands of edges each (the grid
    is coarsened to keep its lists O(n)), so the scan is cut within a
    cell, between the rows of its pair loop."""
    gx, start, item, ex0, ey0, bx0, bx1, by0, by1 = grid
    work = 0
    c, i = state[0], state[1]
    while c < len(start) - 1:
        cx, cy = c % gx, c // gx
        if i < start[c]:
            i = start[c]
        while i < start[c + 1]:
            if work >= budget:
                state[0], state[1], state[2] = c, i, state[2] + work
                return -1, -1
            a = item[i]
            an = nxt[a]
            work += start[c + 1] - i
            for k in range(i + 1, start[c + 1]):
                b = item[k]
                if bx1[a] < bx0[b] or bx1[b] < bx0[a] or by1[a] < by0[b] or by1[b] < by0[a]:
                    continue
                bn = nxt[b]
                if an == b or bn == a:
                    continue            # consecutive: checked above
                if max(ex0[a], ex0[b]) != cx or max(ey0[a], ey0[b]) != cy:
                    continue            # tested in another cell
                if not segments_touch(x[a], y[a], x[an], y[an], x[b], y[b], x[bn], y[bn]):
                    continue
                if not (points_ok and ring[a] != ring[b]
                        and _point_touch(x, y, a, an, b, bn, on_edge)):
                    state[0], state[1], state[2] = c, i, state[2] + work
                    return min(a, b), max(a, b)
            i += 1
        c += 1
    state[0], state[1], state[2] = c, i, state[2] + work
    return -1, -1


@kernel
def scan_pairs(grid):
    """The number of pair tests of the whole scan (for progress fractions)."""
    start = grid[1]
    total = 0
    for c in range(len(start) - 1):
        k = start[c + 1] - start[c]
        total += k * (k + 1) // 2
    return total


@kernel
def _point_touch(x, y, a, an, b, bn, on_edge):
    """Touching edges a-an and b-bn meet in one point, a vertex of one of
    them?  Records a vertex lying inside the other edge in ``on_edge``."""
    o1 = orient2d(x[a], y[a], x[an], y[an], x[b], y[b])
    o2 = orient2d(x[a], y[a], x[an], y[an], x[bn], y[bn])
    if o1 == 0 and o2 == 0:
        return _collinear_end_to_end(x, y, a, an, b, bn)
    o3 = orient2d(x[b], y[b], x[bn], y[bn], x[a], y[a])
    o4 = orient2d(x[b], y[b], x[bn], y[bn], x[an], y[an])
    if o1 != 0 and o2 != 0 and o3 != 0 and o4 != 0:
        return False                    # a proper crossing
    _record(x, y, b, a, an, o1, on_edge)
    _record(x, y, bn, a, an, o2, on_edge)
    _record(x, y, a, b, bn, o3, on_edge)
    _record(x, y, an, b, bn, o4, on_edge)
    return True


@kernel
def _record(x, y, v, s, sn, side, on_edge):
    """Vertex v, on the line of the touching edge s-sn (``side`` 0), lies on
    that edge; inside it unless it is one of its endpoints."""
    if side == 0 and not _same(x, y, v, s) and not _same(x, y, v, sn):
        on_edge[v] = s


@kernel
def _same(x, y, u, v):
    return x[u] == x[v] and y[u] == y[v]


@kernel
def _collinear_end_to_end(x, y, a, an, b, bn):
    """Collinear touching edges share one endpoint and point away from it."""
    for s, u in ((a, an), (an, a)):
        for t, w in ((b, bn), (bn, b)):
            if _same(x, y, s, t):
                if x[u] != x[s]:
                    return (x[u] > x[s]) != (x[w] > x[s])
                return (y[u] > y[s]) != (y[w] > y[s])
    return False


@kernel
def first_conflict(x, y, ring_start):
    """First pair of ring edges violating the contract: (edge a, edge b) or (-1, -1).

    Edge e runs from vertex e to its ring successor.
    """
    a, b, _ = _scan(x, y, ring_start, False)
    return a, b


@kernel
def touch_scan(x, y, ring_start):
    """The contract relaxed to rings touching at points (valid OGC polygons).

    Returns the first pair of edges that still conflicts (a ring touching
    itself, two rings crossing or overlapping) or (-1, -1), and ``on_edge``
    (see :func:`_scan`).  Vertices of different rings at one point are
    allowed and not listed.
    """
    return _scan(x, y, ring_start, True)


@kernel
def prepare_rings(coords, ring_len, strip):
    """The door (module docstring): (xy, order, ring_start, kx, ky, code, info, where).

    ``strip``: drop each ring's last row if it repeats the first (a closing
    vertex).  ``info`` two ring (or row) numbers, ``where`` a point, for the
    message.  In three steps that a caller can also run itself, with the
    scan in bounded calls (:func:`scan_steps`) between them:
    :func:`ring_numbering`, :func:`first_conflict`, :func:`check_rings`.
    """
    xy, order, ring_start, kx, ky, code, info, where = ring_numbering(coords, ring_len, strip)
    if code != OK:
        return xy, order, ring_start, kx, ky, code, info, where
    a, b = first_conflict(kx, ky, ring_start)
    code = check_rings(order, ring_start, kx, ky, a, b, info, where)
    return xy, order, ring_start, kx, ky, code, info, where


@kernel
def ring_numbering(coords, ring_len, strip):
    """The door's first step: what :func:`prepare_rings` returns, with the
    code OK unless a coordinate is not finite or a ring has fewer than 3
    distinct vertices (then ``order`` may be empty)."""
    r = len(ring_len)
    total = 0
    for k in range(r):
        total += ring_len[k]
    xy = np.empty((total, 2))
    in_start = np.zeros(r + 1, np.int64)
    m = 0
    src = 0
    for k in range(r):
        L = ring_len[k]
        if strip and L > 1 and coords[src, 0] == coords[src + L - 1, 0] \
                and coords[src, 1] == coords[src + L - 1, 1]:
            keep = L - 1
        else:
            keep = L
        for i in range(keep):
            xy[m + i, 0] = coords[src + i, 0]
            xy[m + i, 1] = coords[src + i, 1]
        m += keep
        in_start[k + 1] = m
        src += L
    xy = xy[:m]
    info = np.zeros(2, np.int64)
    where = np.zeros(2)
    order = np.empty(m, np.int64)
    ring_start = np.zeros(r + 1, np.int64)
    kx = np.empty(0)
    ky = np.empty(0)
    for k in range(r):
        for i in range(in_start[k], in_start[k + 1]):
            if not (np.isfinite(xy[i, 0]) and np.isfinite(xy[i, 1])):
                info[0], info[1] = k, i - in_start[k]
                where[0], where[1] = xy[i, 0], xy[i, 1]
                return xy, order[:0], ring_start, kx, ky, NOT_FINITE, info, where
    count = 0
    for k in range(r):
        lo, hi = in_start[k], in_start[k + 1]
        first = count
        for i in range(lo, hi):
            if i == lo or xy[i, 0] != xy[i - 1, 0] or xy[i, 1] != xy[i - 1, 1]:
                order[count] = i
                count += 1
        # the last vertices may repeat the first (a second closing vertex)
        while count - first > 1 and xy[order[count - 1], 0] == xy[order[first], 0] \
                and xy[order[count - 1], 1] == xy[order[first], 1]:
            count -= 1
        if count - first < 3:
            info[0], info[1] = k, count - first
            return xy, order[:0], ring_start, kx, ky, FEW, info, where
        ring_start[k + 1] = count
    order = order[:count]
    kx = np.empty(count)
    ky = np.empty(count)
    for v in range(count):
        kx[v] = xy[order[v], 0]
        ky[v] = xy[order[v], 1]
    return xy, order, ring_start, kx, ky, OK, info, where


@kernel
def check_rings(order, ring_start, kx, ky, a, b, info, where):
    """The door's last step, after the scan found the conflict (edge a,
    edge b) or none (-1, -1): the code, ``info`` and ``where`` for the
    message; when OK, the rings are oriented in place (:func:`orient_rings`)."""
    r = len(ring_start) - 1
    vring = np.empty(len(kx), np.int64)
    for k in range(r):
        vring[ring_start[k]:ring_start[k + 1]] = k
    if a >= 0:
        ra, rb = vring[a], vring[b]
        an = a + 1 if a + 1 < ring_start[ra + 1] else ring_start[ra]
        bn = b + 1 if b + 1 < ring_start[rb + 1] else ring_start[rb]
        where[0], where[1] = _crossing_point(kx[a], ky[a], kx[an], ky[an],
                                             kx[b], ky[b], kx[bn], ky[bn])
        info[0], info[1] = ra, rb
        code = NOT_SIMPLE if ra == rb else TOUCH
        return code
    # Holes inside the outer ring, and not inside one another.
    lox = np.empty(r)
    hix = np.empty(r)
    loy = np.empty(r)
    hiy = np.empty(r)
    for k in range(r):
        s, e = ring_start[k], ring_start[k + 1]
        lox[k], hix[k] = kx[s:e].min(), kx[s:e].max()
        loy[k], hiy[k] = ky[s:e].min(), ky[s:e].max()
    for k in range(1, r):
        px, py = kx[ring_start[k]], ky[ring_start[k]]
        if not _inside_ring(kx, ky, ring_start[0], ring_start[1], px, py):
            info[0], info[1] = k, 0
            where[0], where[1] = px, py
            return OUTSIDE
        for j in range(1, r):
            if j == k or px < lox[j] or px > hix[j] or py < loy[j] or py > hiy[j]:
                continue
            if _inside_ring(kx, ky, ring_start[j], ring_start[j + 1], px, py):
                info[0], info[1] = k, j
                where[0], where[1] = px, py
                return NESTED
    orient_rings(order, kx, ky, ring_start)
    return OK


@kernel
def orient_rings(order, kx, ky, ring_start):
    """Outer ring counter-clockwise, holes clockwise, in place (``order``
    too).  Each ring is simple: its lowest-leftmost vertex is convex."""
    for k in range(len(ring_start) - 1):
        s, e = ring_start[k], ring_start[k + 1]
        best = s
        for v in range(s + 1, e):
            if ky[v] < ky[best] or (ky[v] == ky[best] and kx[v] < kx[best]):
                best = v
        p = best - 1 if best > s else e - 1
        q = best + 1 if best + 1 < e else s
        ccw = orient2d(kx[p], ky[p], kx[best], ky[best], kx[q], ky[q]) > 0
        if ccw != (k == 0):
            order[s:e] = order[s:e][::-1].copy()
            kx[s:e] = kx[s:e][::-1].copy()
            ky[s:e] = ky[s:e][::-1].copy()


@kernel
def to_input_numbers(tri, order):
    """Kernel-vertex triangles renumbered in place to input numbers (``order``)."""
    for t in range(len(tri)):
        for k in range(3):
            tri[t, k] = order[tri[t, k]]
    return tri
