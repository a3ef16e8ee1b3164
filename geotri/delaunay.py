"""Unconstrained Delaunay triangulation of a point set."""
import warnings

import numpy as np

from ._kernels import deferred
from ._validate import as_points
from .errors import GeotriError, GeotriWarning
from .triangulation import Triangulation

_sweep = deferred("delaunay_sweep")


class DegenerateInputWarning(GeotriWarning):
    """The input has no triangles: fewer than 3 distinct points, or all collinear."""


class ZConflictWarning(GeotriWarning):
    """Exact duplicate points with different z: the vertex has the first row's z.

    Attributes: ``count`` (vertices whose rows disagree) and ``locations``
    (the first few ``(x, y, (z, ...))``, the z of each row in input order).
    """

    def __init__(self, message, count=0, locations=()):
        super().__init__(message)
        self.count, self.locations = count, tuple(locations)


# Conflicts shown in a warning's message.
_SHOWN = 5


def delaunay(points, *, progress=None):
    """Delaunay triangulation of a point set, with exact predicates.

    Parameters
    ----------
    points : array-like, shape (n, 2) or (n, 3)
        Point coordinates; a third column is carried along as ``z``.
    progress : callable(fraction, message), optional
        Called between chunks of the sweep (every ``2**17`` points); an
        exception it raises (a cancel) stops the triangulation.

    Returns
    -------
    Triangulation
        Exact duplicate points become one vertex (``source_index`` gives the
        first input row of each vertex, ``vertex_of_input`` the vertex of
        every row); its z is the first row's.  Where points are cocircular
        (a regular grid, say) one of the valid Delaunay triangulations is
        returned.

    Raises
    ------
    InputError
        If ``points`` is not a finite real (n, 2) or (n, 3) array (complex
        numbers, text and masked values are refused too), or a nonzero
        coordinate's magnitude lies outside the exact range 2**-200 ..
        2**200; the message names the first bad row.

    Warns
    -----
    DegenerateInputWarning
        If there are fewer than 3 distinct points or they are all collinear.
        The result then has every distinct point as a vertex and no
        triangles: a batch of GIS features is not stopped by one degenerate
        feature.
    ZConflictWarning
        If duplicate points have different z (the first row's z is kept);
        the message gives the count and the first few locations.  For a
        choice of rule and a full report, use :func:`geotri.tin.build_tin`
        (``merge_z``, ``Tin.merges``).

    Examples
    --------
    >>> import geotri
    >>> tri = geotri.delaunay([[0, 0], [1, 0], [0, 1], [1, 1]])
    >>> len(tri), tri.triangles.shape
    (2, (2, 3))
    >>> _ = tri.validate()
    >>> seen = []
    >>> len(geotri.delaunay([[0, 0], [1, 0], [0, 1]], progress=lambda f, m: seen.append(f)))
    1
    >>> seen
    [1.0]
    """
    xy, z = as_points(points)
    x = np.ascontiguousarray(xy[:, 0])
    y = np.ascontiguousarray(xy[:, 1])
    tri, half, duplicate_of, status = _sweep.delaunay_sweep(x, y, progress)
    if status == 3:
        raise GeotriError("internal error: a point fell outside the hull during the sweep")
    if status in (1, 2):
        duplicate_of = _duplicates_of(xy)
    result = _compact(xy, z, tri, half, duplicate_of)
    if z is not None and len(result.points) < len(xy):
        _warn_z_conflicts(xy, z, result.vertex_of_input)
    if status in (1, 2):
        distinct = len(result.points)
        why = f"only {distinct} distinct point(s)" if distinct < 3 else "all points are collinear"
        warnings.warn(f"delaunay: no triangles: {why}", DegenerateInputWarning, stacklevel=2)
    return result


def _warn_z_conflicts(xy, z, vertex_of_input):
    """A ZConflictWarning if rows of one vertex have different z."""
    first_z = np.full(vertex_of_input.max() + 1, np.nan)
    first_z[vertex_of_input[::-1]] = z[::-1]           # the first row's z wins
    kept = first_z[vertex_of_input]
    differs = (z != kept) & ~(np.isnan(z) & np.isnan(kept))
    if not differs.any():
        return
    bad = np.unique(vertex_of_input[differs])
    locations = []
    for v in bad[:_SHOWN]:
        rows = np.flatnonzero(vertex_of_input == v)
        locations.append((float(xy[rows[0], 0]), float(xy[rows[0], 1]), tuple(z[rows].tolist())))
    shown = "; ".join(f"({x:.6g}, {y:.6g}) z {list(values)}" for x, y, values in locations)
    more = f" and {len(bad) - _SHOWN} more" if len(bad) > _SHOWN else ""
    warnings.warn(ZConflictWarning(
        f"delaunay: {len(bad)} duplicate point(s) with different z; each vertex keeps "
        f"the first row's z: {shown}{more}", len(bad), locations), stacklevel=3)


def _duplicates_of(xy):
    """duplicate_of for the degenerate case, where the sweep never ran."""
    _, first, inverse = np.unique(xy, axis=0, return_index=True, return_inverse=True)
    duplicate_of = first[inverse.ravel()].astype(np.int64)
    duplicate_of[duplicate_of == np.arange(len(xy))] = -1
    return duplicate_of


def first_rows(duplicate_of):
    """duplicate_of re-pointed so each group of equal points is named by its first row.

    The sweep keeps whichever copy it met first, which need not be the
    first in the input; the caller's first row should carry the vertex.
    """
    n = len(duplicate_of)
    rows = np.arange(n, dtype=np.int64)
    group = np.where(duplicate_of < 0, rows, duplicate_of)
    first = rows.copy()
    np.minimum.at(first, group, rows)
    first_of_row = first[group]
    return np.where(first_of_row == rows, -1, first_of_row)


def _compact(xy, z, tri, half, duplicate_of):
    """Drop duplicate rows from the vertex list, keeping first occurrences in input order."""
    if (duplicate_of >= 0).any():
        duplicate_of = first_rows(duplicate_of)
        tri = np.where(duplicate_of[tri] >= 0, duplicate_of[tri], tri)
    keep = duplicate_of < 0
    if keep.all():
        n = len(xy)
        return Triangulation(xy, tri, half, z=z,
                             source_index=np.arange(n, dtype=np.int64),
                             vertex_of_input=np.arange(n, dtype=np.int64))
    new_id = np.cumsum(keep, dtype=np.int64) - 1
    vertex_of_input = np.where(keep, new_id, new_id[np.maximum(duplicate_of, 0)])
    source_index = np.flatnonzero(keep).astype(np.int64)
    return Triangulation(xy[keep], new_id[tri], half,
                         z=None if z is None else z[keep],
                         source_index=source_index, vertex_of_input=vertex_of_input)
