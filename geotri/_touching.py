"""Polygons whose rings touch at points, made ready for the polygon kernels.

A valid (OGC) polygon may have a hole touching the exterior, or two holes
touching, at single points.  The kernels of :mod:`geotri.polygon` need
simple, pairwise disjoint rings, so such a polygon is rewritten:

1. a vertex lying inside another ring's edge is inserted into that edge;
2. at each touch point the ring links are re-paired so that each occurrence
   of the point bounds one wedge of the domain (rings that touch become one
   weakly simple ring);
3. every occurrence whose wedge is convex moves a tiny ``eps`` along its
   wedge's bisector (the non-convex wedge, at most one per point, stays):
   the rings become simple and disjoint, and no moved copy sees another
   (the segment between two copies leaves both convex wedges at once).

Triangles of the moved polygon are renumbered to input numbers (the lowest
number of the vertices at a point) and checked exactly against the input
coordinates.  A moved copy leaves the lines through its point, so a
triangle along such a line (a collinear run of the ring next to a touch
point) comes back flat; :func:`unflatten` flips it away.  A failed check is
retried with a smaller ``eps``.
"""
import functools
from typing import NamedTuple

import numpy as np

from ._kernels import deferred
from .errors import InputError
from .predicates import orient2d as orient2d_many

_check = deferred("polygon_check")
_kernel_predicates = deferred("predicates")


class Layout(NamedTuple):
    """The rewritten rings: input-coordinate occurrences ``x``, ``y`` ring
    by ring (``ring_start``; exterior first), the input number of each
    (``number``), the occurrences to move and their unit directions."""
    x: np.ndarray
    y: np.ndarray
    ring_start: np.ndarray
    number: np.ndarray
    moved: np.ndarray
    direction: np.ndarray

    def epsilons(self):
        """Moving distances to try, largest first: relative to the extent,
        and never below a few units in the last place of the coordinates."""
        extent = max(np.ptp(self.x), np.ptp(self.y))
        floor = 4 * np.spacing(max(np.abs(self.x).max(), np.abs(self.y).max()))
        return [max(extent * 2.0 ** -k, floor) for k in (20, 32, 44)]

    def coords(self, eps):
        """(n, 2) coordinates with the occurrences moved by ``eps``."""
        xy = np.c_[self.x, self.y]
        xy[self.moved] += eps * self.direction
        return xy

    def accepts(self, tri, xy):
        """The exact check of triangles (input numbers) found on moved rings:
        the count of a triangulation, all counter-clockwise at ``xy``."""
        count = len(self.x) + 2 * (len(self.ring_start) - 2) - 2
        return len(tri) == count and bool((_orientations(tri, xy) > 0).all())


def ring_name(k):
    return "exterior" if k == 0 else f"hole {k - 1}"


def layout(kx, ky, order, ring_start, touch_scan=None):
    """The rewritten rings (module docstring) of kernel rings that touch.

    ``kx``, ``ky``, ``order``, ``ring_start`` as ``prepare_rings`` returns
    them; ``touch_scan`` a function like ``polygon_check.touch_scan`` (the
    default), as one that runs it in steps.  Raises InputError where the
    rings do more than touch at points.
    """
    kx, ky, order = kx.copy(), ky.copy(), order.copy()
    _check.orient_rings(order, kx, ky, ring_start)    # right for simple rings, checked next
    a, b, on_edge = (touch_scan or _check.touch_scan)(kx, ky, ring_start)
    if a >= 0:
        _raise_conflict(kx, ky, ring_start, a, b)
    x, y, number, ring = _insert_on_edges(kx, ky, order, ring_start, on_edge)
    nxt, _ = _check._links(np.r_[0, np.cumsum(np.bincount(ring))])
    groups = _touch_points(x, y)
    prv = np.empty_like(nxt)
    prv[nxt] = np.arange(len(nxt))
    for g in groups:
        _repair(x, y, nxt, prv, g)
    prv[nxt] = np.arange(len(nxt))
    rings = _rings_of_links(nxt, ring)
    _check_topology(rings, ring, groups, x, y)
    sequence = np.concatenate(rings)
    start = np.r_[0, np.cumsum([len(r) for r in rings])].astype(np.int64)
    canon = _lowest_numbers(number, groups)
    moved, direction = _moves(x, y, nxt, prv, groups)
    new_index = np.empty(len(x), np.int64)
    new_index[sequence] = np.arange(len(x))
    return Layout(x[sequence], y[sequence], start, canon[sequence], new_index[moved], direction)


def _raise_conflict(kx, ky, ring_start, a, b):
    nxt, ring = _check._links(ring_start)
    at = _check._crossing_point(kx[a], ky[a], kx[nxt[a]], ky[nxt[a]],
                                kx[b], ky[b], kx[nxt[b]], ky[nxt[b]])
    at = (float(at[0]), float(at[1]))
    ra, rb = int(ring[a]), int(ring[b])
    if ra == rb:
        raise InputError(f"{ring_name(ra)} is not simple (it crosses or touches itself "
                         f"near {at})")
    raise InputError(f"{ring_name(ra)} and {ring_name(rb)} cross or overlap near {at}: rings "
                     "may touch only at single points")


def _insert_on_edges(kx, ky, order, ring_start, on_edge):
    """Occurrences ring by ring, with each vertex lying inside another ring's
    edge inserted into that edge (in order along it)."""
    nxt, ring = _check._links(ring_start)
    v = np.flatnonzero(on_edge >= 0)
    e = on_edge[v]
    # Exactly on the edge: one coordinate orders them exactly along it
    # (x unless the edge is vertical), negated where it decreases.
    dx, dy = kx[nxt[e]] - kx[e], ky[nxt[e]] - ky[e]
    along = np.where(dx != 0, np.where(dx > 0, kx[v], -kx[v]), np.where(dy > 0, ky[v], -ky[v]))
    by = np.lexsort((along, e))
    seq = np.insert(np.arange(len(kx)), e[by] + 1, v[by])
    ring = np.insert(ring, e[by] + 1, ring[e[by]])
    return kx[seq], ky[seq], order[seq], ring


def _touch_points(x, y):
    """Groups (arrays) of occurrences at one point, two or more each."""
    by = np.lexsort((y, x))
    same = (x[by][1:] == x[by][:-1]) & (y[by][1:] == y[by][:-1])
    first = np.flatnonzero(np.r_[True, ~same])
    end = np.r_[first[1:], len(by)]
    shared = np.flatnonzero(end - first > 1)      # (np.split of every point: seconds)
    return [by[first[k]:end[k]] for k in shared.tolist()]


def _half(dx_pos, dx_zero, dy_pos, dy_zero):
    """0 for directions with angle in [0, pi), 1 for [pi, 2 pi)."""
    return 0 if dy_pos or (dy_zero and dx_pos) else 1


def _ccw_order(px, py, targets):
    """Indices of ``targets`` (points) sorted counter-clockwise around p, exactly."""
    def half(t):
        tx, ty = targets[t]
        return _half(tx > px, tx == px, ty > py, ty == py)

    def cmp(s, t):
        hs, ht = half(s), half(t)
        if hs != ht:
            return hs - ht
        o = _kernel_predicates.orient2d(px, py, *targets[s], *targets[t])
        return -1 if o > 0 else (1 if o < 0 else 0)
    return sorted(range(len(targets)), key=functools.cmp_to_key(cmp))


def _repair(x, y, nxt, prv, group):
    """Re-pair the links at one touch point so each occurrence bounds one wedge.

    With the domain on the left of every ring, the domain at p lies
    counter-clockwise from an outgoing edge to the next incoming one; so
    around p the edges alternate out, in, and the occurrence whose incoming
    edge closes a wedge continues along the outgoing edge that opens it.
    """
    px, py = x[group[0]], y[group[0]]
    rays = [(o, True) for o in group] + [(o, False) for o in group]
    targets = [(x[nxt[o]], y[nxt[o]]) if out else (x[prv[o]], y[prv[o]]) for o, out in rays]
    around = [rays[i] for i in _ccw_order(px, py, targets)]
    if any(around[i][1] == around[i - 1][1] for i in range(len(around))):
        raise InputError(f"rings touch at {(float(px), float(py))} but overlap there "
                         "(a hole outside the exterior, or inside another hole)")
    new_next = {}
    for i, (o, out) in enumerate(around):
        if out:
            closing = around[(i + 1) % len(around)][0]
            new_next[closing] = nxt[o]
    for o, n in new_next.items():
        nxt[o] = n


def _rings_of_links(nxt, ring):
    """The cycles of ``nxt``, the one through the exterior first."""
    sequence, start = _check.cycles(nxt)
    rings = [sequence[a:b] for a, b in zip(start[:-1].tolist(), start[1:].tolist())]
    rings.sort(key=lambda c: 0 if (ring[c] == 0).any() else 1)
    return rings


def _check_topology(rings, ring, groups, x, y):
    """Touching rings must form a forest: then every group of touching rings
    became one ring, the exterior's group the exterior.  A cycle of touches
    (or two touches between the same rings) cuts the interior in pieces."""
    parent = list(range(int(ring.max()) + 1))

    def root(r):
        while parent[r] != r:
            parent[r] = parent[parent[r]]
            r = parent[r]
        return r

    for g in groups:
        rs = [root(int(r)) for r in ring[g]]
        for r in rs[1:]:
            if root(r) == root(rs[0]):
                px, py = float(x[g[0]]), float(y[g[0]])
                raise InputError(f"rings touch at {(px, py)} and close a loop of touches: "
                                 "the polygon's interior is disconnected")
            parent[root(r)] = root(rs[0])
    components = len({root(r) for r in range(len(parent))})
    if len(rings) != components or sum((ring[c] == 0).any() for c in rings) != 1:
        raise InputError("rings touch in a way that disconnects the polygon's interior")


def _lowest_numbers(number, groups):
    """The lowest input number of the vertices at each occurrence's point."""
    canon = number.copy()
    for g in groups:
        canon[g] = number[g].min()
    return canon


def _moves(x, y, nxt, prv, groups):
    """Occurrences to move and their unit bisector directions (module docstring)."""
    moved, direction = [], []
    for g in groups:
        still = 0
        for o in g.tolist():
            p, a, b = (x[o], y[o]), (x[prv[o]], y[prv[o]]), (x[nxt[o]], y[nxt[o]])
            if _kernel_predicates.orient2d(*a, *p, *b) <= 0:
                still += 1
                continue
            u = np.array(a) - p
            w = np.array(b) - p
            d = u / np.hypot(*u) + w / np.hypot(*w)
            moved.append(o)
            direction.append(d / np.hypot(*d))
        if still > 1:
            raise InputError(f"rings touch at {(float(x[g[0]]), float(y[g[0]]))} with two "
                             "non-convex wedges: they overlap there")
    return np.array(moved, np.int64), np.array(direction, np.float64).reshape(-1, 2)


def unflatten(tri, xy):
    """Flip away the flat triangles of ``tri`` (rows of input numbers), or None.

    A flat triangle a, b, c with b between a and c shares its long side
    with a triangle a, c, w; the two become a, b, w and b, c, w, which
    cover the same area.  None if a triangle is clockwise, or a flat one
    has no neighbour to flip with (then the caller retries).
    """
    tri = tri.copy()
    o = _orientations(tri, xy)
    if (o < 0).any():
        return None
    flat = [int(t) for t in np.flatnonzero(o == 0)]
    if not flat:
        return tri
    owner = {(r[k], r[(k + 1) % 3]): t for t, r in enumerate(tri.tolist()) for k in range(3)}
    for _ in range(8 * len(flat) + 8):
        if not flat:
            return tri
        t = flat.pop()
        if _orientations(tri[t:t + 1], xy)[0] != 0:
            continue
        a, b, c = _middle_second(tri[t], xy)
        u = owner.get((a, c))
        if u is None:
            return None
        w = next(int(v) for v in tri[u] if v != a and v != c)
        for old in (t, u):
            r = tri[old]
            for k in range(3):
                owner.pop((int(r[k]), int(r[(k + 1) % 3])), None)
        tri[t], tri[u] = (a, b, w), (b, c, w)
        for new in (t, u):
            r = tri[new]
            owner.update({(int(r[k]), int(r[(k + 1) % 3])): new for k in range(3)})
        flat += [v for v in (t, u) if _orientations(tri[v:v + 1], xy)[0] == 0]
    return None


def _orientations(tri, xy):
    return orient2d_many(xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]])


def _middle_second(row, xy):
    """The corners of a flat triangle rotated so the middle one is second,
    ending with the long side (c, a) traversed like the triangle does."""
    r = [int(v) for v in row]
    for k in range(3):
        a, b, c = r[k - 1], r[k], r[(k + 1) % 3]
        axis = 0 if xy[a, 0] != xy[c, 0] else 1
        if min(xy[a, axis], xy[c, axis]) < xy[b, axis] < max(xy[a, axis], xy[c, axis]):
            return a, b, c
    return r[0], r[1], r[2]      # two corners coincide: no flip can help
