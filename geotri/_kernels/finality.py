"""Kernels of the tiled TIN's finality test (``geotri.tiled``).

A triangle of a window's TIN is final when its closed circumdisk misses
every unseen piece of the points' bounding box (see ``geotri.tiled``).  The
circumcircle is computed in floating point with a bound of its rounding
error (``circle``: the differences, the 2x2 determinant and the numerators,
each step's error bounded with generous constants); the disk is tested with
the bound added to its radius, so a triangle is declared final only when it
surely is.  A degenerate triangle (zero determinant) gets an infinite
radius and bound: never final, its need is the whole box.

Per tile, these run over the millions of triangles of a window once each
(numpy's whole-array version took a dozen temporaries of the triangles'
size and most of a tile's time); the few open triangles then go back to
Python, which turns their disks into boxes to read.

Arrays only: ``points`` (n, 2) float64, ``tris`` (m, 3) int64
counter-clockwise, ``pieces`` (p, 4) closed boxes ``x0, y0, x1, y1``.
"""
import math

import numpy as np

from .jit import kernel

_EPS = np.finfo(np.float64).eps
# Safety factor on the rounding bound of a circumcircle (its derivation is
# loose by design: a too large margin only costs a wider window).
ROUNDING_SAFETY = 64.0


@kernel
def circle(points, tris, t):
    """``(cx, cy, radius, error)`` of triangle ``t``'s circumcircle; ``error``
    bounds the rounding error of the centre and radius (inf: degenerate)."""
    i, j, k = tris[t, 0], tris[t, 1], tris[t, 2]
    ax, ay = points[i, 0], points[i, 1]
    bx, by = points[j, 0] - ax, points[j, 1] - ay
    cx, cy = points[k, 0] - ax, points[k, 1] - ay
    cross = bx * cy - by * cx
    if cross == 0.0:
        return ax, ay, np.inf, np.inf
    size = abs(bx * cy) + abs(by * cx)
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    ux = (cy * b2 - by * c2) / (2 * cross)
    uy = (bx * c2 - cx * b2) / (2 * cross)
    radius = math.hypot(ux, uy)
    longest = max(b2, c2)
    dx, dy = bx - cx, by - cy
    length = math.sqrt(max(longest, dx * dx + dy * dy))
    condition = size / abs(cross)
    spread = (abs(bx) + abs(by) + abs(cx) + abs(cy)) * longest / abs(2 * cross)
    error = ROUNDING_SAFETY * _EPS * (condition * (radius + length) + spread + length
                                      + max(abs(ax), abs(ay)) + radius)
    if not math.isfinite(error):
        error = np.inf
    return ax + ux, ay + uy, radius, error


@kernel
def circumcircles(points, tris):
    """Centres (m, 2), radii (m,) and rounding bounds (m,) of every triangle."""
    m = tris.shape[0]
    centre = np.empty((m, 2))
    radius = np.empty(m)
    error = np.empty(m)
    for t in range(m):
        centre[t, 0], centre[t, 1], radius[t], error[t] = circle(points, tris, t)
    return centre, radius, error


@kernel
def disk_meets(cx, cy, reach, pieces):
    """Whether the closed disk (centre, radius ``reach``) may meet a piece
    (always, for a non-finite ``reach``)."""
    if not math.isfinite(reach):
        return True
    for p in range(pieces.shape[0]):
        dx = max(max(pieces[p, 0] - cx, cx - pieces[p, 2]), 0.0)
        dy = max(max(pieces[p, 1] - cy, cy - pieces[p, 3]), 0.0)
        if not dx * dx + dy * dy > reach * reach:
            return True
    return False


@kernel
def disks_clear(centre, reach, pieces):
    """Whether each closed disk (``centre``, radius ``reach``) misses every piece."""
    m = centre.shape[0]
    clear = np.empty(m, np.bool_)
    for t in range(m):
        clear[t] = not disk_meets(centre[t, 0], centre[t, 1], reach[t], pieces)
    return clear


@kernel
def star_rows(tris, mine):
    """The triangles with a vertex ``mine`` (the stars of the tile's vertices)."""
    m = tris.shape[0]
    rows = np.empty(m, np.int64)
    n = 0
    for t in range(m):
        if mine[tris[t, 0]] or mine[tris[t, 1]] or mine[tris[t, 2]]:
            rows[n] = t
            n += 1
    return rows[:n].copy()


@kernel
def open_rows(points, tris, rows, pieces):
    """The triangles among ``rows`` whose circumdisk (grown by its rounding
    bound) may meet a piece: those not yet proven final."""
    found = np.empty(rows.shape[0], np.int64)
    n = 0
    for r in range(rows.shape[0]):
        cx, cy, radius, error = circle(points, tris, rows[r])
        if disk_meets(cx, cy, radius + error, pieces):
            found[n] = rows[r]
            n += 1
    return found[:n].copy()


@kernel
def owned_rows(points, tris, rows, mine):
    """The triangles among ``rows`` whose lexicographically smallest vertex
    (by x, then y) is ``mine``: those the tile owns."""
    found = np.empty(rows.shape[0], np.int64)
    n = 0
    for r in range(rows.shape[0]):
        t = rows[r]
        best = tris[t, 0]
        for k in (1, 2):
            v = tris[t, k]
            if points[v, 0] < points[best, 0] or \
                    (points[v, 0] == points[best, 0] and points[v, 1] < points[best, 1]):
                best = v
        if mine[best]:
            found[n] = t
            n += 1
    return found[:n].copy()
