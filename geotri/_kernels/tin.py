"""Kernels of TIN products: point location, contours, hull peeling.

* ``triangle_grid`` / ``interpolate_linear``: a uniform grid of buckets over
  the triangles' bounding boxes (each triangle listed in every cell its box
  overlaps), then, per query point, the first candidate triangle that
  owns it by the exact ``orient2d`` (its inside, its boundary edges and its
  top and left edges: each point belongs to one triangle).  Works on any triangulation, also clipped, non-convex ones
  with holes, where a walk could get stuck.  Linear interpolation uses the
  barycentric weights; a query exactly at a vertex returns that vertex's z
  unchanged (so a TIN passes through its input points bit for bit).
* ``triangle_blocks`` / ``rasterize_window``: the same values on a grid of
  cells, triangle by triangle (each visits the cell centres in its box), a
  window at a time: time and memory in the triangles plus the cells, with no
  search per cell.  ``rasterize_window_method`` is the same loop for the
  smooth methods of ``interp``, which take each cell's owner from it.
* ``contour_level``: marching triangles for one level.  A vertex counts as
  *above* when ``z >= level``, so every triangle has zero or two crossing
  edges and each contour piece runs from the edge going above -> below to
  the edge going below -> above (counter-clockwise); higher ground is then
  on the left.  The piece of the neighbour across the second edge starts
  at the twin of that edge, so pieces chain along half-edge twins into
  continuous lines without any search; open lines start on the boundary,
  the rest are rings.  The crossing point of an edge is computed from its
  lexicographically lower vertex (by x, then y), so both triangles at the
  edge get the same bits, in any triangulation that holds the edge (the
  tiles of ``geotri.tiled`` join their pieces by these points).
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
from .interp import LINEAR, method_value, work_arrays
from .jit import kernel
from .predicates import orient2d


@kernel
def triangle_grid(xy, tri, x0, y0, cell, nx, ny):
    """CSR lists of the triangles whose bounding box overlaps each grid cell.

    Cell (i, j) covers ``[x0 + i*cell, x0 + (i+1)*cell) x [y0 + j*cell, ...)``;
    returns ``(start, items)`` with cell ``j * nx + i``.
    """
    m = tri.size // 3
    count = np.zeros(nx * ny + 1, np.int64)
    for t in range(m):
        i0, i1, j0, j1 = _cell_range(xy, tri, t, x0, y0, cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                count[j * nx + i + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int64)
    for t in range(m):
        i0, i1, j0, j1 = _cell_range(xy, tri, t, x0, y0, cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                items[fill[j * nx + i]] = t
                fill[j * nx + i] += 1
    return start, items


@kernel
def _cell_range(xy, tri, t, x0, y0, cell, nx, ny):
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    i0 = _clamp(int((min(xy[a, 0], xy[b, 0], xy[c, 0]) - x0) / cell), nx)
    i1 = _clamp(int((max(xy[a, 0], xy[b, 0], xy[c, 0]) - x0) / cell), nx)
    j0 = _clamp(int((min(xy[a, 1], xy[b, 1], xy[c, 1]) - y0) / cell), ny)
    j1 = _clamp(int((max(xy[a, 1], xy[b, 1], xy[c, 1]) - y0) / cell), ny)
    return i0, i1, j0, j1


@kernel
def _clamp(i, n):
    return min(max(i, 0), n - 1)


@kernel
def interpolate_linear(xy, z, tri, half, start, items, x0, y0, cell, nx, ny, qx, qy):
    """Linear interpolation of ``z`` at each query point; NaN outside.

    Returns ``(values, triangle)``: the triangle that owns the point
    (``_value_in``; -1 outside).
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
            value = _value_in(xy, z, tri, half, t, X, Y)
            if value == value:
                out[k] = value
                where[k] = t
                break
    return out, where


@kernel
def _value_in(xy, z, tri, half, t, X, Y):
    """z at (X, Y) if triangle ``t`` owns that point, else NaN.

    A triangle owns its interior and, of its boundary, the points of the
    edges no other triangle has (``half`` -1) and of its top and left edges
    (a point on a shared edge, or at a shared vertex, then belongs to
    exactly one triangle, as in GPU rasterisation).  The value is computed
    from the corners taken from the lowest (x, y) one on, so it does not
    depend on how the triangle is stored either: the same points give the
    same bits in any triangulation that holds the triangle.
    """
    e = 3 * t
    a, b, c = tri[e], tri[e + 1], tri[e + 2]
    if (X < min(xy[a, 0], xy[b, 0], xy[c, 0]) or X > max(xy[a, 0], xy[b, 0], xy[c, 0])
            or Y < min(xy[a, 1], xy[b, 1], xy[c, 1]) or Y > max(xy[a, 1], xy[b, 1], xy[c, 1])):
        return np.nan
    sa = orient2d(xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1], X, Y)    # edge e + 1; weight of a
    sb = orient2d(xy[c, 0], xy[c, 1], xy[a, 0], xy[a, 1], X, Y)    # edge e + 2
    sc = orient2d(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], X, Y)    # edge e
    if sa < 0 or sb < 0 or sc < 0:
        return np.nan
    if ((sa == 0 and not _owns_edge(xy, half, e + 1, b, c))
            or (sb == 0 and not _owns_edge(xy, half, e + 2, c, a))
            or (sc == 0 and not _owns_edge(xy, half, e, a, b))):
        return np.nan
    # Exactly at a vertex: that vertex's own z, not a rounded weighted sum.
    if sb == 0 and sc == 0:
        return z[a]
    if sa == 0 and sc == 0:
        return z[b]
    if sa == 0 and sb == 0:
        return z[c]
    # A flat triangle is flat exactly (a weighted sum of equal z may round).
    if z[a] == z[b] and z[b] == z[c]:
        return z[a]
    if _before(xy, b, a) and _before(xy, b, c):
        a, b, c = b, c, a
    elif _before(xy, c, a) and _before(xy, c, b):
        a, b, c = c, a, b
    # Weights from coordinates relative to the point: small numbers, little
    # cancellation; the exact signs above only decided containment.
    wa = max(_cross(xy[b, 0] - X, xy[b, 1] - Y, xy[c, 0] - X, xy[c, 1] - Y), 0.0)
    wb = max(_cross(xy[c, 0] - X, xy[c, 1] - Y, xy[a, 0] - X, xy[a, 1] - Y), 0.0)
    wc = max(_cross(xy[a, 0] - X, xy[a, 1] - Y, xy[b, 0] - X, xy[b, 1] - Y), 0.0)
    total = wa + wb + wc
    if total <= 0.0:
        return (z[a] + z[b] + z[c]) / 3.0
    return (wa * z[a] + wb * z[b] + wc * z[c]) / total


@kernel
def _owns_edge(xy, half, e, a, b):
    """Does the triangle of half-edge ``e`` (a -> b, counter-clockwise) own
    the points on it?  Yes on the boundary; else if it is a left edge (going
    down) or a top edge (going left): the twin, reversed, is neither."""
    return half[e] < 0 or xy[b, 1] < xy[a, 1] or (xy[b, 1] == xy[a, 1] and xy[b, 0] < xy[a, 0])


@kernel
def _before(xy, i, j):
    return xy[i, 0] < xy[j, 0] or (xy[i, 0] == xy[j, 0] and xy[i, 1] < xy[j, 1])


@kernel
def triangle_blocks(xy, tri, x0, y0, size, rows, cols, block):
    """CSR lists of the triangles with cell centres in their bounding boxes,
    by the ``block`` x ``block`` blocks of a grid of cells (west edge ``x0``,
    north edge ``y0``, cell ``size``) those cells fall in: returns
    ``(start, items)``, block ``(i // block) * across + j // block`` for
    cell (row i, column j).  A triangle smaller than a cell mostly has none,
    and is not listed at all."""
    down, across = (rows + block - 1) // block, (cols + block - 1) // block
    count = np.zeros(down * across + 1, np.int64)
    listed = np.empty(tri.size // 3, np.int64)
    n = 0
    for t in range(tri.size // 3):
        r0, r1, c0, c1 = _cells_of(xy, tri, t, x0, y0, size, rows, cols)
        if r0 <= r1 and c0 <= c1:
            listed[n] = t
            n += 1
            for br in range(r0 // block, r1 // block + 1):
                for bc in range(c0 // block, c1 // block + 1):
                    count[br * across + bc + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int64)
    for t in listed[:n]:
        r0, r1, c0, c1 = _cells_of(xy, tri, t, x0, y0, size, rows, cols)
        for br in range(r0 // block, r1 // block + 1):
            for bc in range(c0 // block, c1 // block + 1):
                items[fill[br * across + bc]] = t
                fill[br * across + bc] += 1
    return start, items


@kernel
def _cells_of(xy, tri, t, x0, y0, size, rows, cols):
    """Rows r0..r1 and columns c0..c1 (inclusive; empty when r0 > r1 or
    c0 > c1) of the cells whose centres lie in triangle t's bounding box,
    the centres computed as ``rasterize_window`` computes them."""
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    xmin, xmax = min(xy[a, 0], xy[b, 0], xy[c, 0]), max(xy[a, 0], xy[b, 0], xy[c, 0])
    ymin, ymax = min(xy[a, 1], xy[b, 1], xy[c, 1]), max(xy[a, 1], xy[b, 1], xy[c, 1])
    # From a floating-point guess, a step or two to the exact first/last.
    c0 = max(_grid_index((xmin - x0) / size - 0.5, cols), 0)
    while c0 < cols and x0 + (c0 + 0.5) * size < xmin:
        c0 += 1
    while c0 > 0 and x0 + (c0 - 0.5) * size >= xmin:
        c0 -= 1
    c1 = min(_grid_index((xmax - x0) / size - 0.5, cols), cols - 1)
    while c1 >= 0 and x0 + (c1 + 0.5) * size > xmax:
        c1 -= 1
    while c1 < cols - 1 and x0 + (c1 + 1.5) * size <= xmax:
        c1 += 1
    r0 = max(_grid_index((y0 - ymax) / size - 0.5, rows), 0)
    while r0 < rows and y0 - (r0 + 0.5) * size > ymax:
        r0 += 1
    while r0 > 0 and y0 - (r0 - 0.5) * size <= ymax:
        r0 -= 1
    r1 = min(_grid_index((y0 - ymin) / size - 0.5, rows), rows - 1)
    while r1 >= 0 and y0 - (r1 + 0.5) * size < ymin:
        r1 -= 1
    while r1 < rows - 1 and y0 - (r1 + 1.5) * size >= ymin:
        r1 += 1
    return r0, r1, c0, c1


@kernel
def _grid_index(f, n):
    """floor(f), kept within -2..n + 1 (f may be far outside the grid)."""
    return int(math.floor(min(max(f, -2.0), n + 1.0)))


@kernel
def rasterize_window(xy, z, tri, half, start, items, x0, y0, size, rows, cols, block,
                     row0, row1, col0, col1):
    """The cells (rows row0:row1, columns col0:col1) of the grid of
    ``triangle_blocks``: each the z of the triangle that owns its centre
    (``_value_in``, as ``interpolate_linear`` gives it), NaN where none does."""
    return rasterize_window_method(LINEAR, xy, z, tri, half, np.zeros(1, np.bool_),
                                   np.zeros((1, 2)), start, items, x0, y0, size, rows, cols,
                                   block, row0, row1, col0, col1)


@kernel
def rasterize_window_method(method, xy, z, tri, half, barrier, grad, start, items, x0, y0,
                            size, rows, cols, block, row0, row1, col0, col1):
    """``rasterize_window`` by any method of ``interp``: the same owner for
    every cell, then the method's value there (``barrier`` and ``grad`` as
    ``interp.interpolate_method`` takes them)."""
    out = np.full((row1 - row0, col1 - col0), np.nan)
    mark, queue, cp = work_arrays(method, tri.size // 3)
    across = (cols + block - 1) // block
    for br in range(row0 // block, (row1 - 1) // block + 1):
        for bc in range(col0 // block, (col1 - 1) // block + 1):
            # Each triangle is listed in every block it touches: within a
            # block, only that block's cells, so no cell is done twice.
            lo_r, hi_r = max(row0, br * block), min(row1, (br + 1) * block) - 1
            lo_c, hi_c = max(col0, bc * block), min(col1, (bc + 1) * block) - 1
            b = br * across + bc
            for s in range(start[b], start[b + 1]):
                t = items[s]
                r0, r1, c0, c1 = _cells_of(xy, tri, t, x0, y0, size, rows, cols)
                for r in range(max(r0, lo_r), min(r1, hi_r) + 1):
                    Y = y0 - (r + 0.5) * size
                    for c in range(max(c0, lo_c), min(c1, hi_c) + 1):
                        X = x0 + (c + 0.5) * size
                        value = _value_in(xy, z, tri, half, t, X, Y)
                        if value == value and method != LINEAR:
                            value = method_value(method, xy, z, tri, half, barrier, grad, mark,
                                                 queue, cp, t, X, Y, value)
                        if value == value:
                            out[r - row0, c - col0] = value
    return out


@kernel
def _cross(ux, uy, vx, vy):
    return ux * vy - uy * vx


@kernel
def contour_level(x, y, z, tri, half, level):
    """Contour lines of one level, chained along half-edge twins.

    Returns ``(px, py, line_start, line_edges)``: line ``i`` is points
    ``line_start[i] .. line_start[i + 1] - 1``; a ring repeats its first
    point at its end.  ``line_edges[i]``: the half-edges of its first and
    last points.  Zero-length pieces (through vertices exactly at the level)
    are kept; the caller removes repeated points.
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
    line_edges = np.empty((pieces, 2), np.int64)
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
            line_edges[n_lines, 0] = entry[t0]
            n_pts = _add_point(x, y, z, tri, entry[t0], level, px, py, n_pts)
            t = t0
            while t >= 0 and not done[t]:
                done[t] = True
                n_pts = _add_point(x, y, z, tri, leave[t], level, px, py, n_pts)
                line_edges[n_lines, 1] = leave[t]
                twin = half[leave[t]]
                t = twin // 3 if twin >= 0 else -1
            n_lines += 1
    line_start[n_lines] = n_pts
    return px[:n_pts], py[:n_pts], line_start[:n_lines + 1], line_edges[:n_lines]


@kernel
def _add_point(x, y, z, tri, e, level, px, py, n):
    """Append the crossing of ``level`` with the edge of half-edge ``e``."""
    a, b = tri[e], tri[next_edge(e)]
    if x[b] < x[a] or (x[b] == x[a] and y[b] < y[a]):    # the same bits from both sides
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
def triangle_measures(x, y, z, tri, t0, t1, area, slope, aspect, min_angle):
    """Per triangle t0 <= t < t1, into the four arrays: area, slope, aspect
    and smallest angle (all angles in degrees), as :func:`_measures_of`."""
    for t in range(t0, t1):
        a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        area[t], slope[t], aspect[t], min_angle[t] = _measures_of(
            x[a], y[a], z[a], x[b], y[b], z[b], x[c], y[c], z[c])


@kernel
def corner_measures(points, rows, area, slope, aspect, min_angle):
    """:func:`triangle_measures` of the triangles with corners ``points[rows[t]]``:
    `points` (n, 3) xyz, `rows` (k, 3)."""
    for t in range(rows.shape[0]):
        a, b, c = rows[t, 0], rows[t, 1], rows[t, 2]
        area[t], slope[t], aspect[t], min_angle[t] = _measures_of(
            points[a, 0], points[a, 1], points[a, 2], points[b, 0], points[b, 1],
            points[b, 2], points[c, 0], points[c, 1], points[c, 2])


@kernel
def _measures_of(ax, ay, az, bx, by, bz, cx, cy, cz):
    """``(area, slope, aspect, smallest angle)`` of triangle abc.

    Slope is the angle of the triangle's plane from horizontal; aspect the
    down-slope direction clockwise from +y (grid north), NaN when flat.
    The smallest angle is atan2(|cross|, dot) at its corner, which stays
    accurate for needles where an arccos of a cosine near 1 would not.
    """
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    det = _cross(ux, uy, vx, vy)
    if det == 0.0:             # no plane through a degenerate triangle
        gx = gy = np.nan
    else:
        gx, gy = _cross(uz, uy, vz, vy) / det, _cross(ux, uz, vx, vz) / det
    slope = math.degrees(math.atan(math.hypot(gx, gy)))
    aspect = np.nan if gx == 0.0 and gy == 0.0 else math.degrees(math.atan2(-gx, -gy)) % 360.0
    wx, wy = cx - bx, cy - by
    # The smallest angle faces the shortest side: one atan2, not three.
    uu, vv, ww = ux * ux + uy * uy, vx * vx + vy * vy, wx * wx + wy * wy
    if ww <= uu and ww <= vv:
        smallest = _angle(ux, uy, vx, vy)           # at a, facing bc
    elif vv <= uu:
        smallest = _angle(wx, wy, -ux, -uy)         # at b, facing ca
    else:
        smallest = _angle(-vx, -vy, -wx, -wy)       # at c, facing ab
    return 0.5 * det, slope, aspect, math.degrees(smallest)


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
