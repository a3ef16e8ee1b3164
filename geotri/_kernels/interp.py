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
* ``cubic_bound``: a bound on a cubic surface (a Bézier patch lies in the
  hull of its control points), from a few maxima gathered while the
  gradients are made.

Arrays only; triangles counter-clockwise, half-edge ``e`` in triangle
``e // 3``, twins in ``half`` (-1 on the boundary).
"""
import numpy as np

from .halfedge import next_edge, prev_edge
from .jit import kernel, noalloc
from .predicates import incircle, orient2d

LINEAR, NATURAL, CUBIC = 0, 1, 2
THIRD = 1.0 / 3.0


# --- shared: the value at the owned point, by method ---------------------------

@noalloc
def method_value(method, xy, z, tri, half, barrier, grad, mark, queue, cp, t, X, Y, linear):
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
    mark, queue, cp = work_arrays(method, tri.size // 3)
    for k in range(qx.size):
        t = where[k]
        if t >= 0:
            out[k] = method_value(method, xy, z, tri, half, barrier, grad, mark, queue, cp, t,
                                   qx[k], qy[k], linear[k])
    return out


@kernel
def work_arrays(method, m):
    """Per call: a cavity mark per triangle (2k: in query k's cavity,
    2k + 1: tested and out; the last entry counts the queries), the
    cavity's queue, and the control points of the last triangle a cubic
    value was taken in (``_control_points``; none yet)."""
    cp = np.full((11, 3), -1.0)
    if method != NATURAL:
        return np.zeros(1, np.int64), np.zeros(1, np.int64), cp
    return np.zeros(m + 1, np.int64), np.zeros(m, np.int64), cp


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
def both_sides(kind, half, value):
    """Per half-edge: is ``kind`` ``value`` on it or on its twin?"""
    out = np.empty(kind.size, np.bool_)
    for e in range(kind.size):
        out[e] = kind[e] == value or (half[e] >= 0 and kind[half[e]] == value)
    return out


@kernel
def corner_gradients(xy, z, tri, half, hard):
    """Per corner (half-edge ``e``: vertex ``tri[e]`` in triangle ``e // 3``)
    the gradient of its sector (see the module notes): (3m, 2); and a bound
    on the values of the patches made with them (``cubic_bound``)."""
    # A vertex's x, y and z in one cache line: a sector reads its
    # neighbours', scattered over the arrays.
    xyz = np.empty((z.size, 3))
    height = 0.0
    for v in range(z.size):
        xyz[v, 0], xyz[v, 1], xyz[v, 2] = xy[v, 0], xy[v, 1], z[v]
        height = max(height, abs(z[v]))
    grad = np.empty((tri.size, 2))
    done = np.zeros(tri.size, np.bool_)
    seam = np.empty(tri.size, np.bool_)     # the hard breaklines and the boundary
    for e in range(tri.size):
        seam[e] = hard[e] or half[e] < 0
    # A sector has at most the vertex's corners, and one neighbour more.
    size = np.bincount(tri).max() + 1 if tri.size else 1
    corners = np.empty(size, np.int64)
    near = np.empty((size, 3))          # the neighbours' dx, dy, dz
    basis = np.empty((size, 6))         # the fit's columns | weight
    fit = np.empty((5, 7))              # normal equations | coefficients
    longest = steepest = gradient = 0.0     # all squared
    for e0 in range(tri.size):
        if done[e0]:
            continue
        n, full = _sector(half, seam, e0, corners)
        gx, gy = _sector_gradient(xyz, tri, hard, corners, n, full, near, basis, fit)
        gradient = max(gradient, gx * gx + gy * gy)
        for i in range(n):              # every edge is some corner's
            c = corners[i]
            grad[c, 0] = gx
            grad[c, 1] = gy
            done[c] = True
            run = near[i, 0] * near[i, 0] + near[i, 1] * near[i, 1]
            longest = max(longest, run)
            steepest = max(steepest, near[i, 2] * near[i, 2] / run)
    return grad, cubic_bound(height, np.sqrt(longest), np.sqrt(steepest),
                             np.sqrt(gradient))


@noalloc
def cubic_bound(height, longest, steepest, gradient):
    """No value of the patches of ``_control_points`` exceeds this: the
    largest abs(z) ``height``, the longest edge, the steepest slope along an
    edge and the largest gradient norm G.  Each control point lies within
    ``2 * height + longest * (2 / 3 * steepest + 2 * G)``: rows 5 to 7 move
    a corner's z by a third of a rise along an edge or of G times a
    distance within the triangle; row 8 adds ``along`` (at most a third of
    a median over the edge's length) times the edge's rise, and G times
    distances shorter than the longest edge; rows 9 and 10 are averages.
    Loose, but it needs no pass over the patches: it only has to show that
    no value overflows a raster's type."""
    return 2.0 * height + longest * (2.0 / 3.0 * steepest + 2.0 * gradient)


@noalloc
def _sector(half, seam, e0, corners):
    """The corners of ``e0``'s sector, counter-clockwise from the first
    one after a seam, into ``corners``; returns their count and whether
    the sector is the whole fan (no seam at the vertex)."""
    # Clockwise from e0 to the sector's first corner, or round the whole fan.
    n, c = 0, e0
    while True:
        corners[n] = c
        n += 1
        if seam[c]:
            break
        c = next_edge(half[c])
        if c == e0:
            _reverse(corners, n)
            return n, True
    _reverse(corners, n)
    # Then counter-clockwise from e0 to the seam that closes the sector.
    p = prev_edge(e0)
    while not seam[p]:
        c = half[p]
        corners[n] = c
        n += 1
        p = prev_edge(c)
    return n, False


@noalloc
def _reverse(a, n):
    for i in range(n // 2):
        a[i], a[n - 1 - i] = a[n - 1 - i], a[i]


@noalloc
def _sector_gradient(xyz, tri, hard, corners, n, full, near, basis, fit):
    v = tri[corners[0]]
    # The neighbours: the far end of each corner's edge, and the last one's prev.
    k = n
    for i in range(n):
        _offset(xyz, v, tri[next_edge(corners[i])], near, i)
    if not full:
        _offset(xyz, v, tri[prev_edge(corners[n - 1])], near, n)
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
def _offset(xyz, v, w, near, i):
    near[i, 0] = xyz[w, 0] - xyz[v, 0]
    near[i, 1] = xyz[w, 1] - xyz[v, 1]
    near[i, 2] = xyz[w, 2] - xyz[v, 2]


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
        basis[j, 5] = _weight(x, y)
    if k >= 5 and _least_squares(basis, near, k, 5, fit):
        return fit[0, 6] / h, fit[1, 6] / h
    if _least_squares(basis, near, k, 2, fit):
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
        basis[j, 5] = _weight(x, y)
    beta = 0.0
    if k >= 4 and _least_squares(basis, near, k, 4, fit):
        beta = fit[0, 6]
    elif _least_squares(basis, near, k, 1, fit):
        beta = fit[0, 6]
    return slope * ux + beta / h * nx, slope * uy + beta / h * ny


@noalloc
def _scale(near, k):
    h = 0.0
    for j in range(k):
        h = max(h, near[j, 0] * near[j, 0] + near[j, 1] * near[j, 1])
    return np.sqrt(h) if h > 0.0 else 1.0


@noalloc
def _weight(x, y):
    """A neighbour's weight: 1 / distance (none for the vertex itself)."""
    d = np.sqrt(x * x + y * y)
    return 1.0 / d if d > 0.0 else 0.0


@noalloc
def _least_squares(basis, near, k, p, fit):
    """Solve the normal equations of the first ``p`` basis columns for the
    targets ``near[:, 2]``, each row weighted by ``basis[:, 5]``, the
    coefficients into ``fit[:p, 6]``: the upper half of the symmetric
    matrix, eliminated in place without pivoting (it is positive definite
    when the fit is determined; a Cholesky factorisation without its
    roots).  False when a pivot is tiny against the matrix (the neighbours
    do not determine the fit)."""
    for r in range(p):
        for c in range(r, p + 1):
            fit[r, c] = 0.0
    for j in range(k):
        wt = basis[j, 5]
        for r in range(p):
            wr = wt * basis[j, r]
            for c in range(r, p):
                fit[r, c] += wr * basis[j, c]
            fit[r, p] += wr * near[j, 2]
    big = 0.0
    for r in range(p):
        big = max(big, fit[r, r])
    for col in range(p):
        pivot = fit[col, col]
        if not (pivot > 1e-10 * big):
            return False
        for r in range(col + 1, p):
            f = fit[col, r] / pivot
            for c in range(r, p + 1):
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
    i + 1), the corners' coordinates taken relative to corner 0.

    Rows: 0, 1 x and y; 2 z; 5 ``near`` and 6 ``far`` on edge i (at 1/3
    and 2/3 of it); 7 ``toward`` (a third of the way from corner i to the
    centroid); 8 ``mid`` (edge i's patch, off both its edges); 9 ``inner``
    (two thirds of the way to the centroid); 10: the one at the centroid,
    ``t`` (the triangle they are of) and the inverse of twice the
    triangle's area.  Written out corner by corner (no loops over them):
    a raster computes these for most of its cells.
    """
    e = 3 * t
    a, b, c = tri[e], tri[e + 1], tri[e + 2]
    x1, y1 = xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]
    x2, y2 = xy[c, 0] - xy[a, 0], xy[c, 1] - xy[a, 1]
    f0, f1, f2 = z[a], z[b], z[c]
    g0x, g0y, g1x, g1y = grad[e, 0], grad[e, 1], grad[e + 1, 0], grad[e + 1, 1]
    g2x, g2y = grad[e + 2, 0], grad[e + 2, 1]
    sx, sy = (x1 + x2) * THIRD, (y1 + y2) * THIRD           # the centroid
    near0, far0 = _edge_curve(f0, f1, g0x, g0y, g1x, g1y, x1, y1, barrier[e])
    near1, far1 = _edge_curve(f1, f2, g1x, g1y, g2x, g2y, x2 - x1, y2 - y1, barrier[e + 1])
    near2, far2 = _edge_curve(f2, f0, g2x, g2y, g0x, g0y, -x2, -y2, barrier[e + 2])
    to0 = f0 + (g0x * sx + g0y * sy) * THIRD
    to1 = f1 + (g1x * (sx - x1) + g1y * (sy - y1)) * THIRD
    to2 = f2 + (g2x * (sx - x2) + g2y * (sy - y2)) * THIRD
    mid0 = _mid(f0, f1, near0, far0, to0, to1, sx - 0.5 * x1, sy - 0.5 * y1, x1, y1)
    mid1 = _mid(f1, f2, near1, far1, to1, to2, sx - 0.5 * (x1 + x2), sy - 0.5 * (y1 + y2),
                x2 - x1, y2 - y1)
    mid2 = _mid(f2, f0, near2, far2, to2, to0, sx - 0.5 * x2, sy - 0.5 * y2, -x2, -y2)
    in0, in1, in2 = (to0 + mid0 + mid2) * THIRD, (to1 + mid1 + mid0) * THIRD, \
        (to2 + mid2 + mid1) * THIRD
    cp[0, 0], cp[0, 1], cp[0, 2], cp[1, 0], cp[1, 1], cp[1, 2] = 0.0, x1, x2, 0.0, y1, y2
    cp[2, 0], cp[2, 1], cp[2, 2] = f0, f1, f2
    cp[5, 0], cp[5, 1], cp[5, 2] = near0, near1, near2
    cp[6, 0], cp[6, 1], cp[6, 2] = far0, far1, far2
    cp[7, 0], cp[7, 1], cp[7, 2] = to0, to1, to2
    cp[8, 0], cp[8, 1], cp[8, 2] = mid0, mid1, mid2
    cp[9, 0], cp[9, 1], cp[9, 2] = in0, in1, in2
    cp[10, 0], cp[10, 1], cp[10, 2] = (in0 + in1 + in2) * THIRD, t, 1.0 / (x1 * y2 - y1 * x2)


@noalloc
def _edge_curve(fi, fj, gix, giy, gjx, gjy, ex, ey, hard):
    """``near`` and ``far`` of the edge i -> j (vector ``ex, ey``): from the
    ends' gradients, or on a hard breakline the straight line between the
    ends."""
    if hard:
        return fi + (fj - fi) * THIRD, fj + (fi - fj) * THIRD
    return fi + (gix * ex + giy * ey) * THIRD, fj - (gjx * ex + gjy * ey) * THIRD


@noalloc
def _mid(fi, fj, near, far, toward_i, toward_j, vx, vy, ex, ey):
    """``mid`` of edge i -> j (vector ``ex, ey``; ``vx, vy`` from its middle
    to the centroid), such that only the derivative normal to the edge is
    made linear along it: with the cross-boundary derivatives
    c0 = toward_i - (fi + near) / 2 and c2 = toward_j - (far + fj) / 2 at
    the ends, the one in between is (c0 + c2) / 2 + along / 3 * (d1 - (d0 +
    d2) / 2), d the edge curve's differences 3 (near - fi), 3 (far - near),
    3 (fj - far), ``along`` the part of v along the edge; mid = c1 + (near +
    far) / 2, gathered."""
    along = (vx * ex + vy * ey) / (ex * ex + ey * ey)
    return (0.5 * (toward_i + toward_j) + 0.25 * (near + far - fi - fj)
            + along * (1.5 * (far - near) - 0.5 * (fj - fi)))


@noalloc
def _cubic(xy, z, tri, barrier, grad, cp, t, X, Y):
    if cp[10, 1] != t:              # a raster's cells come triangle by triangle
        _control_points(xy, z, tri, barrier, grad, t, cp)
    qx, qy = X - xy[tri[3 * t], 0], Y - xy[tri[3 * t], 1]
    x1, x2, y1, y2 = cp[0, 1], cp[0, 2], cp[1, 1], cp[1, 2]
    l1 = (qx * y2 - qy * x2) * cp[10, 2]          # corner 0 at the origin
    l2 = (qy * x1 - qx * y1) * cp[10, 2]
    l0 = 1.0 - l1 - l2
    # The patch of the edge opposite the smallest weight (corners i, j).
    if l0 <= l1 and l0 <= l2:
        i, j, a, b, c = 1, 2, l1 - l0, l2 - l0, 3.0 * l0
    elif l1 <= l2:
        i, j, a, b, c = 2, 0, l2 - l1, l0 - l1, 3.0 * l1
    else:
        i, j, a, b, c = 0, 1, l0 - l2, l1 - l2, 3.0 * l2
    return (cp[2, i] * a * a * a + cp[2, j] * b * b * b + cp[10, 0] * c * c * c
            + 3.0 * (cp[5, i] * a * a * b + cp[6, i] * a * b * b
                     + cp[7, i] * a * a * c + cp[7, j] * b * b * c
                     + cp[9, i] * a * c * c + cp[9, j] * b * c * c)
            + 6.0 * cp[8, i] * a * b * c)
