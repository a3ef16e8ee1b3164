"""Exact geometric predicates (robust sign), compiled with numba.

Conventions
-----------
orient2d(ax, ay, bx, by, cx, cy): > 0 if a, b, c turn counter-clockwise,
< 0 if clockwise, 0 if exactly collinear.  It is the determinant
``(ax - cx) * (by - cy) - (ay - cy) * (bx - cx)``.

incircle(ax, ay, bx, by, cx, cy, dx, dy): > 0 if d lies strictly inside the
circle through a, b, c when a, b, c are counter-clockwise, < 0 outside,
0 exactly cocircular (the sign flips when a, b, c are clockwise).  It is the
standard determinant with d moved to the origin::

    | adx  ady  adx**2 + ady**2 |
    | bdx  bdy  bdx**2 + bdy**2 |      (adx = ax - dx, ...)
    | cdx  cdy  cdx**2 + cdy**2 |

Guarantee: the SIGN of the returned float always equals the sign of the
exact real determinant of the float64 inputs.  The magnitude is only an
approximation (the plain float determinant when the filter succeeds, a
rounded exact value otherwise; it may be +-inf if the determinant exceeds
the float range, and is never 0 unless the determinant is exactly 0).

How: a floating-point filter (Shewchuk's error bounds ccwerrboundA /
iccerrboundA, plus a tiny absolute term covering gradual underflow) returns
the plain determinant when its sign is certain (hot path: the determinant
plus a few operations and one well-predicted branch).  Otherwise an exact
fallback runs, in separate functions so that the filter stays small:

* cheap exact special cases first, without any array: orient2d with exact
  coordinate differences (the usual case for nearby points) is a
  4-component expansion in scalars; incircle whose differences are small
  integer multiples of a common power of two (grids) is exact in plain
  floating point after an exact rescaling;
* otherwise the coordinates are rescaled by a power of two (exact, and
  sign-preserving since both determinants are homogeneous), the
  differences are taken as exact two-component expansions and the
  determinant is evaluated exactly with expansion arithmetic
  (:mod:`geotri._kernels.exact`) in one preallocated work array.

Exactness range (fallback): orient2d is exact whenever, for the largest
coordinate magnitude ``M`` and the least significant set bit ``b`` of any
nonzero coordinate, ``M / b < 2**1036`` -- e.g. all nonzero coordinates
within a factor ~1e295 of each other in magnitude.  incircle (degree 4) is
exact whenever ``M / b < 2**517`` -- e.g. all nonzero coordinates within a
factor ~1e139 of each other.  Any single magnitude regime of float64 (1e-300
.. 1e300, subnormal coordinates included) is therefore exact; only inputs
mixing wildly different magnitudes in one call can exceed the range.
NaN or infinite inputs give meaningless results.  The public API
(:mod:`geotri.predicates`) rejects them, and checks each row against a
sharper form of this range (per-axis least significant bits) before calling
these kernels: outside it the fallback does give wrong signs.

``incircle_sos`` is incircle with ties broken by a symbolic perturbation
(see its docstring): every decision "is this edge locally Delaunay" in the
kernels goes through it, so that the Delaunay (and constrained Delaunay)
triangulation is unique, whatever the input order.

``orient2d_many`` / ``incircle_many`` / ``incircle_sos_many`` evaluate the
predicates row-wise over ``(n, 2)`` float64 arrays, rows of length-1 arrays
being broadcast.
"""
import math

import numpy as np
from numba import njit

from .exact import (
    EPSILON,
    expansion_product,
    expansion_sign_value,
    fast_expansion_sum_zeroelim,
    negate_expansion,
    power_of_two_exponent,
    sign_value_of_components,
    two_diff,
    two_product,
    two_two_diff,
    unscale,
)

#: Shewchuk's relative error bound of the orient2d filter.
CCW_ERRBOUND_A = (3.0 + 16.0 * EPSILON) * EPSILON
#: Shewchuk's relative error bound of the incircle filter.
ICC_ERRBOUND_A = (10.0 + 96.0 * EPSILON) * EPSILON
#: Absolute slack covering gradual underflow in the filters (products whose
#: rounding error is absolute, at most 2**-1075 each).  2**-1066 is far above
#: the worst case (orient2d: 2 * 2**-1075; incircle: (4 * L + 3) * 2**-1075
#: with L the sum of the three lifts) and negligible otherwise.
UNDERFLOW_GUARD = 2.0 ** -1066
#: The filters test ``|det| > A * permanent + G * X`` (G = UNDERFLOW_GUARD)
#: as ``|det| > 2 A * permanent  and  |det| > 2 G * X``, the second one
#: evaluated as ``|det| * 2**1000 > (2 G 2**1000) * X``: G is subnormal and
#: arithmetic on subnormals is very slow on x86 (microcode assists), so the
#: hot path must never compute with it.  (``|det| * 2**1000`` may overflow
#: to inf, which is then correctly "certain".)
TWO_1000 = 2.0 ** 1000
GUARD_SCALED = 2.0 * UNDERFLOW_GUARD * TWO_1000      # 2**-65, a normal float
CCW_ERRBOUND_2A = 2.0 * CCW_ERRBOUND_A
ICC_ERRBOUND_2A = 2.0 * ICC_ERRBOUND_A

#: After scaling, the largest coordinate magnitude lies in
#: [2**(T-1), 2**T): high enough to keep low-order bits of products above
#: the underflow threshold, low enough that no intermediate overflows
#: (orient2d: |products| <= 4 M**2 < 2**1003; incircle: |det| <= 192 M**4
#: < 2**1008).
ORIENT_SCALE_TARGET = 500
INCIRCLE_SCALE_TARGET = 250

TWO_995 = 2.0 ** 995
TWO_1020 = 2.0 ** 1020
TWO_M960 = 2.0 ** -960
DBL_MAX = 1.7976931348623157e308

#: Work-array sizes of the general exact fallbacks (see the layouts below).
ORIENT_WORK = 64
INCIRCLE_WORK = 4800


# ---------------------------------------------------------------- orient2d


@njit("intp(float64, float64, float64[::1], intp)", cache=True)
def _load_diff(head, tail, buf, off):
    """Store the exact difference ``head + tail`` as an expansion at buf[off:]."""
    if tail != 0.0:
        buf[off] = tail
        buf[off + 1] = head
        return 2
    buf[off] = head
    return 1


@njit("UniTuple(float64, 2)(intp)", cache=True)
def _pow2_factors(k):
    """Floats ``(s1, s2)``, powers of two with ``s1 * s2 == 2**k`` (k <= 2047).

    Multiplying by ``s1`` then ``s2`` scales exactly when ``k >= -1022``
    (scaling down into the subnormal range rounds, but only values outside
    the exactness range are affected) and scales up exactly in two steps
    when ``k > 1023``.
    """
    if k > 1023:
        return TWO_1000, math.ldexp(1.0, k - 1000)
    return math.ldexp(1.0, k), 1.0


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True)
def _orient2d_general(acx, acxt, bcx, bcxt, acy, acyt, bcy, bcyt):
    """Exact ``(acx + acxt) (bcy + bcyt) - (acy + acyt) (bcx + bcxt)``."""
    w = np.empty(ORIENT_WORK)
    # Layout: differences [0:8], tmp [8:12], left pair [12:20] [20:28],
    # right pair [28:36] [36:44], sum [44:60].
    n_acx = _load_diff(acx, acxt, w, 0)
    n_bcy = _load_diff(bcy, bcyt, w, 2)
    n_acy = _load_diff(acy, acyt, w, 4)
    n_bcx = _load_diff(bcx, bcxt, w, 6)
    left, nl = expansion_product(w, 0, n_acx, 2, n_bcy, 12, 8, 20)
    right, nr = expansion_product(w, 4, n_acy, 6, n_bcx, 28, 8, 36)
    negate_expansion(w, right, nr)
    ns = fast_expansion_sum_zeroelim(w, left, nl, right, nr, 44)
    return expansion_sign_value(w, 44, ns)


@njit("float64(float64, float64, float64, float64, float64, float64)", cache=True)
def _orient2d_exact(ax, ay, bx, by, cx, cy):
    """Exact orient2d (sign exact, magnitude approximate).  Not inlined."""
    acx, acxt = two_diff(ax, cx)
    bcx, bcxt = two_diff(bx, cx)
    acy, acyt = two_diff(ay, cy)
    bcy, bcyt = two_diff(by, cy)
    if (acxt == 0.0 and bcxt == 0.0 and acyt == 0.0 and bcyt == 0.0
            and max(abs(acx), abs(bcx), abs(acy), abs(bcy)) < TWO_995):
        # Differences exact (the usual case: nearby points, Sterbenz) and
        # splittable.  The products are exact unless their error terms
        # underflow, which cannot happen if |product| >= 2**-960 (the error
        # term is a multiple of 2**-1064 then) or a factor is exactly 0.
        l1, l0 = two_product(acx, bcy)
        r1, r0 = two_product(acy, bcx)
        # (and the products must not overflow).
        if ((abs(l1) >= TWO_M960 or acx == 0.0 or bcy == 0.0)
                and (abs(r1) >= TWO_M960 or acy == 0.0 or bcx == 0.0)
                and abs(l1) < TWO_1020 and abs(r1) < TWO_1020):
            x3, x2, x1, x0 = two_two_diff(l1, l0, r1, r0)
            return sign_value_of_components(x3, x2, x1, x0)
    # General case: rescale by a power of two so that nothing over- or
    # underflows, then evaluate with expansions.
    m = max(abs(ax), abs(ay), abs(bx), abs(by), abs(cx), abs(cy))
    if m == 0.0:
        return 0.0
    k = ORIENT_SCALE_TARGET - power_of_two_exponent(m)
    s1, s2 = _pow2_factors(k)
    ax = ax * s1 * s2
    ay = ay * s1 * s2
    bx = bx * s1 * s2
    by = by * s1 * s2
    cx = cx * s1 * s2
    cy = cy * s1 * s2
    acx, acxt = two_diff(ax, cx)
    bcx, bcxt = two_diff(bx, cx)
    acy, acyt = two_diff(ay, cy)
    bcy, bcyt = two_diff(by, cy)
    v = _orient2d_general(acx, acxt, bcx, bcxt, acy, acyt, bcy, bcyt)
    return unscale(v, -2 * k)


@njit("float64(float64, float64, float64, float64, float64, float64)", cache=True)
def orient2d(ax, ay, bx, by, cx, cy):
    """Exact-sign orientation of (a, b, c): > 0 CCW, < 0 CW, 0 collinear."""
    detleft = (ax - cx) * (by - cy)
    detright = (ay - cy) * (bx - cx)
    det = detleft - detright
    # Shewchuk returns early when detleft and detright have opposite signs;
    # that branch is unpredictable on random data and costs ~4x here, while
    # the bound below also certifies those cases (|det| = detsum then).
    absdet = abs(det)
    if ((absdet > CCW_ERRBOUND_2A * (abs(detleft) + abs(detright)))
            & (absdet * TWO_1000 > GUARD_SCALED)):
        return det
    return _orient2d_exact(ax, ay, bx, by, cx, cy)


# ---------------------------------------------------------------- incircle


@njit("Tuple((float64, boolean))(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True, inline="always")
def _incircle_filter(ax, ay, bx, by, cx, cy, dx, dy):
    """Plain incircle determinant and whether its sign is certain."""
    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy

    bdxcdy = bdx * cdy
    cdxbdy = cdx * bdy
    alift = adx * adx + ady * ady

    cdxady = cdx * ady
    adxcdy = adx * cdy
    blift = bdx * bdx + bdy * bdy

    adxbdy = adx * bdy
    bdxady = bdx * ady
    clift = cdx * cdx + cdy * cdy

    det = (alift * (bdxcdy - cdxbdy)
           + blift * (cdxady - adxcdy)
           + clift * (adxbdy - bdxady))
    permanent = ((abs(bdxcdy) + abs(cdxbdy)) * alift
                 + (abs(cdxady) + abs(adxcdy)) * blift
                 + (abs(adxbdy) + abs(bdxady)) * clift)
    absdet = abs(det)
    certain = ((absdet > ICC_ERRBOUND_2A * permanent)
               & (absdet * TWO_1000 > GUARD_SCALED * (alift + blift + clift + 1.0)))
    return det, certain


# Offsets into the incircle work array (maximum sizes, reached when every
# coordinate difference has a nonzero tail).
_TMP = 12      # 32 slots: scale_expansion scratch (2 * 16)
_P0 = 44       # 4 x 8 slots: product pairs of the crosses and lifts
_P1 = 52
_Q0 = 60
_Q1 = 68
_BC = 76       # 3 x 16 slots: crosses bc, ca, ab
_CA = 92
_AB = 108
_LA = 124      # 3 x 16 slots: lifts
_LB = 140
_LC = 156
_TA0 = 172     # 2 x 512 slots: lift * cross, pair A
_TA1 = 684
_TB0 = 1196    # 2 x 512 slots: pair B
_TB1 = 1708
_S1 = 2220     # 1024 slots: first partial sum
_S2 = 3244     # 1536 slots: determinant (ends at 4780 <= INCIRCLE_WORK)


@njit("intp(float64[::1], intp, intp, intp, intp, intp, intp, intp, intp, intp)", cache=True)
def _cross_exact(w, x, xn, y, yn, u, un, v, vn, out):
    """``w[out:] = x * y - u * v`` for expansions in ``w``; returns the length."""
    p, np_ = expansion_product(w, x, xn, y, yn, _P0, _TMP, _P1)
    q, nq = expansion_product(w, u, un, v, vn, _Q0, _TMP, _Q1)
    negate_expansion(w, q, nq)
    return fast_expansion_sum_zeroelim(w, p, np_, q, nq, out)


@njit("intp(float64[::1], intp, intp, intp, intp, intp)", cache=True)
def _lift_exact(w, x, xn, y, yn, out):
    """``w[out:] = x * x + y * y`` for expansions in ``w``; returns the length."""
    p, np_ = expansion_product(w, x, xn, x, xn, _P0, _TMP, _P1)
    q, nq = expansion_product(w, y, yn, y, yn, _Q0, _TMP, _Q1)
    return fast_expansion_sum_zeroelim(w, p, np_, q, nq, out)


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64, float64[::1])", cache=True)
def _incircle_exact_work(ax, ay, bx, by, cx, cy, dx, dy, w):
    """Exact incircle using the work array ``w`` (>= INCIRCLE_WORK floats)."""
    m = max(abs(ax), abs(ay), abs(bx), abs(by),
            abs(cx), abs(cy), abs(dx), abs(dy))
    if m == 0.0:
        return 0.0
    k = INCIRCLE_SCALE_TARGET - power_of_two_exponent(m)
    s1, s2 = _pow2_factors(k)
    ax = ax * s1 * s2
    ay = ay * s1 * s2
    bx = bx * s1 * s2
    by = by * s1 * s2
    cx = cx * s1 * s2
    cy = cy * s1 * s2
    dx = dx * s1 * s2
    dy = dy * s1 * s2

    # Differences adx, ady, bdx, bdy, cdx, cdy at offsets 0, 2, ..., 10.
    h, t = two_diff(ax, dx)
    n_adx = _load_diff(h, t, w, 0)
    h, t = two_diff(ay, dy)
    n_ady = _load_diff(h, t, w, 2)
    h, t = two_diff(bx, dx)
    n_bdx = _load_diff(h, t, w, 4)
    h, t = two_diff(by, dy)
    n_bdy = _load_diff(h, t, w, 6)
    h, t = two_diff(cx, dx)
    n_cdx = _load_diff(h, t, w, 8)
    h, t = two_diff(cy, dy)
    n_cdy = _load_diff(h, t, w, 10)

    n_bc = _cross_exact(w, 4, n_bdx, 10, n_cdy, 8, n_cdx, 6, n_bdy, _BC)
    n_ca = _cross_exact(w, 8, n_cdx, 2, n_ady, 0, n_adx, 10, n_cdy, _CA)
    n_ab = _cross_exact(w, 0, n_adx, 6, n_bdy, 4, n_bdx, 2, n_ady, _AB)
    n_la = _lift_exact(w, 0, n_adx, 2, n_ady, _LA)
    n_lb = _lift_exact(w, 4, n_bdx, 6, n_bdy, _LB)
    n_lc = _lift_exact(w, 8, n_cdx, 10, n_cdy, _LC)

    ta, n_ta = expansion_product(w, _LA, n_la, _BC, n_bc, _TA0, _TMP, _TA1)
    tb, n_tb = expansion_product(w, _LB, n_lb, _CA, n_ca, _TB0, _TMP, _TB1)
    n_s1 = fast_expansion_sum_zeroelim(w, ta, n_ta, tb, n_tb, _S1)
    tc, n_tc = expansion_product(w, _LC, n_lc, _AB, n_ab, _TA0, _TMP, _TA1)
    n_s2 = fast_expansion_sum_zeroelim(w, _S1, n_s1, tc, n_tc, _S2)
    v = expansion_sign_value(w, _S2, n_s2)
    return unscale(v, -4 * k)


@njit("Tuple((float64, boolean))(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True)
def _incircle_small_integers(ax, ay, bx, by, cx, cy, dx, dy):
    """Exact incircle without expansions when the differences are coarse.

    If the six coordinate differences are exact and are integer multiples
    of a common power of two ``q`` with magnitude below ``2**12 * q`` (grid
    data, small integer offsets, ...), every intermediate of the plain
    determinant evaluated on the differences divided by ``q`` is an integer
    below ``2**52``, so plain floating point is exact.  Returns
    ``(value, ok)``; ``ok`` False means "not applicable".
    """
    adx, t0 = two_diff(ax, dx)
    ady, t1 = two_diff(ay, dy)
    bdx, t2 = two_diff(bx, dx)
    bdy, t3 = two_diff(by, dy)
    cdx, t4 = two_diff(cx, dx)
    cdy, t5 = two_diff(cy, dy)
    if not (t0 == 0.0 and t1 == 0.0 and t2 == 0.0 and t3 == 0.0
            and t4 == 0.0 and t5 == 0.0):
        return 0.0, False
    big = max(abs(adx), abs(ady), abs(bdx), abs(bdy), abs(cdx), abs(cdy))
    if big == 0.0:
        return 0.0, True
    if not big <= DBL_MAX:
        return 0.0, False
    sh = 12 - power_of_two_exponent(big)     # |d| * 2**sh < 2**12
    if sh > 1023:
        return 0.0, False
    s = math.ldexp(1.0, sh)
    adx_ = adx * s
    ady_ = ady * s
    bdx_ = bdx * s
    bdy_ = bdy * s
    cdx_ = cdx * s
    cdy_ = cdy * s
    # Integer check; "(d != 0) == (x != 0)" rejects differences that the
    # (downward) scaling flushed to zero.
    if not (math.floor(adx_) == adx_ and math.floor(ady_) == ady_
            and math.floor(bdx_) == bdx_ and math.floor(bdy_) == bdy_
            and math.floor(cdx_) == cdx_ and math.floor(cdy_) == cdy_
            and (adx_ != 0.0) == (adx != 0.0) and (ady_ != 0.0) == (ady != 0.0)
            and (bdx_ != 0.0) == (bdx != 0.0) and (bdy_ != 0.0) == (bdy != 0.0)
            and (cdx_ != 0.0) == (cdx != 0.0) and (cdy_ != 0.0) == (cdy != 0.0)):
        return 0.0, False
    alift = adx_ * adx_ + ady_ * ady_
    blift = bdx_ * bdx_ + bdy_ * bdy_
    clift = cdx_ * cdx_ + cdy_ * cdy_
    det = (alift * (bdx_ * cdy_ - bdy_ * cdx_)
           + blift * (cdx_ * ady_ - cdy_ * adx_)
           + clift * (adx_ * bdy_ - ady_ * bdx_))
    return unscale(det, -4 * sh), True


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True)
def _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy):
    """Exact incircle (sign exact, magnitude approximate).  Not inlined."""
    v, ok = _incircle_small_integers(ax, ay, bx, by, cx, cy, dx, dy)
    if ok:
        return v
    w = np.empty(INCIRCLE_WORK)
    return _incircle_exact_work(ax, ay, bx, by, cx, cy, dx, dy, w)


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True, inline="always")
def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """Exact-sign incircle test: > 0 inside, < 0 outside, 0 cocircular.

    ``inline="always"``: numba inlines the filter into every caller (LLVM
    alone judged it too big, which cost a function call per test, ~3x).
    """
    det, certain = _incircle_filter(ax, ay, bx, by, cx, cy, dx, dy)
    if certain:
        return det
    return _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy)


# ------------------------------------------------- incircle, ties broken


@njit("boolean(float64, float64, float64, float64)", cache=True, inline="always")
def lex_less(px, py, qx, qy):
    """Whether p comes before q in the order of (x, then y)."""
    return px < qx or (px == qx and py < qy)


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True)
def incircle_tie(ax, ay, bx, by, cx, cy, dx, dy):
    """The sign ``incircle_sos`` gives four points with ``incircle == 0``.

    The perturbed determinant minus the exact one is the cofactor of the
    lexicographically smallest point's lift, times its perturbation (see
    ``incircle_sos``).  In the 4 x 4 form with rows ``(x, y, x**2 + y**2,
    1)`` of a, b, c, d (whose value is incircle's determinant) the
    cofactors of the lifts are ``+orient2d(b, c, d)``, ``-orient2d(a, c,
    d)``, ``+orient2d(a, b, d)`` and ``-orient2d(a, b, c)``.

    That cofactor is never 0 unless all four points are collinear: three
    distinct collinear points lift to a parabola in the vertical plane over
    their line, which they span, so a fourth point is cocircular with them
    (its lift in that plane) only on the same line.  So no further term of
    the perturbation is ever needed; four collinear points give 0.
    """
    smallest = 0
    sx, sy = ax, ay
    if lex_less(bx, by, sx, sy):
        smallest, sx, sy = 1, bx, by
    if lex_less(cx, cy, sx, sy):
        smallest, sx, sy = 2, cx, cy
    if lex_less(dx, dy, sx, sy):
        smallest = 3
    if smallest == 0:
        return orient2d(bx, by, cx, cy, dx, dy)
    if smallest == 1:
        return -orient2d(ax, ay, cx, cy, dx, dy)
    if smallest == 2:
        return orient2d(ax, ay, bx, by, dx, dy)
    return -orient2d(ax, ay, bx, by, cx, cy)


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True)
def _incircle_exact_sos(ax, ay, bx, by, cx, cy, dx, dy):
    """The exact fallback of ``incircle_sos``.  Not inlined."""
    det = _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy)
    if det != 0.0:
        return det
    return incircle_tie(ax, ay, bx, by, cx, cy, dx, dy)


@njit("float64(float64, float64, float64, float64, float64, float64, float64, float64)", cache=True, inline="always")
def incircle_sos(ax, ay, bx, by, cx, cy, dx, dy):
    """incircle with every tie broken by a rule of the coordinates alone.

    Equal to ``incircle`` (the same value) where that is nonzero.  Where
    the four points are exactly cocircular, the sign is that of the
    determinant with each point's lift ``x**2 + y**2`` raised by
    ``eps**(1 + rank)``, for an infinitesimal ``eps > 0`` and ``rank`` the
    point's place in the lexicographic order of (x, y) (Edelsbrunner and
    Muecke's Simulation of Simplicity, as Devillers and Teillaud use it for
    Delaunay triangulations): the lexicographically smallest of the four
    points is raised most, so it counts as *outside* the circle through
    the other three.  (On a unit square of a grid, the diagonal that
    avoids the square's lower-left corner wins.)

    Never 0 for four distinct points that are not all collinear, and only
    the signs of the points' lexicographic comparisons count: any subset of
    a point set, in any order, with any row numbers, breaks each tie as the
    whole set does, so the triangulation with every edge locally Delaunay
    by this test is unique.  It is a determinant of (perturbed) points, so
    it changes sign under odd permutations of a, b, c, d as incircle does.
    Only the exact-zero branch costs more than incircle.
    """
    det, certain = _incircle_filter(ax, ay, bx, by, cx, cy, dx, dy)
    if certain:
        return det
    return _incircle_exact_sos(ax, ay, bx, by, cx, cy, dx, dy)


# ---------------------------------------------------------- vectorised loops


@njit(cache=True)
def orient2d_many(a, b, c, out):
    """``out[i] = orient2d(a[i], b[i], c[i])``; length-1 arrays broadcast."""
    na = a.shape[0]
    nb = b.shape[0]
    nc = c.shape[0]
    for i in range(out.shape[0]):
        ia = i if na != 1 else 0
        ib = i if nb != 1 else 0
        ic = i if nc != 1 else 0
        out[i] = orient2d(a[ia, 0], a[ia, 1], b[ib, 0], b[ib, 1],
                          c[ic, 0], c[ic, 1])


@njit(cache=True)
def incircle_many(a, b, c, d, out):
    """``out[i] = incircle(a[i], b[i], c[i], d[i])``; length-1 arrays broadcast."""
    na = a.shape[0]
    nb = b.shape[0]
    nc = c.shape[0]
    nd = d.shape[0]
    w = np.empty(0)
    for i in range(out.shape[0]):
        ia = i if na != 1 else 0
        ib = i if nb != 1 else 0
        ic = i if nc != 1 else 0
        id_ = i if nd != 1 else 0
        ax = a[ia, 0]
        ay = a[ia, 1]
        bx = b[ib, 0]
        by = b[ib, 1]
        cx = c[ic, 0]
        cy = c[ic, 1]
        dx = d[id_, 0]
        dy = d[id_, 1]
        det, certain = _incircle_filter(ax, ay, bx, by, cx, cy, dx, dy)
        if not certain:
            det, ok = _incircle_small_integers(ax, ay, bx, by, cx, cy, dx, dy)
            if not ok:
                if w.shape[0] == 0:
                    w = np.empty(INCIRCLE_WORK)
                det = _incircle_exact_work(ax, ay, bx, by, cx, cy, dx, dy, w)
        out[i] = det


@njit(cache=True)
def incircle_sos_many(a, b, c, d, out):
    """``out[i] = incircle_sos(a[i], b[i], c[i], d[i])``; length-1 arrays broadcast."""
    na = a.shape[0]
    nb = b.shape[0]
    nc = c.shape[0]
    nd = d.shape[0]
    for i in range(out.shape[0]):
        ia = i if na != 1 else 0
        ib = i if nb != 1 else 0
        ic = i if nc != 1 else 0
        id_ = i if nd != 1 else 0
        out[i] = incircle_sos(a[ia, 0], a[ia, 1], b[ib, 0], b[ib, 1],
                              c[ic, 0], c[ic, 1], d[id_, 0], d[id_, 1])
