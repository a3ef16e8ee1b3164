"""Checks to call in your own tests: validity, coverage, area deviation.

For map-overlay tests that must trust a triangulation::

    import geotri, geotri.testing
    tri = geotri.triangulate(parcels)
    geotri.testing.assert_valid(tri)
    geotri.testing.assert_covers(tri, parcels.union_all())

``deviation`` is earcut's measure, ``|sum of triangle areas - polygon area| /
polygon area``.  It is cheap but blind to errors that cancel: a triangle
that overlaps another hides a gap of the same area elsewhere.
``assert_covers`` therefore also compares the union of the triangles with
the polygon and measures the overlaps.
"""
import math

import shapely

from .errors import ValidationError

__all__ = ["assert_valid", "coverage", "deviation", "assert_covers"]


def assert_valid(tri, **options):
    """Assert that ``tri.validate(**options)`` passes.

    Parameters
    ----------
    tri : Triangulation
    **options
        Passed to :meth:`Triangulation.validate` (``delaunay``, ``convex_hull``).

    Raises
    ------
    AssertionError
        With the validation message, if an invariant is broken.

    Examples
    --------
    >>> import geotri, geotri.testing
    >>> geotri.testing.assert_valid(geotri.delaunay([[0, 0], [1, 0], [0, 1]]))
    """
    try:
        tri.validate(**options)
    except ValidationError as exc:
        raise AssertionError(str(exc)) from exc


def _triangle_areas(tri):
    p = tri.points[tri.triangles]
    doubled = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
               - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    return doubled / 2


def _polygon(polygons):
    """One (multi)polygon from a geometry or a sequence of them."""
    from .constrained import union_tree

    if isinstance(polygons, shapely.Geometry):
        return polygons
    return union_tree(polygons)


def coverage(tri, polygons):
    """How the triangles cover some polygons: areas covered, missing, overlapping.

    Parameters
    ----------
    tri : Triangulation
    polygons : shapely geometry or sequence of them
        Unioned before comparing.

    Returns
    -------
    dict
        ``area``: area of the polygons; ``covered``: area of the polygons
        covered by the triangles; ``missing``: polygon area not covered;
        ``outside``: triangle area outside the polygons; ``overlap``: sum of
        triangle areas minus the area of their union (0 if no two triangles
        overlap).

    Examples
    --------
    >>> import shapely, geotri, geotri.testing
    >>> square = shapely.box(0, 0, 1, 1)
    >>> c = geotri.testing.coverage(geotri.triangulate(square), square)
    >>> c["missing"], c["overlap"]
    (0.0, 0.0)
    """
    from .constrained import union_tree

    target = _polygon(polygons)
    union = union_tree(tri.to_shapely())
    total = math.fsum(_triangle_areas(tri).tolist())
    covered = shapely.intersection(union, target).area
    return {
        "area": float(target.area),
        "covered": float(covered),
        "missing": float(shapely.difference(target, union).area),
        "outside": float(shapely.difference(union, target).area),
        "overlap": float(max(total - union.area, 0.0)),
    }


def deviation(tri, polygon):
    """Earcut's area deviation: ``|sum of triangle areas - area| / area``.

    Zero for a perfect triangulation, but also when an overlap cancels a
    gap of equal area; use :func:`assert_covers` to rule that out.

    Examples
    --------
    >>> import shapely, geotri, geotri.testing
    >>> square = shapely.box(0, 0, 2, 2)
    >>> geotri.testing.deviation(geotri.triangulate(square), square)
    0.0
    """
    area = _polygon(polygon).area
    total = math.fsum(_triangle_areas(tri).tolist())
    if area == 0:
        return 0.0 if total == 0 else math.inf
    return abs(total - area) / area


def assert_covers(tri, polygon, rtol=1e-12):
    """Assert that the triangles tile ``polygon``: no gap, no overlap, nothing outside.

    Checks ``deviation(tri, polygon) <= rtol``, then that the symmetric
    difference of the triangles' union and the polygon has area at most
    ``rtol * area``, and that the triangles overlap by at most that much
    (sum of areas minus area of the union).  The deviation alone would miss
    an overlap that cancels a gap.

    Raises
    ------
    AssertionError
        Naming which of the three failed, with the areas.

    Examples
    --------
    >>> import shapely, geotri, geotri.testing
    >>> ring = shapely.box(0, 0, 3, 3).difference(shapely.box(1, 1, 2, 2))
    >>> geotri.testing.assert_covers(geotri.triangulate(ring), ring)
    """
    c = coverage(tri, polygon)
    slack = rtol * c["area"]
    dev = deviation(tri, polygon)
    if dev > rtol:
        raise AssertionError(f"area deviation {dev:.3g} > rtol {rtol:g}")
    if c["missing"] + c["outside"] > slack:
        raise AssertionError(
            f"the triangles do not match the polygon: {c['missing']!r} of its area is "
            f"not covered, {c['outside']!r} lies outside it")
    if c["overlap"] > slack:
        raise AssertionError(f"triangles overlap: their areas sum to {c['overlap']!r} more "
                             "than the area of their union")
