"""A whole constrained triangulation of a small, clean input in one call.

For a polygon of a few dozen vertices, the work of a CDT takes microseconds,
while each call into compiled code costs one or two, and each small numpy
step as much: the CDT made of a dozen kernel calls and many numpy steps
spent most of its time between them.  Here the same kernels run in one
call: checks, the Delaunay sweep, the constraint insertion (growing its
arrays itself), the classification of the regions and the cut.

Whatever needs more than that is left to the general driver
(``geotri.constrained``), which the caller runs from the start on a status
other than ``DONE``: input to refuse (with a message naming the row),
fewer than three distinct vertices or all collinear (a warning),
zero-length segments (a warning) and crossings that cannot be resolved.
Both give the same triangulation.  The caller leaves inputs of many polygon
parts (classified with a tree of their bounds) to the general driver.
"""
import numpy as np

from .cdt import (BUDGET_SPENT, FINISHED, NEED_ROOM, SNAP, insert_constraints,
                  new_workspace, start_insertion)
from .delaunay_sweep import (STABLE_ORDER_ROWS, copies_in_order, name_vertices,
                             number_vertices, sweep_begin, sweep_centre, sweep_chunk)
from .jit import kernel
from .parity import (classify_few_parts, cut_mesh, flood_removed, kept_vertices,
                     suspect_parts, triangles_at)
from .ranges import count_out_of_range

MAX_ROWS = STABLE_ORDER_ROWS   # larger inputs: the general driver (progress, chunks)
DONE, REFUSED, DEGENERATE, ZERO_LENGTH, UNRESOLVED = range(5)
BUDGET = 1 << 40  # segments per insertion call: all of them


@kernel
def ring_segments(ring_of_row):
    """The segments (r, r + 1) between consecutive rows of one ring."""
    n = ring_of_row.size
    k = 0
    for r in range(n - 1):
        k += ring_of_row[r] == ring_of_row[r + 1]
    seg = np.empty((k, 2), np.int64)
    s = 0
    for r in range(n - 1):
        if ring_of_row[r] == ring_of_row[r + 1]:
            seg[s, 0], seg[s, 1] = r, r + 1
            s += 1
    return seg


@kernel
def triangulate_polygon(xy, ring_of_row, part_of_ring, seeds, keep_exterior, lo, hi):
    """``triangulate_rows`` for the rings of one (multi)polygon, feature 0:
    ``ring_of_row`` is the ring of each row (closing rows included),
    ``part_of_ring`` the polygon part of each ring, numbered from 0."""
    seg = ring_segments(ring_of_row)
    seg_part = np.empty(seg.shape[0], np.int64)
    for s in range(seg.shape[0]):
        seg_part[s] = part_of_ring[ring_of_row[seg[s, 0]]]
    n_parts = part_of_ring[-1] + 1 if part_of_ring.size else 0
    return triangulate_rows(xy, seg, seg_part, np.zeros(n_parts, np.int64), seeds,
                            keep_exterior, False, lo, hi)


@kernel
def triangulate_rows(xy, seg, seg_part, part_feature, seeds, keep_exterior, remove_open,
                     lo, hi):
    """The constrained triangulation of the rows ``xy`` and the row pairs
    ``seg``, cut as ``geotri.triangulate`` cuts it.

    ``seg_part[s]`` is the polygon part of ring segment s (-1: a line), and
    ``part_feature[p]`` the feature of part p.  With parts, triangles
    outside all of them go unless ``keep_exterior``; without, those open to
    the hull go if ``remove_open``.  The regions of the hole ``seeds`` go.
    Nonzero coordinates must have magnitudes in [lo, hi].

    Returns ``(status, reals, ints, pairs, sizes)``, packed (numba boxes
    each returned array at a microsecond's cost; see ``unpack``): the
    Triangulation's points, triangles, half-edges, constraint ids, regions,
    source rows and vertex of each input row; the parts whose rings may
    cross (``parity.suspect_parts``); and of the uncut CDT, for the checks
    of ``validate`` and for z, its points, segments (rows and vertices),
    parts of the segments, vertex of each row, new number of each vertex, first row of each
    vertex, the segments each created vertex came from, the snap distance
    and its triangle count.  Only the status unless it is DONE.
    """
    n, k = xy.shape[0], seg.shape[0]
    if not _acceptable(xy, seg, seeds, lo, hi):
        return _failed(REFUSED)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    seed_rows, cx, cy, status = sweep_centre(x, y)
    if status != 0:
        return _failed(DEGENERATE)
    # A stable order, as geotri._cdt's for these sizes: points at equal
    # distance (cocircular input) then go in the same order in both drivers,
    # which then number the triangles alike (the triangles are the same anyway).
    distance = (x - cx) ** 2 + (y - cy) ** 2
    order = np.argsort(distance, kind="mergesort")
    leader, m = copies_in_order(x, y, distance, order)
    rows, vertex_at, vertex_of_row, first_row, seed_at = number_vertices(order, leader, m,
                                                                         seed_rows)
    room = max(64, k // 2)
    state = sweep_begin(x, y, rows, seed_at, cx, cy, 2 * room)
    if not sweep_chunk(*state, cx, cy, 0, m):
        return _failed(UNRESOLVED)
    tri0, half0, count0 = state[3], state[4], state[7]
    name_vertices(tri0, count0[0], vertex_at)
    vseg = np.empty((k, 2), np.int64)
    for s in range(k):
        vseg[s, 0], vseg[s, 1] = vertex_of_row[seg[s, 0]], vertex_of_row[seg[s, 1]]
        if vseg[s, 0] == vseg[s, 1]:
            return _failed(ZERO_LENGTH)
    mesh = _insert_all(x[first_row], y[first_row], tri0, half0, count0[0], room, vseg)
    if mesh[0] != DONE:
        return _failed(mesh[0])
    _, points, tri, half, constraint, created_from, snap = mesh
    n_parts = part_feature.size
    suspects = np.zeros(0, np.int64)
    if n_parts > 0:
        suspects = suspect_parts(tri, half, constraint, vseg, seg_part, n_parts,
                                 first_row.size, points.shape[0])
    keep, region = _cut_away(points, tri, half, constraint, seg, seg_part, part_feature,
                             vertex_of_row, seeds, keep_exterior, remove_open)
    ctri, chalf, cconstraint, new_id = cut_mesh(tri, half, constraint, keep, points.shape[0])
    cpoints, source, vertex_of_input = kept_vertices(points, first_row, new_id, vertex_of_row)
    kept_region = np.empty(ctri.size // 3, np.int64)
    t = 0
    for i in range(keep.size):
        if keep[i]:
            kept_region[t] = region[i]
            t += 1
    reals = np.concatenate((cpoints, points))
    ints = np.concatenate((ctri, chalf, cconstraint, kept_region, source, vertex_of_input,
                           suspects, new_id, first_row, vertex_of_row, seg_part))
    pairs = np.concatenate((seg, vseg, created_from))
    sizes = np.array([ctri.size // 3, cpoints.shape[0], suspects.size, points.shape[0],
                      first_row.size, tri.size // 3, k, seg_part.size], np.int64)
    return DONE, reals, ints, pairs, sizes, snap


def unpack(n_rows, reals, ints, pairs, sizes, snap):
    """The arrays of ``triangulate_rows``: ``(points, tri, half, constraint,
    region, source, vertex_of_input, suspects)`` and ``(points, seg, seg_part,
    vseg, vertex_of_row, new_id, first_row, created_from, snap, triangles)``
    of the uncut CDT."""
    m, nv, n_suspects, n_mesh, n_distinct, m_uncut, n_segments, n_parted = sizes.tolist()
    lengths = (3 * m, 3 * m, 3 * m, m, nv, n_rows, n_suspects, n_mesh, n_distinct, n_rows,
               n_parted)
    parts, start = [], 0
    for length in lengths:          # (np.split costs ten times as much)
        parts.append(ints[start:start + length])
        start += length
    (tri, half, constraint, region, source, vertex_of_input, suspects, new_id, first_row,
     vertex_of_row, seg_part) = parts
    out = (reals[:nv], tri, half, constraint, region, source, vertex_of_input, suspects)
    mesh = (reals[nv:], pairs[:n_segments], seg_part, pairs[n_segments:2 * n_segments],
            vertex_of_row, new_id, first_row, pairs[2 * n_segments:], snap, m_uncut)
    return out, mesh


@kernel
def _acceptable(xy, seg, seeds, lo, hi):
    """Finite coordinates in range, segment rows that exist."""
    for v in (xy, seeds):
        flat = v.ravel()
        for i in range(flat.size):
            if not np.isfinite(flat[i]):
                return False
        if count_out_of_range(flat, lo, hi) > 0:
            return False
    n = xy.shape[0]
    for s in range(seg.shape[0]):
        if not (0 <= seg[s, 0] < n and 0 <= seg[s, 1] < n):
            return False
    return True


@kernel
def _insert_all(x0, y0, tri0, half0, count, room, vseg):
    """Every segment into the Delaunay triangulation ``tri0[:3 * count]`` of
    (x0, y0), as ``geotri._cdt.constrained_mesh`` does it.

    Returns (status, points, tri, half, constraint, created_from, snap)."""
    n, k = x0.size, vseg.shape[0]
    ids = np.arange(k)
    (x, y, tri, half, fixed, hull_tri, vert_edge, created, extent, queue, work, sub,
     mark) = start_insertion(x0, y0, tri0, half0, count, room, vseg, ids)
    snap = SNAP * extent
    nv = np.array([n], np.int64)
    tcount = np.array([count], np.int64)
    qn = np.array([k], np.int64)
    stamp = np.zeros(1, np.int64)
    while True:
        queue, status = insert_constraints(x, y, nv, tri, half, fixed, hull_tri, tcount,
                                           vert_edge, queue, qn, created, n, BUDGET, work,
                                           sub, mark, stamp, snap * snap)
        if status == FINISHED:
            break
        if status != NEED_ROOM and status != BUDGET_SPENT:
            return _no_mesh(UNRESOLVED)
        if stamp[0] > 4 * k * k + 16 * k + 1000:
            return _no_mesh(UNRESOLVED)     # a cascade of crossings (geotri._cdt says more)
        if status == NEED_ROOM:
            cap = 2 * x.size
            x, y = _grown(x, cap, 0.0), _grown(y, cap, 0.0)
            hull_tri, vert_edge = _grown(hull_tri, cap, -1), _grown(vert_edge, cap, -1)
            created = _grown_rows(created, cap - n, -1)
            m3 = 3 * tcount[0]
            tri, half = _grown(tri[:m3], 6 * cap, 0), _grown(half[:m3], 6 * cap, 0)
            fixed = _grown(fixed[:m3], 6 * cap, 0)
            work, sub, mark = new_workspace(cap, 2 * cap)
    m = nv[0]
    m3 = 3 * tcount[0]
    points = np.empty((m, 2))
    points[:, 0], points[:, 1] = x[:m], y[:m]
    constraint = fixed[:m3] - 1
    return DONE, points, tri[:m3].copy(), half[:m3].copy(), constraint, created[:m - n].copy(), snap


@kernel
def _cut_away(points, tri, half, constraint, seg, seg_part, part_feature, vertex_of_row,
              seeds, keep_exterior, remove_open):
    """Per triangle of the CDT: whether it is kept, and its region (as
    geotri.constrained._classify)."""
    x, y = points[:, 0].copy(), points[:, 1].copy()
    m = tri.size // 3
    hit = triangles_at(x, y, tri, half, seeds[:, 0].copy(), seeds[:, 1].copy())
    if part_feature.size == 0:
        region = np.full(m, -1, np.int64)
        if not remove_open and seeds.shape[0] == 0:
            return np.ones(m, np.bool_), region
        return flood_removed(half, constraint, np.flatnonzero(hit), remove_open), region
    comp, region_of = classify_few_parts(x, y, tri, half, constraint, seg, seg_part,
                                         part_feature, vertex_of_row)
    keep_of = region_of >= 0
    if keep_exterior:
        keep_of[:] = True
    for t in range(m):
        if hit[t]:
            keep_of[comp[t]] = False
    keep = np.empty(m, np.bool_)
    region = np.empty(m, np.int64)
    for t in range(m):
        keep[t] = keep_of[comp[t]]
        region[t] = region_of[comp[t]]
    return keep, region


@kernel
def _grown(a, size, fill):
    out = np.full(size, fill, a.dtype)
    out[:a.size] = a
    return out


@kernel
def _grown_rows(a, rows, fill):
    out = np.full((rows, a.shape[1]), fill, a.dtype)
    out[:a.shape[0]] = a
    return out


@kernel
def _no_mesh(status):
    e = np.zeros(0, np.int64)
    return status, np.zeros((0, 2)), e, e, e, np.zeros((0, 2), np.int64), 0.0


@kernel
def _failed(status):
    e = np.zeros(0, np.int64)
    return status, np.zeros((0, 2)), e, np.zeros((0, 2), np.int64), e, 0.0
