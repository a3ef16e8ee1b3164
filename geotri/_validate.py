"""The door: cast and check inputs before any kernel sees them."""
import numpy as np

from ._kernels import deferred
from .errors import InputError

_ranges = deferred("ranges")

#: Nonzero coordinates must have magnitudes in [2**-COORD_EXPONENT,
#: 2**COORD_EXPONENT] (about 6.2e-61 .. 1.6e60).  Why: incircle is exact while
#: the largest magnitude M and the least significant bit b of any nonzero
#: coordinate keep M / b < 2**517 (see geotri._kernels.predicates); inside the
#: window M / b <= 2**(200 + 200 + 52) = 2**452.  The window also keeps the
#: plain floating-point geometry of the kernels (squared distances in the
#: sweep, circumcentres, the degree-4 angle test of the refinement) free of
#: overflow and of underflow into loss, which it is not at 2**+-300.
COORD_EXPONENT = 200
COORD_MAX = 2.0 ** COORD_EXPONENT
COORD_MIN = 2.0 ** -COORD_EXPONENT


def column_bounds(values):
    """``(lo, hi)``: the smallest and largest value of each column of a 2-D
    array.  numpy's ``min(axis=0)`` walks a tall, narrow array element by
    element (0.3 s for 6 M points); a column at a time is 30 times as fast."""
    lo = np.array([values[:, j].min() for j in range(values.shape[1])])
    hi = np.array([values[:, j].max() for j in range(values.shape[1])])
    return lo, hi


def as_points(points, name="points"):
    """Return (xy, z) from array-like (n, 2) or (n, 3) points.

    ``xy`` is a fresh C-contiguous float64 (n, 2) array (the caller's data is
    never aliased); ``z`` is a float64 (n,) array or None.  Raises
    :class:`InputError` naming the first bad row.
    """
    raw = as_real_array(points, name)
    try:
        arr = np.array(raw, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: {_first_bad_row(points) or exc}") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise InputError(f"{name}: expected shape (n, 2) or (n, 3), got {arr.shape}")
    require_finite(arr, name)
    xy = np.ascontiguousarray(arr[:, :2])
    require_in_range(xy, name)
    z = np.ascontiguousarray(arr[:, 2]) if arr.shape[1] == 3 else None
    return xy, z


def as_real_array(value, name):
    """``value`` as an ndarray of real numbers (not yet cast), or InputError.

    Refused, rather than converted with a loss: complex numbers (numpy would
    drop the imaginary part with only a ComplexWarning), text (numpy parses
    "1.5" silently), and masked arrays with masked values (``np.asarray``
    ignores the mask; geotri does not guess what a masked value means).
    The message names the dtype or the first bad row.
    """
    if np.ma.isMaskedArray(value):
        _refuse_masked(value, name)
        value = value.data
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: {_first_bad_row(value) or exc}") from None
    kind = raw.dtype.kind
    if kind == "c":
        raise InputError(f"{name}: complex numbers (dtype {raw.dtype}); expected real "
                         "coordinates")
    if kind in "US" and not isinstance(value, np.ndarray):
        raw, kind = np.array(value, dtype=object), "O"    # which entries were text
    if kind in "US" or (kind == "O" and raw.size and _is_text(raw).any()):
        rows = raw.reshape(len(raw), -1) if raw.ndim else raw.reshape(1, 1)
        text = _is_text(rows).any(axis=1) if kind == "O" else np.ones(len(rows), bool)
        row = int(np.flatnonzero(text)[0]) if text.any() else 0
        raise InputError(f"{name}: row {row} is text, not numbers ({rows[row].tolist()}); "
                         f"{int(text.sum())} row(s) hold text")
    return raw


def _is_text(values):
    return np.vectorize(lambda v: isinstance(v, (str, bytes)), otypes=[bool])(values)


def _refuse_masked(value, name):
    mask = np.ma.getmaskarray(value)
    if not mask.any():
        return
    rows = mask.reshape(len(mask), -1).any(axis=1) if mask.ndim else mask.reshape(1)
    raise InputError(f"{name}: row {int(np.flatnonzero(rows)[0])} is masked "
                     f"({int(rows.sum())} masked row(s)); geotri does not guess masked "
                     f"values: drop those rows first (numpy.ma.compress_rows) or fill them")


def as_values(values, name, owner="row"):
    """A 1-D float64 copy of ``values`` (z values, say), or InputError naming
    the first entry that is text, complex or masked."""
    raw = as_real_array(values, name)
    try:
        return np.array(raw, dtype=np.float64, copy=True).reshape(-1)
    except (TypeError, ValueError):
        flat = raw.reshape(-1)
        bad = next(i for i, v in enumerate(flat) if not _is_number(v))
        raise InputError(f"{name}: {owner} {bad} is not a number ({flat[bad]!r})") from None


def _is_number(v):
    try:
        float(v)
    except (TypeError, ValueError):
        return False
    return True


def require_finite(arr, what):
    """Raise :class:`InputError` naming the first row of ``arr`` (n, k) that
    holds NaN or infinity."""
    finite = np.isfinite(arr)
    if finite.all():              # (numpy's per-row all() is ten times slower)
        return
    bad = ~finite.all(axis=1)
    row = int(np.flatnonzero(bad)[0])
    raise InputError(
        f"{what}: row {row} is not finite ({arr[row].tolist()}); "
        f"{int(bad.sum())} row(s) contain NaN or infinity")


def require_in_range(xy, what, feature_of_row=None):
    """Raise :class:`InputError` naming the first row of ``xy`` (n, 2) with a
    nonzero coordinate outside [COORD_MIN, COORD_MAX] in magnitude (the range
    in which every geotri triangulation is exact); ``feature_of_row`` names
    the feature of each row for geometry input."""
    if _ranges.count_out_of_range(np.ascontiguousarray(xy).reshape(-1), COORD_MIN, COORD_MAX) == 0:
        return
    mag = np.abs(xy)
    bad = ((mag > COORD_MAX) | ((mag < COORD_MIN) & (mag > 0))).any(axis=1)
    row = int(np.flatnonzero(bad)[0])
    where = f"row {row}" if feature_of_row is None else \
        f"feature {int(feature_of_row[row])} (row {row})"
    raise InputError(
        f"{what}: {where} has a coordinate outside the range geotri triangulates "
        f"exactly ({xy[row].tolist()}); nonzero coordinates need magnitudes between "
        f"2**-{COORD_EXPONENT} (~{COORD_MIN:.1e}) and 2**{COORD_EXPONENT} (~{COORD_MAX:.1e}); "
        f"{int(bad.sum())} row(s) are outside (rescale the data, or set tiny values to 0)")


def _first_bad_row(points):
    """Describe the first row that is not 2 or 3 numbers, or None."""
    try:
        rows = list(points)
    except TypeError:
        return None
    for i, row in enumerate(rows):
        try:
            values = np.asarray(row, dtype=np.float64)
        except (TypeError, ValueError):
            return f"row {i} is not numeric ({row!r})"
        if values.shape not in ((2,), (3,)):
            return f"row {i} has {values.size} value(s); expected 2 or 3"
    return None
