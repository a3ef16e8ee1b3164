"""Exact geometric predicates, vectorised.

:func:`orient2d` and :func:`incircle` return floats whose **sign is exact**:
it always equals the sign of the exact real determinant of the given float64
coordinates, however close to degenerate the points are.  Only the sign is
meaningful exactly; the magnitude is a floating-point estimate of the
determinant (it may be ``+-inf`` when the determinant exceeds the float64
range and is never 0 unless the determinant is exactly 0).

Every argument is array-like of shape ``(2,)`` (one point) or ``(n, 2)``
(``n`` points); arguments broadcast against each other like numpy arrays
(``(2,)`` and ``(1, 2)`` against ``(n, 2)``).  Coordinates are converted to
float64; integers that float64 cannot represent exactly are rejected rather
than silently rounded.

Exactness range.  Both functions are exact for any finite doubles except
where one row mixes magnitudes so different that the exact expansions would
underflow into loss; such rows raise :class:`~geotri.errors.InputError`
instead of returning a sign that might be wrong.  Precisely, for one row let
``2**(e - 1) <= M < 2**e`` be its largest coordinate magnitude, ``px`` and
``py`` the exponents of the least significant set bit of its nonzero x and
y coordinates (``+inf`` if there are none) and ``p = min(px, py)``.  The
exact fallback scales the row by ``2**k`` and multiplies two (orient2d) or
four (incircle) coordinate differences, whose bits must stay above the
smallest subnormal ``2**-1074``:

* orient2d (``k = 500 - e``): ``px + py + 2k >= -1074`` and
  ``p + k >= -1074``;
* incircle (``k = 250 - e``): ``2p + px + py + 4k >= -1074``.

That holds e.g. when the nonzero coordinates of a row are within a factor
2**980 (orient2d, ~1e295) or 2**465 (incircle, ~1e139) of each other, and
for any single magnitude regime from subnormals to 1e308;
``orient2d([0, 0], [1, 0], [0.5, 1e-300])`` is in range (1e-300 is a y,
multiplied only by x differences of size 1).  The compiled scalar kernels (for use inside numba
code, without this check) live in :mod:`geotri._kernels.predicates`.

:func:`incircle_sos` is :func:`incircle` with exact ties (cocircular points)
broken by a fixed rule of the coordinates; it is the test by which every
Delaunay triangulation of geotri decides which edges are Delaunay.
"""
import numpy as np

from ._kernels import deferred
from ._validate import require_finite
from .errors import InputError

_k = deferred("predicates")
_ranges = deferred("ranges")

__all__ = ["orient2d", "incircle", "incircle_sos"]


def _as_points(value, name):
    """Cast one argument to a float64 (m, 2) array; return (array, was_1d)."""
    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        raise InputError(f"argument {name!r}: has masked values (geotri does not guess "
                         "them; drop or fill them first)")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"argument {name!r}: not a numeric array ({exc})") from None
    if raw.dtype == object or raw.dtype.kind not in "iuf":
        raise InputError(
            f"argument {name!r}: expected real numbers, got dtype {raw.dtype}")
    if raw.ndim == 1 and raw.shape[0] == 2:
        pts, one = raw.reshape(1, 2), True
    elif raw.ndim == 2 and raw.shape[1] == 2:
        pts, one = raw, False
    else:
        raise InputError(
            f"argument {name!r}: expected shape (2,) or (n, 2), got {raw.shape}")
    arr = np.ascontiguousarray(pts, dtype=np.float64)
    if raw.dtype.kind in "iu":
        info = np.iinfo(raw.dtype)
        # float(info.max) rounds up to a power of two, which is out of range.
        out_of_range = (arr < float(info.min)) | (arr >= float(info.max))
        back = np.where(out_of_range, 0.0, arr).astype(raw.dtype)
        inexact = ((back != pts) | out_of_range).any(axis=1)
        if inexact.any():
            row = int(np.flatnonzero(inexact)[0])
            raise InputError(
                f"argument {name!r}: row {row} ({pts[row].tolist()}) has "
                "integers not exactly representable as float64")
    else:
        require_finite(arr, f"argument {name!r}")
    return arr, one


def _prepare(named):
    arrays = []
    all_1d = True
    for name, value in named:
        arr, one = _as_points(value, name)
        arrays.append(arr)
        all_1d = all_1d and one
    n = 1
    for (name, _), arr in zip(named, arrays):
        m = arr.shape[0]
        if m == 1:
            continue
        if n == 1:
            n = m
        elif m != n:
            sizes = ", ".join(f"{nm}: {a.shape[0]}" for (nm, _), a in zip(named, arrays))
            raise InputError(
                f"arguments do not broadcast: numbers of points differ ({sizes})")
    # A (0, 2) argument gives an empty result (like numpy broadcasting).
    if any(arr.shape[0] == 0 for arr in arrays):
        n = 0
    return arrays, n, all_1d


#: Smallest exponent of a product's least significant bit that the exact
#: expansions represent (the smallest subnormal, 2**-1074).
_LEAST_BIT = -1074
_NO_BIT = 1 << 20            # "no nonzero coordinate": no constraint


def _low_bit_exponent(v):
    """Exponent of the least significant set bit of each float in ``v``
    (``_NO_BIT`` for zeros)."""
    mant, exp = np.frexp(v)                  # exact, subnormals included
    digits = np.abs(mant * 2.0 ** 53).astype(np.int64)
    low = digits & -digits
    trailing = np.frexp(low.astype(np.float64))[1] - 1
    return np.where(v == 0, _NO_BIT, exp - 53 + trailing)


#: Rows whose nonzero coordinates lie within these factors of each other are
#: in range (the sufficient rule of the module docstring); only the others are
#: checked bit by bit.
_ORIENT_SPAN = 2.0 ** 980
_INCIRCLE_SPAN = 2.0 ** 465


def _require_exact_range(arrays, n, name):
    """Raise InputError naming the first row outside the exactness range."""
    span = _ORIENT_SPAN if name == "orient2d" else _INCIRCLE_SPAN
    suspects = np.flatnonzero(_ranges.rows_spanning(tuple(arrays), n, span))
    if len(suspects) == 0:
        return
    rows = np.stack([np.broadcast_to(a, (n, 2))[suspects] for a in arrays], axis=1)
    bits = _low_bit_exponent(rows)
    px = bits[:, :, 0].min(axis=1)
    py = bits[:, :, 1].min(axis=1)
    e = np.frexp(np.abs(rows).max(axis=(1, 2)))[1]
    if name == "orient2d":
        k = _k.ORIENT_SCALE_TARGET - e
        ok = (px + py + 2 * k >= _LEAST_BIT) & (np.minimum(px, py) + k >= _LEAST_BIT)
    else:
        k = _k.INCIRCLE_SCALE_TARGET - e
        ok = 2 * np.minimum(px, py) + px + py + 4 * k >= _LEAST_BIT
    if ok.all():
        return
    first = int(np.flatnonzero(~ok)[0])
    raise InputError(
        f"{name}: row {int(suspects[first])} mixes coordinate magnitudes too different for "
        f"exact arithmetic ({rows[first].tolist()}); {int((~ok).sum())} row(s) are outside "
        "the exactness range (see geotri.predicates)")


def orient2d(a, b, c):
    """Orientation of the triangle (a, b, c), with exact sign.

    Parameters
    ----------
    a, b, c : array_like, shape (2,) or (n, 2)
        Points (x, y).  Arguments broadcast against each other.

    Returns
    -------
    float or ndarray of float64, shape (n,)
        ``(ax - cx) * (by - cy) - (ay - cy) * (bx - cx)``: > 0 if a, b, c
        turn counter-clockwise, < 0 if clockwise, 0 if exactly collinear.
        The sign is exact; the magnitude is a floating-point estimate.  A
        float when every argument has shape (2,).

    Raises
    ------
    geotri.errors.InputError
        If an argument is not numeric, has the wrong shape, contains NaN or
        infinity (the message names the argument and row), the arguments
        do not broadcast, or a row lies outside the exactness range (see
        the module docstring).

    Examples
    --------
    >>> from geotri.predicates import orient2d
    >>> orient2d([0, 0], [1, 0], [0, 1]) > 0
    True
    >>> orient2d([0.5, 0.5], [12, 12], [24, 24])
    0.0
    >>> orient2d([0, 0], [1, 0], [[0, 1], [2, 0], [1, -1]])
    array([ 1.,  0., -1.])
    """
    (pa, pb, pc), n, all_1d = _prepare((("a", a), ("b", b), ("c", c)))
    out = np.empty(n, dtype=np.float64)
    if n:
        _require_exact_range((pa, pb, pc), n, "orient2d")
        _k.orient2d_many(pa, pb, pc, out)
    return float(out[0]) if all_1d else out


def incircle(a, b, c, d):
    """In-circle test of d against the circle through a, b, c, with exact sign.

    Parameters
    ----------
    a, b, c, d : array_like, shape (2,) or (n, 2)
        Points (x, y).  Arguments broadcast against each other.

    Returns
    -------
    float or ndarray of float64, shape (n,)
        The determinant of rows ``(adx, ady, adx**2 + ady**2)``, ... with
        ``adx = ax - dx`` etc.: when a, b, c are counter-clockwise it is > 0
        if d lies strictly inside their circle, < 0 outside, 0 if exactly
        cocircular (the sign flips when a, b, c are clockwise).  The sign is
        exact; the magnitude is a floating-point estimate.  A float when
        every argument has shape (2,).

    Raises
    ------
    geotri.errors.InputError
        If an argument is not numeric, has the wrong shape, contains NaN or
        infinity (the message names the argument and row), the arguments
        do not broadcast, or a row lies outside the exactness range (see
        the module docstring).

    Examples
    --------
    >>> from geotri.predicates import incircle
    >>> incircle([0, 0], [1, 0], [0, 1], [0.5, 0.5]) > 0
    True
    >>> incircle([0, 0], [1, 0], [1, 1], [0, 1])
    0.0
    >>> incircle([0, 0], [1, 0], [0, 1], [[0.5, 0.5], [1, 1], [2, 2]])
    array([ 0.5,  0. , -4. ])
    """
    (pa, pb, pc, pd), n, all_1d = _prepare(
        (("a", a), ("b", b), ("c", c), ("d", d)))
    out = np.empty(n, dtype=np.float64)
    if n:
        _require_exact_range((pa, pb, pc, pd), n, "incircle")
        _k.incircle_many(pa, pb, pc, pd, out)
    return float(out[0]) if all_1d else out


def incircle_sos(a, b, c, d):
    """In-circle test with ties broken by geotri's rule: never 0 on cocircular points.

    geotri's Delaunay triangulations decide with this test, which makes them
    unique: the same triangles whatever the order of the points and
    whatever other points far away (any subset, a tile say, decides each
    tie as the whole set does).

    Parameters
    ----------
    a, b, c, d : array_like, shape (2,) or (n, 2)
        Points (x, y).  Arguments broadcast against each other.

    Returns
    -------
    float or ndarray of float64, shape (n,)
        :func:`incircle`'s value wherever that is nonzero.  Where the four
        points are exactly cocircular: the sign after raising each point's
        lift ``x**2 + y**2`` by ``eps**(1 + rank)``, ``eps`` infinitesimal
        and ``rank`` the point's place in the order of (x, then y)
        (Edelsbrunner and Muecke's Simulation of Simplicity).  So the
        lexicographically smallest of the four counts as outside the
        circle through the other three; the value is then, up to sign,
        the :func:`orient2d` of those three.  0 only if the four points
        are collinear (or two coincide).

    Raises
    ------
    geotri.errors.InputError
        As :func:`incircle`.

    Examples
    --------
    The corners of a unit square are cocircular.  The diagonal that avoids
    the lower-left corner (0, 0), the smallest point, is the Delaunay one:
    (0, 0) is outside the circle through (1, 0), (1, 1), (0, 1), and so is
    (1, 1) outside the circle through (0, 0), (1, 0), (0, 1).

    >>> from geotri.predicates import incircle, incircle_sos
    >>> incircle([1, 0], [1, 1], [0, 1], [0, 0])
    0.0
    >>> incircle_sos([1, 0], [1, 1], [0, 1], [0, 0]) < 0
    True
    >>> incircle_sos([0, 0], [1, 0], [0, 1], [1, 1]) < 0
    True
    >>> import geotri
    >>> square = geotri.delaunay([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> sorted(sorted(t) for t in square.triangles.tolist())    # diagonal 1-3
    [[0, 1, 3], [1, 2, 3]]
    >>> incircle_sos([0, 0], [1, 0], [0, 1], [[0.5, 0.5], [2, 2]])
    array([ 0.5, -4. ])
    """
    (pa, pb, pc, pd), n, all_1d = _prepare(
        (("a", a), ("b", b), ("c", c), ("d", d)))
    out = np.empty(n, dtype=np.float64)
    if n:
        _require_exact_range((pa, pb, pc, pd), n, "incircle")
        _k.incircle_sos_many(pa, pb, pc, pd, out)
    return float(out[0]) if all_1d else out
