"""The door: cast and check inputs before any kernel sees them."""
import numpy as np

from .errors import InputError


def as_points(points, name="points"):
    """Return (xy, z) from array-like (n, 2) or (n, 3) points.

    ``xy`` is a fresh C-contiguous float64 (n, 2) array (the caller's data is
    never aliased); ``z`` is a float64 (n,) array or None.  Raises
    :class:`InputError` naming the first bad row.
    """
    try:
        arr = np.array(points, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: {_first_bad_row(points) or exc}") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise InputError(f"{name}: expected shape (n, 2) or (n, 3), got {arr.shape}")
    require_finite(arr, name)
    xy = np.ascontiguousarray(arr[:, :2])
    z = np.ascontiguousarray(arr[:, 2]) if arr.shape[1] == 3 else None
    return xy, z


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
