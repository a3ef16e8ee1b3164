"""Kernels of TIN products: point location, contours, hull peeling.

* ``triangle_grid`` / ``interpolate_linear``: a uniform grid of buckets over
  the triangles' bounding boxes (each triangle listed in every cell its box
  overlaps), then, per query point, the first candidate triangle that
  contains it by the exact ``orient2d`` (closed: a point on an edge or a
  vertex counts).  Works on any triangulation, also clipped, non-convex ones
  with holes, where a walk could get stuck.  Linear interpolation uses the
  barycentric weights; a query exactly at a vertex returns that vertex's z
  unchanged (so a TIN passes through its input points bit for bit).
* ``contour_level``: marching triangles for one level.  A vertex counts as
  *above* when ``z >= level``, so every triangle has zero or two crossing
  edges and each contour piece runs from the edge going above -> below to
  the edge going below -> above (counter-clockwise); higher ground is then
  on the left.  The piece of the neighbour across the second edge starts
  at the twin of that edge, so pieces chain along half-edge twins into
  continuous lines without any search; open lines start on the boundary,
  the rest are rings.  The crossing point of an edge is computed from its
  lower-numbered vertex, so both triangles at the edge get the same bits.
* ``triangle_measures``: area, slope, aspect and smallest angle of every
  triangle in one pass over the vertices (the attributes of a TIN's
  triangles layer; millions of triangles would otherwise take a dozen
  whole-array numpy temporaries).
* ``peel_long_edges``: the chi-shape rule (Duckham et al., 2008,
  "Efficient generation of simple polygons for characterizing the shape of
  a set of points in the plane"): repeatedly remove a boundary triangle
  whose boundary edge is longer than ``max_edge`` and not a constraint, when
  its third vertex is not yet on the boundary.  The boundary stays a set of
  simple cycles and no vertex loses all its triangles.

Arrays only; triangles counter-clockwise, half-edge ``e`` in triangle
``e // 3``, twins in ``half`` (-1 on the boundary).
"""
import math

import numpy as np

from .halfedge import next_edge, prev_edge
from .jit import kernel
from .predicates import orient2d


@kernel
def triangle_grid(x, y, tri, x0, y0, cell, nx, ny):
    """CSR lists of the triangles whose bounding box overlaps each grid cell.

    Cell (i, j) covers ``[x0 + i*cell, x0 + (i+1)*cell) x [y0 + j*cell, ...)``;
    returns ``(start, items)`` with cell ``j * nx + i``.
    """
    m = tri.size // 3
    count = np.zeros(nx * ny + 1, np.int64)
    for t in range(m):
        i0, i1, j0, j1 = _cell_range(x, y, tri, t, x0, y0, cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                count[j * nx + i + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int64)
    for t in range(m):
        i0, i1, j0, j1 = _cell_range(x, y, tri, t, x0, y0, cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                items[fill[j * nx + i]] = t
                fill[j * nx + i] += 1
    return start, items


@kernel
def _cell_range(x, y, tri, t, x0, y0, cell, nx, ny):
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    i0 = _clamp(int((min(x[a], x[b], x[c]) - x0) / cell), nx)
    i1 = _clamp(int((max(x[a], x[b], x[c]) - x0) / cell), nx)
    j0 = _clamp(int((min(y[a], y[b], y[c]) - y0) / cell), ny)
    j1 = _clamp(int((max(y[a], y[b], y[c]) - y0) / cell), ny)
    return i0, i1, j0, j1


@kernel
def _clamp(i, n):
    return min(max(i, 0), n - 1)


@kernel
def interpolate_linear(x, y, z, tri, start, items, x0, y0, cell, nx, ny, qx, qy):
    """Linear interpolation of ``z`` at each query point; NaN outside.

    Returns ``(values, triangle)``: the containing triangle (-1 outside).
    """
    n = qx.size
    out = np.full(n, np.nan)
    where = np.full(n, -1, np.int64)
    for k in range(n):
        X, Y = qx[k], qy[k]
        if not (X >= x0 and Y >= y0 and X <= x0 + nx * cell and Y <= y0 + ny * cell):
            continue       # outside the grid, or NaN
        c = _clamp(int((Y - y0) / cell), ny) * nx + _clamp(int((X - x0) / cell), nx)
        for s in range(start[c], start[c + 1]):
            t = items[s]
            value = _value_in(x, y, z, tri, t, X, Y)
            if value == value:
                out[k] = value
                where[k] = t
                break
    return out, where


@kernel
def _value_in(x, y, z, tri, t, X, Y):
    """z at (X, Y) if the closed triangle ``t`` contains it, else NaN."""
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    if (X < min(x[a], x[b], x[c]) or X > max(x[a], x[b], x[c])
            or Y < min(y[a], y[b], y[c]) or Y > max(y[a], y[b], y[c])):
        return np.nan
    sa = orient2d(x[b], y[b], x[c], y[c], X, Y)    # weight of a
    sb = orient2d(x[c], y[c], x[a], y[a], X, Y)
    sc = orient2d(x[a], y[a], x[b], y[b], X, Y)
    if sa < 0 or sb < 0 or sc < 0:
        return np.nan
    # Exactly at a vertex: that vertex's own z, not a rounded weighted sum.
    if sb == 0 and sc == 0:
        return z[a]
    if sa == 0 and sc == 0:
        return z[b]
    if sa == 0 and sb == 0:
        return z[c]
    # Weights from coordinates relative to the point: small numbers, little
    # cancellation; the exact signs above only decided containment.
    wa = max(_cross(x[b] - X, y[b] - Y, x[c] - X, y[c] - Y), 0.0)
    wb = max(_cross(x[c] - X, y[c] - Y, x[a] - X, y[a] - Y), 0.0)
    wc = max(_cross(x[a] - X, y[a] - Y, x[b] - X, y[b] - Y), 0.0)
    total = wa + wb + wc
    if total <= 0.0:
        return (z[a] + z[b] + z[c]) / 3.0
    return (wa * z[a] + wb * z[b] + wc * z[c]) / total


@kernel
def _cross(ux, uy, vx, vy):
    return ux * vy - uy * vx


@kernel
def contour_level(x, y, z, tri, half, level):
    """Contour lines of one level, chained along half-edge twins.

    Returns ``(px, py, line_start)``: line ``i`` is points
    ``line_start[i] .. line_start[i + 1] - 1``; a ring repeats its first
    point at its end.  Zero-length pieces (through vertices exactly at the
    level) are kept; the caller removes repeated points.
    """
    m = tri.size // 3
    entry = np.full(m, -1, np.int64)       # half-edge above -> below, per triangle
    leave = np.full(m, -1, np.int64)       # half-edge below -> above
    for t in range(m):
        for k in range(3):
            e = 3 * t + k
            up_a = z[tri[e]] >= level
            up_b = z[tri[next_edge(e)]] >= level
            if up_a and not up_b:
                entry[t] = e
            elif up_b and not up_a:
                leave[t] = e
    pieces = 0
    for t in range(m):
        if entry[t] >= 0:
            pieces += 1
    px = np.empty(2 * pieces + 1, np.float64)
    py = np.empty(2 * pieces + 1, np.float64)
    line_start = np.zeros(pieces + 1, np.int64)
    done = np.zeros(m, np.bool_)
    n_pts, n_lines = 0, 0
    # Open lines first: those whose first piece enters from the boundary.
    for phase in range(2):
        for t0 in range(m):
            if entry[t0] < 0 or done[t0]:
                continue
            if phase == 0 and half[entry[t0]] >= 0:
                continue
            line_start[n_lines] = n_pts
            n_lines += 1
            n_pts = _add_point(x, y, z, tri, entry[t0], level, px, py, n_pts)
            t = t0
            while t >= 0 and not done[t]:
                done[t] = True
                n_pts = _add_point(x, y, z, tri, leave[t], level, px, py, n_pts)
                twin = half[leave[t]]
                t = twin // 3 if twin >= 0 else -1
    line_start[n_lines] = n_pts
    return px[:n_pts], py[:n_pts], line_start[:n_lines + 1]


@kernel
def _add_point(x, y, z, tri, e, level, px, py, n):
    """Append the crossing of ``level`` with the edge of half-edge ``e``."""
    a, b = tri[e], tri[next_edge(e)]
    if a > b:            # the same bits from both triangles at this edge
        a, b = b, a
    f = (level - z[a]) / (z[b] - z[a])
    px[n] = x[a] + f * (x[b] - x[a])
    py[n] = y[a] + f * (y[b] - y[a])
    return n + 1


@kernel
def peel_long_edges(x, y, tri, half, fixed, max_edge):
    """Triangles to remove by the chi-shape rule (see the module notes).

    ``half`` is not modified.  Returns a bool mask over triangles.
    """
    m = tri.size // 3
    twin = half.copy()
    removed = np.zeros(m, np.bool_)
    on_boundary = np.zeros(x.size, np.bool_)
    # Each removal pops one edge and pushes two: at most h + m entries.
    stack = np.empty(twin.size + m + 1, np.int64)
    top = 0
    for e in range(twin.size):
        if twin[e] < 0:
            on_boundary[tri[e]] = True
            on_boundary[tri[next_edge(e)]] = True
            stack[top] = e
            top += 1
    limit = max_edge * max_edge
    while top > 0:
        top -= 1
        e = stack[top]
        t = e // 3
        if removed[t] or fixed[e]:
            continue
        a, b, c = tri[e], tri[next_edge(e)], tri[prev_edge(e)]
        if (x[b] - x[a]) ** 2 + (y[b] - y[a]) ** 2 <= limit or on_boundary[c]:
            continue
        removed[t] = True
        on_boundary[c] = True
        for f in (next_edge(e), prev_edge(e)):
            g = twin[f]          # interior: c was not on the boundary
            twin[g] = -1
            stack[top] = g
            top += 1
    return removed


@kernel
def triangle_measures(x, y, z, tri):
    """Per triangle: area, slope, aspect and smallest angle (all angles in degrees).

    Slope is the angle of the triangle's plane from horizontal; aspect the
    down-slope direction clockwise from +y (grid north), NaN when flat.
    The smallest angle is atan2(|cross|, dot) at each corner, which stays
    accurate for needles where an arccos of a cosine near 1 would not.
    """
    m = len(tri) // 3
    area, slope = np.empty(m), np.empty(m)
    aspect, min_angle = np.empty(m), np.empty(m)
    for t in range(m):
        a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        ux, uy, uz = x[b] - x[a], y[b] - y[a], z[b] - z[a]
        vx, vy, vz = x[c] - x[a], y[c] - y[a], z[c] - z[a]
        det = _cross(ux, uy, vx, vy)
        area[t] = 0.5 * det
        if det == 0.0:             # no plane through a degenerate triangle
            gx = gy = np.nan
        else:
            gx, gy = _cross(uz, uy, vz, vy) / det, _cross(ux, uz, vx, vz) / det
        slope[t] = math.degrees(math.atan(math.hypot(gx, gy)))
        if gx == 0.0 and gy == 0.0:
            aspect[t] = np.nan
        else:
            aspect[t] = math.degrees(math.atan2(-gx, -gy)) % 360.0
        wx, wy = x[c] - x[b], y[c] - y[b]
        smallest = min(_angle(ux, uy, vx, vy), _angle(wx, wy, -ux, -uy),
                       _angle(-vx, -vy, -wx, -wy))
        min_angle[t] = math.degrees(smallest)
    return area, slope, aspect, min_angle


@kernel
def _angle(ux, uy, vx, vy):
    """The angle between two vectors, in radians."""
    return math.atan2(abs(_cross(ux, uy, vx, vy)), ux * vx + uy * vy)


@kernel
def shared_sites(site, n_sites):
    """Per site in ``range(n_sites)``: whether ``site`` names it more than
    once (two bytes a site; a bincount would take eight)."""
    seen = np.zeros(n_sites, np.bool_)
    shared = np.zeros(n_sites, np.bool_)
    for s in site:
        if seen[s]:
            shared[s] = True
        seen[s] = True
    return shared
