"""Kernels of WKB output: the coordinates of fixed-size geometries, gathered.

A TIN's layers are millions of geometries of one size (a point, a 2-point
line, a closed 4-point ring).  Their WKB is one packed record array (see
``geotri.io.write._Wkb``); this fills its coordinate field from the
vertex rows of each geometry, and each geometry's bounding box, in one pass
(numpy's gather, copy and four reductions took 3 s of the 12 M triangles of
a 10**7-point LiDAR TIN).
"""
import numpy as np

from .jit import kernel


@kernel
def gather_coordinates(points, index, close, out, xmin, ymin, xmax, ymax):
    """``out[g, j] = points[index[g, j]]`` for every geometry g and corner j,
    plus ``out[g, k] = out[g, 0]`` when `close` (a ring's closing point);
    the four arrays get each geometry's extent in x and y.

    `out` is (m, k or k + 1, d), usually the unaligned coordinate field of
    the WKB records; `points` is (n, d) with d = 2 or 3.
    """
    m, k = index.shape
    d = points.shape[1]
    for g in range(m):
        lo_x = lo_y = np.inf
        hi_x = hi_y = -np.inf
        for j in range(k):
            v = index[g, j]
            x, y = points[v, 0], points[v, 1]
            for c in range(d):
                out[g, j, c] = points[v, c]
            lo_x, hi_x = min(lo_x, x), max(hi_x, x)
            lo_y, hi_y = min(lo_y, y), max(hi_y, y)
        if close:
            for c in range(d):
                out[g, k, c] = out[g, 0, c]
        xmin[g], ymin[g], xmax[g], ymax[g] = lo_x, lo_y, hi_x, hi_y
