"""Kernels of surface information: draping lines on a TIN, planes of triangles,
and the parts of triangles above a level of a linear function.

* ``drape_lines``: every segment of a polyline is cut wherever it crosses
  a TIN edge or passes through a TIN vertex.  The candidate triangles are
  those listed (``tin.triangle_grid``) in the grid cells the segment runs
  through; which edges it crosses is decided by the exact ``orient2d``
  (a proper crossing needs strictly opposite signs on both lines; a vertex
  is hit when it is exactly on the segment).  The crossing point is
  computed from the edge, from its lower-numbered vertex, so the two
  triangles at an edge give the same bits, and its z is the edge's linear
  z there: the draped line lies on the surface.  Between two consecutive
  breaks the segment is inside one triangle or outside the TIN (decided at
  the middle of the piece, by the same closed containment test); pieces
  outside end a part, so a line crossing a hole comes back as two parts.
* ``plane_values``: z of a given triangle's plane at points (barycentric
  weights, not clamped: for points a rounding off the triangle); exactly a
  corner's z at that corner.
* ``clip_polygons`` / ``polygon_integrals``: the part of each convex
  polygon where a linear function is above (or below) a level
  (Sutherland-Hodgman on one line), and the area and integral of the
  function over each polygon.

Arrays only; triangles counter-clockwise, flat, half-edge ``e`` in triangle
``e // 3``.
"""
import math

import numpy as np

from .halfedge import next_edge
from .jit import kernel
from .predicates import orient2d


@kernel
def drape_lines(xy, z, tri, start, items, x0, y0, cell, nx, ny, coords, line_start):
    """Drape polylines (``coords[line_start[i]:line_start[i + 1]]``) on a TIN.

    Returns ``(out, part_start, part_line)``: the (x, y, z, k) points of
    every part (CSR ``part_start``; k: the row of ``coords`` starting the
    segment the point lies on) and the line each part comes from.  A line
    off the TIN has no part.
    """
    m = tri.size // 3
    stamp = np.full(m, -1, np.int64)
    out = np.empty((max(coords.shape[0] * 2, 16), 4))
    n_out = 0
    part_start = np.zeros(coords.shape[0] + 1, np.int64)
    part_line = np.empty(coords.shape[0], np.int64)
    n_parts = 0
    cand = np.empty(64, np.int64)
    brk = np.empty((64, 4))           # t, x, y, z of the breaks of one segment
    seg_id = 0
    for line in range(line_start.size - 1):
        open_part = False
        for k in range(line_start[line], line_start[line + 1] - 1):
            px, py = coords[k, 0], coords[k, 1]
            qx, qy = coords[k + 1, 0], coords[k + 1, 1]
            if px == qx and py == qy:
                continue
            cand, nc = _candidates(xy, tri, start, items, x0, y0, cell, nx, ny,
                                   px, py, qx, qy, stamp, seg_id, cand)
            seg_id += 1
            brk, nb = _breaks(xy, z, tri, cand, nc, px, py, qx, qy, brk)
            for i in range(nb - 1):
                mx = 0.5 * (brk[i, 1] + brk[i + 1, 1])
                my = 0.5 * (brk[i, 2] + brk[i + 1, 2])
                middle = _z_at_any(xy, z, tri, cand, nc, mx, my)
                if middle != middle:                  # this piece is off the TIN
                    if open_part:
                        n_parts, n_out = _close_part(part_start, n_parts, n_out)
                    open_part = False
                    continue
                if not open_part:
                    if n_parts + 2 >= part_line.size:
                        part_line = _grown_int(part_line)
                        part_start = _grown_int(part_start)
                    part_line[n_parts] = line
                    part_start[n_parts] = n_out
                    open_part = True
                    out, n_out = _append(out, n_out, part_start[n_parts],
                                         brk[i, 1], brk[i, 2], brk[i, 3], k)
                out, n_out = _append(out, n_out, part_start[n_parts],
                                     brk[i + 1, 1], brk[i + 1, 2], brk[i + 1, 3], k)
        if open_part:
            n_parts, n_out = _close_part(part_start, n_parts, n_out)
    return out[:n_out].copy(), part_start[:n_parts + 1].copy(), part_line[:n_parts].copy()


@kernel
def _close_part(part_start, n_parts, n_out):
    """End the open part at ``n_out`` points; a part of one point is dropped.
    Returns the counts of parts and points after it."""
    if n_out - part_start[n_parts] >= 2:
        n_parts += 1
        part_start[n_parts] = n_out
        return n_parts, n_out
    return n_parts, part_start[n_parts]


@kernel
def _append(out, n, first, x, y, zz, k):
    """Add a point to the part that starts at ``first``, unless it repeats
    the part's last one (the end of the previous piece or segment)."""
    if n > first and out[n - 1, 0] == x and out[n - 1, 1] == y:
        return out, n
    if n == out.shape[0]:
        bigger = np.empty((2 * n, 4))
        bigger[:n] = out
        out = bigger
    out[n, 0], out[n, 1], out[n, 2], out[n, 3] = x, y, zz, k
    return out, n + 1


@kernel
def _grown_int(a):
    bigger = np.zeros(2 * a.size + 2, np.int64)
    bigger[:a.size] = a
    return bigger


@kernel
def _candidates(xy, tri, start, items, x0, y0, cell, nx, ny, px, py, qx, qy, stamp, seg_id,
                cand):
    """The triangles listed in the grid cells segment PQ runs through (with a
    margin of one cell), each once."""
    nc = 0
    ylo, yhi = min(py, qy), max(py, qy)
    j0 = _clamp(int(math.floor((ylo - y0) / cell)) - 1, ny)
    j1 = _clamp(int(math.floor((yhi - y0) / cell)) + 1, ny)
    for j in range(j0, j1 + 1):
        # The x range of the segment within this row of cells.
        b0, b1 = max(ylo, y0 + j * cell), min(yhi, y0 + (j + 1) * cell)
        if py == qy or b0 > b1:
            xa, xb = px, qx
        else:
            xa = px + (b0 - py) * (qx - px) / (qy - py)
            xb = px + (b1 - py) * (qx - px) / (qy - py)
        i0 = _clamp(int(math.floor((min(xa, xb) - x0) / cell)) - 1, nx)
        i1 = _clamp(int(math.floor((max(xa, xb) - x0) / cell)) + 1, nx)
        for i in range(i0, i1 + 1):
            c = j * nx + i
            for s in range(start[c], start[c + 1]):
                t = items[s]
                if stamp[t] == seg_id:
                    continue
                stamp[t] = seg_id
                if nc == cand.size:
                    bigger = np.empty(2 * nc, np.int64)
                    bigger[:nc] = cand
                    cand = bigger
                cand[nc] = t
                nc += 1
    return cand, nc


@kernel
def _clamp(i, n):
    return min(max(i, 0), n - 1)


@kernel
def _breaks(xy, z, tri, cand, nc, px, py, qx, qy, brk):
    """The breaks (t, x, y, z) of segment PQ, sorted along it, each once:
    its ends (z NaN off the TIN), the TIN vertices on it and its proper
    crossings of TIN edges."""
    nb = 0
    brk, nb = _add_break(brk, nb, 0.0, px, py, _z_at_any(xy, z, tri, cand, nc, px, py))
    brk, nb = _add_break(brk, nb, 1.0, qx, qy, _z_at_any(xy, z, tri, cand, nc, qx, qy))
    dx, dy = qx - px, qy - py
    length2 = dx * dx + dy * dy
    for s in range(nc):
        t = cand[s]
        for e in range(3 * t, 3 * t + 3):
            a, b = tri[e], tri[next_edge(e)]
            if a > b:
                a, b = b, a
            oa = orient2d(px, py, qx, qy, xy[a, 0], xy[a, 1])
            ob = orient2d(px, py, qx, qy, xy[b, 0], xy[b, 1])
            if oa == 0.0 and _within(px, py, qx, qy, xy[a, 0], xy[a, 1]):
                u = ((xy[a, 0] - px) * dx + (xy[a, 1] - py) * dy) / length2
                brk, nb = _add_break(brk, nb, u, xy[a, 0], xy[a, 1], z[a])
            if (oa < 0.0 < ob) or (ob < 0.0 < oa):
                op = orient2d(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], px, py)
                oq = orient2d(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], qx, qy)
                if (op < 0.0 < oq) or (oq < 0.0 < op):
                    # Along the edge from its lower-numbered vertex: the
                    # same bits from both of its triangles.
                    f = oa / (oa - ob)
                    x = xy[a, 0] + f * (xy[b, 0] - xy[a, 0])
                    y = xy[a, 1] + f * (xy[b, 1] - xy[a, 1])
                    u = min(max(op / (op - oq), 0.0), 1.0)
                    brk, nb = _add_break(brk, nb, u, x, y, z[a] + f * (z[b] - z[a]))
    return _sorted_distinct(brk, nb)


@kernel
def _within(px, py, qx, qy, x, y):
    """Is (x, y), known to be on the line PQ, between P and Q?"""
    return min(px, qx) <= x <= max(px, qx) and min(py, qy) <= y <= max(py, qy)


@kernel
def _add_break(brk, nb, u, x, y, zz):
    if nb == brk.shape[0]:
        bigger = np.empty((2 * nb, 4))
        bigger[:nb] = brk
        brk = bigger
    brk[nb, 0], brk[nb, 1], brk[nb, 2], brk[nb, 3] = u, x, y, zz
    return brk, nb + 1


@kernel
def _sorted_distinct(brk, nb):
    """Breaks in order of t; one per place (an edge is seen from both of its
    triangles, a vertex from all of its)."""
    order = np.argsort(brk[:nb, 0], kind="mergesort")
    # The ends first and last whatever rounding gave the crossings near them.
    out = np.empty((nb, 4))
    n = 0
    for k in order:
        if k < 2:
            continue
        x, y = brk[k, 1], brk[k, 2]
        if (x == brk[0, 1] and y == brk[0, 2]) or (x == brk[1, 1] and y == brk[1, 2]):
            continue
        duplicate = False
        for j in range(n - 1, max(n - 8, 0) - 1, -1):    # equal t: neighbours in order
            if out[j, 1] == x and out[j, 2] == y:
                duplicate = True
                break
        if not duplicate:
            out[n] = brk[k]
            n += 1
    result = np.empty((n + 2, 4))
    result[0] = brk[0]
    result[1:n + 1] = out[:n]
    result[n + 1] = brk[1]
    return result, n + 2


@kernel
def _z_at_any(xy, z, tri, cand, nc, x, y):
    """z at (x, y) on the first candidate triangle containing it (closed); NaN if none."""
    for s in range(nc):
        value = _z_in(xy, z, tri, cand[s], x, y)
        if value == value:
            return value
    return np.nan


@kernel
def _z_in(xy, z, tri, t, x, y):
    """z of triangle ``t`` at (x, y) if the closed triangle holds it, else NaN."""
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    sa = orient2d(xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1], x, y)
    sb = orient2d(xy[c, 0], xy[c, 1], xy[a, 0], xy[a, 1], x, y)
    sc = orient2d(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], x, y)
    if sa < 0 or sb < 0 or sc < 0:
        return np.nan
    return _plane_at(xy, z, a, b, c, x, y)


@kernel
def _plane_at(xy, z, a, b, c, x, y):
    """z of the plane through corners a, b, c at (x, y); a corner's own z there."""
    if x == xy[a, 0] and y == xy[a, 1]:
        return z[a]
    if x == xy[b, 0] and y == xy[b, 1]:
        return z[b]
    if x == xy[c, 0] and y == xy[c, 1]:
        return z[c]
    # Coordinates relative to the point: small numbers, little cancellation.
    wa = _cross(xy[b, 0] - x, xy[b, 1] - y, xy[c, 0] - x, xy[c, 1] - y)
    wb = _cross(xy[c, 0] - x, xy[c, 1] - y, xy[a, 0] - x, xy[a, 1] - y)
    wc = _cross(xy[a, 0] - x, xy[a, 1] - y, xy[b, 0] - x, xy[b, 1] - y)
    total = wa + wb + wc
    if total == 0.0:
        return (z[a] + z[b] + z[c]) / 3.0
    return (wa * z[a] + wb * z[b] + wc * z[c]) / total


@kernel
def _cross(ux, uy, vx, vy):
    return ux * vy - uy * vx


@kernel
def plane_values(xy, z, tri, where, points):
    """``out[i, j]``: z of triangle ``where[i]``'s plane at ``points[i, j]``."""
    out = np.empty(points.shape[:2])
    for i in range(points.shape[0]):
        t = where[i]
        a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        for j in range(points.shape[1]):
            out[i, j] = _plane_at(xy, z, a, b, c, points[i, j, 0], points[i, j, 1])
    return out


@kernel
def clip_polygons(xy, value, start, level, above, strict):
    """The part of each convex polygon where a linear function is above
    ``level`` (``above``) or below it; ``strict``: > (<) rather than >= (<=).

    ``xy`` (n, 2) and ``value`` (n,): the corners (CSR ``start``, counter-
    clockwise, not closed) and the function there.  Returns ``(xy, value,
    start, owner)`` of the parts (Sutherland-Hodgman on one line: a convex
    polygon stays one convex polygon, with at most one corner more) and the
    polygon each came from; a polygon with no such part has none.  New
    corners lie on the line, with ``value`` exactly ``level``.
    """
    k = start.size - 1
    out = np.empty((xy.shape[0] + 2 * k, 2))
    out_value = np.empty(xy.shape[0] + 2 * k)
    out_start = np.zeros(k + 1, np.int64)
    owner = np.empty(k, np.int64)
    n, p = 0, 0
    sign = 1.0 if above else -1.0
    for t in range(k):
        first = n
        lo, hi = start[t], start[t + 1]
        for j in range(lo, hi):
            jn = j + 1 if j + 1 < hi else lo
            hj, hn = sign * (value[j] - level), sign * (value[jn] - level)
            in_j = hj > 0.0 if strict else hj >= 0.0
            in_n = hn > 0.0 if strict else hn >= 0.0
            if in_j:
                n = _corner(out, out_value, n, first, xy[j, 0], xy[j, 1], value[j])
            if in_j != in_n:
                # A corner at exactly the level is the crossing itself, bit for bit.
                if hn == 0.0:
                    x, y = xy[jn, 0], xy[jn, 1]
                elif hj == 0.0:
                    x, y = xy[j, 0], xy[j, 1]
                elif _before(xy, j, jn):
                    x, y = _between(xy, j, jn, hj / (hj - hn))
                else:
                    # From the lower corner: the neighbour across this edge,
                    # which runs along it the other way, gets the same bits.
                    x, y = _between(xy, jn, j, hn / (hn - hj))
                n = _corner(out, out_value, n, first, x, y, level)
        if n - first >= 2 and out[n - 1, 0] == out[first, 0] and out[n - 1, 1] == out[first, 1]:
            n -= 1
        if n - first >= 3:
            owner[p] = t
            p += 1
            out_start[p] = n
        else:
            n = first
    return out[:n].copy(), out_value[:n].copy(), out_start[:p + 1].copy(), owner[:p].copy()


@kernel
def _before(xy, i, j):
    return xy[i, 0] < xy[j, 0] or (xy[i, 0] == xy[j, 0] and xy[i, 1] < xy[j, 1])


@kernel
def _between(xy, i, j, f):
    return xy[i, 0] + f * (xy[j, 0] - xy[i, 0]), xy[i, 1] + f * (xy[j, 1] - xy[i, 1])


@kernel
def _corner(out, out_value, n, first, x, y, v):
    """Add a corner unless it repeats the last one; returns the new count."""
    if n > first and out[n - 1, 0] == x and out[n - 1, 1] == y:
        return n
    out[n, 0], out[n, 1], out_value[n] = x, y, v
    return n + 1


@kernel
def polygon_integrals(xy, value, start):
    """Area and integral of the linear ``value`` of each convex polygon (a
    fan of triangles from its first corner, coordinates relative to it)."""
    k = start.size - 1
    area = np.zeros(k)
    integral = np.zeros(k)
    for t in range(k):
        lo = start[t]
        for j in range(lo + 1, start[t + 1] - 1):
            a = 0.5 * _cross(xy[j, 0] - xy[lo, 0], xy[j, 1] - xy[lo, 1],
                             xy[j + 1, 0] - xy[lo, 0], xy[j + 1, 1] - xy[lo, 1])
            area[t] += a
            integral[t] += a * (value[lo] + value[j] + value[j + 1]) / 3.0
    return area, integral
