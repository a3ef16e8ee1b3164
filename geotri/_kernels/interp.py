"""Kernels of the smooth TIN surfaces: natural neighbour and Clough–Tocher.

Both start from the triangle that owns the query point (``tin._value_in``,
the linear method's rule, so all methods agree on where the TIN is) and
return the linear value where the surface is pinned: at a vertex (its z)
and on a seam edge (the line's z, linear along it).

* ``natural``: Sibson's natural-neighbour interpolation (Sibson, 1981, "A
  brief description of natural neighbour interpolation").  The query's
  Bowyer–Watson cavity is grown from its triangle across edges to the
  triangles whose circumcircle strictly contains it (the exact
  ``incircle``), never across a barrier edge (a constraint or the TIN's
  boundary): the constrained natural neighbours, all on the query's side.
  The weight of each cavity-boundary vertex ``w`` is the area the query's
  new Voronoi cell would steal from ``w``'s cell: the polygon of the
  circumcentre of (query, previous boundary vertex, w), the circumcentres
  of the cavity triangles around ``w`` in turn, and the circumcentre of
  (query, w, next boundary vertex) (Watson, 1992, "Contouring", the
  circumcentre form).  All coordinates are taken relative to the query.
  A barrier edge is treated as the hull is in the unconstrained case: the
  query's cell grows without bound as it nears the edge, so the weights
  tend to the edge's two ends and the surface to the line's z there (C0
  across the line, nothing taken from its far side).
* ``corner_gradients`` / ``cubic``: the Clough–Tocher split (each triangle
  cut at its centroid into three cubic Bézier patches) with the reduced
  condition that the derivative normal to each edge is linear along it, so
  neighbouring triangles sharing the vertex gradients join C1 (Farin, 1986,
  "Triangular Bernstein–Bézier patches", section on the CT split).  The
  gradients are per *corner*: the corners of a vertex between two seams (a
  hard breakline or the boundary) form a sector with one gradient,
  estimated from that sector's neighbours only.  The estimator is a
  weighted least-squares quadratic through the vertex (Renka and Cline's
  choice): exact for quadratics, so the gradients are second-order and the
  surface third-order accurate, local (no global solve, unlike the
  minimum-curvature estimator of Nielson), and it stops at seams by
  construction.  A sector bounded by hard breaklines must also follow them:
  its gradient reproduces the slope of each bounding hard edge (two edges
  fix it; one fixes its component along the edge and the fit the rest).
  Edge curves along hard edges are the straight line between the ends, so
  the surface keeps the line's z and is C0 across it.
* ``cubic_bound``: the largest abs control point, a bound on the surface
  (a Bézier patch lies in the hull of its control points).

Arrays only; triangles counter-clockwise, half-edge ``e`` in triangle
``e // 3``, twins in ``half`` (-1 on the boundary).
"""
import numpy as np

from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .predicates import incircle, orient2d
from .tin import _cells_of, _value_in

LINEAR, NATURAL, CUBIC = 0, 1, 2


# --- shared: the value at the owned point, by method ---------------------------

@noalloc
def _method_value(method, xy, z, tri, half, barrier, grad, mark, queue, cp, t, X, Y, linear):
    """The method's value at (X, Y) in triangle ``t`` (which owns it, with
    linear value ``linear``).

    The per-point functions are ``noalloc``: no reference counting of their
    array arguments (with it, a raster took twice the time).
    """
    if method == LINEAR or _pinned(xy, tri, barrier, t, X, Y):
        return linear
    if method == NATURAL:
        value = _natural(xy, z, tri, half, barrier, mark, queue, t, X, Y)
    else:
        value = _cubic(xy, z, tri, barrier, grad, cp, t, X, Y)
    return value if value == value else linear


@noalloc
def _pinned(xy, tri, barrier, t, X, Y):
    """Is (X, Y) at a vertex of ``t`` or on one of its barrier edges?"""
    for k in range(3):
        e = 3 * t + k
        a, b = tri[e], tri[next_edge(e)]
        if xy[a, 0] == X and xy[a, 1] == Y:
            return True
        if barrier[e] and orient2d(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], X, Y) == 0.0:
            return True
    return False


@kernel
def interpolate_method(method, xy, z, tri, half, barrier, grad, where, linear, qx, qy):
    """The method's values at query points whose owning triangles
    (``where``, -1 outside) and linear values are known."""
    out = linear.copy()
    mark, queue = _work(method, tri.size // 3)
    cp = np.empty((10, 3))
    for k in range(qx.size):
        t = where[k]
        if t >= 0:
            out[k] = _method_value(method, xy, z, tri, half, barrier, grad, mark, queue, cp, t,
                                   qx[k], qy[k], linear[k])
    return out


@kernel
def rasterize_window_method(method, xy, z, tri, half, barrier, grad, start, items, x0, y0,
                            size, rows, cols, block, row0, row1, col0, col1):
    """``tin.rasterize_window`` for any method: the same owner for every
    cell, then the method's value there."""
    out = np.full((row1 - row0, col1 - col0), np.nan)
    mark, queue = _work(method, tri.size // 3)
    cp = np.empty((10, 3))
    across = (cols + block - 1) // block
    for br in range(row0 // block, (row1 - 1) // block + 1):
        for bc in range(col0 // block, (col1 - 1) // block + 1):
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
                        if value == value:
                            out[r - row0, c - col0] = _method_value(
                                method, xy, z, tri, half, barrier, grad, mark, queue, cp, t, X,
                                Y, value)
    return out


@kernel
def _work(method, m):
    """Per call: a cavity mark per triangle (2k: in query k's cavity,
    2k + 1: tested and out; the last entry counts the queries) and the
    cavity's queue."""
    if method != NATURAL:
        return np.zeros(1, np.int64), np.zeros(1, np.int64)
    return np.zeros(m + 1, np.int64), np.zeros(m, np.int64)


# --- natural neighbour ------------------------------------------------------

@noalloc
def _natural(xy, z, tri, half, barrier, mark, queue, t0, X, Y):
    stamp = mark.size - 1
    mark[stamp] += 1                   # this query's
    inside = 2 * mark[stamp]
    n = _grow_cavity(xy, tri, half, barrier, mark, queue, inside, t0, X, Y)
    total = 0.0
    value = 0.0
    for q in range(n):
        t = queue[q]
        for k in range(3):
            e = 3 * t + k
            if _on_cavity_boundary(half, barrier, mark, inside, e):
                w = tri[next_edge(e)]
                area = _stolen_area(xy, tri, half, barrier, mark, inside, e, X, Y, n)
                total += area
                value += area * z[w]
    if not (total > 0.0):
        return np.nan
    return value / total


@noalloc
def _grow_cavity(xy, tri, half, barrier, mark, queue, inside, t0, X, Y):
    """The triangles whose circumcircle strictly contains (X, Y), reached
    from ``t0`` without crossing a barrier; returns their count (in
    ``queue``)."""
    mark[t0] = inside
    queue[0] = t0
    n, head = 1, 0
    while head < n:
        t = queue[head]
        head += 1
        for k in range(3):
            e = 3 * t + k
            twin = half[e]
            if twin < 0 or barrier[e]:
                continue
            u = twin // 3
            if mark[u] == inside or mark[u] == inside + 1:
                continue
            a, b, c = tri[3 * u], tri[3 * u + 1], tri[3 * u + 2]
            if incircle(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1], X, Y) > 0.0:
                mark[u] = inside
                queue[n] = u
                n += 1
            else:
                mark[u] = inside + 1
    return n


@noalloc
def _on_cavity_boundary(half, barrier, mark, inside, e):
    twin = half[e]
    return twin < 0 or barrier[e] or mark[twin // 3] != inside


@noalloc
def _stolen_area(xy, tri, half, barrier, mark, inside, e, X, Y, limit):
    """Twice the area the query steals from the cell of the end vertex ``w``
    of cavity-boundary half-edge ``e`` (v -> w): the polygon of the new
    Voronoi vertex on edge v-w, the old ones of the cavity triangles around
    ``w`` (counter-clockwise from ``e``'s), and the new one on the next
    boundary edge from ``w``."""
    v, w = tri[e], tri[next_edge(e)]
    wx, wy = xy[w, 0] - X, xy[w, 1] - Y
    fx, fy = _centre_with_origin(xy[v, 0] - X, xy[v, 1] - Y, wx, wy)
    px, py = fx, fy
    area = 0.0
    f = next_edge(e)                   # w -> x, in the same triangle
    for _ in range(limit + 1):
        cx, cy = _triangle_centre(xy, tri, f // 3, X, Y)
        area += px * cy - py * cx
        px, py = cx, cy
        if _on_cavity_boundary(half, barrier, mark, inside, f):
            break
        f = next_edge(half[f])
    x = tri[next_edge(f)]
    lx, ly = _centre_with_origin(wx, wy, xy[x, 0] - X, xy[x, 1] - Y)
    area += px * ly - py * lx
    area += lx * fy - ly * fx
    return -area


@noalloc
def _centre_with_origin(ax, ay, bx, by):
    """Circumcentre of (origin, a, b); infinite when they are collinear
    in floating point (the query on a barrier edge, as far as it can tell)."""
    d = 2.0 * (ax * by - ay * bx)
    if d == 0.0:
        return np.inf, np.inf
    a2, b2 = ax * ax + ay * ay, bx * bx + by * by
    return (by * a2 - ay * b2) / d, (ax * b2 - bx * a2) / d


@noalloc
def _triangle_centre(xy, tri, t, X, Y):
    """Circumcentre of triangle ``t``, relative to (X, Y)."""
    a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
    ax, ay = xy[a, 0] - X, xy[a, 1] - Y
    ux, uy = _centre_with_origin(xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1],
                                 xy[c, 0] - xy[a, 0], xy[c, 1] - xy[a, 1])
    return ax + ux, ay + uy


# --- Clough–Tocher: the corner gradients -----------------------------------

@kernel
def corner_gradients(xy, z, tri, half, seam, hard):
    """Per corner (half-edge ``e``: vertex ``tri[e]`` in triangle ``e // 3``)
    the gradient of its sector (see the module notes): (3m, 2)."""
    grad = np.zeros((tri.size, 2))
    done = np.zeros(tri.size, np.bool_)
    # A sector has at most the vertex's corners, and one neighbour more.
    degree = np.bincount(tri)
    size = degree.max() + 1 if tri.size else 1
    corners = np.empty(size, np.int64)
    near = np.empty((size, 3))          # the neighbours' dx, dy, dz
    basis = np.empty((size, 5))
    fit = np.empty((5, 7))              # normal equations | coefficients
    for e0 in range(tri.size):
        if done[e0]:
            continue
        n, full = _sector(half, seam, e0, corners)
        gx, gy = _sector_gradient(xy, z, tri, hard, corners, n, full, near, basis, fit)
        for i in range(n):
            grad[corners[i], 0] = gx
            grad[corners[i], 1] = gy
            done[corners[i]] = True
    return grad


@noalloc
def _sector(half, seam, e0, corners):
    """The corners of ``e0``'s sector, counter-clockwise from the first
    one after a seam, into ``corners``; returns their count and whether
    the sector is the whole fan (no seam at the vertex)."""
    first, full = e0, False
    while not seam[first]:
        cw = next_edge(half[first])
        if cw == e0:
            full = True
            break
        first = cw
    n, c = 0, first
    while True:
        corners[n] = c
        n += 1
        p = prev_edge(c)
        if seam[p]:
            break
        c = half[p]
        if c == first:
            break
    return n, full


@noalloc
def _sector_gradient(xy, z, tri, hard, corners, n, full, near, basis, fit):
    v = tri[corners[0]]
    # The neighbours: the far end of each corner's edge, and the last one's prev.
    k = n
    for i in range(n):
        _offset(xy, z, v, tri[next_edge(corners[i])], near, i)
    if not full:
        _offset(xy, z, v, tri[prev_edge(corners[n - 1])], near, n)
        k = n + 1
    # Hard edges bounding the sector bind the gradient: the slope along each.
    first_hard = not full and hard[corners[0]]
    last_hard = not full and hard[prev_edge(corners[n - 1])]
    if first_hard and last_hard:
        ax, ay, az = near[0, 0], near[0, 1], near[0, 2]
        bx, by, bz = near[n, 0], near[n, 1], near[n, 2]
        det = ax * by - ay * bx
        if abs(det) > 1e-9 * np.hypot(ax, ay) * np.hypot(bx, by):
            return (az * by - ay * bz) / det, (ax * bz - az * bx) / det
        # Two hard edges in one line (or one edge, on both sides of the
        # end of a line): one direction, their mean slope along it.
        la, lb = np.hypot(ax, ay), np.hypot(bx, by)
        same = 1.0 if ax * bx + ay * by > 0.0 else -1.0
        return _fit_across(near, k, ax / la, ay / la, 0.5 * (az / la + same * bz / lb),
                           basis, fit)
    if first_hard or last_hard:
        j = 0 if first_hard else n
        length = np.hypot(near[j, 0], near[j, 1])
        return _fit_across(near, k, near[j, 0] / length, near[j, 1] / length,
                           near[j, 2] / length, basis, fit)
    return _fit_free(near, k, basis, fit)


@noalloc
def _offset(xy, z, v, w, near, i):
    near[i, 0], near[i, 1], near[i, 2] = xy[w, 0] - xy[v, 0], xy[w, 1] - xy[v, 1], z[w] - z[v]


@noalloc
def _fit_free(near, k, basis, fit):
    """Weighted least-squares gradient at the origin of a quadratic through
    it (a plane when fewer than five neighbours, or when they leave the
    quadratic undetermined)."""
    h = _scale(near, k)
    for j in range(k):
        x, y = near[j, 0] / h, near[j, 1] / h
        basis[j, 0], basis[j, 1] = x, y
        basis[j, 2], basis[j, 3], basis[j, 4] = 0.5 * x * x, x * y, 0.5 * y * y
    if k >= 5 and _least_squares(basis, near, k, h, 5, fit):
        return fit[0, 6] / h, fit[1, 6] / h
    if _least_squares(basis, near, k, h, 2, fit):
        return fit[0, 6] / h, fit[1, 6] / h
    return 0.0, 0.0


@noalloc
def _fit_across(near, k, ux, uy, slope, basis, fit):
    """The gradient ``slope * u + beta * n`` (``u`` unit, ``n`` its normal)
    with ``beta`` (and curvature terms, when there are enough neighbours)
    fitted by weighted least squares to the rest of ``dz``."""
    h = _scale(near, k)
    nx, ny = -uy, ux
    for j in range(k):
        x, y = near[j, 0] / h, near[j, 1] / h
        near[j, 2] -= slope * (ux * near[j, 0] + uy * near[j, 1])
        basis[j, 0] = nx * x + ny * y
        basis[j, 1], basis[j, 2], basis[j, 3] = 0.5 * x * x, x * y, 0.5 * y * y
    beta = 0.0
    if k >= 4 and _least_squares(basis, near, k, h, 4, fit):
        beta = fit[0, 6]
    elif _least_squares(basis, near, k, h, 1, fit):
        beta = fit[0, 6]
    return slope * ux + beta / h * nx, slope * uy + beta / h * ny


@noalloc
def _scale(near, k):
    h = 0.0
    for j in range(k):
        h = max(h, near[j, 0] * near[j, 0] + near[j, 1] * near[j, 1])
    return np.sqrt(h) if h > 0.0 else 1.0


@noalloc
def _least_squares(basis, near, k, h, p, fit):
    """Solve the normal equations of the first ``p`` basis columns for the
    targets ``near[:, 2]``, each row weighted by 1 / distance (Gaussian
    elimination, partial pivoting), the coefficients into ``fit[:p, 6]``.
    False when a pivot is tiny against the matrix (the neighbours do not
    determine the fit)."""
    for r in range(p):
        for c in range(p + 1):
            fit[r, c] = 0.0
    for j in range(k):
        d = np.sqrt(near[j, 0] * near[j, 0] + near[j, 1] * near[j, 1]) / h
        if d == 0.0:
            continue
        wt = 1.0 / d
        for r in range(p):
            wr = wt * basis[j, r]
            for c in range(r, p):           # symmetric: the upper half, mirrored below
                fit[r, c] += wr * basis[j, c]
            fit[r, p] += wr * near[j, 2]
    for r in range(p):
        for c in range(r):
            fit[r, c] = fit[c, r]
    big = 0.0
    for r in range(p):
        big = max(big, abs(fit[r, r]))
    if not (big > 0.0):
        return False
    for col in range(p):
        pivot = col
        for r in range(col + 1, p):
            if abs(fit[r, col]) > abs(fit[pivot, col]):
                pivot = r
        if abs(fit[pivot, col]) <= 1e-10 * big:
            return False
        if pivot != col:
            for c in range(p + 1):
                fit[col, c], fit[pivot, c] = fit[pivot, c], fit[col, c]
        for r in range(col + 1, p):
            f = fit[r, col] / fit[col, col]
            for c in range(col, p + 1):
                fit[r, c] -= f * fit[col, c]
    for r in range(p - 1, -1, -1):
        acc = fit[r, p]
        for c in range(r + 1, p):
            acc -= fit[r, c] * fit[c, 6]
        fit[r, 6] = acc / fit[r, r]
    return True


# --- Clough–Tocher: the patches ----------------------------------------------

@noalloc
def _control_points(xy, z, tri, barrier, grad, t, cp):
    """The control points of triangle ``t``'s three cubic patches, into the
    rows of ``cp`` (one column per corner i; edge i runs from corner i to
    i + 1), the corners' coordinates taken relative to corner 0; returns
    the one at the centroid.

    Rows: 0, 1 x and y; 2 z; 3, 4 the gradient; 5 ``near`` and 6 ``far``
    on edge i (at 1/3 and 2/3 of it); 7 ``toward`` (a third of the way
    from corner i to the centroid); 8 ``mid`` (edge i's patch, off both
    its edges); 9 ``inner`` (two thirds of the way to the centroid).
    """
    e = 3 * t
    o = tri[e]
    for i in range(3):
        v = tri[e + i]
        cp[0, i], cp[1, i] = xy[v, 0] - xy[o, 0], xy[v, 1] - xy[o, 1]
        cp[2, i], cp[3, i], cp[4, i] = z[v], grad[e + i, 0], grad[e + i, 1]
    sx, sy = (cp[0, 0] + cp[0, 1] + cp[0, 2]) / 3.0, (cp[1, 0] + cp[1, 1] + cp[1, 2]) / 3.0
    for i in range(3):
        j = (i + 1) % 3
        ex, ey = cp[0, j] - cp[0, i], cp[1, j] - cp[1, i]
        fi, fj = cp[2, i], cp[2, j]
        if barrier[e + i]:
            # A hard breakline: the edge curve is the straight line between its ends.
            cp[5, i] = fi + (fj - fi) / 3.0
            cp[6, i] = fj + (fi - fj) / 3.0
        else:
            cp[5, i] = fi + (cp[3, i] * ex + cp[4, i] * ey) / 3.0
            cp[6, i] = fj - (cp[3, j] * ex + cp[4, j] * ey) / 3.0
        cp[7, i] = fi + (cp[3, i] * (sx - cp[0, i]) + cp[4, i] * (sy - cp[1, i])) / 3.0
    for i in range(3):
        j = (i + 1) % 3
        ex, ey = cp[0, j] - cp[0, i], cp[1, j] - cp[1, i]
        fi, fj, near, far = cp[2, i], cp[2, j], cp[5, i], cp[6, i]
        # Toward the centroid from the edge's middle, less its part along
        # the edge: only the normal derivative is made linear.
        vx, vy = sx - 0.5 * (cp[0, i] + cp[0, j]), sy - 0.5 * (cp[1, i] + cp[1, j])
        along = (vx * ex + vy * ey) / (ex * ex + ey * ey)
        c0 = cp[7, i] - 0.5 * (fi + near)
        c2 = cp[7, j] - 0.5 * (far + fj)
        d0, d1, d2 = 3.0 * (near - fi), 3.0 * (far - near), 3.0 * (fj - far)
        c1 = 0.5 * (c0 + c2) + along / 3.0 * (d1 - 0.5 * (d0 + d2))
        cp[8, i] = c1 + 0.5 * (near + far)
    for i in range(3):
        cp[9, i] = (cp[7, i] + cp[8, i] + cp[8, (i + 2) % 3]) / 3.0
    return (cp[9, 0] + cp[9, 1] + cp[9, 2]) / 3.0


@noalloc
def _cubic(xy, z, tri, barrier, grad, cp, t, X, Y):
    centre = _control_points(xy, z, tri, barrier, grad, t, cp)
    qx, qy = X - xy[tri[3 * t], 0], Y - xy[tri[3 * t], 1]
    x0, x1, x2, y0, y1, y2 = cp[0, 0], cp[0, 1], cp[0, 2], cp[1, 0], cp[1, 1], cp[1, 2]
    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    l0 = ((x1 - qx) * (y2 - qy) - (y1 - qy) * (x2 - qx)) / area
    l1 = ((x2 - qx) * (y0 - qy) - (y2 - qy) * (x0 - qx)) / area
    l2 = 1.0 - l0 - l1
    # The patch of the edge opposite the smallest weight (corners i, j).
    if l0 <= l1 and l0 <= l2:
        i, j, a, b, c = 1, 2, l1 - l0, l2 - l0, 3.0 * l0
    elif l1 <= l2:
        i, j, a, b, c = 2, 0, l2 - l1, l0 - l1, 3.0 * l1
    else:
        i, j, a, b, c = 0, 1, l0 - l2, l1 - l2, 3.0 * l2
    return (cp[2, i] * a * a * a + cp[2, j] * b * b * b + centre * c * c * c
            + 3.0 * (cp[5, i] * a * a * b + cp[6, i] * a * b * b
                     + cp[7, i] * a * a * c + cp[7, j] * b * b * c
                     + cp[9, i] * a * c * c + cp[9, j] * b * c * c)
            + 6.0 * cp[8, i] * a * b * c)


@kernel
def cubic_bound(xy, z, tri, barrier, grad):
    """The largest abs control point of any patch: no value is larger."""
    bound = 0.0
    cp = np.empty((10, 3))
    for t in range(tri.size // 3):
        bound = max(bound, abs(_control_points(xy, z, tri, barrier, grad, t, cp)))
        for row in (2, 5, 6, 7, 8, 9):
            for i in range(3):
                bound = max(bound, abs(cp[row, i]))
    return bound
