"""Coordinate range checks of the door, in one pass without temporaries.

(numpy needed float and boolean temporaries of the input's size: ~15 ms for
10**6 points in the triangulations' door, seconds for 10**6 incircle rows;
these loops take ~1 and ~10 ms.)
"""
import numpy as np

from .jit import kernel, noalloc


@noalloc
def count_out_of_range(flat, lo, hi):
    """How many values of ``flat`` are nonzero with magnitude outside [lo, hi]."""
    n = 0
    for i in range(flat.size):
        m = abs(flat[i])
        n += (m > hi) | ((m < lo) & (m != 0.0))
    return n


@kernel
def rows_spanning(arrays, n, factor):
    """Rows ``i`` (of the broadcast ``(n, 2)`` arrays) whose nonzero
    coordinates span more than ``factor`` in magnitude: ``max > min * factor``.

    The predicates' exactness range holds for every other row; only these few
    need the exact per-bit check (geotri.predicates).
    """
    out = np.zeros(n, np.bool_)
    for i in range(n):
        hi = 0.0
        lo = np.inf
        for arr in arrays:
            r = i if arr.shape[0] != 1 else 0
            for j in range(2):
                m = abs(arr[r, j])
                hi = max(hi, m)
                lo = min(lo, m if m != 0.0 else np.inf)
        out[i] = hi > lo * factor
    return out
