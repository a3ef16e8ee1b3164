"""Recursive diagonal insertion: find a diagonal, split, repeat.

The baseline of Lamot & Zalik's comparison (after Chazelle's
polygon-cutting view; the diagonal rule is the textbook one, e.g.
O'Rourke, "Computational Geometry in C", 1.6): take the lowest vertex v
(strictly convex) with neighbours u, w.  If no other vertex lies in the
closed triangle uvw, uw is a diagonal; otherwise the vertex z in it
farthest from line uw gives the diagonal vz.  The two sub-polygons go on
an explicit stack.  Farthest is judged in floating point, so the chosen
diagonal is then checked exactly (open cones, no edge touching) and the
next candidates are tried if it fails.  O(n^2) time; no holes.
"""
import numpy as np

from .jit import kernel
from .polygon_common import in_cone, orient, segments_touch


@kernel
def _lowest(x, y, P):
    best = 0
    for i in range(1, len(P)):
        v, b = P[i], P[best]
        if y[v] < y[b] or (y[v] == y[b] and x[v] < x[b]):
            best = i
    return best


@kernel
def _sees(x, y, P, i, j):
    """Whether P[i] P[j] is a diagonal of the sub-polygon P (exact)."""
    k = len(P)
    a, b = P[i], P[j]
    if not in_cone(x, y, P[i - 1], a, P[(i + 1) % k], b):
        return False
    if not in_cone(x, y, P[j - 1], b, P[(j + 1) % k], a):
        return False
    for e in range(k):
        p, q = P[e], P[(e + 1) % k]
        if p == a or p == b or q == a or q == b:
            continue
        if segments_touch(x[a], y[a], x[b], y[b], x[p], y[p], x[q], y[q]):
            return False
    return True


@kernel
def _split_at(P, i, j):
    """The two sub-polygons P[i..j] and P[j..i] (cyclic, ends shared)."""
    k = len(P)
    first = np.empty((j - i) % k + 1, np.int64)
    second = np.empty((i - j) % k + 1, np.int64)
    for t in range(len(first)):
        first[t] = P[(i + t) % k]
    for t in range(len(second)):
        second[t] = P[(j + t) % k]
    return first, second


@kernel
def _diagonal_from(x, y, P, i):
    """Position j of the other end of a diagonal from P[i] (or from P[i-1])."""
    k = len(P)
    u, v, w = P[i - 1], P[i], P[(i + 1) % k]
    cand = np.empty(k, np.int64)
    depth = np.empty(k)
    c = 0
    for t in range(k):
        z = P[t]
        if z == u or z == v or z == w:
            continue
        if orient(x, y, u, v, z) >= 0 and orient(x, y, v, w, z) >= 0 and orient(x, y, w, u, z) >= 0:
            cand[c] = t
            depth[c] = orient(x, y, w, u, z)
            c += 1
    if c == 0:
        return -1                       # uw is the diagonal
    order = np.argsort(-depth[:c], kind="mergesort")
    for s in order:
        if _sees(x, y, P, i, cand[s]):
            return cand[s]
    return -2                           # assumptions broken


@kernel
def triangulate(x, y):
    """((n - 2, 3) triangles, ok) of one counter-clockwise ring."""
    n = len(x)
    out = np.empty((n - 2, 3), np.int64)
    m = 0
    stack = [np.arange(n)]
    while len(stack) > 0:
        P = stack.pop()
        k = len(P)
        if k == 3:
            if orient(x, y, P[0], P[1], P[2]) <= 0:
                return out[:0].copy(), False
            out[m, 0], out[m, 1], out[m, 2] = P[0], P[1], P[2]
            m += 1
            continue
        i = _lowest(x, y, P)
        j = _diagonal_from(x, y, P, i)
        if j == -2:
            return out[:0].copy(), False
        if j == -1:
            i, j = (i - 1) % k, (i + 1) % k
        first, second = _split_at(P, i, j)
        stack.append(first)
        stack.append(second)
    return out, m == n - 2
