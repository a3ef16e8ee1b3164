"""Error-free transformations and floating-point expansion arithmetic.

Follows J. R. Shewchuk, "Adaptive Precision Floating-Point Arithmetic and
Fast Robust Geometric Predicates", Discrete & Computational Geometry 18
(1997) 305-363.

What it guarantees
------------------
Assuming IEEE 754 binary64 arithmetic with round-to-nearest-even (which is
what numba/LLVM emits on every supported platform as long as *fastmath is
off* -- it is off everywhere in this module, and must stay off: contraction
into FMA or reassociation silently destroys exactness) and **no overflow or
underflow in any intermediate product**:

* ``two_sum(a, b)``, ``fast_two_sum(a, b)`` (needs ``|a| >= |b|`` or
  ``a == 0``), ``two_diff(a, b)`` return ``(x, y)`` with ``x = fl(a op b)``
  and ``x + y == a op b`` exactly.
* ``split(a)`` (Dekker) returns ``(hi, lo)`` with ``hi + lo == a`` exactly,
  each half fitting in 26 bits, so products of halves are exact.  Needs
  ``|a| < 2**996`` (the scaled product ``(2**27 + 1) * a`` must not
  overflow).
* ``two_product(a, b)`` returns ``(x, y)`` with ``x = fl(a * b)`` and
  ``x + y == a * b`` exactly (Dekker/Veltkamp; no FMA needed).  The error
  term ``y`` is representable only if ``a * b`` does not underflow, i.e. if
  the product of the least significant bits of ``a`` and ``b`` is at least
  ``2**-1074``.
* An *expansion* is a run ``w[e:e+elen]`` of nonoverlapping float64
  components sorted by increasing magnitude whose exact (real) sum is the
  represented value.  ``grow_expansion_zeroelim``,
  ``fast_expansion_sum_zeroelim`` and ``scale_expansion_zeroelim``
  (Shewchuk's Figures 6, 8 (the fast variant, valid under round-to-even)
  and 7) compute expansions of ``e + b``, ``e + f`` and ``e * b`` exactly,
  dropping zero components; the result of a zero value is the one-element
  expansion ``[0.0]``.  Output regions must hold ``elen + 1``,
  ``elen + flen`` and ``2 * elen`` components respectively and must not
  overlap the inputs.  ``expansion_product`` multiplies two expansions.
* ``estimate`` is the floating-point sum (an approximation);
  ``expansion_sign_value`` returns an approximation of the value whose sign
  is the exact sign of the expansion (the sign of its most significant
  component).

Memory layout: every expansion lives in ONE float64 work array ``w`` and is
addressed by an integer offset and a length.  (Numba reference-counts every
array argument and every slice with atomic operations; passing separate
arrays or slices to these small functions made the exact predicates ~7x
slower.)  All functions are ``@njit(cache=True)`` and allocate nothing.
"""
import math

from numba import njit

#: Machine epsilon in Shewchuk's sense: half an ulp of 1.0, 2**-53.
EPSILON = 2.0 ** -53
#: Dekker's splitter 2**27 + 1 (ceil(53 / 2) = 27).
SPLITTER = 134217729.0


@njit("UniTuple(float64, 2)(float64, float64)", cache=True)
def fast_two_sum(a, b):
    """``x + y == a + b`` exactly, ``x = fl(a + b)``; needs ``|a| >= |b|``."""
    x = a + b
    bvirt = x - a
    y = b - bvirt
    return x, y


@njit("UniTuple(float64, 2)(float64, float64)", cache=True)
def two_sum(a, b):
    """``x + y == a + b`` exactly, ``x = fl(a + b)`` (Knuth, no branch)."""
    x = a + b
    bvirt = x - a
    avirt = x - bvirt
    bround = b - bvirt
    around = a - avirt
    y = around + bround
    return x, y


@njit("UniTuple(float64, 2)(float64, float64)", cache=True)
def two_diff(a, b):
    """``x + y == a - b`` exactly, ``x = fl(a - b)``."""
    x = a - b
    bvirt = a - x
    avirt = x + bvirt
    bround = bvirt - b
    around = a - avirt
    y = around + bround
    return x, y


@njit("UniTuple(float64, 2)(float64)", cache=True)
def split(a):
    """Dekker split: ``hi + lo == a``, both with at most 26 significant bits."""
    c = SPLITTER * a
    abig = c - a
    hi = c - abig
    lo = a - hi
    return hi, lo


@njit("UniTuple(float64, 2)(float64, float64, float64, float64)", cache=True)
def two_product_presplit(a, b, bhi, blo):
    """``two_product(a, b)`` with ``b`` already split into ``(bhi, blo)``."""
    x = a * b
    ahi, alo = split(a)
    err1 = x - ahi * bhi
    err2 = err1 - alo * bhi
    err3 = err2 - ahi * blo
    y = alo * blo - err3
    return x, y


@njit("UniTuple(float64, 2)(float64, float64)", cache=True)
def two_product(a, b):
    """``x + y == a * b`` exactly, ``x = fl(a * b)`` (no underflow assumed)."""
    bhi, blo = split(b)
    return two_product_presplit(a, b, bhi, blo)


@njit("UniTuple(float64, 3)(float64, float64, float64)", cache=True)
def two_one_diff(a1, a0, b):
    """Expansion ``(x2, x1, x0)`` of ``(a1 + a0) - b``; ``a1 + a0`` nonoverlapping."""
    i, x0 = two_diff(a0, b)
    x2, x1 = two_sum(a1, i)
    return x2, x1, x0


@njit("UniTuple(float64, 4)(float64, float64, float64, float64)", cache=True)
def two_two_diff(a1, a0, b1, b0):
    """Expansion ``(x3, x2, x1, x0)`` of ``(a1 + a0) - (b1 + b0)``.

    Components are nonoverlapping and sorted by increasing magnitude from
    ``x0`` to ``x3``, but some may be zero.
    """
    j, k, x0 = two_one_diff(a1, a0, b0)
    x3, x2, x1 = two_one_diff(j, k, b1)
    return x3, x2, x1, x0


@njit("intp(float64[::1], intp, intp, float64, intp)", cache=True)
def grow_expansion_zeroelim(w, e, elen, b, h):
    """``w[h:] = w[e:e+elen] + b`` exactly; returns the length (<= elen + 1)."""
    q = b
    hi = h
    for i in range(elen):
        q, hh = two_sum(q, w[e + i])
        if hh != 0.0:
            w[hi] = hh
            hi += 1
    if q != 0.0 or hi == h:
        w[hi] = q
        hi += 1
    return hi - h


@njit("intp(float64[::1], intp, intp, intp, intp, intp)", cache=True)
def fast_expansion_sum_zeroelim(w, e, elen, f, flen, h):
    """``w[h:] = w[e:e+elen] + w[f:f+flen]`` exactly; returns the length.

    The length is at most ``elen + flen``.  Both inputs must be
    nonoverlapping expansions (as produced by this module); valid under
    round-to-nearest-even (Shewchuk's Theorem 13).
    """
    ei = 0
    fi = 0
    enow = w[e]
    fnow = w[f]
    # Always consume the component of smaller magnitude next.
    if (fnow > enow) == (fnow > -enow):
        q = enow
        ei += 1
        if ei < elen:
            enow = w[e + ei]
    else:
        q = fnow
        fi += 1
        if fi < flen:
            fnow = w[f + fi]
    hi = h
    if ei < elen and fi < flen:
        if (fnow > enow) == (fnow > -enow):
            q, hh = fast_two_sum(enow, q)
            ei += 1
            if ei < elen:
                enow = w[e + ei]
        else:
            q, hh = fast_two_sum(fnow, q)
            fi += 1
            if fi < flen:
                fnow = w[f + fi]
        if hh != 0.0:
            w[hi] = hh
            hi += 1
        while ei < elen and fi < flen:
            if (fnow > enow) == (fnow > -enow):
                q, hh = two_sum(q, enow)
                ei += 1
                if ei < elen:
                    enow = w[e + ei]
            else:
                q, hh = two_sum(q, fnow)
                fi += 1
                if fi < flen:
                    fnow = w[f + fi]
            if hh != 0.0:
                w[hi] = hh
                hi += 1
    while ei < elen:
        q, hh = two_sum(q, w[e + ei])
        ei += 1
        if hh != 0.0:
            w[hi] = hh
            hi += 1
    while fi < flen:
        q, hh = two_sum(q, w[f + fi])
        fi += 1
        if hh != 0.0:
            w[hi] = hh
            hi += 1
    if q != 0.0 or hi == h:
        w[hi] = q
        hi += 1
    return hi - h


@njit("intp(float64[::1], intp, intp, float64, intp)", cache=True)
def scale_expansion_zeroelim(w, e, elen, b, h):
    """``w[h:] = w[e:e+elen] * b`` exactly; returns the length (<= 2 * elen)."""
    bhi, blo = split(b)
    q, hh = two_product_presplit(w[e], b, bhi, blo)
    hi = h
    if hh != 0.0:
        w[hi] = hh
        hi += 1
    for i in range(1, elen):
        p1, p0 = two_product_presplit(w[e + i], b, bhi, blo)
        s, hh = two_sum(q, p0)
        if hh != 0.0:
            w[hi] = hh
            hi += 1
        q, hh = fast_two_sum(p1, s)
        if hh != 0.0:
            w[hi] = hh
            hi += 1
    if q != 0.0 or hi == h:
        w[hi] = q
        hi += 1
    return hi - h


@njit("void(float64[::1], intp, intp)", cache=True)
def negate_expansion(w, e, elen):
    """Negate ``w[e:e+elen]`` in place (exact)."""
    for i in range(elen):
        w[e + i] = -w[e + i]


@njit("float64(float64[::1], intp, intp)", cache=True)
def estimate(w, e, elen):
    """Floating-point approximation of the value of ``w[e:e+elen]``."""
    q = w[e]
    for i in range(1, elen):
        q += w[e + i]
    return q


@njit("float64(float64[::1], intp, intp)", cache=True)
def expansion_sign_value(w, e, elen):
    """Approximate value of ``w[e:e+elen]`` carrying its exact sign.

    For a zero-eliminated expansion the exact sign is that of the most
    significant component; the float estimate has it too except in
    pathological cases, where the top component is returned instead.
    """
    top = w[e + elen - 1]
    est = estimate(w, e, elen)
    if (est > 0.0) != (top > 0.0) or (est < 0.0) != (top < 0.0):
        return top
    return est


@njit("float64(float64, float64, float64, float64)", cache=True)
def sign_value_of_components(x3, x2, x1, x0):
    """Like :func:`expansion_sign_value` for a 4-component expansion in scalars.

    ``x3`` is the most significant component; some components may be zero.
    """
    top = x3
    if top == 0.0:
        top = x2
        if top == 0.0:
            top = x1
            if top == 0.0:
                top = x0
    est = ((x0 + x1) + x2) + x3
    if (est > 0.0) != (top > 0.0) or (est < 0.0) != (top < 0.0):
        return top
    return est


@njit("UniTuple(intp, 2)(float64[::1], intp, intp, intp, intp, intp, intp, intp)", cache=True)
def expansion_product(w, e, elen, f, flen, h, tmp, acc):
    """``w[e:e+elen] * w[f:f+flen]`` exactly.

    Scratch regions: ``tmp`` needs ``2 * elen`` slots, ``h`` and ``acc``
    ``2 * elen * flen`` slots each (none may overlap each other or the
    inputs).  Returns ``(offset, length)`` of the result, which is at ``h``
    or at ``acc``.
    """
    hlen = scale_expansion_zeroelim(w, e, elen, w[f], h)
    cur = h
    other = acc
    for i in range(1, flen):
        tlen = scale_expansion_zeroelim(w, e, elen, w[f + i], tmp)
        hlen = fast_expansion_sum_zeroelim(w, cur, hlen, tmp, tlen, other)
        cur, other = other, cur
    return cur, hlen


@njit("intp(float64)", cache=True)
def power_of_two_exponent(m):
    """Exponent ``k`` with ``m == f * 2**k``, ``0.5 <= f < 1`` (``m > 0`` finite)."""
    return math.frexp(m)[1]


@njit("float64(float64, intp)", cache=True)
def unscale(value, k):
    """``value * 2**k`` without letting a nonzero value underflow to zero."""
    r = math.ldexp(value, k)
    if r == 0.0 and value != 0.0:
        r = math.copysign(5e-324, value)
    return r
