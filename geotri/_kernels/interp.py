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
from .jit import kernel
from .predicates import incircle, orient2d
from .tin import _cells_of, _value_in

LINEAR, NATURAL, CUBIC = 0, 1, 2


# --- shared: the value at the owned point, by method ---------------------------

@kernel
def _method_value(method, xy, z, tri, half, barrier, grad, work, scratch, t, X, Y, linear):
    """The method's value at (X, Y) in triangle ``t`` (which owns it, with
    linear value ``linear``)."""
    if method == LINEAR or _pinned(xy, tri, barrier, t, X, Y):
        return linear
    if method == NATURAL:
        value = _natural(xy, z, tri, half, barrier, work, t, X, Y)
    else:
        value = _cubic(xy, z, tri, barrier, grad, scratch, t, X, Y)
    return value if value == value else linear


@kernel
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
    work, scratch = _work(method, tri.size // 3), np.empty((10, 3))
    for k in range(qx.size):
        t = where[k]
        if t >= 0:
            out[k] = _method_value(method, xy, z, tri, half, barrier, grad, work, scratch, t,
                                   qx[k], qy[k], linear[k])
    return out


@kernel
def rasterize_window_method(method, xy, z, tri, half, barrier, grad, start, items, x0, y0,
                            size, rows, cols, block, row0, row1, col0, col1):
    """``tin.rasterize_window`` for any method: the same owner for every
    cell, then the method's value there."""
    out = np.full((row1 - row0, col1 - col0), np.nan)
    work, scratch = _work(method, tri.size // 3), np.empty((10, 3))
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
                                method, xy, z, tri, half, barrier, grad, work, scratch, t, X, Y,
                                value)
    return out


@kernel
def _work(method, m):
    """Per call: a cavity mark per triangle (row 0; 2k: in query k's
    cavity, 2k + 1: tested and out) and the cavity's queue (row 1)."""
    if method != NATURAL:
        return np.zeros((2, 1), np.int64)
    work = np.zeros((2, m + 1), np.int64)
    return work


# --- natural neighbour ------------------------------------------------------

@kernel
def _natural(xy, z, tri, half, barrier, work, t0, X, Y):
    mark, queue = work[0], work[1]
    mark[-1] += 1                      # this query's stamp
    inside = 2 * mark[-1]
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


@kernel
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


@kernel
def _on_cavity_boundary(half, barrier, mark, inside, e):
    twin = half[e]
    return twin < 0 or barrier[e] or mark[twin // 3] != inside


@kernel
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


@kernel
def _centre_with_origin(ax, ay, bx, by):
    """Circumcentre of (origin, a, b); infinite when they are collinear
    in floating point (the query on a barrier edge, as far as it can tell)."""
    d = 2.0 * (ax * by - ay * bx)
    if d == 0.0:
        return np.inf, np.inf
    a2, b2 = ax * ax + ay * ay, bx * bx + by * by
    return (by * a2 - ay * b2) / d, (ax * b2 - bx * a2) / d


@kernel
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
    corners = np.empty(16, np.int64)
    for e0 in range(tri.size):
        if done[e0]:
            continue
        first, full = _sector_first(half, seam, e0)
        n = 0
        c = first
        while True:
            if n == corners.size:
                corners = _grown(corners)
            corners[n] = c
            n += 1
            p = prev_edge(c)
            if seam[p]:
                break
            c = half[p]
            if c == first:
                break
        gx, gy = _sector_gradient(xy, z, tri, hard, corners, n, full)
        for i in range(n):
            grad[corners[i], 0] = gx
            grad[corners[i], 1] = gy
            done[corners[i]] = True
    return grad


@kernel
def _sector_first(half, seam, e0):
    """The first (most clockwise) corner of ``e0``'s sector, and whether
    the sector is the whole fan (no seam at the vertex)."""
    s = e0
    while not seam[s]:
        n = next_edge(half[s])
        if n == e0:
            return e0, True
        s = n
    return s, False


@kernel
def _grown(a):
    b = np.empty(2 * a.size, a.dtype)
    b[:a.size] = a
    return b


@kernel
def _sector_gradient(xy, z, tri, hard, corners, n, full):
    v = tri[corners[0]]
    # Hard edges bounding the sector: their slopes bind the gradient.
    nh = 0
    hx = np.zeros(2)
    hy = np.zeros(2)
    hz = np.zeros(2)
    if not full:
        if hard[corners[0]]:
            w = tri[next_edge(corners[0])]
            hx[nh], hy[nh], hz[nh] = xy[w, 0] - xy[v, 0], xy[w, 1] - xy[v, 1], z[w] - z[v]
            nh += 1
        last = prev_edge(corners[n - 1])
        if hard[last]:
            u = tri[last]
            hx[nh], hy[nh], hz[nh] = xy[u, 0] - xy[v, 0], xy[u, 1] - xy[v, 1], z[u] - z[v]
            nh += 1
    # The neighbours: the far end of each corner's edge, and the last one's prev.
    k = n if full else n + 1
    dx = np.empty(k)
    dy = np.empty(k)
    dz = np.empty(k)
    for i in range(n):
        w = tri[next_edge(corners[i])]
        dx[i], dy[i], dz[i] = xy[w, 0] - xy[v, 0], xy[w, 1] - xy[v, 1], z[w] - z[v]
    if not full:
        u = tri[prev_edge(corners[n - 1])]
        dx[n], dy[n], dz[n] = xy[u, 0] - xy[v, 0], xy[u, 1] - xy[v, 1], z[u] - z[v]
    if nh == 2:
        det = hx[0] * hy[1] - hy[0] * hx[1]
        scale = np.hypot(hx[0], hy[0]) * np.hypot(hx[1], hy[1])
        if abs(det) > 1e-9 * scale:
            return ((hz[0] * hy[1] - hy[0] * hz[1]) / det,
                    (hx[0] * hz[1] - hz[0] * hx[1]) / det)
        # Two hard edges in one line (or one edge, on both sides of the
        # end of a line): one direction, their mean slope along it.
        length0, length1 = np.hypot(hx[0], hy[0]), np.hypot(hx[1], hy[1])
        same = 1.0 if hx[0] * hx[1] + hy[0] * hy[1] > 0.0 else -1.0
        s = 0.5 * (hz[0] / length0 + same * hz[1] / length1)
        return _fit_across(dx, dy, dz, hx[0] / length0, hy[0] / length0, s)
    if nh == 1:
        length = np.hypot(hx[0], hy[0])
        return _fit_across(dx, dy, dz, hx[0] / length, hy[0] / length, hz[0] / length)
    return _fit_free(dx, dy, dz)


@kernel
def _fit_free(dx, dy, dz):
    """Weighted least-squares gradient at the origin of a quadratic through
    it (a plane when fewer than five neighbours, or when they leave the
    quadratic undetermined)."""
    h = _scale(dx, dy)
    basis = np.empty((dx.size, 5))
    for j in range(dx.size):
        x, y = dx[j] / h, dy[j] / h
        basis[j, 0], basis[j, 1] = x, y
        basis[j, 2], basis[j, 3], basis[j, 4] = 0.5 * x * x, x * y, 0.5 * y * y
    if dx.size >= 5:
        ok, c = _least_squares(basis, dx, dy, dz, h, 5)
        if ok:
            return c[0] / h, c[1] / h
    ok, c = _least_squares(basis, dx, dy, dz, h, 2)
    if ok:
        return c[0] / h, c[1] / h
    return 0.0, 0.0


@kernel
def _fit_across(dx, dy, dz, ux, uy, slope):
    """The gradient ``slope * u + beta * n`` (``u`` unit, ``n`` its normal)
    with ``beta`` (and curvature terms, when there are enough neighbours)
    fitted by weighted least squares to the rest of ``dz``."""
    h = _scale(dx, dy)
    nx, ny = -uy, ux
    basis = np.empty((dx.size, 4))
    rest = np.empty(dx.size)
    for j in range(dx.size):
        x, y = dx[j] / h, dy[j] / h
        rest[j] = dz[j] - slope * (ux * dx[j] + uy * dy[j])
        basis[j, 0] = nx * x + ny * y
        basis[j, 1], basis[j, 2], basis[j, 3] = 0.5 * x * x, x * y, 0.5 * y * y
    beta = 0.0
    ok = False
    if dx.size >= 4:
        ok, c = _least_squares(basis, dx, dy, rest, h, 4)
        beta = c[0]
    if not ok:
        ok, c = _least_squares(basis, dx, dy, rest, h, 1)
        beta = c[0] if ok else 0.0
    return slope * ux + beta / h * nx, slope * uy + beta / h * ny


@kernel
def _scale(dx, dy):
    h = 0.0
    for j in range(dx.size):
        h = max(h, np.hypot(dx[j], dy[j]))
    return h if h > 0.0 else 1.0


@kernel
def _least_squares(basis, dx, dy, target, h, p):
    """Solve the normal equations of the first ``p`` basis columns, each
    row weighted by 1 / distance (Gaussian elimination, partial pivoting).
    Returns ``(ok, coefficients)``; not ok when a pivot is tiny against the
    matrix (the neighbours do not determine the fit)."""
    a = np.zeros((p, p + 1))
    for j in range(dx.size):
        d = np.hypot(dx[j], dy[j]) / h
        if d == 0.0:
            continue
        wt = 1.0 / d
        for r in range(p):
            for c in range(p):
                a[r, c] += wt * basis[j, r] * basis[j, c]
            a[r, p] += wt * basis[j, r] * target[j]
    big = 0.0
    for r in range(p):
        big = max(big, abs(a[r, r]))
    coefficients = np.zeros(p)
    if not (big > 0.0):
        return False, coefficients
    for col in range(p):
        pivot = col
        for r in range(col + 1, p):
            if abs(a[r, col]) > abs(a[pivot, col]):
                pivot = r
        if abs(a[pivot, col]) <= 1e-10 * big:
            return False, coefficients
        if pivot != col:
            for c in range(p + 1):
                a[col, c], a[pivot, c] = a[pivot, c], a[col, c]
        for r in range(col + 1, p):
            f = a[r, col] / a[col, col]
            for c in range(col, p + 1):
                a[r, c] -= f * a[col, c]
    for r in range(p - 1, -1, -1):
        s = a[r, p]
        for c in range(r + 1, p):
            s -= a[r, c] * coefficients[c]
        coefficients[r] = s / a[r, r]
    return True, coefficients


# --- Clough–Tocher: the patches ----------------------------------------------

@kernel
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
    px, py, f, gx, gy = cp[0], cp[1], cp[2], cp[3], cp[4]
    near, far, toward, mid, inner = cp[5], cp[6], cp[7], cp[8], cp[9]
    sx, sy = (px[0] + px[1] + px[2]) / 3.0, (py[0] + py[1] + py[2]) / 3.0
    for i in range(3):
        j = (i + 1) % 3
        ex, ey = px[j] - px[i], py[j] - py[i]
        if barrier[e + i]:
            # A hard breakline: the edge curve is the straight line between its ends.
            near[i] = f[i] + (f[j] - f[i]) / 3.0
            far[i] = f[j] + (f[i] - f[j]) / 3.0
        else:
            near[i] = f[i] + (gx[i] * ex + gy[i] * ey) / 3.0
            far[i] = f[j] - (gx[j] * ex + gy[j] * ey) / 3.0
        toward[i] = f[i] + (gx[i] * (sx - px[i]) + gy[i] * (sy - py[i])) / 3.0
    for i in range(3):
        j = (i + 1) % 3
        ex, ey = px[j] - px[i], py[j] - py[i]
        # Toward the centroid from the edge's middle, less its part along
        # the edge: only the normal derivative is made linear.
        vx, vy = sx - 0.5 * (px[i] + px[j]), sy - 0.5 * (py[i] + py[j])
        along = (vx * ex + vy * ey) / (ex * ex + ey * ey)
        c0 = toward[i] - 0.5 * (f[i] + near[i])
        c2 = toward[j] - 0.5 * (far[i] + f[j])
        d0, d1, d2 = 3.0 * (near[i] - f[i]), 3.0 * (far[i] - near[i]), 3.0 * (f[j] - far[i])
        c1 = 0.5 * (c0 + c2) + along / 3.0 * (d1 - 0.5 * (d0 + d2))
        mid[i] = c1 + 0.5 * (near[i] + far[i])
    for i in range(3):
        inner[i] = (toward[i] + mid[i] + mid[(i + 2) % 3]) / 3.0
    return (inner[0] + inner[1] + inner[2]) / 3.0


@kernel
def _cubic(xy, z, tri, barrier, grad, cp, t, X, Y):
    centre = _control_points(xy, z, tri, barrier, grad, t, cp)
    px, py, f = cp[0], cp[1], cp[2]
    near, far, toward, mid, inner = cp[5], cp[6], cp[7], cp[8], cp[9]
    qx, qy = X - xy[tri[3 * t], 0], Y - xy[tri[3 * t], 1]
    area = (px[1] - px[0]) * (py[2] - py[0]) - (py[1] - py[0]) * (px[2] - px[0])
    l0 = ((px[1] - qx) * (py[2] - qy) - (py[1] - qy) * (px[2] - qx)) / area
    l1 = ((px[2] - qx) * (py[0] - qy) - (py[2] - qy) * (px[0] - qx)) / area
    l2 = 1.0 - l0 - l1
    # The patch of the edge opposite the smallest weight (corners i, j).
    if l0 <= l1 and l0 <= l2:
        i, j, a, b, c = 1, 2, l1 - l0, l2 - l0, 3.0 * l0
    elif l1 <= l2:
        i, j, a, b, c = 2, 0, l2 - l1, l0 - l1, 3.0 * l1
    else:
        i, j, a, b, c = 0, 1, l0 - l2, l1 - l2, 3.0 * l2
    return (f[i] * a * a * a + f[j] * b * b * b + centre * c * c * c
            + 3.0 * (near[i] * a * a * b + far[i] * a * b * b
                     + toward[i] * a * a * c + toward[j] * b * b * c
                     + inner[i] * a * c * c + inner[j] * b * c * c)
            + 6.0 * mid[i] * a * b * c)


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
