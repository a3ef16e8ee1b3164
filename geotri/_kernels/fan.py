"""Fan triangulation from a kernel vertex of a star-shaped polygon.

A vertex v whose triangles (v, p_i, p_i+1) over all edges not touching v
are all strictly counter-clockwise sees the whole polygon (the triangles
sweep monotonically around v, so they tile it): join v to every vertex.
O(n) for a given apex; searching for an apex tries the vertices in turn
(O(n) each; the first one succeeds for convex polygons).  Assumes one
counter-clockwise ring.
"""
import numpy as np

from .jit import kernel
from .polygon_common import orient


@kernel
def is_apex(x, y, v):
    """Whether the fan from v is a triangulation (exact)."""
    n = len(x)
    for k in range(1, n - 1):
        if orient(x, y, v, (v + k) % n, (v + k + 1) % n) <= 0:
            return False
    return True


@kernel
def find_apex(x, y):
    """The first vertex the fan works from, or -1 (not star-shaped from a vertex)."""
    for v in range(len(x)):
        if is_apex(x, y, v):
            return v
    return -1


@kernel
def fan(n, v):
    out = np.empty((n - 2, 3), np.int64)
    for k in range(1, n - 1):
        out[k - 1, 0], out[k - 1, 1], out[k - 1, 2] = v, (v + k) % n, (v + k + 1) % n
    return out
