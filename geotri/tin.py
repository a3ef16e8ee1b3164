"""TINs from elevation points and breaklines, and the products made from them.

:func:`build_tin` turns elevation points, hard breaklines (with z), soft
breaklines (shape only), a boundary and holes into a :class:`Tin`: a
:class:`~geotri.Triangulation` whose every vertex has a z and knows the
layer and feature it came from.  The steps:

1. *Rows.*  Every input coordinate becomes a row with its kind (point,
   hard breakline, soft breakline, boundary ring), layer and feature id.
   Breaklines are clipped to the domain (boundary minus holes) first, so
   that no constraint pokes out of it.
2. *Merging.*  Rows closer than ``tolerance`` become one vertex
   (``geotri._pslg.merge_vertices``, the rule of ``geotri.triangulate``).
   When several rows with z meet in one vertex, ``merge_z`` picks its z and
   every disagreement larger than ``z_tolerance`` is reported in
   ``Tin.merges``.
3. *Soft z.*  Vertices with no z of their own (soft breaklines, boundary
   rings) get the z of the surface made by the points and hard breaklines
   alone (linear interpolation; the nearest such vertex outside it).  So a
   soft breakline changes the triangles but not the surface it lies on.
4. *Triangulation.*  ``geotri.triangulate`` in its vertex + segment form:
   crossings get a new vertex; the exterior of the boundary and the holes
   are cut away (hole seeds for the pieces of the convex hull outside the
   domain).
5. *Crossings.*  A vertex made where breaklines cross takes, from the hard
   breaklines there, the z that ``crossing_z`` says; ``Tin.crossings``
   lists every crossing whose hard z values differ by more than
   ``z_tolerance`` (a bridge over a river).  Soft lines take the surface.
6. *max_edge.*  Hull triangles with an unconstrained boundary edge longer
   than ``max_edge`` are peeled away (the chi-shape rule, see
   ``geotri._kernels.tin``); no vertex is lost.

Products: :meth:`Tin.interpolate`, :attr:`Tin.slope`, :attr:`Tin.aspect`,
:meth:`Tin.contours`, :meth:`Tin.to_raster`, :meth:`Tin.volume`.  Writing
them to files is :mod:`geotri.io`'s job.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely

from . import _pslg
from ._kernels import tin as kernels
from .constrained import triangulate
from .refine import refine as refine_mesh
from ._validate import as_values
from .errors import DegenerateInputError, GeotriError, InputError
from .triangulation import Triangulation

__all__ = ["Layer", "Tin", "Crossing", "MergeConflict", "Contours", "Raster", "Volume",
           "build_tin", "raster_grid", "CROSSING_RULES"]

#: The rules that choose one z where several values meet.
CROSSING_RULES = ("min", "max", "mean", "first", "last", "error")

# Kinds of vertices (``Tin.vertex_kind``) and of segments.
POINT, HARD, SOFT, BOUNDARY, CROSSING, STEINER = 0, 1, 2, 3, 4, 5
KIND_NAMES = ("point", "breakline", "soft breakline", "boundary", "crossing", "steiner")

_LINE_TYPES = ("LineString", "MultiLineString", "LinearRing")
_POLYGON_TYPES = ("Polygon", "MultiPolygon")
_POINT_TYPES = ("Point", "MultiPoint")
# Conflicts listed in an error message before "and N more".
_SHOWN = 5


def edge_segments(tri):
    """Per half-edge of ``tri``, the input segment row along it (-1: none)."""
    return tri.edge_segment


# --- inputs -----------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Layer:
    """Features of one input layer: geometries plus their identity.

    Parameters
    ----------
    geometries : sequence of shapely geometries
    fid : sequence of int, optional
        Feature id of each geometry (default 0, 1, ...).
    name : str
        Layer name, used in messages and in ``Tin.layers``.
    z : sequence of float, optional
        One z per feature (e.g. a contour line's elevation field); it
        overrides the geometries' own z.

    Examples
    --------
    >>> import shapely
    >>> contour = Layer([shapely.LineString([(0, 0), (5, 5)])], z=[100.0], name="contours")
    >>> contour.z.tolist(), contour.fid.tolist()
    ([100.0], [0])
    """

    geometries: np.ndarray
    fid: np.ndarray = None
    name: str = "layer"
    z: np.ndarray = None

    def __post_init__(self):
        geoms = _object_array(self.geometries, self.name)
        object.__setattr__(self, "geometries", geoms)
        fid = np.arange(len(geoms), dtype=np.int64) if self.fid is None \
            else np.asarray(self.fid, dtype=np.int64).reshape(-1)
        if len(fid) != len(geoms):
            raise InputError(f"layer '{self.name}': {len(fid)} feature ids for "
                             f"{len(geoms)} geometries")
        object.__setattr__(self, "fid", fid)
        if self.z is not None:
            z = as_values(self.z, f"layer '{self.name}': z", owner="value")
            if len(z) != len(geoms):
                raise InputError(f"layer '{self.name}': {len(z)} z values for "
                                 f"{len(geoms)} features")
            object.__setattr__(self, "z", z)

    def __len__(self):
        return len(self.geometries)


def _object_array(geometries, name):
    if isinstance(geometries, shapely.Geometry):
        geometries = [geometries]
    arr = np.empty(len(geometries), dtype=object)
    arr[:] = geometries if isinstance(geometries, np.ndarray) else list(geometries)
    bad = np.flatnonzero(~shapely.is_geometry(arr) & ~shapely.is_missing(arr))
    if len(bad):
        raise InputError(f"layer '{name}', feature {int(bad[0])}: a "
                         f"{type(arr[bad[0]]).__name__}, not a shapely geometry")
    return arr


def _present(geometries):
    """Which geometries are neither None nor empty."""
    return ~shapely.is_missing(geometries) & ~shapely.is_empty(geometries)


def _present_geometries(layers):
    return [g for layer in layers for g in layer.geometries[_present(layer.geometries)]]


def _as_layers(value, default_name):
    """A list of :class:`Layer` from a Layer, a geometry, or a sequence of them."""
    if value is None:
        return []
    if isinstance(value, Layer):
        return [value]
    if isinstance(value, shapely.Geometry):
        return [Layer([value], name=default_name)]
    items = list(value)
    if all(isinstance(v, Layer) for v in items):
        return items
    return [Layer(items, name=default_name)]


class _Rows:
    """Input coordinates as rows, with kind, layer and feature; segments of rows."""

    def __init__(self):
        self.xy, self.z, self.kind, self.layer, self.fid = [], [], [], [], []
        self.seg, self.seg_kind = [], []
        self.count = 0
        self.names = []

    def add_layer(self, name):
        self.names.append(name)
        return len(self.names) - 1

    def add(self, xy, z, kind, layer, fid):
        """Append rows; returns their first index."""
        first = self.count
        self.xy.append(np.asarray(xy, np.float64).reshape(-1, 2))
        self.z.append(np.asarray(z, np.float64).reshape(-1))
        self.kind.append(np.asarray(kind, np.int8).reshape(-1) if np.ndim(kind)
                         else np.full(len(self.xy[-1]), kind, np.int8))
        self.layer.append(np.full(len(self.xy[-1]), layer, np.int64))
        self.fid.append(np.broadcast_to(np.asarray(fid, np.int64), (len(self.xy[-1]),)))
        self.count += len(self.xy[-1])
        return first

    def add_chain(self, xy, z, kind, layer, fid, line_kind):
        """Rows of a polyline and the segments joining consecutive ones."""
        first = self.add(xy, z, kind, layer, fid)
        n = len(xy)
        if n >= 2:
            rows = np.arange(first, first + n - 1, dtype=np.int64)
            self.seg.append(np.stack([rows, rows + 1], axis=1))
            self.seg_kind.append(np.full(n - 1, line_kind, np.int8))

    def arrays(self):
        cat = (lambda parts, empty: np.concatenate(parts) if parts else empty)
        return (cat(self.xy, np.zeros((0, 2))), cat(self.z, np.zeros(0)),
                cat(self.kind, np.zeros(0, np.int8)), cat(self.layer, np.zeros(0, np.int64)),
                np.array(cat(self.fid, np.zeros(0, np.int64)), dtype=np.int64),
                cat(self.seg, np.zeros((0, 2), np.int64)), cat(self.seg_kind, np.zeros(0, np.int8)))


def _point_layer(points, z):
    """The points argument as ``(xy, z, fid, name)``."""
    if isinstance(points, Layer) or (not isinstance(points, np.ndarray) and _is_geometry_list(points)):
        layer = points if isinstance(points, Layer) else Layer(points, name="points")
        _require_types(layer, _POINT_TYPES, "points")
        geoms = layer.geometries
        present = _present(geoms)
        coords, owner = shapely.get_coordinates(geoms[present], include_z=True, return_index=True)
        owner = np.flatnonzero(present)[owner]
        xy = coords[:, :2].copy()
        values = layer.z[owner] if layer.z is not None else coords[:, 2].copy()
        fid, name = layer.fid[owner], layer.name
    else:
        from ._validate import as_points
        xy, values = as_points(points, "points")
        fid, name = np.arange(len(xy), dtype=np.int64), "points"
    if z is not None:
        values = as_values(z, "z")
        if len(values) != len(xy):
            raise InputError(f"z: {len(values)} values for {len(xy)} points")
    if values is None:
        raise InputError(f"layer '{name}': the points have no z; give (n, 3) points, "
                         "z=..., or PointZ geometries")
    bad = ~np.isfinite(values)
    if bad.any():
        raise InputError(f"layer '{name}', feature {int(fid[np.flatnonzero(bad)[0]])}: "
                         f"z is missing or not finite ({int(bad.sum())} point(s))")
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        raise InputError(f"layer '{name}', feature {int(fid[np.flatnonzero(bad)[0]])}: "
                         "coordinates not finite")
    return xy, values, fid, name


def _is_geometry_list(value):
    try:
        return len(value) > 0 and isinstance(next(iter(value)), shapely.Geometry)
    except TypeError:
        return False


def _require_types(layer, allowed, role):
    kinds = shapely.get_type_id(layer.geometries)
    names = np.array(["Point", "LineString", "LinearRing", "Polygon", "MultiPoint",
                      "MultiLineString", "MultiPolygon", "GeometryCollection"] + [""] * 8,
                     dtype=object)
    wrong = np.flatnonzero((kinds >= 0) & ~np.isin(names[kinds], allowed))
    if len(wrong):
        i = wrong[0]
        raise InputError(f"layer '{layer.name}', feature {int(layer.fid[i])}: geometry is "
                         f"{names[kinds[i]]}; {role} must be {' or '.join(allowed)}")


def _line_parts(layer, soft):
    """The line parts of a layer: ``[(xy (p, 2), z (p,), fid)]``.

    z from the layer's field, else from the geometry (NaN without one);
    all NaN for soft breaklines.
    """
    _require_types(layer, _LINE_TYPES, "breaklines")
    geoms = layer.geometries
    keep = np.flatnonzero(_present(geoms))
    parts, owner = shapely.get_parts(geoms[keep], return_index=True)
    owner = keep[owner]
    coords, part_of = shapely.get_coordinates(parts, include_z=True, return_index=True)
    z = coords[:, 2].copy()
    if layer.z is not None:
        z = layer.z[owner[part_of]]
    elif not soft:
        _require_z_where_3d(layer, parts, owner, part_of, z)
    if soft:
        z = np.full(len(coords), np.nan)
    bad = ~np.isfinite(coords[:, :2]).all(axis=1)
    if bad.any():
        raise InputError(f"layer '{layer.name}', feature "
                         f"{int(layer.fid[owner[part_of[np.flatnonzero(bad)[0]]]])}: "
                         "coordinates not finite")
    cuts = np.searchsorted(part_of, np.arange(1, len(parts)))
    return [(xy, zz, int(layer.fid[o])) for xy, zz, o in
            zip(np.split(coords[:, :2], cuts), np.split(z, cuts), owner)], parts


def _require_z_where_3d(layer, parts, owner, part_of, z):
    """A 3D hard breakline needs a z at every vertex: NaN would quietly make
    it soft there (z from the surface), not what its z asked for."""
    missing = np.isnan(z) & shapely.has_z(parts)[part_of]
    if missing.any():
        row = int(np.flatnonzero(missing)[0])
        vertex = row - int(np.searchsorted(part_of, part_of[row]))
        raise InputError(f"layer '{layer.name}', feature {int(layer.fid[owner[part_of[row]]])}: "
                         f"vertex {vertex} of a 3D breakline has z NaN "
                         f"({int(missing.sum())} vertex/vertices in the layer); give every "
                         "vertex a z, or give the layer as soft breaklines")


# --- the domain ---------------------------------------------------------------

def _domain(boundary_layers, hole_layers, data_xy):
    """Boundary minus holes (shapely), or None; the boundary features for regions."""
    for layer in boundary_layers:
        _require_types(layer, _POLYGON_TYPES, "a boundary")
    for layer in hole_layers:
        _require_types(layer, _POLYGON_TYPES, "holes")
    boundary, holes = _present_geometries(boundary_layers), _present_geometries(hole_layers)
    if not boundary and not holes:
        return None
    base = shapely.union_all(shapely.make_valid(np.array(boundary, dtype=object))) if boundary \
        else shapely.convex_hull(shapely.multipoints(data_xy))
    if holes:
        base = shapely.difference(base, shapely.union_all(shapely.make_valid(
            np.array(holes, dtype=object))))
    polygons = [p for p in shapely.get_parts(base) if isinstance(p, shapely.Polygon)
                and not p.is_empty]
    if not polygons:
        raise InputError("boundary/holes: nothing is left of the domain (the holes cover "
                         "the boundary, or the boundary is empty)")
    return shapely.MultiPolygon(polygons)


def _clip_parts(parts_geoms, part_list, domain):
    """Clip line parts to the domain; z of new vertices along the original line.

    Returns the parts and the ends of the clipped pieces (they lie on the
    domain's rings up to rounding).
    """
    if domain is None or not part_list:
        return part_list, []
    shapely.prepare(domain)
    inside = shapely.covered_by(parts_geoms, domain)
    touching = shapely.intersects(parts_geoms, domain)
    out, ends = [], []
    for k, (xy, z, fid) in enumerate(part_list):
        if inside[k]:
            out.append((xy, z, fid))
        elif touching[k]:
            pieces = _clip_one(xy, z, fid, domain)
            out.extend(pieces)
            ends.extend(piece[0][i] for piece in pieces for i in (0, -1))
    return out, ends


def _ring_through(domain, ends, extent):
    """The domain with each clipped line end inserted into its ring.

    A clipped end is rounded off the ring segment it lies on; left so, the
    triangulation would get a sliver triangle between the two.  Snapping the
    ring onto the ends (within a rounding-sized distance) makes the ring
    pass exactly through them.
    """
    if not ends:
        return domain
    return shapely.snap(domain, shapely.multipoints(np.asarray(ends)), 1e-9 * extent)


def _clip_one(xy, z, fid, domain):
    line = shapely.LineString(xy)
    pieces = [p for p in shapely.get_parts(shapely.intersection(line, domain))
              if isinstance(p, shapely.LineString)]
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    out = []
    for piece in pieces:
        coords = shapely.get_coordinates(piece)
        if len(coords) < 2:
            continue
        if np.isnan(z).all():
            zz = np.full(len(coords), np.nan)
        else:
            zz = np.interp(shapely.line_locate_point(line, shapely.points(coords)), along, z)
        out.append((coords, zz, fid))
    return out


def _hole_seeds(domain, xy):
    """A point inside each piece of the convex hull that lies outside the domain."""
    hull = shapely.convex_hull(shapely.multipoints(xy))
    outside = shapely.get_parts(shapely.difference(hull, domain))
    seeds = []
    for piece in outside:
        if not isinstance(piece, shapely.Polygon) or piece.is_empty:
            continue
        p = piece.representative_point()
        if not shapely.covers(domain, p):     # a sliver may put it on the ring
            seeds.append((p.x, p.y))
    return np.array(seeds, dtype=np.float64).reshape(-1, 2)


# --- merging and z ------------------------------------------------------------

class MergeConflict(NamedTuple):
    """Rows with different z merged into one vertex (within ``tolerance``)."""

    vertex: int          # the output vertex (-1 if it was cut away)
    x: float
    y: float
    z: float             # the z chosen by ``merge_z``
    z_values: tuple      # the z of each merged row, in input order
    layers: tuple        # their layer names
    fids: tuple          # their feature ids


class Crossing(NamedTuple):
    """A vertex where hard breaklines with different z cross."""

    vertex: int
    x: float
    y: float
    z: float             # the z chosen by ``crossing_z``
    z_values: tuple      # each line's own z there, in input order
    layers: tuple
    fids: tuple


def _check_rule(rule, what):
    if rule not in CROSSING_RULES:
        raise InputError(f"{what}: expected one of {CROSSING_RULES}, got {rule!r}")


def _grouped(cluster, values, rows):
    """Rows sorted by (cluster, row) and the start of each cluster's run."""
    order = np.lexsort((rows, cluster))
    c = cluster[order]
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    return order, starts, c[starts]


def _pick(values, starts, rule):
    """One value per run of ``values`` (sorted runs starting at ``starts``)."""
    ends = np.r_[starts[1:], len(values)]
    if rule == "min":
        return np.minimum.reduceat(values, starts)
    if rule == "max":
        return np.maximum.reduceat(values, starts)
    if rule == "mean":
        return np.add.reduceat(values, starts) / (ends - starts)
    if rule == "last":
        return values[ends - 1]
    return values[starts]          # "first", and "error" once checked


def _merge_z(cluster_of_row, z, has_z, n_clusters, rule, z_tolerance):
    """z per cluster from its rows with z; the clusters whose rows disagree."""
    rows = np.flatnonzero(has_z)
    out = np.full(n_clusters, np.nan)
    if len(rows) == 0:
        return out, []
    order, starts, clusters = _grouped(cluster_of_row[rows], z[rows], rows)
    values = z[rows][order]
    spread = np.maximum.reduceat(values, starts) - np.minimum.reduceat(values, starts)
    out[clusters] = _pick(values, starts, rule)
    ends = np.r_[starts[1:], len(values)]
    bad = np.flatnonzero(spread > z_tolerance)
    groups = [(int(clusters[k]), rows[order[starts[k]:ends[k]]]) for k in bad]
    return out, groups


# --- the surface used for soft vertices ----------------------------------------

class _Locator:
    """Linear interpolation on a triangulation (grid of triangle buckets)."""

    def __init__(self, points, triangles, z):
        self.x = np.ascontiguousarray(points[:, 0], dtype=np.float64)
        self.y = np.ascontiguousarray(points[:, 1], dtype=np.float64)
        self.z = np.ascontiguousarray(z, dtype=np.float64)
        self.tri = np.ascontiguousarray(np.asarray(triangles, np.int64).ravel())
        m = max(len(self.tri) // 3, 1)
        lo = points.min(axis=0) if len(points) else np.zeros(2)
        hi = points.max(axis=0) if len(points) else np.ones(2)
        span = np.maximum(hi - lo, 1e-300)
        # About one triangle's bounding box per cell on average.
        cell = float(max(math.sqrt(span[0] * span[1] / m), span.max() / 4096, 1e-300))
        self.nx = int(min(span[0] / cell, 4096)) + 1
        self.ny = int(min(span[1] / cell, 4096)) + 1
        self.cell = max(cell, float(span[0] / self.nx), float(span[1] / self.ny))
        self.nx = int(span[0] / self.cell) + 1
        self.ny = int(span[1] / self.cell) + 1
        self.x0, self.y0 = float(lo[0]), float(lo[1])
        self.start, self.items = kernels.triangle_grid(self.x, self.y, self.tri, self.x0,
                                                       self.y0, self.cell, self.nx, self.ny)

    def __call__(self, qx, qy, z=None):
        qx = np.ascontiguousarray(qx, dtype=np.float64).ravel()
        qy = np.ascontiguousarray(qy, dtype=np.float64).ravel()
        return kernels.interpolate_linear(self.x, self.y, self.z if z is None else z,
                                          self.tri, self.start, self.items, self.x0,
                                          self.y0, self.cell, self.nx, self.ny, qx, qy)


def _surface_z(hard_xy, hard_z, hard_seg, query_xy):
    """z of the surface of the hard data at ``query_xy``; nearest outside it."""
    out = np.full(len(query_xy), np.nan)
    if len(query_xy) == 0:
        return out
    if len(hard_xy) >= 3:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # degenerate hard data: nearest below
            surface = _triangulate(np.column_stack([hard_xy, hard_z]), hard_seg, None,
                                   False, None)
        if len(surface):
            values, _ = _Locator(surface.points, surface.triangles, surface.z)(
                query_xy[:, 0], query_xy[:, 1])
            out[:] = values
    missing = np.flatnonzero(np.isnan(out))
    if len(missing) and len(hard_xy):
        tree = shapely.STRtree(shapely.points(hard_xy))
        pairs = tree.query_nearest(shapely.points(query_xy[missing]))
        _, first = np.unique(pairs[0], return_index=True)
        out[missing[pairs[0][first]]] = hard_z[pairs[1][first]]
    return out


# --- the TIN ------------------------------------------------------------------

class Volume(NamedTuple):
    """Volumes between a TIN and a horizontal reference plane."""

    cut: float    # above the plane: material to remove to bring the surface down to it
    fill: float   # below the plane: material to add to bring the surface up to it

    @property
    def net(self):
        return self.cut - self.fill


class TriangleMeasures(NamedTuple):
    """Per-triangle values of a TIN (:meth:`Tin.measures`)."""

    area: np.ndarray        # CRS units squared
    slope: np.ndarray       # degrees from horizontal
    aspect: np.ndarray      # degrees clockwise from grid north; NaN flat
    min_angle: np.ndarray   # degrees


class Contours(NamedTuple):
    """Contour lines of a TIN: LineStringZ geometries and the level of each."""

    lines: np.ndarray    # object array of shapely LineStrings with z = level
    levels: np.ndarray   # float64, one per line


class Raster(NamedTuple):
    """An elevation grid: ``values[row, col]``, row 0 at the top (north).

    Cell (row, col) covers ``x0 + col * cell_size`` .. ``+ cell_size`` and
    ``y0 - row * cell_size`` .. ``- cell_size``; NaN outside the TIN.
    """

    values: np.ndarray
    x0: float          # west edge
    y0: float          # north edge
    cell_size: float
    crs: object = None

    @property
    def transform(self):
        """The GDAL geotransform ``(x0, cell, 0, y0, 0, -cell)``."""
        return (self.x0, self.cell_size, 0.0, self.y0, 0.0, -self.cell_size)

    def cell_centres(self):
        """``(x, y)`` arrays of the cell centres, shaped like ``values``."""
        rows, cols = self.values.shape
        x = self.x0 + (np.arange(cols) + 0.5) * self.cell_size
        y = self.y0 - (np.arange(rows) + 0.5) * self.cell_size
        return np.meshgrid(x, y)


class Tin(Triangulation):
    """A triangulated irregular network: a Triangulation with z and provenance.

    Made by :func:`build_tin`.  Beyond the :class:`Triangulation` arrays:

    Attributes
    ----------
    z : (n,) float64
        Elevation of every vertex.
    layers : list of str
        Names of the input layers; ``vertex_layer`` and ``edge_layer`` index it.
    vertex_layer, vertex_fid : (n,) int64
        Source layer and feature id of each vertex (-1 for vertices geotri
        made: crossings and Steiner points).
    vertex_kind : (n,) int8
        ``KIND_NAMES[k]``: point, breakline, soft breakline, boundary,
        crossing, steiner.
    source_index : (n,) int64
        The input row of each vertex (rows: points, then breakline
        vertices, soft breakline vertices, domain rings, in order).
    edge_layer, edge_fid : (3m,) int64
        Per half-edge, the layer and feature of the breakline or boundary
        along it (-1: an ordinary edge).
    edge_kind : (3m,) int8
        Per half-edge: -1 ordinary, else ``HARD``, ``SOFT`` or ``BOUNDARY``.
    crossings : list of Crossing
        Crossings whose hard z values differ by more than ``z_tolerance``.
    merges : list of MergeConflict
        Merged rows whose z differ by more than ``z_tolerance``.
    crs : pyproj.CRS or None
        Set by :mod:`geotri.io` when the TIN comes from files.
    """

    def _adopt(self, tri):
        self.__dict__.update(tri.__dict__)
        self.crossings, self.merges, self.crs = [], [], None
        self._locator = None
        self._measures = None

    # --- per-triangle values -----------------------------------------------------

    def measures(self):
        """Area, slope, aspect and smallest angle of every triangle, in one pass.

        Returns
        -------
        TriangleMeasures
            ``area`` (CRS units squared), ``slope``, ``aspect`` (as
            :attr:`slope` and :attr:`aspect`) and ``min_angle`` (degrees).

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [1, 0, 1], [0, 1, 0]])
        >>> [round(float(v[0]), 6) for v in tin.measures()]
        [0.5, 45.0, 270.0, 45.0]
        """
        if self._measures is None:
            x = np.ascontiguousarray(self.points[:, 0])
            y = np.ascontiguousarray(self.points[:, 1])
            z = np.ascontiguousarray(self.z, dtype=np.float64)
            self._measures = TriangleMeasures(*kernels.triangle_measures(x, y, z, self._tri))
        return self._measures

    @property
    def slope(self):
        """Slope of each triangle, degrees from horizontal (0 flat, 90 vertical).

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [1, 0, 1], [0, 1, 0]])
        >>> tin.slope.round(6).tolist()
        [45.0]
        """
        return self.measures().slope.copy()

    @property
    def aspect(self):
        """Direction each triangle faces (down-slope), degrees clockwise from
        north (grid north of the CRS): 0 north, 90 east; NaN where flat.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [1, 0, 1], [0, 1, 0]])   # rises to the east
        >>> tin.aspect.tolist()
        [270.0]
        """
        return self.measures().aspect.copy()

    # --- products --------------------------------------------------------------

    def interpolate(self, x, y):
        """Linear interpolation of z at points; NaN outside the TIN.

        Parameters
        ----------
        x, y : array_like
            Coordinates in the TIN's CRS (any matching shapes).

        Returns
        -------
        ndarray of float64, shaped like ``x``.  At a vertex, exactly its z.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 4], [2, 2, 6]])
        >>> tin.interpolate([1, 0, 5], [1, 2, 5]).tolist()
        [3.0, 4.0, nan]
        """
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        if self._locator is None:
            self._locator = _Locator(self.points, self.triangles, self.z)
        values, _ = self._locator(x.ravel(), y.ravel(), self.z)
        return values.reshape(x.shape)

    def contours(self, interval=None, levels=None, base=0.0):
        """Contour lines by marching triangles, joined into continuous lines.

        Parameters
        ----------
        interval : float, optional
            Contour every ``interval`` (levels ``base + k * interval``
            within the z range).
        levels : sequence of float, optional
            Explicit levels instead.
        base : float
            A level the interval grid passes through.

        Returns
        -------
        Contours
            ``lines``: LineStrings with z equal to their level, each a
            maximal chain (rings closed; lines end on the TIN's boundary),
            with higher ground on the left; ``levels``: the level of each.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
        >>> c = tin.contours(interval=2)
        >>> c.levels.tolist(), c.lines[0].wkt
        ([2.0, 4.0], 'LINESTRING Z (2 4 2, 2 2 2, 2 0 2)')

        A vertex exactly at a level counts as above it, so a level equal to
        the lowest z gives no line (here 0), one equal to the highest runs
        along the top (here the east edge).
        """
        levels = self._levels(interval, levels, base)
        x = np.ascontiguousarray(self.points[:, 0])
        y = np.ascontiguousarray(self.points[:, 1])
        z = np.ascontiguousarray(self.z, dtype=np.float64)
        lines, out_levels = [], []
        for level in levels:
            px, py, start = kernels.contour_level(x, y, z, self._tri, self.halfedges,
                                                  float(level))
            for a, b in zip(start[:-1], start[1:]):
                coords = _drop_repeats(np.column_stack([px[a:b], py[a:b]]))
                if len(coords) >= 2:
                    lines.append(np.column_stack([coords, np.full(len(coords), level)]))
                    out_levels.append(float(level))
        geoms = np.empty(len(lines), dtype=object)
        geoms[:] = [shapely.LineString(c) for c in lines]
        return Contours(geoms, np.array(out_levels, dtype=np.float64))

    def _levels(self, interval, levels, base):
        if (interval is None) == (levels is None):
            raise InputError("contours: give either interval or levels")
        if levels is not None:
            values = np.unique(np.asarray(levels, dtype=np.float64).ravel())
            if not np.isfinite(values).all():
                raise InputError("contours: levels must be finite numbers")
            return values
        interval = float(interval)
        if not (math.isfinite(interval) and interval > 0):
            raise InputError(f"contours: interval must be > 0, got {interval!r}")
        lo, hi = float(np.min(self.z)), float(np.max(self.z))
        first, last = math.ceil((lo - base) / interval), math.floor((hi - base) / interval)
        if last - first > 100_000:
            raise InputError(f"contours: interval {interval!r} gives {last - first + 1} "
                             "levels; choose a larger one")
        return base + np.arange(first, last + 1) * interval

    def to_raster(self, cell_size, bounds=None):
        """An elevation grid sampled at cell centres (NaN outside the TIN).

        Parameters
        ----------
        cell_size : float
            Cell width and height, in CRS units.
        bounds : (xmin, ymin, xmax, ymax), optional
            The grid's extent; by default the TIN's extent grown to whole
            multiples of ``cell_size``.

        Returns
        -------
        Raster
            Write it with :func:`geotri.io.write_raster` (GeoTIFF).

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
        >>> r = tin.to_raster(2.0)
        >>> r.values.tolist(), r.transform
        ([[1.0, 3.0], [1.0, 3.0]], (0.0, 2.0, 0.0, 4.0, 0.0, -2.0))
        """
        if bounds is None:
            lo, hi = self.points.min(axis=0), self.points.max(axis=0)
            grid = raster_grid((lo[0], lo[1], hi[0], hi[1]), cell_size, snap=True)
        else:
            grid = raster_grid(bounds, cell_size)
        cx, cy = grid.cell_centres()
        return grid._replace(values=self.interpolate(cx, cy), crs=getattr(self, "crs", None))

    def volume(self, reference_z=0.0):
        """Cut and fill volumes between the TIN and the plane z = ``reference_z``.

        Exact for the piecewise-linear surface (each triangle is split where
        it crosses the plane).

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])  # z = x
        >>> [round(v, 12) for v in tin.volume(1.0)]
        [1.0, 1.0]
        """
        ref = float(reference_z)
        h = self.z[self.triangles] - ref
        area = self.areas
        cut = _positive_volume(h, area)
        fill = _positive_volume(-h, area)
        return Volume(float(math.fsum(cut.tolist())), float(math.fsum(fill.tolist())))


def raster_grid(bounds, cell_size, snap=False, crs=None):
    """A :class:`Raster` laid over ``bounds`` (values not yet filled in).

    With ``snap``, the bounds grow outwards to whole multiples of the cell
    size (grids of neighbouring runs then line up).
    """
    cell = float(cell_size)
    if not (math.isfinite(cell) and cell > 0):
        raise InputError(f"raster: cell size must be > 0, got {cell_size!r}")
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    if snap:
        xmin, ymin = math.floor(xmin / cell) * cell, math.floor(ymin / cell) * cell
        xmax, ymax = math.ceil(xmax / cell) * cell, math.ceil(ymax / cell) * cell
    elif not (xmax > xmin and ymax > ymin):
        raise InputError(f"raster: bounds {tuple(bounds)} are empty")
    cols = max(int(round((xmax - xmin) / cell)), 1)
    rows = max(int(round((ymax - ymin) / cell)), 1)
    if rows * cols > 400_000_000:
        raise InputError(f"raster: {rows} x {cols} cells is too many; "
                         "choose a larger cell size")
    return Raster(np.empty((rows, cols)), float(xmin), float(ymax), cell, crs)


def _positive_volume(h, area):
    """Volume of max(h, 0) over each triangle, h linear (corner values ``h``).

    With one corner above (h0 > 0 >= h1, h2), the part above is a corner
    tetrahedron-like wedge of volume area * h0^3 / (3 (h0 - h1)(h0 - h2));
    with two above, it is the whole signed volume minus the part below.
    """
    hs = np.sort(h, axis=1)[:, ::-1]                 # descending: h0 >= h1 >= h2
    h0, h1, h2 = hs[:, 0], hs[:, 1], hs[:, 2]
    whole = area * (h0 + h1 + h2) / 3.0
    out = np.zeros(len(h))
    all_up = h2 >= 0
    out[all_up] = whole[all_up]
    one = (h0 > 0) & (h1 <= 0)
    out[one] = area[one] * h0[one] ** 3 / (3.0 * (h0[one] - h1[one]) * (h0[one] - h2[one]))
    two = (h1 > 0) & (h2 < 0)
    below = area[two] * (-h2[two]) ** 3 / (3.0 * (h0[two] - h2[two]) * (h1[two] - h2[two]))
    out[two] = whole[two] + below
    return out


def _drop_repeats(coords):
    if len(coords) < 2:
        return coords
    keep = np.r_[True, (coords[1:] != coords[:-1]).any(axis=1)]
    return coords[keep]


# --- build_tin ----------------------------------------------------------------

def build_tin(points, *, z=None, breaklines=(), soft_breaklines=(), boundary=None, holes=(),
              crossing_z="min", merge_z="mean", z_tolerance=0.0, max_edge=None,
              min_angle=None, max_area=None, max_steiner=None, tolerance=0.0, progress=None):
    """Build a TIN from elevation points and breaklines.

    Parameters
    ----------
    points : array (n, 3) or (n, 2), sequence of shapely Points, or Layer
        Elevation points (PointZ geometries, or z from ``z`` / a Layer's z).
    z : array (n,), optional
        z of the points, when ``points`` has none (or to replace it).
    breaklines : Layer, LineString(s), or sequence of Layers
        Hard breaklines: their z (from the geometry, or the Layer's z field)
        is kept along them.  A feature without z is a soft breakline.
    soft_breaklines : as ``breaklines``
        Lines whose shape is kept as edges but whose z comes from the
        surface of the points and hard breaklines.
    boundary : Polygon(s) or Layer, optional
        The TIN covers only the inside (clipping points and lines).
    holes : Polygon(s) or Layers, optional
        Areas removed from the TIN (lakes); also without a boundary.
    crossing_z : {"min", "max", "mean", "first", "last", "error"}
        z of a vertex where hard breaklines cross ("first"/"last": by input
        order); "error" raises if their z differ by more than ``z_tolerance``.
    merge_z : same choices
        z of a vertex where rows with z were merged (``tolerance``, or
        exact duplicates), e.g. a point on a breakline vertex.
    z_tolerance : float
        Differences up to this are not reported as conflicts.
    max_edge : float, optional
        Peel hull triangles whose unconstrained boundary edge is longer
        (a concave outline).  Boundary and breakline edges are never peeled.
    min_angle, max_area, max_steiner : optional
        Quality refinement by :func:`geotri.refine`, after crossings, merges,
        clipping and ``max_edge``: a Steiner point on a breakline or the
        boundary takes z linearly along it, one inside from the triangle it
        falls in; its kind is ``steiner``.
    tolerance : float
        Input coordinates closer than this are merged into one vertex.
    progress : callable(fraction, message), optional

    Returns
    -------
    Tin

    Raises
    ------
    InputError
        Bad geometry types, points without z, non-finite values, text or
        complex z, a vertex of a 3D hard breakline with z NaN, unknown
        rules; the message names the layer and feature.
    GeotriError
        ``crossing_z="error"`` / ``merge_z="error"`` with conflicting z.
    DegenerateInputError
        Fewer than 3 distinct points, or all collinear.

    Examples
    --------
    Four corners and a ridge line across them at z = 10:

    >>> import shapely
    >>> corners = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]]
    >>> ridge = shapely.LineString([(0, 5, 10), (10, 5, 10)])
    >>> tin = build_tin(corners, breaklines=[ridge]).validate()
    >>> float(tin.interpolate(5, 5)), len(tin)
    (10.0, 4)
    """
    _check_rule(crossing_z, "crossing_z")
    _check_rule(merge_z, "merge_z")
    z_tolerance = _non_negative(z_tolerance, "z_tolerance")
    refine = {k: v for k, v in (("min_angle", min_angle), ("max_area", max_area),
                                ("max_steiner", max_steiner)) if v is not None}
    rows = _Rows()
    pxy, pz, pfid, pname = _point_layer(points, z)
    rows.add(pxy, pz, POINT, rows.add_layer(pname), pfid)
    hard_layers = _as_layers(breaklines, "breaklines")
    soft_layers = _as_layers(soft_breaklines, "soft_breaklines")
    boundary_layers = _as_layers(boundary, "boundary")
    hole_layers = _as_layers(holes, "holes")
    line_sets = [(layer, _line_parts(layer, soft=False)) for layer in hard_layers] + \
                [(layer, _line_parts(layer, soft=True)) for layer in soft_layers]
    data_xy = np.concatenate([pxy] + [xy for _, (parts, _) in line_sets for xy, _, _ in parts])
    domain = _domain(boundary_layers, hole_layers, data_xy)
    all_ends = []
    for layer, (parts, geoms) in line_sets:
        index = rows.add_layer(layer.name)
        clipped, ends = _clip_parts(geoms, parts, domain)
        all_ends.extend(ends)
        for xy, zz, fid in clipped:
            kind = np.where(np.isfinite(zz), HARD, SOFT).astype(np.int8)
            rows.add_chain(xy, zz, kind, index, fid, HARD if (kind == HARD).all() else SOFT)
    if domain is not None:
        domain = _ring_through(domain, all_ends, float(np.ptp(data_xy, axis=0).max()))
        _add_rings(rows, domain, boundary_layers, hole_layers)
    return _build(rows, domain, boundary_layers, crossing_z, merge_z, z_tolerance, max_edge,
                  tolerance, progress, refine)


def _non_negative(value, what):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected a number, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise InputError(f"{what}: expected a finite number >= 0, got {value!r}")
    return v


def _add_rings(rows, domain, boundary_layers, hole_layers):
    """The domain's rings as rows and segments (kind BOUNDARY, soft z)."""
    name = "+".join(layer.name for layer in boundary_layers + hole_layers)
    index = rows.add_layer(name)
    for polygon in shapely.get_parts(domain):
        for ring in shapely.get_rings(polygon):
            xy = shapely.get_coordinates(ring)[:-1]       # the closing row is the first
            if len(xy) < 3:
                continue
            first = rows.add(xy, np.full(len(xy), np.nan), BOUNDARY, index, -1)
            r = np.arange(first, first + len(xy), dtype=np.int64)
            rows.seg.append(np.stack([r, np.roll(r, -1)], axis=1))
            rows.seg_kind.append(np.full(len(xy), BOUNDARY, np.int8))


def _build(rows, domain, boundary_layers, crossing_z, merge_z, z_tolerance, max_edge,
           tolerance, progress, refine):
    xy, z, kind, layer, fid, seg, seg_kind = rows.arrays()
    tolerance = _non_negative(tolerance, "tolerance")
    cluster_of_row, first_row = _pslg.merge_vertices(xy, tolerance)
    n_clusters = len(first_row)
    has_z = np.isfinite(z) & ((kind == POINT) | (kind == HARD))
    cz, conflicts = _merge_z(cluster_of_row, z, has_z, n_clusters, merge_z, z_tolerance)
    if merge_z == "error" and conflicts:
        raise GeotriError(_conflict_message("merged points", conflicts, z, layer, fid,
                                            rows.names))
    cxy = xy[first_row]
    cseg, seg_kind, seg_row = _cluster_segments(cluster_of_row, seg, seg_kind)
    hard = np.isfinite(cz)
    soft = np.flatnonzero(~hard)
    hard_ids = np.flatnonzero(hard)
    hard_seg = _segments_within(cseg[seg_kind == HARD], hard, hard_ids)
    surface = _SurfaceCache(cxy[hard_ids], cz[hard_ids], hard_seg)
    cz[soft] = surface(cxy[soft])
    seeds = _hole_seeds(domain, cxy) if domain is not None else None
    tri = _triangulate(np.column_stack([cxy, cz]), cseg, seeds, domain is not None, progress)
    if len(tri) == 0:
        raise DegenerateInputError("no TIN: fewer than 3 distinct points, or all collinear")
    tin = Tin.__new__(Tin)
    tin._adopt(tri)
    _set_identity(tin, tri, first_row, cluster_of_row, kind, layer, fid, rows.names)
    _set_crossing_z(tin, tri, cxy, cz, cseg, seg_kind, seg_row, rows.names, crossing_z,
                    z_tolerance, surface, layer, fid)
    _set_edges(tin, seg_kind, seg_row, layer, fid)
    tin.merges = _merge_reports(conflicts, cz, cluster_of_row, tri, xy, z, layer, fid,
                                rows.names)
    if boundary_layers:
        tin.region = _regions(tin, boundary_layers)
    if max_edge is not None:
        _peel(tin, _non_negative(max_edge, "max_edge"))
    if refine:
        tin = _refined(tin, refine, seg_kind, seg_row, layer, fid, progress)
    return tin


def _refined(tin, options, seg_kind, seg_row, layer, fid, progress):
    """The TIN refined by geotri.refine; Steiner points get kind STEINER."""
    mesh = refine_mesh(tin, progress=progress, **options)
    out = Tin.__new__(Tin)
    out._adopt(mesh)
    added = len(mesh.points) - len(tin.points)
    out.layers = tin.layers
    out.vertex_layer = np.concatenate([tin.vertex_layer, np.full(added, -1, np.int64)])
    out.vertex_fid = np.concatenate([tin.vertex_fid, np.full(added, -1, np.int64)])
    out.vertex_kind = np.concatenate([tin.vertex_kind,
                                      np.full(added, STEINER, np.int8)]).astype(np.int8)
    out.crossings, out.merges, out.crs = tin.crossings, tin.merges, tin.crs
    _set_edges(out, seg_kind, seg_row, layer, fid)
    return out


def _triangulate(xyz, seg, seeds, clip, progress):
    """``geotri.triangulate`` of vertices + segments; plain Delaunay without any.

    (Without segments the two are the same triangulation; ``delaunay`` also
    sidesteps triangulate's segment-row lookup, which fails on zero segments
    in the version this was written against.)
    """
    if len(seg) == 0 and not clip:
        from .delaunay import delaunay
        return delaunay(xyz)
    return triangulate(xyz, seg, holes=seeds, exterior="remove" if clip else "keep",
                       progress=progress)


class _SurfaceCache:
    """The hard-data surface, triangulated on first use only."""

    def __init__(self, xy, z, seg):
        self.xy, self.z, self.seg = xy, z, seg

    def __call__(self, query):
        return _surface_z(self.xy, self.z, self.seg, np.asarray(query, np.float64).reshape(-1, 2))


def _cluster_segments(cluster_of_row, seg, seg_kind):
    """Segments in cluster indices, their kind and first row (for layer and
    feature); zero-length ones (both ends merged) dropped."""
    cseg = cluster_of_row[seg] if len(seg) else np.zeros((0, 2), np.int64)
    keep = cseg[:, 0] != cseg[:, 1]
    return np.ascontiguousarray(cseg[keep]), seg_kind[keep], seg[keep, 0]


def _segments_within(seg, member, ids):
    """Segments whose both ends are members, renumbered to positions in ``ids``."""
    both = member[seg].all(axis=1) if len(seg) else np.zeros(0, bool)
    position = np.full(len(member), -1, np.int64)
    position[ids] = np.arange(len(ids))
    return position[seg[both]].reshape(-1, 2)


def _set_identity(tin, tri, first_row, cluster_of_row, kind, layer, fid, names):
    cluster = tri.source_index
    made = cluster < 0
    row = np.where(made, -1, first_row[np.maximum(cluster, 0)])
    tin.source_index = row
    tin.vertex_of_input = tri.vertex_of_input[cluster_of_row]
    tin.layers = list(names)
    tin.vertex_layer = np.where(made, -1, layer[np.maximum(row, 0)])
    tin.vertex_fid = np.where(made, -1, fid[np.maximum(row, 0)])
    tin.vertex_kind = np.where(made, STEINER, kind[np.maximum(row, 0)]).astype(np.int8)


def _set_crossing_z(tin, tri, cxy, cz, cseg, seg_kind, seg_row, names, rule, z_tolerance,
                    surface, layer, fid):
    """z of vertices made where segments cross: the rule over the hard lines there."""
    vertex, segment = _segments_at_made_vertices(tin, tri)
    if len(vertex) == 0:
        return
    counts = np.bincount(vertex, minlength=len(tin.points))
    crossing = np.flatnonzero(counts >= 2)
    tin.vertex_kind[crossing] = CROSSING
    p = tin.points[vertex]
    a, b = cseg[segment, 0], cseg[segment, 1]
    along = _parameter(p, cxy[a], cxy[b])
    line_z = np.where(seg_kind[segment] == HARD, cz[a] + along * (cz[b] - cz[a]), np.nan)
    at_crossing = counts[vertex] >= 2
    z = tin.z.copy()
    hard = at_crossing & np.isfinite(line_z)
    reports = []
    if hard.any():
        v, s, values = vertex[hard], segment[hard], line_z[hard]
        order = np.lexsort((s, v))
        v, s, values = v[order], s[order], values[order]
        starts = np.flatnonzero(np.r_[True, v[1:] != v[:-1]])
        z[v[starts]] = _pick(values, starts, "first" if rule == "error" else rule)
        spread = np.maximum.reduceat(values, starts) - np.minimum.reduceat(values, starts)
        ends = np.r_[starts[1:], len(v)]
        for k in np.flatnonzero(spread > z_tolerance):
            sl = slice(starts[k], ends[k])
            r = seg_row[s[sl]]
            reports.append(Crossing(int(v[starts[k]]), float(tin.points[v[starts[k]], 0]),
                                    float(tin.points[v[starts[k]], 1]), float(z[v[starts[k]]]),
                                    tuple(values[sl].tolist()),
                                    tuple(names[i] for i in layer[r]),
                                    tuple(fid[r].tolist())))
        if rule == "error" and reports:
            raise GeotriError(_crossing_message(reports))
    only_soft = np.setdiff1d(crossing, vertex[hard])
    if len(only_soft):
        z[only_soft] = surface(tin.points[only_soft])
    tin.z = z
    tin.crossings = reports


def _segments_at_made_vertices(tin, tri):
    """Distinct (vertex, segment) pairs for the vertices geotri made."""
    es = edge_segments(tri)
    e = np.flatnonzero(es >= 0)
    starts = tri._tri[e]
    ends = tri._tri[e - e % 3 + (e % 3 + 1) % 3]
    made = tin.source_index < 0
    v = np.concatenate([starts[made[starts]], ends[made[ends]]])
    s = np.concatenate([es[e][made[starts]], es[e][made[ends]]])
    if len(v) == 0:
        return v, s
    pairs = np.unique(np.stack([v, s], axis=1), axis=0)
    return pairs[:, 0], pairs[:, 1]


def _parameter(p, a, b):
    """Position of ``p`` along a -> b, clipped to [0, 1]."""
    d = b - a
    length2 = (d * d).sum(axis=1)
    t = ((p - a) * d).sum(axis=1) / np.where(length2 > 0, length2, 1.0)
    return np.clip(t, 0.0, 1.0)


def _set_edges(tin, seg_kind, seg_row, layer, fid):
    """Kind, layer and feature of the breakline or ring along each half-edge."""
    es = edge_segments(tin)
    row = _lookup(seg_row, es)
    tin.edge_kind = _lookup(seg_kind, es).astype(np.int8)
    tin.edge_layer = _lookup(layer, row)
    tin.edge_fid = _lookup(fid, row)


def _lookup(values, index):
    """``values[index]`` with -1 (none) passed through."""
    out = np.full(len(index), -1, np.int64)
    has = index >= 0
    out[has] = values[index[has]]
    return out


def _merge_reports(conflicts, cz, cluster_of_row, tri, xy, z, layer, fid, names):
    reports = []
    for cluster, members in conflicts:
        vertex = int(tri.vertex_of_input[cluster])
        x, y = xy[members[0]]
        reports.append(MergeConflict(vertex, float(x), float(y), float(cz[cluster]),
                                     tuple(z[members].tolist()),
                                     tuple(names[i] for i in layer[members]),
                                     tuple(fid[members].tolist())))
    return reports


def _conflict_message(what, conflicts, z, layer, fid, names):
    shown = []
    for _, members in conflicts[:_SHOWN]:
        shown.append(" vs ".join(f"layer '{names[layer[r]]}' feature {int(fid[r])} "
                                 f"z={z[r]:g}" for r in members))
    more = f" and {len(conflicts) - _SHOWN} more" if len(conflicts) > _SHOWN else ""
    return f"{len(conflicts)} {what} with different z: " + "; ".join(shown) + more


def _crossing_message(reports):
    shown = []
    for c in reports[:_SHOWN]:
        shown.append(f"at ({c.x:.6g}, {c.y:.6g}): " + " vs ".join(
            f"layer '{n}' feature {f} z={v:g}" for n, f, v in zip(c.layers, c.fids, c.z_values)))
    more = f" and {len(reports) - _SHOWN} more" if len(reports) > _SHOWN else ""
    return (f"crossing_z='error': {len(reports)} breakline crossing(s) with different z: "
            + "; ".join(shown) + more)


def _regions(tin, boundary_layers):
    """Per triangle, the feature id of the first boundary feature containing it."""
    geoms = np.concatenate([layer.geometries for layer in boundary_layers])
    fids = np.concatenate([layer.fid for layer in boundary_layers])
    centroid = tin.points[tin.triangles].mean(axis=1)
    # The tree holds the centroids and the boundary features are the queries:
    # shapely then prepares each (large) polygon once, not per centroid.
    tree = shapely.STRtree(shapely.points(centroid))
    g, t = tree.query(geoms, predicate="intersects")
    region = np.full(len(tin), np.iinfo(np.int64).max, np.int64)
    np.minimum.at(region, t, g)
    found = region != np.iinfo(np.int64).max
    return np.where(found, fids[np.minimum(region, len(fids) - 1)], -1)


def _peel(tin, max_edge):
    """Remove hull triangles by the chi-shape rule, compacting the arrays."""
    removed = kernels.peel_long_edges(np.ascontiguousarray(tin.points[:, 0]),
                                      np.ascontiguousarray(tin.points[:, 1]), tin._tri,
                                      tin.halfedges, tin._fixed, max_edge)
    if not removed.any():
        return
    kept = np.flatnonzero(~removed)
    new_t = np.full(len(removed), -1, np.int64)
    new_t[kept] = np.arange(len(kept))
    edges = (3 * kept[:, None] + np.arange(3)).ravel()
    twin = tin.halfedges[edges]
    twin_t = np.where(twin >= 0, new_t[np.maximum(twin, 0) // 3], -1)
    tin.halfedges = np.where(twin_t >= 0, 3 * twin_t + twin % 3, -1).astype(np.int64)
    tin._tri = tin._tri[edges]
    tin._fixed = tin._fixed[edges]
    for name in ("edge_segment", "edge_kind", "edge_layer", "edge_fid"):
        if getattr(tin, name, None) is not None:
            setattr(tin, name, getattr(tin, name)[edges])
    tin.region = tin.region[kept]
    tin.clipped = True
    tin._domain = None          # the area is no longer the input's domain
    tin._locator = tin._measures = None
