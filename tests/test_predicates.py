"""Tests of the exact predicates against an exact rational oracle.

The oracle evaluates the very same determinants with ``fractions.Fraction``
(every float64 is a rational number, so this is exact).  Every check
compares SIGNS: the predicates promise the exact sign, the magnitude is
only an estimate.
"""
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from geotri import predicates as api
from geotri._kernels import exact as ex
from geotri._kernels import predicates as kp
from geotri.errors import GeotriError, InputError

# ------------------------------------------------------------------ oracle


def sign(v):
    return (v > 0) - (v < 0)


def orient_oracle(ax, ay, bx, by, cx, cy):
    ax, ay, bx, by, cx, cy = map(Fraction, (ax, ay, bx, by, cx, cy))
    return sign((ax - cx) * (by - cy) - (ay - cy) * (bx - cx))


def incircle_oracle(ax, ay, bx, by, cx, cy, dx, dy):
    ax, ay, bx, by, cx, cy, dx, dy = map(Fraction, (ax, ay, bx, by, cx, cy, dx, dy))
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    return sign((adx * adx + ady * ady) * (bdx * cdy - bdy * cdx)
                + (bdx * bdx + bdy * bdy) * (cdx * ady - cdy * adx)
                + (cdx * cdx + cdy * cdy) * (adx * bdy - ady * bdx))


def naive_orient(ax, ay, bx, by, cx, cy):
    return (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)


def naive_incircle(ax, ay, bx, by, cx, cy, dx, dy):
    adx, ady, bdx, bdy, cdx, cdy = ax - dx, ay - dy, bx - dx, by - dy, cx - dx, cy - dy
    return ((adx * adx + ady * ady) * (bdx * cdy - bdy * cdx)
            + (bdx * bdx + bdy * bdy) * (cdx * ady - cdy * adx)
            + (cdx * cdx + cdy * cdy) * (adx * bdy - ady * bdx))


def check_orient(*p):
    """All entry points of orient2d agree with the oracle on p."""
    p = tuple(float(v) for v in p)
    want = orient_oracle(*p)
    assert sign(kp.orient2d(*p)) == want, p
    assert sign(kp._orient2d_exact(*p)) == want, p          # the fallback alone
    return want


def check_incircle(*p):
    """All entry points of incircle agree with the oracle on p."""
    p = tuple(float(v) for v in p)
    want = incircle_oracle(*p)
    assert sign(kp.incircle(*p)) == want, p
    assert sign(kp._incircle_exact(*p)) == want, p          # the fallback alone
    w = np.empty(kp.INCIRCLE_WORK)
    assert sign(kp._incircle_exact_work(*p, w)) == want, p  # general expansions
    return want


def up_nz(x, y, k=1):
    """Point (x, y) with its first nonzero coordinate moved k ulps.

    (Moving a zero coordinate one ulp gives a subnormal next to coordinates
    of ordinary size, beyond the documented exactness range.)
    """
    return (up(x, k), y) if x != 0 else (x, up(y, k))


def nudge(x, k):
    """x moved k ulps, but 0 stays 0 (see up_nz)."""
    return up(x, k) if x != 0 else x


def up(x, k=1):
    """x moved k ulps up (k < 0: down)."""
    for _ in range(abs(k)):
        x = np.nextafter(x, math.inf if k > 0 else -math.inf)
    return float(x)


# ------------------------------------------------- error-free transformations

moderate = st.floats(min_value=-1e150, max_value=1e150, allow_nan=False,
                     allow_infinity=False).filter(lambda v: v == 0 or abs(v) > 1e-150)
eft = settings(deadline=None, max_examples=300, database=None)

anyfloat = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False,
                     allow_infinity=False)


@eft
@given(anyfloat, anyfloat)
def test_two_sum_and_two_diff_are_exact(a, b):
    x, y = ex.two_sum(a, b)
    assert x == a + b
    assert Fraction(x) + Fraction(y) == Fraction(a) + Fraction(b)
    x, y = ex.two_diff(a, b)
    assert x == a - b
    assert Fraction(x) + Fraction(y) == Fraction(a) - Fraction(b)
    big, small = (a, b) if abs(a) >= abs(b) else (b, a)
    x, y = ex.fast_two_sum(big, small)
    assert Fraction(x) + Fraction(y) == Fraction(a) + Fraction(b)


def significant_bits(v):
    if v == 0:
        return 0
    num, den = abs(v).as_integer_ratio()
    while num % 2 == 0:
        num //= 2
    return num.bit_length()


@eft
@given(moderate)
def test_split_halves(a):
    hi, lo = ex.split(a)
    assert Fraction(hi) + Fraction(lo) == Fraction(a)
    assert significant_bits(hi) <= 26 and significant_bits(lo) <= 26


products = st.floats(min_value=-1e120, max_value=1e120, **dict(
    allow_nan=False, allow_infinity=False)).filter(lambda v: v == 0 or abs(v) > 1e-120)


@eft
@given(products, products)
def test_two_product_is_exact(a, b):
    # (exact whenever the error term does not underflow, here >= ~1e-272)
    x, y = ex.two_product(a, b)
    assert x == a * b
    assert Fraction(x) + Fraction(y) == Fraction(a) * Fraction(b)


def test_two_product_catches_fma_or_missing_error_term():
    # (1 + 2**-30)**2 = 1 + 2**-29 + 2**-60: the error term must be 2**-60.
    a = 1.0 + 2.0 ** -30
    assert ex.two_product(a, a) == (1.0 + 2.0 ** -29, 2.0 ** -60)
    assert ex.two_sum(1.0, 2.0 ** -60) == (1.0, 2.0 ** -60)
    assert ex.two_diff(1.0, 2.0 ** -60) == (1.0, -(2.0 ** -60))


def build_expansion(values, w, off):
    """Sum values into an expansion at w[off:] by repeated grow_expansion."""
    w[off] = 0.0
    n = 1
    scratch = off + len(values) + 2
    for v in values:
        n2 = ex.grow_expansion_zeroelim(w, off, n, v, scratch)
        w[off:off + n2] = w[scratch:scratch + n2]
        n = n2
    return n


def assert_expansion(w, off, n, value):
    comps = [float(c) for c in w[off:off + n]]
    assert sum(map(Fraction, comps), Fraction(0)) == value
    nonzero = [c for c in comps if c != 0]
    assert len(nonzero) == len(comps) or comps == [0.0]   # zero-eliminated
    # nonoverlapping and increasing: each component smaller than the lowest
    # set bit of the next one.
    for lo, hi in zip(nonzero, nonzero[1:]):
        num, den = abs(hi).as_integer_ratio()
        assert abs(Fraction(lo)) < Fraction(num & -num, den), comps
    assert sign(ex.expansion_sign_value(w, off, n)) == sign(value)


expansion_terms = st.lists(
    st.floats(min_value=-1e60, max_value=1e60, allow_nan=False)
    .filter(lambda v: v == 0 or abs(v) > 1e-60), min_size=1, max_size=12)


@eft
@given(expansion_terms, expansion_terms, moderate.filter(lambda v: abs(v) < 1e60))
def test_expansion_arithmetic(es, fs, b):
    w = np.zeros(2000)
    ne = build_expansion(es, w, 0)
    nf = build_expansion(fs, w, 100)
    e_val = sum(map(Fraction, es), Fraction(0))
    f_val = sum(map(Fraction, fs), Fraction(0))
    assert_expansion(w, 0, ne, e_val)
    assert_expansion(w, 100, nf, f_val)
    n = ex.fast_expansion_sum_zeroelim(w, 0, ne, 100, nf, 200)
    assert_expansion(w, 200, n, e_val + f_val)
    n = ex.scale_expansion_zeroelim(w, 0, ne, b, 300)
    assert_expansion(w, 300, n, e_val * Fraction(b))
    off, n = ex.expansion_product(w, 0, ne, 100, nf, 400, 700, 1000)
    assert_expansion(w, off, n, e_val * f_val)
    assert ex.estimate(w, off, n) == pytest.approx(float(e_val * f_val), rel=1e-12, abs=1e-300)


def test_expansion_cancellation_to_zero():
    w = np.zeros(100)
    n = build_expansion([1e30, 1.0, -1e30, -1.0, 2.0 ** -60, -(2.0 ** -60)], w, 0)
    assert n == 1 and w[0] == 0.0
    assert ex.expansion_sign_value(w, 0, n) == 0.0


# ----------------------------------------------------- orient2d: adversarial


def test_orient2d_basic_signs():
    assert kp.orient2d(0.0, 0.0, 1.0, 0.0, 0.0, 1.0) > 0
    assert kp.orient2d(0.0, 0.0, 0.0, 1.0, 1.0, 0.0) < 0
    assert kp.orient2d(0.0, 0.0, 1.0, 1.0, 2.0, 2.0) == 0
    assert kp.orient2d(1.0, 1.0, 1.0, 1.0, 1.0, 1.0) == 0


def test_orient2d_failure_map_256x256():
    """Shewchuk's famous map: a = (0.5 + i u, 0.5 + j u), b = (12, 12), c = (24, 24)."""
    u = 2.0 ** -53                      # ulp of 0.5
    i, j = np.meshgrid(np.arange(256), np.arange(256), indexing="ij")
    a = np.column_stack([0.5 + i.ravel() * u, 0.5 + j.ravel() * u])
    b = np.array([12.0, 12.0])
    c = np.array([24.0, 24.0])
    want = np.array([orient_oracle(x, y, 12.0, 12.0, 24.0, 24.0) for x, y in a.tolist()])
    naive = np.sign(naive_orient(a[:, 0], a[:, 1], 12.0, 12.0, 24.0, 24.0))
    got = np.sign(api.orient2d(a, b, c))
    assert (naive != want).sum() > 1000          # the plain determinant fails a lot
    assert (want == 0).sum() == 256 and (want > 0).any() and (want < 0).any()
    assert np.array_equal(got, want)
    # the same through the scalar kernel, a sample
    for k in range(0, a.shape[0], 257):
        assert sign(kp.orient2d(a[k, 0], a[k, 1], 12.0, 12.0, 24.0, 24.0)) == want[k]


@pytest.mark.parametrize("scale_exp", [0, -20, 20, -300, 300, -1000, 480])
def test_orient2d_on_a_line_and_one_ulp_off(scale_exp):
    s = 2.0 ** scale_exp
    for (x0, y0, dx, dy) in [(0.0, 0.0, 1.0, 1.0), (1.0, -3.0, 3.0, 7.0),
                             (5e5, 6.7e6, 2.0 ** -10, 3 * 2.0 ** -12),
                             (0.5, 0.5, 11.5, 11.5)]:
        pts = [(x0 + t * dx, y0 + t * dy) for t in (0.0, 1.0, 2.5, -4.0)]
        pts = [(x * s, y * s) for x, y in pts]
        (ax, ay), (bx, by), (cx, cy), (qx, qy) = pts
        assert check_orient(ax, ay, bx, by, cx, cy) == 0
        assert kp.orient2d(ax, ay, bx, by, cx, cy) == 0
        assert check_orient(ax, ay, bx, by, qx, qy) == 0
        for k in (1, -1, 2):
            assert check_orient(ax, ay, bx, by, up(cx, k), cy) != 0
            assert check_orient(ax, ay, bx, by, cx, up(cy, k)) != 0
            assert check_orient(up(ax, k), ay, bx, by, cx, cy) != 0


def test_orient2d_gis_coordinates():
    rng = np.random.default_rng(7)
    x0, y0 = 512345.678, 6712345.891
    for _ in range(300):
        ax, ay = x0 + rng.uniform(-50, 50), y0 + rng.uniform(-50, 50)
        bx, by = x0 + rng.uniform(-50, 50), y0 + rng.uniform(-50, 50)
        t = rng.uniform(-2, 2)
        cx, cy = ax + t * (bx - ax), ay + t * (by - ay)         # nearly collinear
        cx = up(cx, int(rng.integers(-2, 3)))
        cx += rng.choice([0.0, 1e-4, -1e-4, 0.0])
        check_orient(ax, ay, bx, by, cx, cy)
        # sub-millimetre offsets along an axis-parallel line: exactly collinear
        assert check_orient(ax, ay, ax + 1e-4, ay, ax - 3e-4, ay) == 0


def test_orient2d_huge_and_tiny():
    for s in (1e100, 1e-100, 1e150, 1e-150, 1e300, 1e-300, 5e-324):
        base = [(0.5, 0.5), (12.0, 12.0), (24.0, 24.0)]
        (ax, ay), (bx, by), (cx, cy) = [(x * s, y * s) for x, y in base]
        for k in (0, 1, -1, 3):
            check_orient(up(ax, k), ay, bx, by, cx, cy)
            check_orient(ax, ay, bx, by, cx, up(cy, k))
    # products that underflow in the filter: the filter must not trust 0
    assert check_orient(0.0, 0.0, 1e-200, 1e-200, 2e-200, up(2e-200)) > 0
    assert check_orient(0.0, 0.0, 3e-170, 1e-170, 5e-170, 2e-170) != 0
    # products that overflow in the filter
    assert check_orient(-1e300, -1e300, 1e300, 1e300, 0.0, 1e10) > 0
    assert check_orient(-1e300, -1e300, 1e300, 1e300, 5e299, 5e299) == 0


def test_orient2d_mixed_magnitudes_within_documented_range():
    rng = np.random.default_rng(3)
    for _ in range(200):
        mags = 10.0 ** rng.uniform(-140, 140, 6)
        p = mags * rng.choice([-1.0, 1.0], 6)
        p[4], p[5] = p[0] + (p[2] - p[0]) * 0.5, p[1] + (p[3] - p[1]) * 0.5
        check_orient(*p)


# ----------------------------------------------------- incircle: adversarial


def test_incircle_basic_signs():
    assert kp.incircle(0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.5, 0.5) > 0
    assert kp.incircle(0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 2.0, 2.0) < 0
    assert kp.incircle(0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.5, 0.5) < 0     # clockwise
    assert kp.incircle(0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0) == 0


PYTHAGOREAN_CIRCLE = [(3, 4), (4, 3), (5, 0), (0, 5), (-3, 4), (-4, -3), (0, -5),
                      (3, -4), (-5, 0), (-4, 3)]


@pytest.mark.parametrize("scale_exp", [0, -10, 10, -300, 300, -1060, 240])
def test_incircle_pythagorean_cocircular(scale_exp):
    s = 2.0 ** scale_exp
    rng = np.random.default_rng(scale_exp + 5000)
    for center in [(0.0, 0.0), (0.5, 0.5), (5e5, 6.7e6)]:
        if center != (0.0, 0.0) and abs(scale_exp) > 30:
            continue                       # translation would not be exact
        pts = [(center[0] + x * s, center[1] + y * s) for x, y in PYTHAGOREAN_CIRCLE]
        for _ in range(15):
            idx = rng.choice(len(pts), 4, replace=False)
            (ax, ay), (bx, by), (cx, cy), (dx, dy) = [pts[k] for k in idx]
            assert check_incircle(ax, ay, bx, by, cx, cy, dx, dy) == 0
            assert kp.incircle(ax, ay, bx, by, cx, cy, dx, dy) == 0
            for k in (1, -1):
                assert check_incircle(ax, ay, bx, by, cx, cy, *up_nz(dx, dy, k)) != 0
                assert check_incircle(ax, ay, bx, by, cx, cy, *up_nz(dy, dx, k)[::-1]) != 0
                assert check_incircle(*up_nz(ax, ay, k), bx, by, cx, cy, dx, dy) != 0


def big_pythagorean_circle():
    """Points of the circle of radius m^2 + n^2 ~ 2**53 about the origin.

    The coordinates are odd/even integers near 2**52, so differences of
    points on opposite sides are not representable: the exact fallback has
    to carry the tails of the differences (general expansion path).
    """
    m, n = 94906263, 1234
    a, b, r = m * m - n * n, 2 * m * n, m * m + n * n
    assert r < 2 ** 53 and a % 2 == 1
    assert (a * a + b * b) == r * r
    return [(a, b), (-a, b), (a, -b), (-a, -b), (b, a), (-b, a), (b, -a), (-b, -a),
            (r, 0), (0, r), (-r, 0), (0, -r)]


def test_incircle_big_pythagorean_cocircular_with_inexact_differences():
    pts = [(float(x), float(y)) for x, y in big_pythagorean_circle()]
    rng = np.random.default_rng(11)
    tails = 0
    for _ in range(40):
        idx = rng.choice(len(pts), 4, replace=False)
        (ax, ay), (bx, by), (cx, cy), (dx, dy) = [pts[k] for k in idx]
        tails += any(ex.two_diff(p, q)[1] != 0 for p, q in
                     [(ax, dx), (ay, dy), (bx, dx), (by, dy), (cx, dx), (cy, dy)])
        assert check_incircle(ax, ay, bx, by, cx, cy, dx, dy) == 0
        for k in (1, -1):
            assert check_incircle(ax, ay, bx, by, cx, cy, *up_nz(dx, dy, k)) != 0
            assert check_incircle(ax, ay, *up_nz(bx, by, k), cx, cy, dx, dy) != 0
    assert tails > 10          # the general path really was exercised


def test_incircle_integer_grid_cocircular():
    # every unit square of a grid, and rectangles, are cocircular
    for x0, y0, h in [(0.0, 0.0, 1.0), (5e5, 6.7e6, 1.0), (5e5, 6.7e6, 0.25),
                      (-7.0, 3.0, 2.0 ** -20), (5e5 + 0.1, 6.7e6 + 0.3, 0.5)]:
        for w, hgt in [(1, 1), (2, 1), (3, 5)]:
            a = (x0, y0)
            b = (x0 + w * h, y0)
            c = (x0 + w * h, y0 + hgt * h)
            d = (x0, y0 + hgt * h)
            assert check_incircle(*a, *b, *c, *d) == 0
            assert kp.incircle(*a, *b, *c, *d) == 0
            assert check_incircle(*a, *b, *c, up(d[0]), d[1]) != 0
            assert check_incircle(*a, *b, *c, d[0], up(d[1], -1)) != 0


def test_incircle_failure_map_near_half():
    """64 x 64 ulp perturbations of a around (0.5, 0.5) on a cocircular set."""
    u = 2.0 ** -53
    b, c, d = (6.5, 0.5), (-0.5, 7.5), (8.5, 4.5)      # circle (3.5, 4.5), r = 5
    i, j = np.meshgrid(np.arange(64) - 32, np.arange(64) - 32, indexing="ij")
    a = np.column_stack([0.5 + i.ravel() * u, 0.5 + j.ravel() * u * 2])
    want = np.array([incircle_oracle(x, y, *b, *c, *d) for x, y in a.tolist()])
    naive = np.sign(naive_incircle(a[:, 0], a[:, 1], *b, *c, *d))
    got = np.sign(api.incircle(a, b, c, d))
    assert (naive != want).sum() > 100
    assert (want == 0).sum() == 1 and (want > 0).any() and (want < 0).any()
    assert np.array_equal(got, want)


def test_incircle_failure_map_rounded_circle():
    """Points rounded onto an awkward circle; a perturbed by ulps."""
    cx0, cy0 = 0.5 + 1 / 3, 0.5 + 1 / 7
    r = math.hypot(0.5 - cx0, 0.5 - cy0)
    b, c, d = [(cx0 + r * math.cos(t), cy0 + r * math.sin(t)) for t in (1.0, 2.5, 4.0)]
    u = 2.0 ** -53
    i, j = np.meshgrid(np.arange(48) - 24, np.arange(48) - 24, indexing="ij")
    a = np.column_stack([0.5 + i.ravel() * u, 0.5 + j.ravel() * u])
    want = np.array([incircle_oracle(x, y, *b, *c, *d) for x, y in a.tolist()])
    naive = np.sign(naive_incircle(a[:, 0], a[:, 1], *b, *c, *d))
    got = np.sign(api.incircle(a, b, c, d))
    assert (naive != want).sum() > 0
    assert (want > 0).any() and (want < 0).any()
    assert np.array_equal(got, want)


def test_incircle_gis_coordinates():
    rng = np.random.default_rng(17)
    x0, y0 = 512345.678, 6712345.891
    for _ in range(150):
        cxc, cyc = x0 + rng.uniform(-20, 20), y0 + rng.uniform(-20, 20)
        r = rng.uniform(1e-3, 30)
        th = rng.uniform(0, 2 * math.pi, 4)
        p = []
        for t in th:
            p += [cxc + r * math.cos(t), cyc + r * math.sin(t)]
        p[6] = up(p[6], int(rng.integers(-3, 4)))
        p[7] += rng.choice([0.0, 1e-4, -1e-4])
        check_incircle(*p)


def test_incircle_huge_and_tiny():
    base = [0.5, 0.5, 6.5, 0.5, -0.5, 7.5, 8.5, 4.5]            # cocircular
    for s in (1e100, 1e-100, 1e150, 1e-150, 2.0 ** 332, 2.0 ** -332, 1e300, 1e-300):
        p = [v * s for v in base]
        want = check_incircle(*p)
        if math.log2(s).is_integer():
            assert want == 0                   # power-of-two scaling is exact
        for k in (1, -1):
            q = list(p)
            q[6] = up(q[6], k)
            assert check_incircle(*q) != 0
            q = list(p)
            q[1] = up(q[1], k)
            assert check_incircle(*q) != 0
    # magnitudes whose determinant under/overflows float64
    assert kp.incircle(0.0, 0.0, 1e100, 0.0, 0.0, 1e100, 2e99, 3e99) > 0
    assert kp.incircle(0.0, 0.0, 1e-100, 0.0, 0.0, 1e-100, 2e-101, 3e-101) > 0
    assert kp.incircle(0.0, 0.0, 1e-100, 0.0, 0.0, 1e-100, 2e-100, 3e-100) < 0


def test_incircle_mixed_magnitudes_within_documented_range():
    rng = np.random.default_rng(5)
    for _ in range(150):
        mags = 10.0 ** rng.uniform(-60, 60, 8)
        p = mags * rng.choice([-1.0, 1.0], 8)
        check_incircle(*p)


def test_underflow_guard_in_filters():
    # All true determinants are nonzero but far below the smallest subnormal:
    # the plain determinant is 0 (or garbage); the filter must not trust it.
    t = 1e-90
    p = (0.0, 0.0, t, 0.0, 0.0, t, up(t), t)
    assert naive_incircle(*p) == 0.0
    assert check_incircle(*p) != 0
    assert check_orient(0.0, 0.0, 1e-170, 1e-170, 1e-170, up(1e-170)) != 0
    # subnormal coordinates
    s = 5e-324
    assert check_orient(0.0, 0.0, 3 * s, s, 6 * s, 2 * s) == 0
    assert check_orient(0.0, 0.0, 3 * s, s, 6 * s, 3 * s) > 0
    assert check_incircle(0.0, 0.0, 4 * s, 0.0, 4 * s, 4 * s, 0.0, 4 * s) == 0
    assert check_incircle(0.0, 0.0, 4 * s, 0.0, 4 * s, 4 * s, s, 3 * s) > 0


def test_magnitude_never_zero_unless_exact_zero():
    # true determinant ~1e-400: the returned value must be a nonzero float
    v = kp.incircle(0.0, 0.0, 1e-100, 0.0, 0.0, 1e-100, 2e-101, 3e-101)
    assert v > 0
    v = kp.orient2d(0.0, 0.0, 1e-200, 1e-200, 2e-200, up(2e-200))
    assert v > 0
    # and roughly right when the fallback runs in the normal range
    p = (0.5, 0.5, 6.5, 0.5, -0.5, 7.5, 8.5, up(4.5))
    assert kp._incircle_exact(*p) == pytest.approx(naive_incircle(*[Fraction(x) for x in p]),
                                                    rel=1e-12)


# ------------------------------------------------------------- hypothesis

finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def point_sets(draw, npts):
    """Points from a mixture of regimes, often nearly degenerate."""
    regime = draw(st.sampled_from(["unit", "gis", "int", "huge", "tiny", "wild",
                                   "collinear", "cocircular"]))
    if regime == "unit":
        # (no subnormals next to O(1) values: beyond the exactness range)
        coords = draw(st.lists(st.floats(-1, 1, **finite).filter(
            lambda v: v == 0 or abs(v) > 1e-100), min_size=2 * npts, max_size=2 * npts))
    elif regime == "gis":
        x0 = draw(st.floats(4e5, 6e5, **finite))
        y0 = draw(st.floats(6.6e6, 6.8e6, **finite))
        offs = st.one_of(st.integers(-1000, 1000).map(lambda k: k * 1e-4),
                         st.floats(-100, 100, **finite),
                         st.integers(-5, 5).map(float))
        coords = []
        for _ in range(npts):
            x = x0 + draw(offs)
            y = y0 + draw(offs)
            coords += [up(x, draw(st.integers(-2, 2))), up(y, draw(st.integers(-2, 2)))]
    elif regime == "int":
        coords = [float(v) for v in draw(st.lists(st.integers(-4, 4), min_size=2 * npts,
                                                  max_size=2 * npts))]
    elif regime in ("huge", "tiny"):
        e = draw(st.integers(80, 150)) * (1 if regime == "huge" else -1)
        unit = draw(st.lists(st.floats(-1, 1, **finite).filter(lambda v: abs(v) > 1e-5
                                                               or v == 0),
                             min_size=2 * npts, max_size=2 * npts))
        coords = [v * 10.0 ** e for v in unit]
    elif regime == "wild":
        coords = draw(st.lists(st.floats(-1e60, 1e60, **finite).filter(
            lambda v: v == 0 or abs(v) > 1e-60), min_size=2 * npts, max_size=2 * npts))
    elif regime == "collinear":
        ax, ay, bx, by = draw(st.lists(st.floats(-1e3, 1e3, **finite), min_size=4,
                                       max_size=4))
        coords = [ax, ay, bx, by]
        while len(coords) < 2 * npts:
            t = draw(st.floats(-3, 3, **finite))
            coords += [nudge(ax + t * (bx - ax), draw(st.integers(-1, 1))),
                       nudge(ay + t * (by - ay), draw(st.integers(-1, 1)))]
    else:  # cocircular
        cx = draw(st.floats(-1e3, 1e3, **finite))
        cy = draw(st.floats(-1e3, 1e3, **finite))
        r = draw(st.floats(1e-3, 1e3, **finite))
        coords = []
        for _ in range(npts):
            t = draw(st.floats(0, 2 * math.pi, **finite))
            coords += [nudge(cx + r * math.cos(t), draw(st.integers(-1, 1))),
                       nudge(cy + r * math.sin(t), draw(st.integers(-1, 1)))]
    scale = draw(st.sampled_from([1.0, 1.0, 1.0, 2.0 ** 200, 2.0 ** -200, 2.0 ** 600]))
    if regime in ("huge", "tiny", "wild"):
        scale = 1.0
    return [v * scale for v in coords]


def within_exactness_range(coords, log2_limit):
    """The documented exactness range: M / b < 2**log2_limit, M the largest
    magnitude, b the least significant set bit of any nonzero coordinate."""
    nz = [abs(v) for v in coords if v != 0]
    if not nz:
        return True
    low = min(Fraction(n & -n, d) for n, d in (v.as_integer_ratio() for v in nz))
    return Fraction(max(nz)) / low < Fraction(2) ** log2_limit


def test_exactness_range_helper():
    assert within_exactness_range([1.0, 2.0 ** -400], 517)
    assert not within_exactness_range([1.0, 2.0 ** -520], 517)
    assert not within_exactness_range([2.0 ** 100, 2.0 ** -420 * (1.0 + 2.0 ** -52)], 517)


hyp = settings(max_examples=400, deadline=None, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@hyp
@given(point_sets(3))
def test_orient2d_matches_oracle(p):
    assume(within_exactness_range(p, 1036))
    want = check_orient(*p)
    ax, ay, bx, by, cx, cy = p
    # exact antisymmetry / cyclic invariance follow from exactness
    assert sign(kp.orient2d(bx, by, ax, ay, cx, cy)) == -want
    assert sign(kp.orient2d(bx, by, cx, cy, ax, ay)) == want


@hyp
@given(point_sets(4))
def test_incircle_matches_oracle(p):
    assume(within_exactness_range(p, 517))
    want = check_incircle(*p)
    ax, ay, bx, by, cx, cy, dx, dy = p
    assert sign(kp.incircle(bx, by, ax, ay, cx, cy, dx, dy)) == -want
    assert sign(kp.incircle(bx, by, cx, cy, ax, ay, dx, dy)) == want


# ------------------------------------------------------------- public API


def test_api_scalar_inputs_give_float():
    r = api.orient2d((0, 0), (1, 0), (0, 1))
    assert isinstance(r, float) and r > 0
    r = api.incircle([0, 0], [1, 0], [1, 1], [0, 1])
    assert isinstance(r, float) and r == 0.0
    assert api.orient2d(np.array([0.5, 0.5]), [12, 12], [24, 24]) == 0.0


def test_api_broadcasting_and_shapes():
    rng = np.random.default_rng(0)
    a = rng.random((50, 2))
    b = rng.random((50, 2))
    c = rng.random(2)
    r = api.orient2d(a, b, c)
    assert r.shape == (50,) and r.dtype == np.float64
    for k in range(50):
        assert r[k] == kp.orient2d(a[k, 0], a[k, 1], b[k, 0], b[k, 1], c[0], c[1])
    r1 = api.orient2d(a, b, c[None, :])              # (1, 2) broadcasts too
    assert np.array_equal(r, r1)
    d = rng.random((50, 2))
    r = api.incircle(a, b[:1], c, d)
    assert r.shape == (50,)
    for k in range(50):
        assert r[k] == kp.incircle(a[k, 0], a[k, 1], b[0, 0], b[0, 1], c[0], c[1],
                                   d[k, 0], d[k, 1])
    # a single (1, 2) argument among 1-D ones gives an array of one
    r = api.orient2d([0, 0], [1, 0], [[0, 1]])
    assert isinstance(r, np.ndarray) and r.shape == (1,) and r[0] > 0
    # empty
    assert api.orient2d(np.empty((0, 2)), [0, 0], [1, 1]).shape == (0,)
    assert api.incircle(np.empty((0, 2)), [0, 0], [1, 1], [2, 2]).shape == (0,)


def test_api_vectorised_exactness_on_degenerate_batches():
    """Many fallbacks in one call (shared work array in incircle_many)."""
    pts = [(float(x), float(y)) for x, y in big_pythagorean_circle()]
    rng = np.random.default_rng(2)
    idx = np.array([rng.choice(len(pts), 4, replace=False) for _ in range(200)])
    P = np.array(pts)
    a, b, c, d = (P[idx[:, k]].copy() for k in range(4))
    for k in range(0, 200, 3):
        d[k] = up_nz(*d[k], 1)
    for k in range(1, 200, 3):
        d[k] = up_nz(*d[k][::-1], -1)[::-1]
    got = np.sign(api.incircle(a, b, c, d))
    want = np.array([incircle_oracle(*a[k], *b[k], *c[k], *d[k]) for k in range(200)])
    assert np.array_equal(got, want)
    assert (want == 0).sum() > 50 and (want != 0).sum() > 100
    # grid squares (small-integer path) mixed with random points
    g = np.array([[5e5, 6.7e6], [5e5 + 1, 6.7e6], [5e5 + 1, 6.7e6 + 1], [5e5, 6.7e6 + 1]])
    dd = np.repeat(g[3:4], 30, axis=0)
    dd[10:20, 0] = np.nextafter(dd[10:20, 0], np.inf)
    dd[20:] += rng.random((10, 2))
    got = np.sign(api.incircle(g[0], g[1], g[2], dd))
    want = np.array([incircle_oracle(*g[0], *g[1], *g[2], *q) for q in dd])
    assert np.array_equal(got, want) and (want == 0).sum() == 10


def test_api_accepts_lists_and_integers():
    assert api.orient2d([0, 0], [2, 0], [1, 1]) == 2.0
    assert api.orient2d(np.array([0, 0], dtype=np.int32), [2, 0], [1, 1]) == 2.0
    r = api.orient2d([[0, 0], [1, 1]], [2, 0], [1, 1])
    assert r.tolist() == [2.0, 0.0]


@pytest.mark.parametrize("bad, fragment", [
    ("abc", "'b'"),
    ([["x", "y"]], "'b'"),
    ([1, 2, 3], "shape"),
    ([[1, 2, 3]], "shape"),
    (np.zeros((2, 2, 2)), "shape"),
    (5.0, "shape"),
    ([[0, 0], [1]], "'b'"),
    (np.array([1 + 2j, 3]), "'b'"),
    (None, "'b'"),
    (np.array([True, False]), "'b'"),
])
def test_api_rejects_malformed_input(bad, fragment):
    with pytest.raises(InputError) as err:
        api.orient2d([0, 0], bad, [1, 1])
    assert fragment in str(err.value)
    assert "'b'" in str(err.value)
    with pytest.raises(GeotriError):
        api.incircle([0, 0], bad, [1, 1], [2, 2])


@pytest.mark.parametrize("badval", [math.nan, math.inf, -math.inf])
def test_api_rejects_nonfinite_and_names_row(badval):
    c = np.zeros((6, 2))
    c[:, 0] = np.arange(6)
    c[4, 1] = badval
    with pytest.raises(InputError) as err:
        api.orient2d([0, 0], [1, 1], c)
    msg = str(err.value)
    assert "'c'" in msg and "row 4" in msg
    d = np.ones((6, 2))
    d[2, 0] = badval
    with pytest.raises(InputError) as err:
        api.incircle([0, 0], [1, 0], [0, 1], d)
    msg = str(err.value)
    assert "'d'" in msg and "row 2" in msg
    with pytest.raises(InputError, match="'a'"):
        api.orient2d([badval, 0], [1, 1], [2, 2])


def test_api_rejects_unrepresentable_integers():
    big = np.array([[0, 0], [2 ** 53 + 1, 0]], dtype=np.int64)
    with pytest.raises(InputError) as err:
        api.orient2d(big, [0, 1], [1, 1])
    assert "'a'" in str(err.value) and "row 1" in str(err.value)
    ok = np.array([[0, 0], [2 ** 53, 0]], dtype=np.int64)
    assert api.orient2d(ok, [0, 1], [1, 1]).shape == (2,)


def test_api_rejects_non_broadcastable():
    with pytest.raises(InputError, match="broadcast"):
        api.orient2d(np.zeros((3, 2)), np.zeros((4, 2)), [0, 0])
    with pytest.raises(InputError, match="broadcast"):
        api.incircle(np.zeros((3, 2)), [0, 0], np.zeros((2, 2)), [1, 1])


def test_api_does_not_modify_inputs():
    a = np.array([[0.5, 0.5], [1.0, 2.0]])
    before = a.copy()
    api.incircle(a, [12.0, 12.0], [24.0, 24.0], [0.0, 1.0])
    api.orient2d(a, [12.0, 12.0], [24.0, 24.0])
    assert np.array_equal(a, before)


def test_hot_path_returns_plain_determinant():
    # when the filter certifies the sign, the value is the plain determinant
    rng = np.random.default_rng(9)
    for _ in range(100):
        p = rng.random(8)
        assert kp.orient2d(*p[:6]) == naive_orient(*p[:6])
        assert kp.incircle(*p) == naive_incircle(*p)



# ------------------------------------------------- the API's exactness range


def test_api_refuses_rows_outside_the_exactness_range():
    # 1e-300 next to 1 in an incircle row: lifts of 1e-600 underflow.  The
    # kernels alone may answer such rows wrongly; the API says so instead.
    with pytest.raises(InputError, match=r"incircle: row 0 mixes coordinate magnitudes"):
        api.incircle([0, 0], [1, 0], [0, 1], [1e-300, 0])
    d = [[0.5, 0.5], [0.25, 0.25], [1e-300, 0.0]]
    with pytest.raises(InputError, match=r"incircle: row 2 .* 1 row\(s\)"):
        api.incircle([0, 0], [1, 0], [0, 1], d)
    with pytest.raises(InputError, match=r"orient2d: row 0 mixes"):
        api.orient2d([0, 0], [1e300, 1e-300], [1e-300, 1e300])
    # in range: a tiny y multiplied only by x differences of size 1
    assert api.orient2d([0, 0], [1, 0], [0.5, 1e-300]) > 0
    assert api.incircle([0, 0], [2.0 ** -1070, 0], [0, 2.0 ** -1070], [5e-324, 5e-324]) > 0


magnitude = st.integers(-1074, 1000)


@st.composite
def wide_degenerate(draw, npts):
    """Exactly collinear (3 points) or cocircular (4) points whose x, y, offset
    and radius have independent magnitudes over the whole double range, one
    coordinate then moved by an ulp or not at all."""
    def num(e):
        return math.ldexp(draw(st.integers(1, 2 ** 20)) * draw(st.sampled_from([-1, 1])), e)
    ex, ey, eo = draw(magnitude), draw(magnitude), draw(magnitude)
    if npts == 3:
        ox, oy, dx, dy = num(eo), num(draw(magnitude)), num(ex), num(ey)
        p = [ox, oy, ox + dx, oy + dy, ox + 2 * dx, oy + 2 * dy]
    else:
        r = math.ldexp(1.0, min(ex, 1000))
        ox, oy = num(eo), num(ey)
        p = [ox + r, oy, ox, oy + r, ox - r, oy, ox, oy - r]
    assume(all(math.isfinite(v) for v in p))
    i, k = draw(st.integers(0, len(p) - 1)), draw(st.integers(-1, 1))
    p[i] = nudge(p[i], k)
    return p


def answers_or_refuses(fn, p, oracle):
    pts = [p[i:i + 2] for i in range(0, len(p), 2)]
    try:
        got = fn(*pts)
    except InputError:
        return None
    assert sign(got) == oracle(*p), p
    return got


@hyp
@given(wide_degenerate(3))
def test_api_orient2d_exact_wherever_it_answers(p):
    answers_or_refuses(api.orient2d, p, orient_oracle)


@hyp
@given(wide_degenerate(4))
def test_api_incircle_exact_wherever_it_answers(p):
    answers_or_refuses(api.incircle, p, incircle_oracle)


def test_api_answers_within_the_documented_factors():
    # Within 2**980 (orient2d) / 2**465 (incircle) the API always answers.
    rng = np.random.default_rng(11)
    for _ in range(200):
        for fn, oracle, n, f in ((api.orient2d, orient_oracle, 6, 980),
                                 (api.incircle, incircle_oracle, 8, 465)):
            base = int(rng.integers(-1074 + f + 53, 1000))
            p = [math.ldexp(float(rng.uniform(0.5, 1)) * rng.choice([-1, 1]),
                            base - int(rng.integers(0, f))) for _ in range(n)]
            assert answers_or_refuses(fn, p, oracle) is not None, p


def test_api_refuses_masked_values():
    c = np.ma.masked_array([[0.0, 1.0], [2.0, 0.0]], mask=[[0, 0], [0, 1]])
    with pytest.raises(InputError, match=r"argument 'c': has masked values"):
        api.orient2d([0, 0], [1, 0], c)
    assert api.orient2d([0, 0], [1, 0], np.ma.masked_array([0.0, 1.0])) > 0
