"""Kong, Everett & Toussaint's Graham-scan ear cutting.

X. Kong, H. Everett, G. Toussaint, "The Graham scan triangulates simple
polygons", Pattern Recognition Letters 11 (1990): scan the ring once with
a pointer i; the candidate ear is the vertex just behind i.  After a cut
the scan backs up (the previous vertex becomes the new candidate), as in
Graham's convex-hull scan; otherwise it advances.  The start vertex p0 is
never a candidate (the two-ears theorem leaves another one).  With the
ear test of ``earclip`` (which scans only the reflex list) this is O(k n)
for k reflex vertices.  Holes are joined by the same bridges as
``earclip``.
"""
import numpy as np

from .earclip import bridge_holes, cut, drop_if_convex, is_ear, node_coords, reflex_list
from .jit import kernel
from .polygon_common import orient


@kernel
def scan(nx, ny, nxt, prv, start, size, out):
    """Cut ears by the Graham scan into out; triangle count or -1."""
    reflex, slot, count = reflex_list(nx, ny, nxt, prv, len(nx))
    remaining, m = size, 0
    i = nxt[nxt[start]]
    steps, limit = 0, 4 * size * size + 16
    while remaining > 3:
        steps += 1
        if steps > limit:
            return -1
        b = prv[i]
        if b != start and is_ear(nx, ny, nxt, prv, reflex, count, b):
            a = prv[b]
            out[m, 0], out[m, 1], out[m, 2] = a, b, i
            m += 1
            cut(nxt, prv, b)
            remaining -= 1
            count = drop_if_convex(nx, ny, nxt, prv, reflex, slot, count, a)
            count = drop_if_convex(nx, ny, nxt, prv, reflex, slot, count, i)
            if a == start:
                i = nxt[i]          # nothing behind p0 to back up to
        else:
            i = nxt[i]
    a, b, c = prv[i], i, nxt[i]
    if orient(nx, ny, a, b, c) <= 0:
        return -1
    out[m, 0], out[m, 1], out[m, 2] = a, b, c
    return m + 1


@kernel
def triangulate(x, y, ring_start):
    """Graham-scan triangulation: ((m, 3) vertex rows, ok)."""
    node_vert, nxt, prv, start = bridge_holes(x, y, ring_start)
    size = len(node_vert)
    out = np.empty((max(size - 2, 0), 3), np.int64)
    if start < 0:
        return out[:0].copy(), False
    nx, ny = node_coords(x, y, node_vert)
    m = scan(nx, ny, nxt, prv, start, size, out)
    if m < 0:
        return out[:0].copy(), False
    tri = np.empty((m, 3), np.int64)
    for t in range(m):
        for k in range(3):
            tri[t, k] = node_vert[out[t, k]]
    return tri, True
