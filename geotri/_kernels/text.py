"""Kernels of text output: lines of numbers, as bytes, for mesh files (2DM).

``numpy.savetxt`` formats every number through Python (about 40 s for a
2DM of 12 million triangles); these write digits straight into a byte
array.  Integers are exact.  A float is written as its shortest decimal
with at most ``MAX_DECIMALS`` decimals that reads back as the same float
(``short_decimal``); the few that have none (more digits, or far from 1)
are formatted by the caller (pyarrow's shortest round-trip cast) and
copied in.

Why the short form reads back exactly: it is the integer ``k`` over
``10**d`` with ``|k| < 2**53`` and ``d <= 15``, so both are exact doubles
and their IEEE quotient is the double nearest to ``k / 10**d``, which is
what a correctly rounding reader makes of the text.  The quotient is
compared with the float itself.
"""
import numpy as np

from .jit import kernel

MAX_DECIMALS = 15
_EXACT_INT = 2.0 ** 53
_POWERS = np.array([10.0 ** d for d in range(MAX_DECIMALS + 1)])   # exact up to 1e22


@kernel
def short_decimals(values):
    """``(k, d)`` for each float: ``values = k / 10**d`` read back exactly
    with the fewest decimals d; d = -1 where there is no such pair."""
    k = np.zeros(values.size, np.int64)
    d = np.full(values.size, -1, np.int8)
    for i in range(values.size):
        v = values[i]
        if not np.isfinite(v):
            continue
        for places in range(MAX_DECIMALS + 1):
            scaled = v * _POWERS[places]
            if abs(scaled) >= _EXACT_INT:
                break
            whole = np.rint(scaled)
            if whole / _POWERS[places] == v:
                k[i], d[i] = np.int64(whole), places
                break
    return k, d


@kernel
def number_lines(prefix, first_id, ints, k, d, other, other_start):
    """Lines ``prefix id i0 i1 ... f0 f1 ...`` (ids from ``first_id``), as bytes.

    ``ints`` (rows, a) int64 columns (a may be 0); floats as ``k``, ``d``
    (rows, b) from
    ``short_decimals``; where ``d`` is -1, the text is taken from ``other``
    (bytes) ``other_start[j]:other_start[j + 1]``, the j-th such float in
    row order.
    """
    rows = ints.shape[0]
    longest = 24 + 21 * ints.shape[1] + 20 * k.shape[1] + prefix.size
    out = np.empty(rows * longest + other.size, np.uint8)
    digits = np.empty(24, np.uint8)
    n, j = 0, 0
    for r in range(rows):
        out[n:n + prefix.size] = prefix
        n += prefix.size
        n = _put_integer(out, n, first_id + r, 0, digits)
        for c in range(ints.shape[1]):
            n = _put_integer(out, n, ints[r, c], 0, digits)
        for c in range(k.shape[1]):
            if d[r, c] >= 0:
                n = _put_integer(out, n, k[r, c], d[r, c], digits)
            else:
                lo, hi = other_start[j], other_start[j + 1]
                out[n] = 32
                out[n + 1:n + 1 + hi - lo] = other[lo:hi]
                n += 1 + hi - lo
                j += 1
        out[n] = 10
        n += 1
    return out[:n].copy()           # not the room for the longest lines


@kernel
def _put_integer(out, n, value, places, digits):
    """Write ' ' and ``value / 10**places`` in decimal at out[n]; the new end."""
    out[n] = 32
    n += 1
    if value < 0:
        out[n] = 45                                  # '-'
        n += 1
    u = np.uint64(abs(value))
    count = 0
    while u > 0 or count <= places:                  # at least one digit before the point
        q = u // np.uint64(10)
        digits[count] = np.uint8(48 + (u - q * np.uint64(10)))
        count += 1
        u = q
    for i in range(count - 1, -1, -1):
        out[n] = digits[i]
        n += 1
        if i == places and places > 0:
            out[n] = 46                              # '.'
            n += 1
    return n
