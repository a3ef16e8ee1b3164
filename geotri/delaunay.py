"""Unconstrained Delaunay triangulation of a point set."""
import warnings

import numpy as np

from ._kernels import deferred
from ._memory import lean_pages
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
        (a regular grid, say) the Delaunay triangulation is not unique; the
        one returned is fixed by a rule of the coordinates alone, so it is
        the same in any input order: of four cocircular points, the
        lexicographically smallest (by x, then y) counts as outside the
        circle through the other three (see
        :func:`geotri.predicates.incircle_sos`).  So a triangle whose
        closed circumcircle holds only points of a subset (a tile with its
        margin) is in the triangulation of the subset exactly when it is in
        that of all the points.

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
    with lean_pages():
        xy, z = as_points(points)
        # Column views, not copies: the kernels read them with their strides.
        tri, half, vertex_of_row, status = _sweep.delaunay_sweep(xy[:, 0], xy[:, 1], progress)
        if status == 3:
            raise GeotriError("internal error: a point fell outside the hull during the sweep")
        if vertex_of_row is None:
            result = Triangulation(xy, tri, half, z=z)
        else:
            if z is not None:
                _warn_z_conflicts(xy, z, vertex_of_row)
            # source_index is made from vertex_of_input when first read: kept,
            # it would cost 8 bytes a point (the vertices are numbered in order
            # of their first rows).
            result = Triangulation(_keep_rows(xy, vertex_of_row), tri, half,
                                   z=None if z is None else _keep_rows(z, vertex_of_row),
                                   vertex_of_input=vertex_of_row)
        if status in (1, 2):
            distinct = len(result.points)
            why = (f"only {distinct} distinct point(s)" if distinct < 3
                   else "all points are collinear")
            warnings.warn(f"delaunay: no triangles: {why}", DegenerateInputWarning, stacklevel=2)
        return result


def _warn_z_conflicts(xy, z, vertex_of_input):
    """A ZConflictWarning if rows of one vertex have different z."""
    first_row = _sweep.first_rows(vertex_of_input, int(vertex_of_input.max()) + 1)
    kept = z[first_row][vertex_of_input]                # the first row's z wins
    del first_row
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


def _keep_rows(values, vertex_of_row):
    """``values`` at the first row of each vertex, moved in place in the
    (private) array ``values``: a copy would cost 16 bytes a point at the peak."""
    return values[:_sweep.keep_first_rows(values, vertex_of_row)]
