"""Surface information on a TIN, and cut and fill between two TINs.

Everything here is exact for the piecewise-linear surfaces (up to the
rounding of the points where lines cross): nothing samples a grid.

* :func:`drape` cuts lines wherever they cross a TIN edge or pass through a
  TIN vertex (``geotri._kernels.surface.drape_lines``) and gives every
  point the surface's z, so the 3-D line lies on the surface.
* :func:`profile` is the draped line as distance and z (or z at a fixed
  step); :func:`surface_info` sums draped lines (z range, mean, 3-D
  length, slope) and integrates over polygons (3-D area, volume above and
  below a level).
* :func:`cut_fill` overlays two TINs: a constrained triangulation of both
  edge sets (and of the polygon's rings), whose every triangle lies within
  one triangle of each TIN.  On such a piece both surfaces are planes, so
  their difference ``d = after - before`` is linear: its positive and
  negative parts integrate in closed form (``geotri.tin._positive_volume``)
  and the piece splits at ``d = 0`` (or ``+-z_tolerance``) along a straight
  line into the fill, cut and unchanged parts.

All coordinates are in the TIN's CRS; reprojecting layers to it and back is
:mod:`geotri.io`'s job.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import shapely

from ._kernels import deferred
from .constrained import triangulate
from .errors import InputError

kernels = deferred("surface")

__all__ = ["drape", "profile", "surface_info", "cut_fill", "Profile", "SurfaceInfo",
           "CutFill"]

_POINTS = ("Point", "MultiPoint")
_LINES = ("LineString", "MultiLineString", "LinearRing")
_POLYGONS = ("Polygon", "MultiPolygon")
REPORT_EVERY = 64          # features done between progress reports


def _reported(n, progress, message):
    """``range(n)``, calling ``progress(fraction, message)`` before the
    first item, every ``REPORT_EVERY`` items and at the end: a cancel (an
    exception from ``progress``) stops the work within that many features."""
    if progress is None:
        yield from range(n)
        return
    for i in range(n):
        if i % REPORT_EVERY == 0:
            progress(i / n, message)
        yield i
    progress(1.0, message)


# --- draping ------------------------------------------------------------------

def _grid(tin):
    """The TIN's triangle grid (made once, by ``Tin.interpolate``)."""
    tin.interpolate(np.zeros(0), np.zeros(0))
    return tin._locator


def _draped_lines(tin, coords_list):
    """Drape polylines: per line, a list of (k, 4) arrays (x, y, z, segment row)."""
    lines = [np.asarray(c, dtype=np.float64)[:, :2] for c in coords_list]
    if not lines:
        return []
    g = _grid(tin)
    coords = np.ascontiguousarray(np.concatenate(lines))
    line_start = np.zeros(len(lines) + 1, np.int64)
    line_start[1:] = np.cumsum([len(c) for c in lines])
    out, part_start, part_line = kernels.drape_lines(g.xy, g.z, g.tri, g.start, g.items,
                                                     g.x0, g.y0, g.cell, g.nx, g.ny,
                                                     coords, line_start)
    parts = [[] for _ in lines]
    for p, line in enumerate(part_line.tolist()):
        rows = out[part_start[p]:part_start[p + 1]].copy()
        rows[:, 3] -= line_start[line]
        parts[line].append(rows)
    return parts


def drape(tin, geometries, *, progress=None):
    """3-D geometries that follow the TIN's surface exactly.

    Parameters
    ----------
    tin : geotri.tin.Tin
    geometries : shapely geometry or sequence of them
        Points, lines and polygons (and their Multi- forms) in the TIN's CRS;
        any z they have is replaced.
    progress : callable(fraction, message), optional
        Called every ``REPORT_EVERY`` features; an exception it raises
        (a cancel) stops the work and propagates.

    Returns
    -------
    ndarray of object
        One geometry (or None) per input.  Points get the surface z; a
        point off the TIN is dropped (None when nothing is left).  Lines
        get a vertex wherever they cross a TIN edge or pass through a TIN
        vertex, so every piece between two vertices lies in one triangle:
        the 3-D line lies on the surface.  Where a line leaves the TIN (its
        outline, a hole) it is cut, and comes back as a MultiLineString.
        Polygons are first clipped to the TIN's area; then each ring is
        draped as a line.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])   # z = x
    >>> drape(tin, [shapely.LineString([(0, 1), (2, 1)])])[0].wkt
    'LINESTRING Z (0 1 0, 1 1 1, 2 1 2)'
    """
    geoms = _geometry_array(geometries, "drape")
    out = np.empty(len(geoms), dtype=object)
    footprint = None
    for i in _reported(len(geoms), progress, "drape"):
        g = geoms[i]
        if g is None or g.is_empty:
            out[i] = None
            continue
        kind = g.geom_type
        if kind in _POINTS:
            out[i] = _draped_points(tin, g)
        elif kind in _LINES:
            out[i] = _as_lines([p for parts in _draped_lines(tin, _line_coords(g))
                                for p in parts])
        else:
            if footprint is None:
                footprint = _footprint(tin)
            out[i] = _draped_polygon(tin, g, footprint)
    return out


def _geometry_array(geometries, what):
    if isinstance(geometries, shapely.Geometry):
        geometries = [geometries]
    geoms = np.empty(len(geometries), dtype=object)
    geoms[:] = list(geometries)
    for i, g in enumerate(geoms):
        if g is not None and g.geom_type not in _POINTS + _LINES + _POLYGONS:
            raise InputError(f"{what}: geometry {i} is a {g.geom_type}; give points, lines "
                             "or polygons")
    return geoms


def _line_coords(g):
    return [np.asarray(part.coords) for part in shapely.get_parts(g)]


def _as_lines(parts):
    lines = [shapely.LineString(p[:, :3]) for p in parts]
    if not lines:
        return None
    return lines[0] if len(lines) == 1 else shapely.MultiLineString(lines)


def _draped_points(tin, g):
    xy = shapely.get_coordinates(g)
    z = tin.interpolate(xy[:, 0], xy[:, 1])
    keep = ~np.isnan(z)
    if not keep.any():
        return None
    xyz = np.column_stack([xy[keep], z[keep]])
    return shapely.Point(xyz[0]) if g.geom_type == "Point" else shapely.MultiPoint(xyz)


def _footprint(tin):
    """The TIN's area as one (multi)polygon."""
    rings = tin.points[tin.triangles]
    return shapely.coverage_union_all(shapely.polygons(rings))


def _draped_polygon(tin, g, footprint):
    if not footprint.contains(g):
        g = shapely.intersection(g, footprint)
        g = shapely.MultiPolygon([p for p in shapely.get_parts(g)
                                  if p.geom_type == "Polygon" and not p.is_empty])
    polygons = []
    for part in shapely.get_parts(g):
        rings = [part.exterior, *part.interiors]
        draped = _draped_lines(tin, [np.asarray(r.coords) for r in rings])
        # A ring on the TIN's closed area comes back whole (one part).
        coords = [np.concatenate(p)[:, :3] if p else None for p in draped]
        if coords[0] is None or len(coords[0]) < 4:
            continue
        polygons.append(shapely.Polygon(coords[0], [c for c in coords[1:]
                                                    if c is not None and len(c) >= 4]))
    if not polygons:
        return None
    return polygons[0] if len(polygons) == 1 else shapely.MultiPolygon(polygons)


# --- profiles -------------------------------------------------------------------

class Profile(NamedTuple):
    """A line's profile on a TIN: one row per point, in order along the line."""

    distance: np.ndarray   # along the line (2-D, CRS units) from its start
    z: np.ndarray          # NaN off the TIN (with a step)
    x: np.ndarray
    y: np.ndarray
    part: np.ndarray       # int64: the stretch on the TIN each point is on (step=None)


def profile(tin, line, step=None):
    """Distance and z along a line on the TIN.

    Parameters
    ----------
    tin : geotri.tin.Tin
    line : shapely LineString (or a MultiLineString, its parts one after
        another), in the TIN's CRS
    step : float, optional
        Without it, the points are the line's breaks on the surface: its
        ends and vertices on the TIN, and every crossing of a TIN edge
        (exact: the surface is linear between them); stretches off the TIN
        are left out, and ``part`` numbers the stretches on it.  With it,
        z every ``step`` along the line and at its end (NaN off the TIN).

    Returns
    -------
    Profile

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])   # z = x
    >>> p = profile(tin, shapely.LineString([(0, 1), (2, 1)]))
    >>> p.distance.tolist(), p.z.tolist()
    ([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    >>> profile(tin, shapely.LineString([(0, 1), (3, 1)]), step=1.5).z.tolist()
    [0.0, 1.5, nan]
    """
    if not isinstance(line, shapely.Geometry) or line.geom_type not in _LINES:
        raise InputError(f"profile: give a line, got {getattr(line, 'geom_type', type(line))}")
    coords = np.concatenate(_line_coords(line))[:, :2]
    coords = coords[np.r_[True, (coords[1:] != coords[:-1]).any(axis=1)]]
    along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(coords, axis=0).T))]
    if step is not None:
        return _stepped_profile(tin, coords, along, step)
    parts = _draped_lines(tin, [coords])[0]
    rows = np.concatenate(parts) if parts else np.zeros((0, 4))
    k = rows[:, 3].astype(np.int64)
    distance = along[k] + np.hypot(rows[:, 0] - coords[k, 0], rows[:, 1] - coords[k, 1])
    part = np.repeat(np.arange(len(parts)), [len(p) for p in parts])
    return Profile(distance, rows[:, 2].copy(), rows[:, 0].copy(), rows[:, 1].copy(), part)


def _stepped_profile(tin, coords, along, step):
    step = float(step)
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"profile: step must be > 0, got {step!r}")
    total = along[-1]
    distance = np.arange(0.0, total, step) if total > 0 else np.zeros(1)
    distance = np.r_[distance, total] if total > 0 else distance
    x = np.interp(distance, along, coords[:, 0])
    y = np.interp(distance, along, coords[:, 1])
    return Profile(distance, tin.interpolate(x, y), x, y, np.zeros(len(distance), np.int64))


# --- surface information ----------------------------------------------------------

class SurfaceInfo(NamedTuple):
    """Per feature (NaN where a value does not apply or the feature is off the TIN)."""

    z: np.ndarray             # points (a MultiPoint: the mean of its points on the TIN)
    z_min: np.ndarray         # lines and polygons (polygons: over their area)
    z_max: np.ndarray
    z_mean: np.ndarray        # lines: mean z along the line; polygons: over their area
    length_3d: np.ndarray     # lines: length on the surface
    avg_slope: np.ndarray     # lines: degrees, the mean of the slope along the line
    area_3d: np.ndarray       # polygons: area of the surface over them
    volume_above: np.ndarray  # polygons: between the surface and reference_z, above it
    volume_below: np.ndarray  # ... and below it


def surface_info(tin, geometries, reference_z=0.0, *, progress=None):
    """Surface measures of points, lines and polygons on a TIN (ArcGIS's
    Add Surface Information, exact).

    Parameters
    ----------
    tin : geotri.tin.Tin
    geometries : shapely geometry or sequence of them, in the TIN's CRS
    reference_z : float
        The level of the polygons' volumes.
    progress : callable(fraction, message), optional
        As for :func:`drape`.

    Returns
    -------
    SurfaceInfo
        Arrays of one value per geometry.  Lines: ``z_min``, ``z_max``,
        ``z_mean`` (the mean along the line, weighted by 2-D length),
        ``length_3d`` and ``avg_slope`` (degrees: the angle from
        horizontal of each piece, weighted by its 2-D length), over the
        parts of the line on the TIN.  Polygons: ``area_3d``, the volumes
        between the surface and ``reference_z`` over the polygon (the part
        on the TIN), ``z_min``/``z_max``/``z_mean`` over that area.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])   # z = x
    >>> info = surface_info(tin, [shapely.Point(1, 1), shapely.LineString([(0, 1), (2, 1)]),
    ...                           shapely.box(0, 0, 1, 2)], reference_z=0.5)
    >>> [round(float(v), 12) for v in (info.z[0], info.length_3d[1] ** 2, info.area_3d[2] ** 2)]
    [1.0, 8.0, 8.0]
    >>> round(float(info.volume_above[2]), 12), round(float(info.volume_below[2]), 12)
    (0.25, 0.25)
    """
    geoms = _geometry_array(geometries, "surface_info")
    info = SurfaceInfo(*(np.full(len(geoms), np.nan) for _ in SurfaceInfo._fields))
    ref = float(reference_z)
    if not math.isfinite(ref):
        raise InputError(f"surface_info: reference_z must be finite, got {reference_z!r}")
    for i in _reported(len(geoms), progress, "surface information"):
        g = geoms[i]
        if g is None or g.is_empty:
            continue
        if g.geom_type in _POINTS:
            xy = shapely.get_coordinates(g)
            z = tin.interpolate(xy[:, 0], xy[:, 1])
            if not np.isnan(z).all():
                info.z[i] = np.nanmean(z)
        elif g.geom_type in _LINES:
            _line_info(info, i, [p for parts in _draped_lines(tin, _line_coords(g))
                                 for p in parts])
        else:
            _polygon_info(info, i, tin, g, ref)
    return info


def _line_info(info, i, parts):
    if not parts:
        return
    z = np.concatenate([p[:, 2] for p in parts])
    flat = np.concatenate([np.hypot(*np.diff(p[:, :2], axis=0).T) for p in parts])
    rise = np.concatenate([np.abs(np.diff(p[:, 2])) for p in parts])
    middle = np.concatenate([0.5 * (p[1:, 2] + p[:-1, 2]) for p in parts])
    length = math.fsum(flat.tolist())
    info.z_min[i], info.z_max[i] = z.min(), z.max()
    info.length_3d[i] = math.fsum(np.hypot(flat, rise).tolist())
    if length > 0:
        info.z_mean[i] = math.fsum((flat * middle).tolist()) / length
        info.avg_slope[i] = math.degrees(math.fsum((flat * np.arctan2(rise, flat)).tolist())
                                         / length)


def _polygon_info(info, i, tin, g, ref):
    overlay = _overlay([tin], g, near=g.bounds)
    if len(overlay.corners) == 0:
        return
    corners, z = overlay.corners, overlay.values[0]
    area = _areas(corners)
    h = z - ref
    from .tin import _positive_volume

    info.volume_above[i] = math.fsum(_positive_volume(h, area).tolist())
    info.volume_below[i] = math.fsum(_positive_volume(-h, area).tolist())
    info.area_3d[i] = math.fsum(_areas_3d(corners, z).tolist())
    info.z_min[i], info.z_max[i] = z.min(), z.max()
    total = math.fsum(area.tolist())
    if total > 0:
        info.z_mean[i] = math.fsum((area * z.mean(axis=1)).tolist()) / total


def _areas(corners):
    """Areas of triangles (k, 3, 2), from coordinates relative to the first corner."""
    u = corners[:, 1] - corners[:, 0]
    v = corners[:, 2] - corners[:, 0]
    return 0.5 * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


def _areas_3d(corners, z):
    u = np.column_stack([corners[:, 1] - corners[:, 0], z[:, 1] - z[:, 0]])
    v = np.column_stack([corners[:, 2] - corners[:, 0], z[:, 2] - z[:, 0]])
    return 0.5 * np.linalg.norm(np.cross(u, v), axis=1)


# --- overlay of TINs --------------------------------------------------------------

class _Overlay(NamedTuple):
    triangulation: object   # the constrained triangulation of every edge
    keep: np.ndarray        # its triangles on every TIN (and in the polygon)
    corners: np.ndarray     # (k, 3, 2) their corners
    values: list            # per TIN, (k, 3): its plane's z at those corners


def _overlay(tins, polygon=None, near=None, progress=None):
    """The common refinement of the TINs' triangles, within ``polygon``.

    A constrained triangulation of every TIN edge (only of triangles whose
    box meets ``near``, if given) and of the polygon's rings: each of its
    triangles then lies within one triangle of each TIN and wholly inside or
    outside the polygon, which its centroid decides.
    """
    xy_parts, segment_parts, offset = [], [], 0
    for tin in tins:
        triangles = np.asarray(tin.triangles, dtype=np.int64)
        if near is not None:
            triangles = triangles[_boxes_meet(tin.points[triangles], near)]
        edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        # Each edge once, by one integer key (a 1-D unique: far faster than by rows).
        n = np.int64(len(tin.points))
        key = np.unique(edges[:, 0] * n + edges[:, 1])
        edges = np.column_stack([key // n, key % n])
        used, local = np.unique(edges, return_inverse=True)
        xy_parts.append(tin.points[used])
        segment_parts.append(local.reshape(-1, 2) + offset)
        offset += len(used)
    if polygon is not None:
        ring_xy, ring_segments = _ring_segments(polygon)
        xy_parts.append(ring_xy)
        segment_parts.append(ring_segments + offset)
    xy = np.concatenate(xy_parts)
    segments = np.concatenate(segment_parts)
    empty = _Overlay(None, np.zeros(0, bool), np.zeros((0, 3, 2)),
                     [np.zeros((0, 3)) for _ in tins])
    if len(xy) < 3 or any(len(s) == 0 for s in segment_parts[:len(tins)]):
        return empty
    mesh = triangulate(xy, segments, progress=progress)
    if len(mesh) == 0:
        return empty
    corners = mesh.points[mesh.triangles]
    centre = corners.mean(axis=1)
    keep = np.ones(len(corners), bool)
    where = []
    for tin in tins:
        _, t = _grid(tin)(centre[:, 0], centre[:, 1], tin.z)
        where.append(t)
        keep &= t >= 0
    if polygon is not None:
        keep &= shapely.contains_xy(polygon, centre[:, 0], centre[:, 1])
    corners = np.ascontiguousarray(corners[keep])
    kept = mesh.triangles[keep]
    values = []
    for tin, t in zip(tins, where):
        # One value per vertex, so that triangles sharing an edge are cut at
        # the same point of it; a vertex a rounding off the TIN takes its
        # triangle's plane.
        at = tin.interpolate(mesh.points[:, 0], mesh.points[:, 1])[kept]
        missing = np.isnan(at)
        if missing.any():
            g = _grid(tin)
            at[missing] = kernels.plane_values(g.xy, g.z, g.tri, t[keep], corners)[missing]
        values.append(at)
    return _Overlay(mesh, keep, corners, values)


def _boxes_meet(corners, bounds):
    xmin, ymin, xmax, ymax = bounds
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    return (lo[:, 0] <= xmax) & (hi[:, 0] >= xmin) & (lo[:, 1] <= ymax) & (hi[:, 1] >= ymin)


def _ring_segments(polygon):
    xy_parts, segment_parts, offset = [], [], 0
    for part in shapely.get_parts(polygon):
        if part.geom_type != "Polygon":
            raise InputError(f"cut_fill: the area must be polygons, got a {part.geom_type}")
        for ring in [part.exterior, *part.interiors]:
            coords = np.asarray(ring.coords)[:-1, :2]
            n = len(coords)
            xy_parts.append(coords)
            segment_parts.append(offset + np.column_stack([np.arange(n),
                                                           (np.arange(n) + 1) % n]))
            offset += n
    if not xy_parts:
        return np.zeros((0, 2)), np.zeros((0, 2), np.int64)
    return np.concatenate(xy_parts), np.concatenate(segment_parts)


# --- cut and fill -------------------------------------------------------------------

class CutFill:
    """Cut and fill between two TINs (:func:`cut_fill`).

    Attributes
    ----------
    cut, fill : float
        Volumes where ``after`` is below ``before`` (material taken away)
        and above it (material added): the integrals of the negative and
        positive parts of ``d = after - before``, exact for the two
        piecewise-linear surfaces, whatever ``z_tolerance``.
    cut_area, fill_area, unchanged_area : float
        Where ``d < -z_tolerance``, ``d > z_tolerance`` and in between
        (with the default 0: where the surfaces agree exactly).
    z_tolerance : float
    overlay : geotri.Triangulation
        The constrained triangulation of both TINs' edges (and of the
        polygon) the volumes are integrated on.
    crs
        ``before.crs`` (if it has one).
    """

    KINDS = ("cut", "fill", "unchanged")

    def __init__(self, before, after, polygon, z_tolerance, overlay, d):
        self.before, self.after, self.polygon = before, after, polygon
        self.z_tolerance = z_tolerance
        self.overlay = overlay.triangulation
        self.crs = getattr(before, "crs", None)
        self._corners, self._d = overlay.corners, d
        from .tin import _positive_volume

        area = _areas(overlay.corners)
        self.cut = math.fsum(_positive_volume(-d, area).tolist())
        self.fill = math.fsum(_positive_volume(d, area).tolist())
        self._pieces = {kind: self._region(kind) for kind in self.KINDS}
        self.cut_area, self.fill_area, self.unchanged_area = (
            math.fsum(self._pieces[kind][3].tolist()) for kind in self.KINDS)

    @property
    def net(self):
        """fill - cut: the volume added."""
        return self.fill - self.cut

    def _region(self, kind):
        """``(xy, d, start, area, integral)`` of the pieces of one kind."""
        corners = self._corners.reshape(-1, 2)
        start = np.arange(0, len(corners) + 1, 3, dtype=np.int64)
        d = np.ascontiguousarray(self._d.ravel())
        tol = self.z_tolerance
        if kind == "fill":
            xy, d, start, _ = kernels.clip_polygons(corners, d, start, tol, True, True)
        elif kind == "cut":
            xy, d, start, _ = kernels.clip_polygons(corners, d, start, -tol, False, True)
        else:
            xy, d, start, _ = kernels.clip_polygons(corners, d, start, tol, False, False)
            xy, d, start, _ = kernels.clip_polygons(xy, d, start, -tol, True, False)
        area, integral = kernels.polygon_integrals(xy, d, start)
        return xy, d, start, area, integral

    def polygons(self):
        """The cut, fill and unchanged ground as one (multi)polygon each.

        Returns
        -------
        list of (kind, geometry, area, volume)
            ``volume``: of the difference over that ground (positive; for
            unchanged ground the net volume there, within the tolerance).
        """
        out = []
        for kind in self.KINDS:
            xy, _, start, area, integral = self._pieces[kind]
            geometry = _union(_polygons(xy, start, area > 0))
            volume = math.fsum(integral.tolist())
            out.append((kind, geometry, math.fsum(area.tolist()),
                        -volume if kind == "cut" else volume))
        return out

    def raster_plan(self, cell_size, bounds=None):
        """A grid of the difference ``after - before`` at cell centres (NaN
        where either TIN is missing or outside the polygon), laid out as
        :meth:`geotri.tin.Tin.raster_plan` lays out a TIN's.

        Returns
        -------
        geotri.tin.RasterPlan
        """
        from .tin import RasterPlan, raster_layout

        if bounds is None:
            lo, hi = self._corners.reshape(-1, 2).min(axis=0), \
                self._corners.reshape(-1, 2).max(axis=0)
            bounds, snap = (lo[0], lo[1], hi[0], hi[1]), True
        else:
            snap = False
        x0, y0, rows, cols = raster_layout(bounds, cell_size, snap)
        z_bound = float(np.abs(self.before.z).max(initial=0.0)
                        + np.abs(self.after.z).max(initial=0.0))
        return RasterPlan(x0, y0, float(cell_size), rows, cols, self.difference, self.crs,
                          z_bound)

    def difference(self, x, y):
        """``after - before`` at points (NaN off either TIN or outside the polygon)."""
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        d = self.after.interpolate(x, y) - self.before.interpolate(x, y)
        if self.polygon is not None:
            d[~shapely.contains_xy(self.polygon, x, y)] = np.nan
        return d

    def __repr__(self):
        return (f"CutFill(cut={self.cut:g}, fill={self.fill:g}, cut_area={self.cut_area:g}, "
                f"fill_area={self.fill_area:g}, unchanged_area={self.unchanged_area:g})")


def _polygons(xy, start, keep):
    """shapely polygons of the CSR rings ``xy[start[i]:start[i + 1]]`` that ``keep`` marks."""
    ring = np.repeat(np.arange(len(start) - 1), np.diff(start))
    mask = keep[ring]
    if not mask.any():
        return np.zeros(0, dtype=object)
    _, index = np.unique(ring[mask], return_inverse=True)
    return shapely.polygons(shapely.linearrings(xy[mask], indices=index))


def _union(pieces):
    """One geometry of polygons that tile an area: their coverage union (fast),
    or the general union where rounding left them not exactly noded."""
    if len(pieces) == 0:
        return shapely.MultiPolygon()
    try:
        return shapely.coverage_union_all(pieces)
    except shapely.errors.GEOSException:
        return shapely.union_all(pieces)


def cut_fill(before, after, polygon=None, *, z_tolerance=0.0, progress=None):
    """Cut and fill volumes and areas between two TINs, exactly.

    Parameters
    ----------
    before, after : geotri.tin.Tin
        The two surfaces, in one CRS.  Only where both are defined counts.
    polygon : shapely Polygon or MultiPolygon, optional
        Count only inside it.
    z_tolerance : float
        Ground whose change is within this (``|after - before| <=
        z_tolerance``) is *unchanged*; the default 0 counts only ground
        where the surfaces agree exactly.  The volumes do not depend on it.
    progress : callable(fraction, message), optional
        Called as the overlay is triangulated; an exception it raises (a
        cancel) stops the work.

    Returns
    -------
    CutFill
        ``cut``, ``fill``, ``cut_area``, ``fill_area``, ``unchanged_area``;
        ``polygons()`` and ``raster_plan(cell_size)`` for the outputs.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> square = [[0, 0], [2, 0], [0, 2], [2, 2]]
    >>> before = build_tin([[x, y, 1.0] for x, y in square])             # flat at 1
    >>> after = build_tin([[x, y, float(x)] for x, y in square])         # z = x
    >>> r = cut_fill(before, after)
    >>> round(r.cut, 12), round(r.fill, 12), round(r.cut_area, 12), round(r.fill_area, 12)
    (1.0, 1.0, 2.0, 2.0)
    """
    tol = float(z_tolerance)
    if not (math.isfinite(tol) and tol >= 0):
        raise InputError(f"cut_fill: z_tolerance must be 0 or more, got {z_tolerance!r}")
    before_crs, after_crs = getattr(before, "crs", None), getattr(after, "crs", None)
    if before_crs is not None and after_crs is not None and before_crs != after_crs:
        raise InputError("cut_fill: the two TINs are in different CRSs "
                         f"({before_crs.name} and {after_crs.name}); build them in one")
    if polygon is not None and not isinstance(polygon, shapely.Geometry):
        raise InputError(f"cut_fill: polygon must be a shapely polygon, got {type(polygon)}")
    overlay = _overlay([before, after], polygon, progress=progress)
    if len(overlay.corners) == 0:
        raise InputError("cut_fill: the two TINs do not overlap"
                         + (" inside the polygon" if polygon is not None else ""))
    d = overlay.values[1] - overlay.values[0]
    if progress is not None:
        progress(1.0, "cut and fill")
    return CutFill(before, after, polygon, tol, overlay, d)
