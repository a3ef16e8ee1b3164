"""Constrained Delaunay triangulation of geometries: holes, crossings, regions.

``triangulate`` takes shapely geometries (or Triangle's vertices + segments
form), merges and snaps vertices, builds the constrained Delaunay
triangulation (CDT) of the convex hull with every input segment present
(crossings split, overlaps shared), then cuts out the domain:

1. the CDT's triangles fall into connected components separated by
   constrained edges;
2. each component is classified once, at a representative point (the
   centroid of its largest triangle), by the even-odd rule against the
   ring segments of each candidate polygon (STRtree on polygon bounds);
3. components outside the domain, or holding a hole seed, are removed;
   the rest is compacted into a :class:`~geotri.Triangulation`.
"""
import math
import warnings

import numpy as np
import shapely

from . import _pslg
from ._cdt import constrained_mesh, distinct_delaunay
from ._kernels import deferred
from ._memory import lean_pages
from ._progress import scaled as _scaled
from ._validate import COORD_MAX, COORD_MIN
from .delaunay import DegenerateInputWarning
from .errors import GeotriError, GeotriWarning, InputError
from .refine import refine
from .triangulation import Triangulation

parity = deferred("parity")
whole = deferred("cdt_whole")

__all__ = ["triangulate", "triangulate_each"]

EXTERIOR_MODES = ("auto", "keep", "remove")
FEW_PARTS = 8          # polygon parts up to which no STRtree is built for the classification
NO_ROWS = np.zeros(0, np.int64)
NO_SEEDS = np.zeros((0, 2))
ONE_RING = np.zeros(1, np.int64)   # the part of each ring of a polygon without holes


def triangulate(source, segments=None, *, holes=None, exterior="auto", tolerance=0.0,
                min_angle=None, max_area=None, max_steiner=None, conforming=False,
                progress=None):
    """Constrained Delaunay triangulation of polygons, lines and points.

    Parameters
    ----------
    source : shapely geometry, sequence of geometries, or array (n, 2) / (n, 3)
        Polygons, MultiPolygons, LineStrings, MultiLineStrings, LinearRings,
        Points, MultiPoints and GeometryCollections of them.  Or the
        vertices of a planar straight-line graph, with ``segments`` (the
        form of Shewchuk's Triangle); a third column is carried as ``z``.
    segments : array (k, 2) of int, optional
        With vertex-array ``source``: pairs of row indices to join by a
        constraint.  Crossing, overlapping and duplicate segments are
        allowed.
    holes : array (h, 2), optional
        Hole seed points: the region around each seed bounded by
        constraints is removed (Triangle's semantics); a seed exactly on a
        constraint removes the regions on all its sides; a seed outside the
        convex hull does nothing.
    exterior : {"auto", "keep", "remove"}
        What happens outside the polygons.  ``"auto"``: with polygons in the
        input, keep only what lies inside some polygon (polygon holes are
        removed); with only lines and points, keep the whole convex hull.
        ``"keep"``: keep the convex hull (``region`` still tells which
        triangles lie in which polygon; polygon holes then stay as region
        -1 unless seeded).  ``"remove"``: as ``"auto"`` with polygons;
        without polygons, remove every triangle reachable from the convex
        hull without crossing a constraint (Triangle's behaviour).
    tolerance : float, default 0
        Vertices closer than this (Euclidean) are snapped together: greedy,
        in input order, each vertex joins the nearest earlier cluster centre
        within ``tolerance`` or starts a new cluster.  Exact duplicates
        are always merged.
    min_angle, max_area, max_steiner, conforming : optional
        Refine the result into a quality mesh with :func:`geotri.refine`
        (see there); without them the CDT has no Steiner points except at
        crossings.
    progress : callable(fraction, message), optional
        Called between bounded steps of the constraint insertion (and of
        the refinement).

    Returns
    -------
    Triangulation
        With ``segments`` (the constraint edges), ``constrained``,
        ``region`` (per triangle: the index of the first input geometry
        containing it, -1 if none), ``source_index`` (per vertex: its input
        row, -1 for a vertex created where segments cross) and
        ``vertex_of_input`` (per input row: its output vertex, -1 if it was
        removed with the exterior or a hole).

    Raises
    ------
    InputError
        Non-finite coordinates or coordinates outside the exact range
        (nonzero magnitudes from 2**-200 to 2**200), wrong shapes, segment
        indices out of range, an unknown ``exterior``, a negative tolerance;
        the message names the feature or row.
    GeotriError
        If crossings cannot be resolved (snap the input with ``tolerance``).

    Warns
    -----
    GeotriWarning
        Empty geometries skipped (naming the feature), self-intersecting
        rings (the even-odd rule decides), zero-length segments dropped
        (naming the segment rows, or the features whose whole line or ring
        has zero length; a repeated vertex inside a line or ring is dropped
        silently).
    DegenerateInputWarning
        Fewer than three distinct vertices, or all collinear: no triangles.

    Notes
    -----
    *Input rows.*  For geometry input the rows are the coordinates of all
    geometries concatenated in order, as ``shapely.get_coordinates(source)``
    lists them (closing coordinates of rings included; they map to the same
    vertex as the ring's first coordinate).

    *Inside.*  Each polygon part is read with the even-odd rule over all its
    rings, so a self-intersecting (bow-tie) ring still has an inside.
    Where polygons overlap, ``region`` names the first of them (lowest
    input index).  A LinearRing on its own is a closed line, not a polygon.

    *z.*  A merged or snapped vertex keeps the z of its first row.  A vertex
    created at a crossing gets z interpolated linearly along the crossing
    segment that comes first in the input.  Geometries without z have NaN z
    when others have it.

    *Rounding.*  Crossing points are rounded to float64, so a created vertex
    can lie off each of its segments by a few ulps; everything else is
    exact (exact predicates, no tolerance unless asked).

    Examples
    --------
    A square with a square hole: 8 vertices, 1 hole, so 8 + 2 - 2 = 8
    triangles.

    >>> import shapely, geotri
    >>> square = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)],
    ...                          holes=[[(1, 1), (1, 3), (3, 3), (3, 1)]])
    >>> tri = geotri.triangulate(square).validate()
    >>> len(tri), sorted(set(tri.region.tolist()))
    (8, [0])

    Two crossing segments (Triangle's PSLG form) get a shared vertex:

    >>> tri = geotri.triangulate([[0, 0], [2, 2], [0, 2], [2, 0]], [[0, 1], [2, 3]])
    >>> tri.points[tri.source_index < 0].tolist()
    [[1.0, 1.0]]
    >>> len(tri.segments)
    4
    """
    with lean_pages():
        exterior, tolerance = _check_options(exterior, tolerance)
        out = None
        if tolerance == 0 and progress is None:
            out = _in_one_call(source, segments, holes, exterior)
        refined = min_angle is not None or max_area is not None or conforming
        if out is None:
            pslg = _pslg.from_input(source, segments)
            out = _constrained(pslg, _pslg.as_seeds(holes), exterior, tolerance,
                               _scaled(progress, 0.0, 0.5 if refined else 1.0))
        if not refined:
            return out
        return refine(out, min_angle=min_angle, max_area=max_area, max_steiner=max_steiner,
                      conforming=conforming, progress=_scaled(progress, 0.5, 1.0))


def triangulate_each(geometries, *, holes=None, exterior="auto", tolerance=0.0,
                     min_angle=None, max_area=None, max_steiner=None, conforming=False,
                     progress=None):
    """Triangulate each geometry on its own: ``[triangulate(g, ...) for g in geometries]``.

    The same results, in one call: Polygons and MultiPolygons of a few parts
    go to one compiled call each; the other geometries are read, checked and
    cut into rings in one pass for all of them, then each gets its own
    constrained triangulation (and refinement).

    Parameters
    ----------
    geometries : sequence of shapely geometries (None allowed)
        Each is triangulated alone, as :func:`triangulate` would.
    holes, exterior, tolerance, min_angle, max_area, max_steiner, conforming
        As in :func:`triangulate`, applied to each geometry (``region`` 0 is
        the geometry itself, so ``max_area={0: a}`` bounds every one).
    progress : callable(fraction, message), optional
        Called after each geometry, and within each between the bounded
        steps of :func:`triangulate` (its fractions scaled into the
        geometry's share).

    Returns
    -------
    list of Triangulation
        One per input geometry, in order, each as ``triangulate(g, ...)``
        returns it: ``region`` 0 inside the geometry, ``source_index`` rows
        of that geometry's coordinates.  A missing or empty geometry gives
        a triangulation with no triangles (and a warning), not refined.

    Raises
    ------
    InputError, GeotriError
        As :func:`triangulate`, naming the geometry by its index in
        ``geometries`` ("feature i"); also where ``geometries`` holds
        something that is not a geometry, or ``max_area`` names a region
        that a geometry without polygons does not have.

    Examples
    --------
    >>> import shapely, geotri
    >>> squares = [shapely.box(0, 0, 1, 1), None, shapely.box(5, 0, 7, 1)]
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")      # feature 1 is missing
    ...     tris = geotri.triangulate_each(squares)
    >>> [len(t.validate()) for t in tris]
    [2, 0, 2]
    >>> tris[2].points.min(axis=0).tolist(), tris[2].region.tolist()
    ([5.0, 0.0], [0, 0])
    """
    exterior, tolerance = _check_options(exterior, tolerance)
    seeds = _pslg.as_seeds(holes)
    refined = min_angle is not None or max_area is not None or conforming
    work = _Work(progress, 2 if refined else 1)
    quick = _each_in_one_call(geometries, seeds, exterior, work) if tolerance == 0 else None
    done = None if quick is None else np.array([t is not None for t in quick], bool)
    pieces = _pslg.from_each(geometries, done)
    work.expect(len(pieces))
    out = []
    for i, pslg in enumerate(pieces):
        try:
            tri = None if quick is None else quick[i]
            if tri is None and tolerance == 0:
                tri = _pslg_in_one_call(pslg, seeds, exterior)
            if tri is None:
                tri = _constrained(pslg, seeds, exterior, tolerance, work.within())
            if pslg is not None:       # features numbered in the whole list
                np.subtract(tri.region, i, out=tri.region, where=tri.region >= 0)
                work.triangulated()
            if refined:
                if len(tri):
                    tri = refine(tri, min_angle=min_angle, max_area=max_area,
                                 max_steiner=max_steiner, conforming=conforming,
                                 progress=work.within())
                work.refined()
        except GeotriError as error:
            raise type(error)(f"feature {i}: {error}") from error
        out.append(tri)
    return out


class _Work:
    """The progress of ``triangulate_each``: per geometry one unit of work for
    its CDT (and one for its refinement), counted as they are done (the
    geometries of one kernel call each go first), so that the fraction only
    grows."""

    def __init__(self, progress, steps):
        self.progress, self.steps = progress, steps
        self.units = self.cdts = self.refinements = 0
        self.total = self.n = 1

    def expect(self, n_geometries):
        self.n = n_geometries
        self.total = max(n_geometries * self.steps, 1)

    def triangulated(self):
        self.cdts += 1
        self._advance(f"triangulated {self.cdts} of {self.n}")

    def refined(self):
        self.refinements += 1
        self._advance(f"refined {self.refinements} of {self.n}")

    def _advance(self, message):
        self.units += 1
        if self.progress is not None:
            self.progress(self.units / self.total, message)

    def within(self):
        """``progress`` for the steps of the next unit (None without progress)."""
        if self.progress is None:
            return None
        start = self.units
        return _scaled(self.progress, start / self.total, (start + 1) / self.total)


# --- small, clean input: one kernel call ----------------------------------------

def _in_one_call(source, segments, holes, exterior, feature=0):
    """``triangulate`` of plain arrays or one Polygon by ``cdt_whole``, or None
    where the general driver must do it (see there): the door's numpy and
    shapely steps and a dozen kernel calls cost more than the work itself on
    the small polygons of a layer.  Anything unusual (other types, shapes
    or dtypes, z in arrays, problems the kernel finds) goes the general way,
    which gives the same triangulation or the error or warning.  Warnings
    name the geometry ``feature``."""
    seeds = _plain_seeds(holes)
    if seeds is None:
        return None
    if segments is not None:
        xy, seg = _plain_arrays(source, segments)
        if xy is None:
            return None
        done = whole.triangulate_rows(xy, seg, NO_ROWS, NO_ROWS, seeds, exterior == "keep",
                                      exterior == "remove", COORD_MIN, COORD_MAX)
        return _whole_result(len(xy), done, None, NO_ROWS, (), seeds, exterior)
    rows = _polygon_rows(source)
    if rows is None:
        return None
    xy, z, ring_of_row, part_of_ring, parts = rows
    done = whole.triangulate_polygon(xy, ring_of_row, part_of_ring, seeds, exterior == "keep",
                                     COORD_MIN, COORD_MAX)
    return _whole_result(len(xy), done, z, np.zeros(len(parts), np.int64), parts, seeds,
                         exterior, feature)


def _each_in_one_call(geometries, seeds, exterior, work):
    """``_in_one_call`` of each geometry (None where it declined), or None if
    ``geometries`` is not a list, tuple or array of objects; ``work`` is
    told of each one done."""
    if not (isinstance(geometries, (list, tuple))
            or isinstance(geometries, np.ndarray) and geometries.dtype == object):
        return None
    work.expect(len(geometries))
    out = []
    for i, g in enumerate(geometries):
        out.append(_in_one_call(g, None, seeds, exterior, feature=i))
        if out[-1] is not None:
            work.triangulated()
    return out


def _pslg_in_one_call(pslg, seeds, exterior):
    """As ``_in_one_call`` for one geometry of ``triangulate_each``."""
    if len(pslg.xy) > whole.MAX_ROWS or len(pslg.part_feature) > FEW_PARTS:
        return None
    done = whole.triangulate_rows(pslg.xy, pslg.segments, pslg.segment_part,
                                  pslg.part_feature, seeds, exterior == "keep",
                                  exterior == "remove", COORD_MIN, COORD_MAX)
    return _whole_result(len(pslg.xy), done, pslg.z, pslg.part_feature, pslg, seeds, exterior)


def _whole_result(n_rows, done, z_rows, part_feature, polygons, seeds, exterior, feature=0):
    """The Triangulation of ``cdt_whole``'s results, as ``_assemble`` makes
    it; None unless the kernel is done.  ``part_feature``: the feature of
    each polygon part; ``polygons``: the parts, for a warning naming ``feature``."""
    if done[0] != whole.DONE:
        return None
    out, mesh = whole.unpack(n_rows, *done[1:])
    points, tri, half, constraint, region, source, vertex_of_input, suspects = out
    (mesh_points, seg, seg_part, vseg, vertex_of_row, new_id, first_row, created_from, snap,
     m_uncut) = mesh
    rings = (seg, seg_part, part_feature)
    if len(suspects):
        _warn_suspects(polygons, rings, suspects, feature)
    z = None
    if z_rows is not None:
        z = _z(z_rows, mesh_points, created_from, vseg, first_row)[new_id >= 0]
    result = Triangulation(points, tri, half, z=z, source_index=source,
                           vertex_of_input=vertex_of_input, fixed=constraint >= 0,
                           region=region, clipped=len(tri) < 3 * m_uncut,
                           edge_segment=constraint)
    return _InputChecks(mesh_points, vseg, new_id, rings, len(first_row), vertex_of_row, seeds,
                        exterior).attach(result, snap)


def _warn_suspects(polygons, rings, suspects, feature):
    """The self-intersection warning of ``_constrained``, for ``_in_one_call``."""
    if isinstance(polygons, _pslg.Pslg):
        pslg = polygons
    else:
        k = len(rings[0])
        pslg = _pslg.Pslg(None, None, rings[0], np.zeros(k, np.int64), rings[1],
                          rings[2] + feature, np.ones(k, bool), np.array(polygons, dtype=object))
    _pslg.warn_self_intersections(pslg, suspects, stacklevel=6)   # at triangulate's caller


def _plain_seeds(holes):
    """Hole seeds as the kernel takes them; None: let the general door read them."""
    if holes is None:
        return NO_SEEDS
    if (type(holes) is np.ndarray and holes.dtype == np.float64 and holes.ndim == 2
            and holes.shape[1] == 2):
        return np.ascontiguousarray(holes)
    return None


def _plain_arrays(vertices, segments):
    """(n, 2) float64 vertices and (k, 2) integer segments, as the kernel takes
    them, or (None, None)."""
    if not (type(vertices) is np.ndarray and vertices.dtype == np.float64
            and vertices.ndim == 2 and vertices.shape[1] == 2
            and len(vertices) <= whole.MAX_ROWS):
        return None, None
    if not (type(segments) is np.ndarray and segments.dtype.kind in "iu"
            and segments.ndim == 2 and segments.shape[1] == 2):
        return None, None
    if segments.dtype.kind == "u" and segments.size and segments.max() > len(vertices):
        return None, None       # (would wrap round as int64)
    return (np.ascontiguousarray(vertices),
            np.ascontiguousarray(segments, dtype=np.int64))


def _polygon_rows(geometry):
    """The rows of one Polygon or MultiPolygon of at most ``FEW_PARTS`` parts (as
    ``_pslg`` numbers them), their z, the ring of each row, the part of each
    ring and the parts; None for anything else."""
    if type(geometry) is shapely.Polygon:
        if geometry.is_empty:
            return None
        parts = (geometry,)
        if len(geometry.interiors) == 0:     # most often: no ring objects needed
            return _rows_of(geometry, None, ONE_RING, parts)
    elif type(geometry) is shapely.MultiPolygon and len(geometry.geoms) <= FEW_PARTS:
        parts = tuple(geometry.geoms)
    else:
        return None
    rings, part_of_ring = [], []
    for i, part in enumerate(parts):
        if part.is_empty:
            return None
        rings += [part.exterior, *part.interiors]
        part_of_ring += [i] * (len(rings) - len(part_of_ring))
    return _rows_of(geometry, np.array(rings, dtype=object), np.array(part_of_ring, np.int64),
                    parts)


def _rows_of(geometry, rings, part_of_ring, parts):
    """``_polygon_rows`` from the rings (None: ``geometry`` is one ring)."""
    has_z = geometry.has_z
    if rings is None:
        coords = shapely.get_coordinates(geometry, include_z=has_z)
        ring_of_row = np.zeros(len(coords), np.int64)
    else:
        coords, ring_of_row = shapely.get_coordinates(rings, include_z=has_z, return_index=True)
    if len(coords) > whole.MAX_ROWS:
        return None
    z = None
    if has_z:
        coords, z = np.ascontiguousarray(coords[:, :2]), np.ascontiguousarray(coords[:, 2])
    return coords, z, ring_of_row, part_of_ring, parts


def _check_options(exterior, tolerance):
    if exterior not in EXTERIOR_MODES:
        raise InputError(f"exterior: expected one of {EXTERIOR_MODES}, got {exterior!r}")
    return exterior, _as_tolerance(tolerance)


def _constrained(pslg, seeds, exterior, tolerance, progress):
    """The constrained triangulation of a PSLG, cut to its domain (no refinement)."""
    vertex_of_row, first_row, dt = distinct_delaunay(pslg.xy, tolerance, len(pslg.segments),
                                                    _scaled(progress, 0.0, 0.5))
    xy = pslg.xy if len(first_row) == len(pslg.xy) else pslg.xy[first_row]
    seg, seg_row = _vertex_segments(pslg, vertex_of_row)
    if dt is None:
        _pslg.warn_self_intersections(pslg, stacklevel=4)
        return _empty(pslg, xy, first_row, vertex_of_row)
    try:
        mesh = constrained_mesh(xy, seg, np.arange(len(seg), dtype=np.int64), dt,
                                progress=_scaled(progress, 0.5, 1.0))
    except GeotriError:
        _pslg.warn_self_intersections(pslg, stacklevel=4)
        raise
    _pslg.warn_self_intersections(pslg, _suspect_parts(mesh, pslg, seg, seg_row),
                                  stacklevel=4)
    keep, region = _classify(mesh, pslg, xy, vertex_of_row, seeds, exterior)
    out = _assemble(mesh, pslg, xy, seg, first_row, vertex_of_row, keep, region, seeds,
                    exterior)
    if len(seg_row) < len(pslg.segments):          # zero-length pieces were dropped
        named = out.edge_segment >= 0
        out.edge_segment[named] = seg_row[out.edge_segment[named]]
    return out


def _as_tolerance(tolerance):
    try:
        tol = float(tolerance)
    except (TypeError, ValueError):
        raise InputError(f"tolerance: expected a number, got {tolerance!r}") from None
    if not math.isfinite(tol) or tol < 0:
        raise InputError(f"tolerance: expected a finite number >= 0, got {tolerance!r}")
    return tol


def _vertex_segments(pslg, vertex_of_row):
    """Segments in vertex indices, and their input rows; zero-length ones dropped.

    Zero-length segments (both ends the same vertex: the same row, equal
    coordinates or snapped together) are routine in real data and carry no
    constraint.  Dropping them warns once, naming the segment rows (array
    input) or the features whose line or ring has nothing but zero-length
    pieces (geometry input: a repeated vertex inside a line is dropped
    silently, its line keeps its shape).
    """
    seg = vertex_of_row[pslg.segments] if len(pslg.segments) else np.zeros((0, 2), np.int64)
    zero = seg[:, 0] == seg[:, 1]
    if not zero.any():
        return np.ascontiguousarray(seg, dtype=np.int64), np.arange(len(seg))
    _warn_zero_length(pslg, zero)
    return np.ascontiguousarray(seg[~zero], dtype=np.int64), np.flatnonzero(~zero)


def _warn_zero_length(pslg, zero):
    """One warning for the zero-length segments that remove a whole constraint."""
    if not pslg.from_rings.any():
        rows = np.flatnonzero(zero)
        warnings.warn(f"triangulate: dropped {rows.size} zero-length segment(s) (segments "
                      f"row {_pslg._list(rows)}: both ends are the same point)",
                      GeotriWarning, stacklevel=5)
        return
    # Pieces of one line or ring follow each other, end row to start row.
    rows = pslg.segments
    leaf = np.concatenate([[0], np.cumsum(rows[1:, 0] != rows[:-1, 1])])
    pieces = np.bincount(leaf)
    gone = np.bincount(leaf, weights=zero) == pieces
    if gone.any():
        first = np.searchsorted(leaf, np.flatnonzero(gone))
        feats = np.unique(pslg.segment_feature[first])
        warnings.warn(f"triangulate: dropped {int(gone.sum())} line(s) or ring(s) of zero "
                      f"length (feature {_pslg._list(feats)}: all their points are the "
                      "same point)", GeotriWarning, stacklevel=5)


def _suspect_parts(mesh, pslg, seg, seg_row):
    """Polygon parts whose rings may cross or touch themselves or each other
    (what the CDT shows: ``parity.suspect_parts``); GEOS decides on these."""
    n_parts = len(pslg.part_feature)
    if n_parts == 0:
        return np.zeros(0, np.int64)
    return parity.suspect_parts(mesh.triangles, mesh.halfedges, mesh.edge_constraint, seg,
                                pslg.segment_part[seg_row], n_parts,
                                len(mesh.points) - len(mesh.created_from), len(mesh.points))


def _empty(pslg, xy, first_row, vertex_of_row):
    warnings.warn("triangulate: no triangles: fewer than 3 distinct vertices or all "
                  "collinear", DegenerateInputWarning, stacklevel=4)
    z = None if pslg.z is None else pslg.z[first_row]
    return Triangulation(xy, np.zeros(0, np.int64), np.zeros(0, np.int64), z=z,
                         source_index=first_row, vertex_of_input=vertex_of_row)


# --- regions ------------------------------------------------------------------

def _classify(mesh, pslg, xy, vertex_of_row, seeds, exterior):
    """Per triangle: whether it is kept, and its region (None: -1 everywhere)."""
    if len(pslg.part_feature) == 0:
        return _kept_without_polygons(mesh, seeds, exterior), None
    comp, region = _component_regions(mesh, pslg, vertex_of_row)
    count = len(region)
    keep = np.ones(count, bool) if exterior == "keep" else region >= 0
    if len(seeds):
        keep[comp[_triangles_at(mesh, seeds)]] = False
    return keep[comp], region[comp]


def _kept_without_polygons(mesh, seeds, exterior):
    """Per triangle, whether it is kept when no polygon decides: the regions
    of the hole seeds go, and with ``"remove"`` those open to the hull.
    A flood over the removed triangles only (no component labels)."""
    start = _triangles_at(mesh, seeds) if len(seeds) else np.zeros(0, np.int64)
    if exterior != "remove" and len(start) == 0:
        return np.ones(len(mesh.triangles) // 3, bool)
    return parity.flood_removed(mesh.halfedges, mesh.edge_constraint, start,
                                exterior == "remove")


def _triangles_at(mesh, seeds):
    """Every triangle containing a seed (closed: a seed on an edge hits both sides)."""
    x, y = _xy(mesh.points)
    sx, sy = _xy(seeds)
    hit = parity.triangles_at(x, y, mesh.triangles, mesh.halfedges, sx, sy)
    return np.flatnonzero(hit)


def _xy(points):
    return np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])


def _component_regions(mesh, pslg, vertex_of_row):
    """The components of the mesh (separated by constraints), and for each the
    first input polygon containing it (-1: none)."""
    x, y = _xy(mesh.points)
    tri = mesh.triangles
    if len(pslg.part_feature) <= FEW_PARTS:
        # Every point is tested against every part, which is cheaper than
        # building and querying a tree; all in one kernel call.
        return parity.classify_few_parts(x, y, tri, mesh.halfedges, mesh.edge_constraint,
                                         pslg.segments, pslg.segment_part, pslg.part_feature,
                                         vertex_of_row)
    comp, count = parity.label_components(mesh.halfedges, mesh.edge_constraint >= 0)
    rings = _Rings(pslg, x, y, vertex_of_row)
    rep = parity.largest_triangles(x, y, tri, comp, count)
    corners = tri.reshape(-1, 3)[rep]
    region = np.full(count, -1, np.int64)
    todo = np.arange(count)
    # Try a second and third interior point where the first lies on a ring.
    for weights in parity.REPRESENTATIVE_WEIGHTS:
        w = np.asarray(weights)
        px = x[corners[todo]] @ w
        py = y[corners[todo]] @ w
        found, unsure = _first_containing(px, py, rings)
        region[todo] = found
        todo = todo[unsure]
        if todo.size == 0:
            break
    # A component reaching an unconstrained hull edge touches the unbounded
    # face without crossing a ring: outside every polygon, whatever rounding
    # did to its representative point (a sliver at a nearly flat vertex).
    region[parity.open_hull_components(mesh.halfedges, mesh.edge_constraint, comp, count)] = -1
    return comp, region


class _Rings:
    """Ring segments grouped by polygon part (snapped coordinates), and a tree of
    the parts' bounds (for many parts: see ``_component_regions``).

    ``x, y`` are the vertices' coordinates, ``vertex_of_row`` each input
    row's vertex.
    """

    def __init__(self, pslg, x, y, vertex_of_row):
        self.feature = pslg.part_feature
        self.start, self.x1, self.y1, self.x2, self.y2 = parity.ring_segments(
            pslg.segments, pslg.segment_part, len(self.feature), x, y, vertex_of_row)
        self.tree = self._bounds_tree(np.stack([self.x1, self.y1], axis=1),
                                      np.stack([self.x2, self.y2], axis=1))

    def _bounds_tree(self, a, b):
        """An STRtree of the parts' bounding boxes (segments ``a`` -> ``b``)."""
        n_parts, n_rows = len(self.feature), len(a)
        if n_rows == 0:
            lo, hi = np.full((n_parts, 2), np.inf), np.full((n_parts, 2), -np.inf)
        else:
            nonempty = (self.start[1:] > self.start[:-1])[:, None]
            starts = np.minimum(self.start[:-1], n_rows - 1)
            lo = np.where(nonempty, np.minimum.reduceat(np.minimum(a, b), starts), np.inf)
            hi = np.where(nonempty, np.maximum.reduceat(np.maximum(a, b), starts), -np.inf)
        return shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))

    def candidates(self, px, py):
        """(point, part) pairs to test: the parts whose bounds hold the point."""
        pairs = self.tree.query(shapely.points(px, py))
        return pairs[0].astype(np.int64), pairs[1].astype(np.int64)


def _first_containing(px, py, rings):
    """First feature containing each point; and which points lay on a ring."""
    point, part = rings.candidates(px, py)
    inside = parity.crossing_parity(px, py, point, part, rings.start,
                                    rings.x1, rings.y1, rings.x2, rings.y2)
    found = np.full(len(px), np.iinfo(np.int64).max, np.int64)
    hit = inside == 1
    np.minimum.at(found, point[hit], rings.feature[part[hit]])
    found[found == np.iinfo(np.int64).max] = -1
    unsure = np.zeros(len(px), bool)
    unsure[point[inside < 0]] = True
    return found, unsure


# --- output ---------------------------------------------------------------

def _assemble(mesh, pslg, xy, seg, first_row, vertex_of_row, keep, region, seeds, exterior):
    """Cut to the kept triangles, drop unused vertices, carry identities."""
    tri, half, constraint, new_id = parity.cut_mesh(mesh.triangles, mesh.halfedges,
                                                    mesh.edge_constraint, keep,
                                                    len(mesh.points))
    points, source, vertex_of_input = parity.kept_vertices(mesh.points, first_row, new_id,
                                                           vertex_of_row)
    z = None if pslg.z is None else _z(pslg.z, mesh.points, mesh.created_from, seg, first_row)
    out = Triangulation(
        points, tri, half,
        z=None if z is None else np.compress(new_id >= 0, z),
        source_index=source,
        vertex_of_input=vertex_of_input,
        fixed=constraint >= 0,
        region=np.full(len(tri) // 3, -1, np.int64) if region is None else region[keep],
        clipped=len(tri) < len(mesh.triangles),
        edge_segment=constraint,
    )
    rings = (pslg.segments, pslg.segment_part, pslg.part_feature)
    return _InputChecks(mesh.points, seg, new_id, rings, len(xy), vertex_of_row, seeds,
                        exterior).attach(out, mesh.snap)


def _z(z_rows, points, created_from, seg, first_row):
    """z of original vertices (first row) and of created ones (interpolated)."""
    n = len(first_row)
    z = np.concatenate([z_rows[first_row], np.full(len(points) - n, np.nan)])
    if len(points) > n:
        first = created_from.min(axis=1)
        a, b = seg[first, 0], seg[first, 1]
        p, pa, pb = points[n:], points[a], points[b]
        unit = np.abs(pb - pa).max(axis=1, keepdims=True)   # no underflow
        d = (pb - pa) / unit
        t = ((p - pa) / unit * d).sum(axis=1) / (d * d).sum(axis=1)
        z[n:] = z[a] + np.clip(t, 0, 1) * (z[b] - z[a])
    return z


class _InputChecks:
    """What ``validate`` checks a result against, computed when first asked
    (most results are never validated).

    ``points``: the uncut CDT's vertices, the first ``len(first_row)`` of
    them the input's; ``seg``: the segments in those vertices; ``new_id``:
    each vertex's number in the result (-1: cut away); ``rings``: the input
    rows' segments, the polygon part of each and the parts' features.  One
    object rather than closures: results kept by the thousand
    (``triangulate_each``) made the garbage collector a quarter of the run.
    """
    __slots__ = ("points", "seg", "new_id", "rings", "n", "vertex_of_row", "seeds",
                 "exterior")

    def __init__(self, points, seg, new_id, rings, n, vertex_of_row, seeds, exterior):
        self.points, self.seg, self.new_id, self.rings = points, seg, new_id, rings
        self.n, self.vertex_of_row, self.seeds, self.exterior = n, vertex_of_row, seeds, exterior

    def attach(self, tri, snap):
        tri._set_lazy_checks(self.segments, self.seeds, self.domain, snap=snap)
        return tri

    def segments(self):
        """The input segments' end coordinates and their vertices in the result."""
        return self.points[self.seg], self.new_id[self.seg]

    def domain(self):
        """The expected domain (shapely), independent of the triangulation:
        the union of the polygons (rebuilt by the even-odd rule, see
        ``_snapped_parts``), or the faces enclosed by the constraint lines
        (``polygonize``), or the convex hull; minus the faces holding a hole seed.
        """
        xy, seg, seeds = self.points[:self.n], self.seg, self.seeds
        has_polygons = len(self.rings[2]) > 0
        lines = shapely.linestrings(xy[seg]) if len(seg) else np.empty(0, object)
        hull = shapely.convex_hull(shapely.multipoints(xy))
        if self.exterior == "keep" or not (has_polygons or self.exterior == "remove"):
            domain = hull
        elif has_polygons:
            domain = union_tree(_snapped_parts(self.rings, xy[self.vertex_of_row]))
        else:
            domain = union_tree(_faces(lines))
        if len(seeds):
            domain = shapely.difference(domain, _seed_regions(lines, seeds, hull))
        return domain


def _snapped_parts(rings, xy_of_row):
    """The input polygon parts rebuilt from merged/snapped vertex coordinates;
    ``rings``: the row pairs, the polygon part of each, the parts' features."""
    segments, segment_part, part_feature = rings
    parts = []
    for p in range(len(part_feature)):
        rows = segments[segment_part == p]
        parts.append(_even_odd_polygon(xy_of_row, rows))
    return np.array(parts, dtype=object)


def _even_odd_polygon(xy, rows):
    """Polygon of ring segments by the even-odd rule (symmetric difference of rings)."""
    breaks = np.flatnonzero(rows[1:, 0] != rows[:-1, 1]) + 1
    return _xor_all([_even_odd_ring(xy[np.append(ring[:, 0], ring[-1, 1])])
                     for ring in np.split(rows, breaks)])


def _even_odd_ring(coords):
    """The even-odd inside of one closed ring of coordinates.

    A simple ring is its polygon.  Otherwise: a point is inside a closed
    ring iff it lies in an odd number of the fan triangles (p0, p_i,
    p_i+1) (the parity of the winding number), so the inside is the
    symmetric difference of the fan triangles.
    """
    c = coords[:-1] if len(coords) > 1 and (coords[0] == coords[-1]).all() else coords
    if len(np.unique(c, axis=0)) < 3:
        return shapely.Polygon()
    ring = shapely.linearrings(c)
    if shapely.is_simple(ring):
        return shapely.polygons(ring)
    apex = np.repeat(c[:1], len(c) - 2, axis=0)
    fan = shapely.polygons(np.stack([apex, c[1:-1], c[2:], apex], axis=1))
    return _xor_all(fan[shapely.area(fan) > 0])


def union_tree(shapes):
    """Union of many shapes by pairwise ``shapely.union`` in a balanced tree.

    One shape is returned as it is: GEOS (3.14.1) re-nodes even a single
    input and, for some self-touching even-odd results, loses area (46.8
    instead of 64.8 in tests/test_constrained.py's
    ``test_union_of_self_touching_pieces``).
    """
    shapes = np.asarray(list(shapes), dtype=object)
    if len(shapes) == 0:
        return shapely.Polygon()
    while len(shapes) > 1:
        half = len(shapes) // 2
        merged = shapely.union(shapes[:half], shapes[half:2 * half])
        shapes = np.concatenate([merged, shapes[2 * half:]])
    return shapes[0]


def _xor_all(shapes):
    """Symmetric difference of many shapes, pairwise in a balanced tree."""
    shapes = list(shapes)
    while len(shapes) > 1:
        paired = [shapely.symmetric_difference(a, b) for a, b in zip(shapes[::2], shapes[1::2])]
        shapes = paired + shapes[len(paired) * 2:]
    return shapes[0] if shapes else shapely.Polygon()


def _faces(lines):
    noded = shapely.union_all(lines)
    return shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))


def _seed_regions(lines, seeds, hull):
    """The region bounded by constraints around each seed (the faces of the lines)."""
    faces = _faces(lines) if len(lines) else np.empty(0, object)
    outside = shapely.difference(hull, union_tree(faces)) if len(faces) else hull
    pieces = []
    for sx, sy in seeds:
        point = shapely.Point(sx, sy)
        holder = [f for f in faces if shapely.intersects(f, point)]
        if holder:
            pieces.extend(holder)
        elif shapely.intersects(outside, point):
            pieces.append(outside)
    return union_tree(pieces)
