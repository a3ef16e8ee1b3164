"""Ear clipping with convex/reflex/ear bookkeeping; holes joined by bridges.

Follows the classic method (Meisters' two-ears theorem; ElGindy, Everett &
Toussaint 1993 for the reflex-list ear test; Eberly's "Triangulation by Ear
Clipping" for the hole bridges):

1. each hole, from the rightmost one leftwards, is joined to the outer ring
   by a bridge from its rightmost vertex M to the nearest vertex P (x >= M.x)
   of the ring built so far that sees it -- checked exactly: open cones at
   both ends and no ring edge or earlier bridge touching PM.  The bridge
   duplicates M and P, giving one weakly simple ring.  O(n) per hole, and
   O(n) more per candidate P that does not see M (``bridge_steps`` runs it
   in bounded calls, for a caller that reports progress);
2. a vertex b with neighbours a, c is an ear when it is strictly convex
   and no reflex or flat vertex lies in the closed triangle abc (a vertex
   inside implies a reflex one inside, so only reflex vertices are looked
   at).  The candidates come from a uniform grid of the reflex vertices
   (about two cells per reflex vertex over the bounding box; only the cells
   under the triangle's bounding box are scanned; vertices that became
   convex are dropped from a cell when it is scanned).  At bridge ends
   (copied vertices) the diagonal ac must also lie inside the open cones at
   a and c, and copies of a triangle corner are skipped;
3. ears are cut walking forward from the last cut, except that a corner
   that has just become convex is tested next (long straight runs are then
   cut as a fan instead of one vertex per turn round the ring); reflex
   vertices that become convex leave the grid (clipping only shrinks
   angles).

Assumes simple, disjoint rings (outer CCW, holes CW).  O(n r) time with r
reflex vertices (O(n^2) worst), O(n) space.  Returns -1 (no ear found in a
full turn) instead of looping if the assumptions are broken.
"""
import numpy as np

from .jit import kernel
from .polygon_check import prepare_rings, to_input_numbers
from .polygon_common import edge_touches_segment, in_cone, ring_links, segments_cross_inside
from .predicates import orient2d

UNFINISHED = -2     # clip_steps: its steps ran out before the last ear


@kernel
def _orient_nodes(nx, ny, a, b, c):
    return orient2d(nx[a], ny[a], nx[b], ny[b], nx[c], ny[c])


@kernel
def _rightmost(x, y, lo, hi):
    best = lo
    for v in range(lo + 1, hi):
        if x[v] > x[best] or (x[v] == x[best] and y[v] > y[best]):
            best = v
    return best


@kernel
def _bridge_ok(x, y, ring_nxt, ring_prv, node_vert, nxt, prv, bridges, nb, c, m):
    """Whether node c of the merged ring sees hole vertex m through a bridge."""
    vc = node_vert[c]
    if not in_cone(x, y, node_vert[prv[c]], vc, node_vert[nxt[c]], m):
        return False
    if not in_cone(x, y, ring_prv[m], m, ring_nxt[m], vc):
        return False
    if edge_touches_segment(x, y, ring_nxt, vc, m):
        return False
    for k in range(nb):
        p, q = bridges[k, 0], bridges[k, 1]
        if segments_cross_inside(x[vc], y[vc], x[m], y[m], x[p], y[p], x[q], y[q]):
            return False
    return True


@kernel
def bridge_holes(x, y, ring_start):
    """One weakly simple ring through all rings: (node_vert, nxt, prv, start node).

    Nodes 0..n-1 are the vertices; each bridge adds two nodes (copies of its
    ends).  Returns start = -1 if some hole found no bridge.
    """
    node_vert, nxt, prv, bridging, state = bridge_setup(x, y, ring_start)
    start = bridge_steps(x, y, node_vert, nxt, prv, bridging, state, 1 << 62)
    return node_vert, nxt, prv, start


@kernel
def bridge_setup(x, y, ring_start):
    """Everything :func:`bridge_steps` works on: (node_vert, nxt, prv,
    bridging, state), the ring links before any bridge, and ``state`` at
    the first hole."""
    n = len(x)
    h = len(ring_start) - 2
    ring_nxt, ring_prv = ring_links(ring_start)
    size = n + 2 * h
    node_vert = np.empty(size, np.int64)
    node_vert[:n] = np.arange(n)
    nxt = np.empty(size, np.int64)
    prv = np.empty(size, np.int64)
    nxt[:n] = ring_nxt
    prv[:n] = ring_prv
    tops = np.empty(h, np.int64)
    keys = np.empty(h)
    for k in range(h):
        tops[k] = _rightmost(x, y, ring_start[k + 1], ring_start[k + 2])
        keys[k] = -x[tops[k]]
    queue = tops[np.argsort(keys, kind="mergesort")]        # rightmost hole first
    bridges = np.empty((h, 2), np.int64)
    cand = np.empty(size, np.int64)
    dist = np.empty(size)
    rank = np.empty(size, np.int64)
    state = np.array([0, -1, -1], np.int64)
    return node_vert, nxt, prv, (ring_nxt, ring_prv, queue, bridges, cand, dist, rank), state


@kernel
def bridge_steps(x, y, node_vert, nxt, prv, bridging, state, budget):
    """The bridges of :func:`bridge_holes` from ``state`` = [holes bridged,
    candidates listed for the next hole (-1: not yet), candidates tried in
    order of distance (-1: only the nearest)], for about ``budget`` units
    of work (a node visited, an edge or bridge tested; then ``state`` is
    updated, so that a caller can report progress between calls).

    Returns the start node 0 when every hole is bridged, -1 if a hole found
    no bridge, ``UNFINISHED`` when the budget ran out.  A hole whose nearest
    candidate is hidden tries the others nearest first, each test O(n):
    the work is cut between two tests.
    """
    ring_nxt, ring_prv, queue, bridges, cand, dist, rank = bridging
    n = len(x)
    nb, count, tried = state[0], state[1], state[2]
    work = 0
    while nb < len(queue):
        if work >= budget:
            state[0], state[1], state[2] = nb, count, tried
            return UNFINISHED
        m = queue[nb]
        if count < 0:
            count, visited = _candidates(x, y, node_vert, nxt, m, cand, dist)
            work += visited
            tried = -1
            continue
        found = -1
        if tried < 0:
            # The nearest candidate nearly always sees m: sort only when it does not.
            if count > 0:
                first = cand[np.argmin(dist[:count])]
                work += count + n + nb
                if _bridge_ok(x, y, ring_nxt, ring_prv, node_vert, nxt, prv, bridges, nb,
                              first, m):
                    found = first
            if found < 0:
                rank[:count] = np.argsort(dist[:count], kind="mergesort")
                work += count
                tried = 0
        else:
            while tried < count and work < budget:
                c = cand[rank[tried]]
                work += n + nb
                if _bridge_ok(x, y, ring_nxt, ring_prv, node_vert, nxt, prv, bridges, nb, c, m):
                    found = c
                    break
                tried += 1
            if found < 0 and tried >= count:
                return -1
        if found >= 0:
            bridges[nb, 0] = node_vert[found]
            bridges[nb, 1] = m
            _splice(node_vert, nxt, prv, found, m, n + 2 * nb)
            nb += 1
            count = -1
    state[0], state[1], state[2] = nb, count, tried
    return 0


@kernel
def _candidates(x, y, node_vert, nxt, m, cand, dist):
    """The nodes of the merged ring (through node 0) at or right of hole
    vertex m, with their squared distances to m, into ``cand``, ``dist``:
    (their count, the nodes visited)."""
    count = 0
    visited = 0
    c = 0
    while True:
        v = node_vert[c]
        if x[v] >= x[m]:
            cand[count] = c
            dist[count] = (x[v] - x[m]) ** 2 + (y[v] - y[m]) ** 2
            count += 1
        visited += 1
        c = nxt[c]
        if c == 0:
            break
    return count, visited


@kernel
def _splice(node_vert, nxt, prv, c, m, fresh):
    """Join the hole ring through m into the ring through c: c, m, ..., m', c'."""
    m2, c2 = fresh, fresh + 1
    node_vert[m2] = node_vert[m]
    node_vert[c2] = node_vert[c]
    after_c, before_m = nxt[c], prv[m]
    nxt[c] = m
    prv[m] = c
    nxt[before_m] = m2
    prv[m2] = before_m
    nxt[m2] = c2
    prv[c2] = m2
    nxt[c2] = after_c
    prv[after_c] = c2


@kernel
def node_coords(x, y, node_vert):
    return x[node_vert].copy(), y[node_vert].copy()


@kernel
def _same_point(nx, ny, p, q):
    return nx[p] == nx[q] and ny[p] == ny[q]


@kernel
def is_ear(nx, ny, nxt, prv, reflex, nreflex, b):
    """The ear test at node b (see the module docstring)."""
    a, c = prv[b], nxt[b]
    if _orient_nodes(nx, ny, a, b, c) <= 0:
        return False
    if not in_cone(nx, ny, prv[a], a, b, c) or not in_cone(nx, ny, b, c, nxt[c], a):
        return False
    lox = min(nx[a], nx[b], nx[c])
    hix = max(nx[a], nx[b], nx[c])
    loy = min(ny[a], ny[b], ny[c])
    hiy = max(ny[a], ny[b], ny[c])
    for k in range(nreflex):
        p = reflex[k]
        if p == a or p == b or p == c:
            continue
        if nx[p] < lox or nx[p] > hix or ny[p] < loy or ny[p] > hiy:
            continue
        if _same_point(nx, ny, p, a) or _same_point(nx, ny, p, b) or _same_point(nx, ny, p, c):
            continue
        if (_orient_nodes(nx, ny, a, b, p) >= 0 and _orient_nodes(nx, ny, b, c, p) >= 0
                and _orient_nodes(nx, ny, c, a, p) >= 0):
            return False
    return True


@kernel
def reflex_list(nx, ny, nxt, prv, size):
    """Nodes that are not strictly convex, and each node's slot (-1 if convex)."""
    reflex = np.empty(size, np.int64)
    slot = np.full(size, -1, np.int64)
    count = 0
    for v in range(size):
        if _orient_nodes(nx, ny, prv[v], v, nxt[v]) <= 0:
            reflex[count] = v
            slot[v] = count
            count += 1
    return reflex, slot, count


@kernel
def drop_if_convex(nx, ny, nxt, prv, reflex, slot, count, v):
    """Remove v from the reflex list if it became strictly convex; new count."""
    if slot[v] < 0 or _orient_nodes(nx, ny, prv[v], v, nxt[v]) <= 0:
        return count
    last = reflex[count - 1]
    reflex[slot[v]] = last
    slot[last] = slot[v]
    slot[v] = -1
    return count - 1


@kernel
def cut(nxt, prv, b):
    """Unlink node b from the ring."""
    a, c = prv[b], nxt[b]
    nxt[a] = c
    prv[c] = a


@kernel
def reflex_grid(nx, ny, nxt, prv):
    """A uniform grid of the non-convex nodes (the ear test's candidates).

    Returns (is_reflex, cell_start, cell_live, cell_item, geometry) with
    geometry = (gx, gy, x0, y0, sx, sy): about one cell per reflex node over
    the nodes' bounding box, cells numbered row by row.  Nodes that become
    convex are only unflagged; the ear test drops them from the cells it
    scans (``cell_live`` counts the entries still to look at).
    """
    size = len(nx)
    is_reflex = np.zeros(size, np.bool_)
    count = 0
    for v in range(size):
        if _orient_nodes(nx, ny, prv[v], v, nxt[v]) <= 0:
            is_reflex[v] = True
            count += 1
    x0, x1, y0, y1 = nx.min(), nx.max(), ny.min(), ny.max()
    w, h = x1 - x0, y1 - y0
    target = max(2 * count, 1)
    if not (w > 0) or not (h > 0):
        gx = target if w > 0 else 1
        gy = target if (h > 0 and not (w > 0)) else 1
    else:
        gx = min(max(int(np.sqrt(target * w / h)), 1), target)
        gy = min(max(target // gx, 1), target)
    sx = gx / w if w > 0 else 0.0
    sy = gy / h if h > 0 else 0.0
    cell = np.empty(size, np.int64)
    start = np.zeros(gx * gy + 1, np.int64)
    for v in range(size):
        if is_reflex[v]:
            cx = min(int((nx[v] - x0) * sx), gx - 1)
            cy = min(int((ny[v] - y0) * sy), gy - 1)
            cell[v] = cy * gx + cx
            start[cell[v] + 1] += 1
    for c in range(gx * gy):
        start[c + 1] += start[c]
    live = np.zeros(gx * gy, np.int64)
    item = np.empty(max(count, 1), np.int64)
    for v in range(size):
        if is_reflex[v]:
            c = cell[v]
            item[start[c] + live[c]] = v
            live[c] += 1
    return is_reflex, start, live, item, (gx, gy, x0, y0, sx, sy)


@kernel
def is_ear_grid(nx, ny, nxt, prv, twin, is_reflex, start, live, item, geometry, b):
    """The ear test at node b (module docstring), reflex candidates from the grid.

    The cone tests at a and c matter only where the ring touches itself, at
    the bridge ends (``twin``); elsewhere a convex corner whose closed
    triangle holds no other reflex or flat vertex is an ear.
    """
    a, c = prv[b], nxt[b]
    if _orient_nodes(nx, ny, a, b, c) <= 0:
        return False
    if twin[a] and not in_cone(nx, ny, prv[a], a, b, c):
        return False
    if twin[c] and not in_cone(nx, ny, b, c, nxt[c], a):
        return False
    gx, gy, x0, y0, sx, sy = geometry
    lox = min(nx[a], nx[b], nx[c])
    hix = max(nx[a], nx[b], nx[c])
    loy = min(ny[a], ny[b], ny[c])
    hiy = max(ny[a], ny[b], ny[c])
    cx0 = min(int((lox - x0) * sx), gx - 1)
    cx1 = min(int((hix - x0) * sx), gx - 1)
    cy0 = min(int((loy - y0) * sy), gy - 1)
    cy1 = min(int((hiy - y0) * sy), gy - 1)
    for cy in range(cy0, cy1 + 1):
        for cx in range(cx0, cx1 + 1):
            cell = cy * gx + cx
            i = start[cell]
            while i < start[cell] + live[cell]:
                p = item[i]
                if not is_reflex[p]:
                    live[cell] -= 1
                    item[i] = item[start[cell] + live[cell]]
                    continue
                i += 1
                if p == a or p == b or p == c:
                    continue
                if nx[p] < lox or nx[p] > hix or ny[p] < loy or ny[p] > hiy:
                    continue
                if (_same_point(nx, ny, p, a) or _same_point(nx, ny, p, b)
                        or _same_point(nx, ny, p, c)):
                    continue
                if (_orient_nodes(nx, ny, a, b, p) >= 0 and _orient_nodes(nx, ny, b, c, p) >= 0
                        and _orient_nodes(nx, ny, c, a, p) >= 0):
                    return False
    return True


@kernel
def clip(nx, ny, nxt, prv, twin, start, size, out):
    """Clip ears of the ring through ``start`` (``size`` nodes) into out (rows of nodes).

    ``twin[v]``: node v has a copy (a bridge end).

    Returns the number of triangles written, or -1 if no ear was found in a
    full turn (broken assumptions).
    """
    is_reflex, cstart, live, item, geometry = reflex_grid(nx, ny, nxt, prv)
    state = np.array([start, start, size, 0], np.int64)
    return clip_steps(nx, ny, nxt, prv, twin, is_reflex, cstart, live, item, geometry, state,
                      out, 1 << 62)


@kernel
def clip_steps(nx, ny, nxt, prv, twin, is_reflex, cstart, live, item, geometry, state, out,
               steps):
    """``clip`` for at most ``steps`` ear tests, from ``state`` = [ear, stop,
    nodes remaining, triangles written] (updated): a bounded call, so a
    caller can report progress.  Returns ``clip``'s result, or ``UNFINISHED``."""
    ear, stop, remaining, m = state[0], state[1], state[2], state[3]
    for _ in range(steps):
        if remaining <= 3:
            break
        if is_ear_grid(nx, ny, nxt, prv, twin, is_reflex, cstart, live, item, geometry, ear):
            a, c = prv[ear], nxt[ear]
            out[m, 0], out[m, 1], out[m, 2] = a, ear, c
            m += 1
            cut(nxt, prv, ear)
            remaining -= 1
            # Clipping only shrinks the angles at a and c: a reflex one may
            # become convex, never the other way round.
            ear = nxt[c]
            if is_reflex[c] and _orient_nodes(nx, ny, prv[c], c, nxt[c]) > 0:
                is_reflex[c] = False
                ear = c
            if is_reflex[a] and _orient_nodes(nx, ny, prv[a], a, nxt[a]) > 0:
                is_reflex[a] = False
                ear = a
            # Continue past the cut (spreads the cuts around the ring: better
            # shaped triangles than re-testing a at once), except at a corner
            # that just became convex: it is the likely next ear, and going
            # round first would make a long straight run (flat vertices,
            # which only become convex one by one from its ends) cost a full
            # turn per vertex, O(n^2).
            stop = ear
            continue
        ear = nxt[ear]
        if ear == stop:
            return -1
    state[0], state[1], state[2], state[3] = ear, stop, remaining, m
    if remaining > 3:
        return UNFINISHED
    a, c = prv[ear], nxt[ear]
    if _orient_nodes(nx, ny, a, ear, c) <= 0:
        return -1
    out[m, 0], out[m, 1], out[m, 2] = a, ear, c
    return m + 1


@kernel
def clip_setup(x, y, node_vert, nxt, prv, start):
    """Everything ``clip_steps`` works on, for the ring that the bridges
    made (:func:`bridge_holes`, or :func:`bridge_steps` done): (nx, ny, nxt,
    prv, twin, is_reflex, cell_start, cell_live, cell_item, geometry,
    state, out)."""
    size = len(node_vert)
    out = np.empty((max(size - 2, 0), 3), np.int64)
    nx, ny = node_coords(x, y, node_vert)
    twin = np.zeros(size, np.bool_)
    for v in range(len(x), size):
        twin[v] = True
        twin[node_vert[v]] = True
    is_reflex, cstart, live, item, geometry = reflex_grid(nx, ny, nxt, prv)
    state = np.array([start, start, size, 0], np.int64)
    return nx, ny, nxt, prv, twin, is_reflex, cstart, live, item, geometry, state, out


@kernel
def clipped_triangles(node_vert, out, m):
    """The first m rows of ``out`` (nodes) as vertex numbers."""
    tri = np.empty((max(m, 0), 3), np.int64)
    for t in range(m):
        for k in range(3):
            tri[t, k] = node_vert[out[t, k]]
    return tri


@kernel
def triangulate(x, y, ring_start):
    """Ear-clipping triangulation; (m, 3) vertex rows, or None-like empty on failure.

    Returns (triangles, ok).
    """
    node_vert, nxt, prv, start = bridge_holes(x, y, ring_start)
    size = len(node_vert)
    out = np.empty((max(size - 2, 0), 3), np.int64)
    if start < 0:
        return out[:0], False
    nx, ny = node_coords(x, y, node_vert)
    twin = np.zeros(size, np.bool_)
    for v in range(len(x), size):
        twin[v] = True
        twin[node_vert[v]] = True
    m = clip(nx, ny, nxt, prv, twin, start, size, out)
    if m < 0:
        return out[:0], False
    return clipped_triangles(node_vert, out, m), True


@kernel
def triangulate_rings(coords, ring_len, strip):
    """The door and ear clipping in one call (the public fast path).

    Returns (door code, triangles in input numbers, ok); the code is
    ``polygon_check.OK`` or the code of the contract's first violation
    (``polygon_check.prepare_rings`` gives the details for the message).
    """
    _, order, ring_start, kx, ky, code, _, _ = prepare_rings(coords, ring_len, strip)
    if code != 0:
        return code, np.empty((0, 3), np.int64), False
    tri, ok = triangulate(kx, ky, ring_start)
    return code, to_input_numbers(tri, order), ok
