"""TINs from elevation points and breaklines, and the products made from them.

:func:`build_tin` turns elevation points, hard breaklines (with z), soft
breaklines (shape only), a boundary and holes into a :class:`Tin`: a
:class:`~geotri.Triangulation` whose every vertex has a z and knows the
layer and feature it came from.  The steps:

1. *Rows.*  Every input coordinate becomes a row with its kind (point,
   hard breakline, soft breakline, boundary ring), layer and feature id.
   Breaklines are clipped to the domain (boundary minus holes) first, so
   that no constraint pokes out of it.  Replace polygons drop the points
   they cover and cut the hard breaklines away inside them; their rings
   join as hard breaklines at their z, tag rings as soft breaklines (see
   "replace and tag polygons" below; after step 6 the vertices inside a
   replace polygon get its z exactly and the triangles their tags).
2. *Merging.*  Rows closer than ``tolerance`` become one vertex
   (``geotri._pslg.merge_vertices``, the rule of ``geotri.triangulate``).
3. *Triangulation.*  ``geotri.triangulate`` in its vertex + segment form:
   crossings get a new vertex, a segment through a vertex is split there;
   the exterior of the boundary and the holes are cut away (hole seeds for
   the pieces of the convex hull outside the domain).  Without a
   ``tolerance`` the crossings are found first, from the lines and rings
   alone (:func:`prepare_lines`), so that they do not depend on the points;
   the triangulation then gets the pieces, which cross nothing.
4. *z where values meet.*  Each point and hard breakline vertex offers its
   own z to its vertex; each hard breakline offers its own z (linear along
   the segment) to every vertex lying inside one of its segments: where
   lines cross, where they overlap, where a line ends on another, where a
   point lies on a line (decided by the triangulation, exactly; for
   overlapping lines, which share edges, by exact collinearity).  Where a
   vertex is offered several values, ``crossing_z`` picks its z if a hard
   breakline is among them, ``merge_z`` if only points are; every place
   whose values differ by more than ``z_tolerance`` is listed, in
   ``Tin.crossings`` or ``Tin.merges`` respectively.
5. *Soft z.*  Vertices offered no z (soft breaklines, boundary rings,
   crossings of soft lines) get the z of the surface made by the points
   and hard breaklines alone, with their z as decided in step 4 (linear
   interpolation).  So a soft breakline changes the triangles but not the
   surface it lies on.  Beyond that surface (outside the convex hull of
   the points and hard breaklines) a vertex takes the z of the nearest
   point or hard breakline vertex, with an :class:`ExtrapolatedZWarning`
   naming the layers; a TIN all of whose vertices are so is refused.
6. *max_edge.*  Hull triangles with an unconstrained boundary edge longer
   than ``max_edge`` are peeled away (the chi-shape rule, see
   ``geotri._kernels.tin``); no vertex is lost.

Products: :meth:`Tin.interpolate` and :meth:`Tin.to_raster` (by ``method``:
linear, natural neighbour, Clough–Tocher; ``geotri._kernels.interp``),
:attr:`Tin.slope`, :attr:`Tin.aspect`, :meth:`Tin.contours`,
:meth:`Tin.volume`, and from :mod:`geotri.surface` :meth:`Tin.drape`,
:meth:`Tin.profile`, :meth:`Tin.surface_info` and :func:`cut_fill` (between
two TINs).  Writing them to files is :mod:`geotri.io`'s job.
"""
from __future__ import annotations

import functools
import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely

from . import _memory, _pslg
from ._parallel import each_slice
from ._kernels import deferred
from .constrained import triangulate
from .predicates import orient2d
from .refine import refine as refine_mesh
from ._options import CROSSING_RULES, METHODS
from ._validate import as_points, as_values, column_bounds
from .errors import DegenerateInputError, GeotriError, GeotriWarning, InputError
from .triangulation import MadeOnFirstUse, Triangulation

kernels = deferred("tin")
interp_kernels = deferred("interp")

__all__ = ["Layer", "Tin", "Crossing", "MergeConflict", "Contours", "Raster", "RasterPlan",
           "Volume", "ExtrapolatedZWarning", "build_tin", "raster_grid", "raster_shape",
           "raster_layout", "sample_raster",
           "interval_levels", "METHODS", "CROSSING_RULES", "SOURCE_NAMES", "cut_fill"]

# Kinds of vertices (``Tin.vertex_kind``) and of segments.
POINT, HARD, SOFT, BOUNDARY, CROSSING, STEINER = 0, 1, 2, 3, 4, 5
KIND_NAMES = ("point", "breakline", "soft breakline", "boundary", "crossing", "steiner")

_LINE_TYPES = ("LineString", "MultiLineString", "LinearRing")
_POLYGON_TYPES = ("Polygon", "MultiPolygon")
_POINT_TYPES = ("Point", "MultiPoint")
# Conflicts listed in an error message before "and N more".
_SHOWN = 5

MAX_LEVELS = 10_000                 # contour levels allowed by default
RASTER_BYTES_PER_CELL = 8 + 4       # float64 values, and the float32 copy for GeoTIFF
CHUNK_CELLS = 1 << 20               # raster cells sampled between progress reports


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
        One z per feature (e.g. a contour line's elevation field, a lake's
        water level); it overrides the geometries' own z.
    values : sequence, optional
        One value per feature (numbers or text): the value ``build_tin``'s
        ``tag`` polygons give the triangles inside them.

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
    values: np.ndarray = None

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
        if self.values is not None:
            values = np.asarray(self.values).reshape(-1)
            if len(values) != len(geoms):
                raise InputError(f"layer '{self.name}': {len(values)} values for "
                                 f"{len(geoms)} features")
            object.__setattr__(self, "values", values)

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
        # Views, not arrays, of one value: a point layer of 10**7 rows would
        # spend 8 bytes a row on its layer index.
        self.layer.append(np.broadcast_to(np.int64(layer), (len(self.xy[-1]),)))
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
        # One part (points alone) is used as it is: these arrays are
        # build_tin's own, and a copy of 10**7 rows costs 40 bytes a row.
        # (layer and fid may then be read-only views; nothing writes them.)
        cat = (lambda parts, empty: (parts[0] if len(parts) == 1 else np.concatenate(parts))
               if parts else empty)
        return (cat(self.xy, np.zeros((0, 2))), cat(self.z, np.zeros(0)),
                cat(self.kind, np.zeros(0, np.int8)), cat(self.layer, np.zeros(0, np.int64)),
                np.asarray(cat(self.fid, np.zeros(0, np.int64)), dtype=np.int64),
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
    elif _is_point_arrays(points):
        xy, _ = as_points(points.xy, f"layer '{points.name}'")
        values = None if points.z is None else np.asarray(points.z, dtype=np.float64)
        fid, name = np.asarray(points.fid, dtype=np.int64), points.name
    else:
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


def _is_point_arrays(value):
    # geotri.io.read_points's PointLayer, or any object of the same arrays:
    # 10**7 LiDAR points need not become 10**7 shapely Points and back.
    return all(hasattr(value, name) for name in ("xy", "z", "fid", "name"))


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


# --- where z values meet ----------------------------------------------------------
#
# Every z value offered for a vertex is a *claim*: each point and hard
# breakline row with z claims its vertex (rows merged by ``tolerance``, or
# exact duplicates, share one), and each hard breakline segment claims,
# with its own z interpolated there, every vertex lying inside it (an
# overlapping line's end, a T junction, a point on the line, a crossing).
# Where the claims of a vertex differ, one rule picks its z: ``crossing_z``
# if a hard breakline takes part, ``merge_z`` if only points do.

class MergeConflict(NamedTuple):
    """Points with different z that became one vertex (z chosen by ``merge_z``)."""

    vertex: int          # the output vertex (-1 if it was cut away)
    x: float
    y: float
    z: float             # the z chosen by ``merge_z``
    z_values: tuple      # the z of each point, in input order
    layers: tuple        # their layer names
    fids: tuple          # their feature ids
    kind: str = "duplicate"   # "duplicate" (same x, y) or "merged" (within tolerance)
    sources: tuple = ()       # what each z value is: "point" (see SOURCE_NAMES)


class Crossing(NamedTuple):
    """A vertex where a hard breakline meets a different z (chosen by ``crossing_z``).

    ``kind`` says how they met: "crossing" (breaklines cross at a vertex
    geotri made), "on breakline" (a point or another line's vertex lies
    inside a hard breakline's segment: overlapping lines, a T junction),
    "duplicate" (rows at the same x, y: a point on a breakline vertex, two
    lines sharing a vertex) or "merged" (rows within ``tolerance``).
    """

    vertex: int          # the output vertex (-1 if it was cut away)
    x: float
    y: float
    z: float             # the z chosen by ``crossing_z``
    z_values: tuple      # each value there, in input order
    layers: tuple        # the layer of each value
    fids: tuple          # the feature of each value
    kind: str = "crossing"
    sources: tuple = ()  # per value: "point", "breakline vertex" or "breakline"
    #                      (a line's own z inside one of its segments)


#: What a claimed z value is (``Crossing.sources``, ``MergeConflict.sources``).
SOURCE_NAMES = ("point", "breakline vertex", "breakline")
_FROM_POINT, _FROM_VERTEX, _FROM_LINE = 0, 1, 2


class _Graph(NamedTuple):
    """The TIN's input after merging: rows, the clusters they form, segments."""

    xy: np.ndarray              # (r, 2) per row
    z: np.ndarray               # (r,) NaN for rows without z
    kind: np.ndarray            # (r,) POINT, HARD, SOFT, BOUNDARY
    layer: np.ndarray           # (r,) index into names
    fid: np.ndarray             # (r,)
    names: list
    cluster_of_row: np.ndarray  # (r,) as geotri._pslg.merge_vertices
    first_row: np.ndarray       # (c,)
    seg: np.ndarray             # (k, 2) segments in clusters
    seg_kind: np.ndarray        # (k,) HARD, SOFT, BOUNDARY
    seg_rows: np.ndarray        # (k, 2) the rows each segment joins
    tolerance: float            # rows this close were merged (0: exact duplicates only)

    @property
    def n_clusters(self):
        return len(self.first_row)


class _Claims(NamedTuple):
    """z values claimed for sites: a cluster, or ``n_clusters + v`` for a
    vertex v that geotri made."""

    site: np.ndarray
    value: np.ndarray
    row: np.ndarray      # the row the value comes from (a segment: its first row)
    source: np.ndarray   # _FROM_POINT, _FROM_VERTEX, _FROM_LINE


def _check_rule(rule, what):
    if rule not in CROSSING_RULES:
        raise InputError(f"{what}: expected one of {CROSSING_RULES}, got {rule!r}")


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


def _own_claims(g):
    """A claim per point or hard breakline row: its own z, for its cluster."""
    claims = np.isfinite(g.z) & ((g.kind == POINT) | (g.kind == HARD))
    if claims.all():                    # every row (points alone): no copies
        # int32 rows where they fit: 4 bytes a point less at build_tin's peak.
        rows = np.arange(len(claims), dtype=np.int32 if len(claims) < 2 ** 31 else np.int64)
        site, value = g.cluster_of_row, g.z
    else:
        rows = np.flatnonzero(claims)
        site, value = g.cluster_of_row[rows], g.z[rows]
    del claims
    source = np.full(len(rows), _FROM_VERTEX, np.int8)
    source[g.kind[rows] == POINT] = _FROM_POINT
    return _Claims(site, value, rows, source)


def _line_claims(tin, tri, g, site_of_vertex):
    """A claim per hard segment and vertex inside it: the line's own z there.

    The triangulation decided (exactly) which vertices a segment passes
    through: its chain of edges.  The line's z comes from its own rows,
    not from the (perhaps conflicting) z of its end vertices.
    """
    if not (g.seg_kind == HARD).any():
        return _Claims(np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64),
                       np.zeros(0, np.int8))
    v, s = _vertices_on_segments(tri, g.seg_kind == HARD)
    v, s = _with_overlapping(v, s, tin.points, g.xy[g.first_row], g.seg,
                             _overlapping_pairs(g.xy[g.first_row], g.seg, g.seg_kind == HARD))
    ends = tri.vertex_of_input[g.seg[s]].reshape(-1, 2)
    inside = (v != ends[:, 0]) & (v != ends[:, 1])
    v, s = v[inside], s[inside]
    cxy = g.xy[g.first_row]
    t = _parameter(tin.points[v], cxy[g.seg[s, 0]], cxy[g.seg[s, 1]])
    za, zb = g.z[g.seg_rows[s, 0]], g.z[g.seg_rows[s, 1]]
    site = v if site_of_vertex is None else site_of_vertex[v]
    return _Claims(site, za + t * (zb - za), g.seg_rows[s, 0],
                   np.full(len(v), _FROM_LINE, np.int8))


def _overlapping_pairs(xy, seg, member):
    """Pairs ``(s, t)``, both ways, of member segments that overlap along a
    stretch: exactly collinear, their spans sharing more than a point.

    The triangulation gives shared edges one segment only; these pairs
    restore the other one.
    """
    ids = np.flatnonzero(member)
    if len(ids) < 2:
        return np.zeros((0, 2), np.int64)
    a, b = xy[seg[ids, 0]], xy[seg[ids, 1]]
    tree = shapely.STRtree(shapely.linestrings(np.stack([a, b], axis=1)))
    i, j = tree.query(tree.geometries)               # bounding boxes meet
    keep = i < j
    i, j = i[keep], j[keep]
    collinear = (orient2d(a[i], b[i], a[j]) == 0) & (orient2d(a[i], b[i], b[j]) == 0)
    i, j = i[collinear], j[collinear]
    axis = _span_axis(a[i], b[i])
    rows = np.arange(len(i))
    lo_i, hi_i = _span(a[i], b[i], axis, rows)
    lo_j, hi_j = _span(a[j], b[j], axis, rows)
    overlap = np.maximum(lo_i, lo_j) < np.minimum(hi_i, hi_j)
    pairs = np.stack([ids[i[overlap]], ids[j[overlap]]], axis=1)
    return np.concatenate([pairs, pairs[:, ::-1]])


def _span_axis(a, b):
    """0 where a segment is not vertical (its x span decides), else 1."""
    return (a[:, 0] == b[:, 0]).astype(np.int64)


def _span(a, b, axis, rows):
    return (np.minimum(a[rows, axis], b[rows, axis]), np.maximum(a[rows, axis], b[rows, axis]))


def _with_overlapping(v, s, points, xy, seg, pairs):
    """The (vertex, segment) pairs plus, for each, the segments overlapping
    ``s`` whose span holds the vertex strictly inside."""
    if len(pairs) == 0 or len(v) == 0:
        return v, s
    pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    first = np.searchsorted(pairs[:, 0], s, side="left")
    count = np.searchsorted(pairs[:, 0], s, side="right") - first
    pv = np.repeat(v, count)
    pick = np.repeat(first - np.cumsum(count) + count, count) + np.arange(count.sum())
    other = pairs[pick, 1]
    a, b = xy[seg[other, 0]], xy[seg[other, 1]]
    axis = _span_axis(a, b)
    rows = np.arange(len(other))
    lo, hi = _span(a, b, axis, rows)
    at = points[pv, axis]
    inside = (lo < at) & (at < hi)
    return _distinct_pairs(np.concatenate([v, pv[inside]]), np.concatenate([s, other[inside]]))


def _joined(a, b):
    if len(b.site) == 0:                # no line claims: no copy of a
        return a
    return _Claims(*(np.concatenate([x, y]) for x, y in zip(a, b)))


def _resolve_z(claims, n_sites, crossing_z, merge_z, z_tolerance):
    """z per site from its claims, and the sites whose claims disagree.

    Returns ``(z, groups)``: z is NaN for a site without claims; groups
    (``_Groups``) the sites whose values spread more than ``z_tolerance``.
    """
    out = np.full(n_sites, np.nan)
    if len(claims.site) == 0:
        return out, _Groups.none()
    # A site with one claim takes its value; only the others are sorted (a
    # TIN of points has one claim a vertex but where rows repeat a point).
    # Every site takes one of its values first (shared ones are overwritten
    # below): no index arrays of the single claims.
    out[claims.site] = claims.value
    is_shared = kernels.shared_sites(claims.site, n_sites)
    shared = np.flatnonzero(is_shared[claims.site])
    del is_shared
    if len(shared) == 0:
        return out, _Groups.none()
    order = shared[np.lexsort((claims.row[shared], claims.site[shared]))]
    site, values = claims.site[order], claims.value[order]
    starts = np.flatnonzero(np.r_[True, site[1:] != site[:-1]])
    ends = np.r_[starts[1:], len(site)]
    lo, hi = np.minimum.reduceat(values, starts), np.maximum.reduceat(values, starts)
    by_line = np.maximum.reduceat(claims.source[order] != _FROM_POINT, starts)
    chosen = np.where(by_line, _pick(values, starts, crossing_z), _pick(values, starts, merge_z))
    del values
    site = site[starts]
    # Equal claims keep their value exactly (a mean of equal floats need not).
    out[site] = np.where(hi == lo, lo, np.clip(chosen, lo, hi))
    disagree = hi - lo > z_tolerance
    sizes = ends - starts
    # Duplicates with other z (multiple returns) usually all disagree: then
    # the members are `order` itself, not a copy.
    members = order if disagree.all() else order[np.repeat(disagree, sizes)]
    sizes = sizes[disagree]
    return out, _Groups(site[disagree], np.r_[0, np.cumsum(sizes)],
                        by_line[disagree].astype(bool), members)


class _Groups(NamedTuple):
    """Sites whose claims disagree: group k is site ``site[k]``, its claims
    ``members[offsets[k]:offsets[k + 1]]`` (input order), decided by
    crossing_z if ``by_line[k]`` else by merge_z."""

    site: np.ndarray
    offsets: np.ndarray
    by_line: np.ndarray
    members: np.ndarray

    @classmethod
    def none(cls):
        empty = np.zeros(0, np.int64)
        return cls(empty, np.zeros(1, np.int64), np.zeros(0, bool), empty)


_KINDS = ("crossing", "on breakline", "merged", "duplicate")


def _conflict_reports(groups, claims, site_z, tri, points, g):
    """``(crossings, merges)``: a Crossing or MergeConflict per disagreeing site
    (a cluster, or ``n_clusters + v`` for a vertex v that geotri made), as
    lazy sequences over arrays: 3 M duplicates with other z (30 % of a
    10**7-point cloud) would otherwise be 3 M Python objects."""
    site, made = groups.site, groups.site >= g.n_clusters
    cluster = np.where(made, 0, site)
    vertex = np.where(made, site - g.n_clusters,
                      cluster if tri._vertex_of_input is None else tri.vertex_of_input[cluster])
    del cluster
    offsets, members = groups.offsets, groups.members
    sizes = np.diff(offsets)
    rows, sources = claims.row[members], claims.source[members]
    kind = np.zeros(len(site), np.int8)
    if len(site):
        from_line = np.maximum.reduceat(sources == _FROM_LINE, offsets[:-1])
        kind = np.where(made, 0, np.where(from_line, 1, np.where(
            _moved_groups(g, rows, sources, sizes, offsets), 2, 3))).astype(np.int8)
    columns = {"vertex": vertex, "x": points[vertex, 0], "y": points[vertex, 1],
               "z": site_z[site], "kind": kind, "offsets": offsets,
               "value": claims.value[members], "layer": g.layer[rows], "fid": g.fid[rows],
               "source": sources}
    crossings = _Reports(Crossing, columns, np.flatnonzero(groups.by_line), g.names)
    merges = _Reports(MergeConflict, columns, np.flatnonzero(~groups.by_line), g.names)
    return crossings, merges


def _moved_groups(g, rows, sources, sizes, offsets):
    """Per group: does an own row (not from a line) lie at another xy than the
    group's first own row?  Only rows merged by ``tolerance`` can: a cluster
    of exact duplicates shares its xy (and this saves two coordinate arrays
    per claim at build_tin's peak)."""
    if g.tolerance == 0:
        return np.zeros(len(sizes), bool)
    own = sources != _FROM_LINE
    first_own = rows[offsets[:-1]]        # without a line claim, the first is own
    moved = own & (g.xy[rows] != g.xy[np.repeat(first_own, sizes)]).any(axis=1)
    return np.maximum.reduceat(moved, offsets[:-1])


class _Reports(Sequence):
    """Crossing or MergeConflict reports made from arrays when read: a
    sequence (``len``, indexing, slicing, iteration, ``== []``), and
    ``kind_counts()`` without making them."""

    def __init__(self, report, columns, groups, names):
        self._report, self._columns, self._groups, self._names = report, columns, groups, names

    @classmethod
    def none(cls, report):
        return cls(report, None, np.zeros(0, np.int64), [])

    def __len__(self):
        return len(self._groups)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        c, group = self._columns, int(self._groups[k])
        a, b = c["offsets"][group], c["offsets"][group + 1]
        return self._report(
            int(c["vertex"][group]), float(c["x"][group]), float(c["y"][group]),
            float(c["z"][group]), tuple(c["value"][a:b].tolist()),
            tuple(self._names[i] for i in c["layer"][a:b]), tuple(c["fid"][a:b].tolist()),
            _KINDS[c["kind"][group]], tuple(SOURCE_NAMES[s] for s in c["source"][a:b]))

    def __eq__(self, other):
        return isinstance(other, Sequence) and list(self) == list(other)

    def __repr__(self):
        return f"[{len(self)} {self._report.__name__} reports]"

    def kind_counts(self):
        """``{kind: count}``, in the order the kinds first appear."""
        if not len(self):
            return {}
        kinds = self._columns["kind"][self._groups]
        values, first = np.unique(kinds, return_index=True)
        counts = np.bincount(kinds, minlength=len(_KINDS))
        return {_KINDS[k]: int(counts[k]) for k in values[np.argsort(first)]}


def _raise_for_error_rules(crossings, merges, crossing_z, merge_z):
    if merge_z == "error" and merges:
        raise GeotriError(_conflict_message("merge_z", "merged points with different z",
                                            merges))
    if crossing_z == "error" and crossings:
        raise GeotriError(_conflict_message(
            "crossing_z", "place(s) where a hard breakline meets a different z "
            "(a crossing line, an overlapping line, a point on it)", crossings))


def _conflict_message(rule, what, reports):
    shown = [f"at ({c.x:.6g}, {c.y:.6g}), {c.kind}: " + " vs ".join(
        f"layer '{n}' feature {f} z={v:g}" for n, f, v in zip(c.layers, c.fids, c.z_values))
        for c in reports[:_SHOWN]]
    more = f" and {len(reports) - _SHOWN} more" if len(reports) > _SHOWN else ""
    return f"{rule}='error': {len(reports)} {what}: " + "; ".join(shown) + more


# --- the surface used for soft vertices ----------------------------------------

_LOCATING = threading.Lock()


class _Locator:
    """Linear interpolation on a triangulation (grid of triangle buckets)."""

    def __init__(self, points, triangles, halfedges, z):
        self.xy = np.ascontiguousarray(points, dtype=np.float64)
        self.z = np.ascontiguousarray(z, dtype=np.float64)
        self.tri = np.ascontiguousarray(np.asarray(triangles, np.int64).ravel())
        self.half = np.ascontiguousarray(halfedges, dtype=np.int64)
        m = max(len(self.tri) // 3, 1)
        lo, hi = column_bounds(points) if len(points) else (np.zeros(2), np.ones(2))
        span = np.maximum(hi - lo, 1e-300)
        # About four triangles per cell: a query tests a handful of them, and
        # each triangle's box overlaps few cells.  (At one a cell the lists
        # took 190 bytes a vertex: 1.1 GB at 6 M points, for the same speed.)
        cell = float(max(math.sqrt(4 * span[0] * span[1] / m), span.max() / 4096, 1e-300))
        self.nx = int(min(span[0] / cell, 4096)) + 1
        self.ny = int(min(span[1] / cell, 4096)) + 1
        self.cell = max(cell, float(span[0] / self.nx), float(span[1] / self.ny))
        self.nx = int(span[0] / self.cell) + 1
        self.ny = int(span[1] / self.cell) + 1
        self.x0, self.y0 = float(lo[0]), float(lo[1])
        self.start, self.items = kernels.triangle_grid(self.xy, self.tri, self.x0,
                                                       self.y0, self.cell, self.nx, self.ny)

    def __call__(self, qx, qy, z=None):
        qx = np.ascontiguousarray(qx, dtype=np.float64).ravel()
        qy = np.ascontiguousarray(qy, dtype=np.float64).ravel()
        return kernels.interpolate_linear(self.xy, self.z if z is None else z,
                                          self.tri, self.half, self.start, self.items, self.x0,
                                          self.y0, self.cell, self.nx, self.ny, qx, qy)


class _Surface:
    """What a smooth method needs beyond the linear locator
    (``geotri._kernels.interp``), made once per TIN and method.

    ``natural``: the barrier half-edges its neighbourhoods stop at (every
    constraint, and the boundary).  ``cubic``: the hard breakline
    half-edges (its seams, with the boundary) and the gradient of every
    triangle corner, estimated per side of the seams.
    """

    def __init__(self, tin, method):
        self.code = METHODS.index(method)
        half = np.ascontiguousarray(tin.halfedges, dtype=np.int64)
        self.grad = np.zeros((1, 2))
        self.bound = float(np.abs(tin.z).max(initial=0.0))
        if method == "natural":
            self.barrier = np.ascontiguousarray(tin._fixed | (half < 0))
        elif method == "cubic":
            kind = np.ascontiguousarray(tin.edge_kind)
            self.barrier = hard = interp_kernels.both_sides(kind, half, HARD)
            xy = np.ascontiguousarray(tin.points, dtype=np.float64)
            z = np.ascontiguousarray(tin.z, dtype=np.float64)
            tri = np.ascontiguousarray(tin._tri, dtype=np.int64)
            # A cubic may overshoot its vertices; its control points bound it.
            self.grad, bound = interp_kernels.corner_gradients(xy, z, tri, half, hard)
            self.bound = max(self.bound, bound)
        else:
            self.barrier = np.zeros(half.size, np.bool_)


def _check_method(method):
    if method not in METHODS:
        raise InputError(f"interpolation method must be one of {', '.join(METHODS)}; "
                         f"got {method!r}")
    return method


def _surface_z(hard_xy, hard_z, hard_seg, query_xy):
    """z of the surface of the hard data at ``query_xy``; nearest outside it.

    Returns ``(z, outside, (surface, triangle))``: ``outside`` marks the
    queries beyond the surface (its convex hull, or all of them when the
    hard data has no triangles), which take the z of the nearest hard
    vertex; ``surface`` is the triangulation (None without one) and
    ``triangle`` the one each query's z came from (-1 outside).
    """
    out = np.full(len(query_xy), np.nan)
    surface, where = None, np.full(len(query_xy), -1, np.int64)
    if len(query_xy) == 0:
        return out, np.zeros(0, bool), (surface, where)
    # Degenerate hard data has no surface (every query takes the nearest z);
    # it is not triangulated at all, rather than triangulated with its
    # warning silenced: warning filters are process-wide, and QGIS runs
    # algorithms on several threads at once.
    if _spans_an_area(hard_xy):
        surface = _triangulate(np.column_stack([hard_xy, hard_z]), hard_seg, None, False, None)
        values, where = _Locator(surface.points, surface.triangles, surface.halfedges,
                                 surface.z)(query_xy[:, 0], query_xy[:, 1])
        out[:] = values
    outside = np.isnan(out)
    missing = np.flatnonzero(outside)
    if len(missing) and len(hard_xy):
        tree = shapely.STRtree(shapely.points(hard_xy))
        pairs = tree.query_nearest(shapely.points(query_xy[missing]))
        _, first = np.unique(pairs[0], return_index=True)
        out[missing[pairs[0][first]]] = hard_z[pairs[1][first]]
    return out, outside, (surface, where)


def _spans_an_area(xy):
    """Are three of the points ``xy`` not collinear (by the exact orientation)?"""
    if len(xy) < 3:
        return False
    other = np.flatnonzero((xy != xy[0]).any(axis=1))
    return len(other) > 0 and bool((orient2d(xy[0], xy[other[0]], xy) != 0).any())


class ExtrapolatedZWarning(GeotriWarning):
    """TIN vertices without z of their own lie beyond the points and hard
    breaklines: they take the z of the nearest point or breakline vertex.

    Attributes: ``count`` (vertices), ``layers`` (``(layer, role, count)``
    per layer they lie on) and ``locations`` (the first few ``(x, y)``).
    """

    def __init__(self, message, count=0, layers=(), locations=()):
        super().__init__(message)
        self.count, self.layers, self.locations = count, tuple(layers), tuple(locations)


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


class RasterPlan(NamedTuple):
    """A grid laid over a surface whose cells are sampled only when asked for.

    The layout of a :class:`Raster` without its values: ``window`` samples
    any block of cells, so a writer can fill a GeoTIFF tile by tile and a
    grid far larger than memory never exists whole
    (:func:`geotri.io.write_raster`).  ``to_raster`` samples every cell
    into a :class:`Raster`; a window's cells get exactly the values they
    get there.

    Attributes
    ----------
    x0, y0, cell_size, crs
        As for :class:`Raster` (west edge, north edge).
    rows, cols : int
    sample : callable(x, y) -> ndarray
        z at cell centres (arrays of one shape); NaN where there is none.
    z_bound : float
        No sampled value is larger in magnitude (for a TIN, its largest
        abs(z): linear interpolation stays within its vertices' range).
    fill : callable(row0, row1, col0, col1) -> ndarray, optional
        The cells of a window, as ``sample`` gives them at their centres,
        made another way (a TIN's plan rasterises its triangles: no search
        per cell).

    Examples
    --------
    >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
    >>> plan = tin.raster_plan(1.0)
    >>> plan.shape, plan.window(0, 1, 1, 3).tolist()
    ((4, 4), [[1.5, 2.5]])
    """

    x0: float
    y0: float
    cell_size: float
    rows: int
    cols: int
    sample: object
    crs: object = None
    z_bound: float = math.inf
    fill: object = None

    @property
    def shape(self):
        return (self.rows, self.cols)

    @property
    def transform(self):
        """The GDAL geotransform ``(x0, cell, 0, y0, 0, -cell)``."""
        return (self.x0, self.cell_size, 0.0, self.y0, 0.0, -self.cell_size)

    def window(self, row0, row1, col0=0, col1=None):
        """The sampled values of rows ``row0:row1`` and columns ``col0:col1``."""
        col1 = self.cols if col1 is None else col1
        if self.fill is not None:
            return self.fill(row0, row1, col0, col1)
        x = self.x0 + (np.arange(col0, col1) + 0.5) * self.cell_size
        y = self.y0 - (np.arange(row0, row1) + 0.5) * self.cell_size
        cx, cy = np.meshgrid(x, y)
        return self.sample(cx, cy)

    def to_raster(self, progress=None):
        """Every cell sampled into a :class:`Raster`, a block of rows at a time.

        Raises an :class:`InputError` giving the grid's size, before
        anything is allocated, when it would not fit in memory
        (``RASTER_BYTES_PER_CELL`` per cell).  ``progress``: as for
        :meth:`Tin.to_raster`.
        """
        _require_raster_memory(self.rows, self.cols, self.cell_size)
        grid = Raster(np.empty(self.shape), self.x0, self.y0, self.cell_size, self.crs)
        _fill_by_rows(grid.values, self.window, progress)
        return grid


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
    crossings : sequence of Crossing
        Every vertex where a hard breakline meets a z differing by more than
        ``z_tolerance`` (``kind``: crossing, on breakline, duplicate,
        merged), with the z ``crossing_z`` chose.
    merges : sequence of MergeConflict
        Every vertex where points alone (duplicates, or merged by
        ``tolerance``) have z differing by more than ``z_tolerance``, with
        the z ``merge_z`` chose.  Both are sequences whose reports are made
        when read (``kind_counts()`` counts them by kind without that).
    crs : pyproj.CRS or None
        Set by :mod:`geotri.io` when the TIN comes from files.
    crossing_index : (n,) int64
        For a vertex made where breaklines cross, its number among the
        crossings of the lines alone (``prepare_lines``: they are found
        before the points join, so they do not depend on them); -1 for the
        others, and for all with a ``tolerance`` (then the crossings are
        made with the points).  With ``source_index``, a name for every
        vertex.
    tags : (m,) numpy.ma.MaskedArray or None
        With ``build_tin(tag=...)``: per triangle the value of the tag
        polygon it lies in (int64, float64 or text, as the values are),
        masked for the triangles outside every tag polygon; else None.
    """

    # Made on first use (also for a Tin made straight from arrays).
    _locator = _measures = crs = None
    tags = None
    # All -1 until set (no breakline or ring along any edge): a TIN of points
    # alone would spend 100 bytes a point on them.
    edge_kind = MadeOnFirstUse(lambda t: np.full(t._edge_count, -1, np.int8))
    edge_layer = MadeOnFirstUse(lambda t: np.full(t._edge_count, -1, np.int64))
    edge_fid = MadeOnFirstUse(lambda t: np.full(t._edge_count, -1, np.int64))
    crossing_index = MadeOnFirstUse(lambda t: np.full(len(t.points), -1, np.int64))

    def _adopt(self, tri):
        self.__dict__.update(tri.__dict__)
        self.crossings, self.merges = _Reports.none(Crossing), _Reports.none(MergeConflict)
        self.crs = None
        self._locator = None
        self._measures = None
        self.__dict__.pop("_smooth", None)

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
            m = len(self._tri) // 3
            measures = TriangleMeasures(*(np.empty(m) for _ in TriangleMeasures._fields))
            each_slice(lambda t0, t1: kernels.triangle_measures(x, y, z, self._tri, t0, t1,
                                                                *measures), m)
            self._measures = measures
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

    def interpolate(self, x, y, method="linear"):
        """Interpolation of z at points; NaN outside the TIN.

        Parameters
        ----------
        x, y : array_like
            Coordinates in the TIN's CRS (any matching shapes).
        method : {"linear", "natural", "cubic"}
            ``linear``: the plane of the triangle the point lies in.
            ``natural``: Sibson's natural-neighbour interpolation (C1
            away from the vertices and the constraints), with the
            constrained natural neighbours: the neighbourhood of a point
            stops at every constraint edge (hard or soft breakline,
            boundary ring) and at the TIN's boundary, so nothing is taken
            from the far side of a line (C0 across it).  ``cubic``: Clough–Tocher patches, C1 everywhere except
            across hard breaklines (C0 there), with vertex gradients fitted
            per side of them (a weighted least-squares quadratic through
            each vertex and its neighbours on that side); it may overshoot
            the vertices' z range.  All three are exact for planes, agree
            with the linear method's value at every vertex (its z, bit for
            bit) and along hard breaklines (the line's z), and are NaN
            outside the TIN.  At the TIN's boundary, ``natural`` is linear
            along the boundary edges; ``cubic`` follows the edge's cubic
            from its end gradients (one-sided there).

        Returns
        -------
        ndarray of float64, shaped like ``x``.  At a vertex, exactly its z.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 4], [2, 2, 6]])
        >>> tin.interpolate([1, 0, 5], [1, 2, 5]).tolist()
        [3.0, 4.0, nan]
        >>> tin.interpolate([1, 0.5], [1, 1.5], method="natural").round(12).tolist()
        [3.0, 3.5]
        """
        surface = self._surface(method)
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        with _LOCATING:          # once, also when raster windows are sampled on threads
            if self._locator is None:
                self._locator = _Locator(self.points, self.triangles, self.halfedges, self.z)
        qx, qy = np.ascontiguousarray(x.ravel()), np.ascontiguousarray(y.ravel())
        values, where = self._locator(qx, qy, self.z)
        if surface.code:            # the smooth value, in the triangle the point lies in
            loc = self._locator
            values = interp_kernels.interpolate_method(
                surface.code, loc.xy, np.ascontiguousarray(self.z, dtype=np.float64), loc.tri,
                loc.half, surface.barrier, surface.grad, where, values, qx, qy)
        return values.reshape(x.shape)

    def _surface(self, method):
        """The :class:`_Surface` of ``method``, made on first use."""
        _check_method(method)
        with _LOCATING:
            surfaces = self.__dict__.setdefault("_smooth", {})
            if method not in surfaces:
                surfaces[method] = _Surface(self, method)
            return surfaces[method]

    def contours(self, interval=None, levels=None, base=0.0, *, max_levels=MAX_LEVELS,
                 progress=None):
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
        max_levels : int
            More levels than this (10,000 by default) raise an
            :class:`InputError` giving their count: usually an interval
            in the wrong unit.  Each level is one pass over the triangles.
        progress : callable(fraction, message), optional
            Called after each level; an exception it raises (a cancel)
            stops the work and propagates.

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
        levels = self._levels(interval, levels, base, max_levels)
        x = np.ascontiguousarray(self.points[:, 0])
        y = np.ascontiguousarray(self.points[:, 1])
        z = np.ascontiguousarray(self.z, dtype=np.float64)
        lines, out_levels = [], []
        for k, level in enumerate(levels):
            if progress is not None:
                progress(k / len(levels), "contours")
            px, py, start, _ = kernels.contour_level(x, y, z, self._tri, self.halfedges,
                                                     float(level))
            for a, b in zip(start[:-1], start[1:]):
                coords = _drop_repeats(np.column_stack([px[a:b], py[a:b]]))
                if len(coords) >= 2:
                    lines.append(np.column_stack([coords, np.full(len(coords), level)]))
                    out_levels.append(float(level))
        geoms = np.empty(len(lines), dtype=object)
        geoms[:] = [shapely.LineString(c) for c in lines]
        return Contours(geoms, np.array(out_levels, dtype=np.float64))

    def _levels(self, interval, levels, base, max_levels):
        if (interval is None) == (levels is None):
            raise InputError("contours: give either interval or levels")
        if levels is not None:
            values = np.unique(np.asarray(levels, dtype=np.float64).ravel())
            if not np.isfinite(values).all():
                raise InputError("contours: levels must be finite numbers")
            if len(values) > max_levels:
                raise InputError(f"contours: {len(values):,} levels, more than max_levels="
                                 f"{max_levels:,}")
            return values
        return interval_levels(float(np.min(self.z)), float(np.max(self.z)), interval, base,
                               max_levels)

    def to_raster(self, cell_size, bounds=None, *, method="linear", progress=None):
        """An elevation grid sampled at cell centres (NaN outside the TIN).

        Parameters
        ----------
        cell_size : float
            Cell width and height, in CRS units.
        bounds : (xmin, ymin, xmax, ymax), optional
            The grid's extent; by default the TIN's extent grown to whole
            multiples of ``cell_size``.
        method : {"linear", "natural", "cubic"}
            As for :meth:`interpolate` (each cell gets exactly the value it
            gives at the cell's centre).
        progress : callable(fraction, message), optional
            Called between blocks of rows (about a million cells each); an
            exception it raises (a cancel) stops the work and propagates.

        Returns
        -------
        Raster
            Write it with :func:`geotri.io.write_raster` (GeoTIFF).

        Raises
        ------
        InputError
            A grid that would not fit in memory (see :func:`raster_grid`),
            before any of it is allocated.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
        >>> r = tin.to_raster(2.0)
        >>> r.values.tolist(), r.transform
        ([[1.0, 3.0], [1.0, 3.0]], (0.0, 2.0, 0.0, 4.0, 0.0, -2.0))
        """
        return self.raster_plan(cell_size, bounds, method=method).to_raster(progress)

    def raster_plan(self, cell_size, bounds=None, *, method="linear"):
        """The grid of :meth:`to_raster`, sampled only window by window.

        Same parameters and layout; for rasters larger than memory (written
        tile by tile by :func:`geotri.io.write_raster`).

        Returns
        -------
        RasterPlan

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
        >>> plan = tin.raster_plan(2.0)
        >>> plan.shape, plan.window(0, 2).tolist() == tin.to_raster(2.0).values.tolist()
        ((2, 2), True)
        """
        if bounds is None:
            lo, hi = column_bounds(self.points)
            bounds, snap = (lo[0], lo[1], hi[0], hi[1]), True
        else:
            snap = False
        x0, y0, rows, cols = raster_layout(bounds, cell_size, snap)
        surface = self._surface(method)
        return RasterPlan(x0, y0, float(cell_size), rows, cols,
                          functools.partial(self.interpolate, method=method),
                          getattr(self, "crs", None), surface.bound,
                          _Rasterizer(self, x0, y0, float(cell_size), rows, cols, surface))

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

    # --- surface information (geotri.surface) ------------------------------------

    def drape(self, geometries, *, progress=None):
        """3-D geometries following the surface exactly: see :func:`geotri.surface.drape`.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])   # z = x
        >>> tin.drape([shapely.Point(1.5, 1)])[0].wkt
        'POINT Z (1.5 1 1.5)'
        """
        from . import surface

        return surface.drape(self, geometries, progress=progress)

    def profile(self, line, step=None):
        """Distance and z along a line: see :func:`geotri.surface.profile`.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])   # z = x
        >>> tin.profile(shapely.LineString([(0, 1), (2, 1)])).z.tolist()
        [0.0, 1.0, 2.0]
        """
        from . import surface

        return surface.profile(self, line, step)

    def surface_info(self, geometries, reference_z=0.0, *, progress=None):
        """z, z range, 3-D lengths, slopes, 3-D areas and volumes of features:
        see :func:`geotri.surface.surface_info`.

        Examples
        --------
        >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])   # z = x
        >>> tin.surface_info([shapely.Point(1.5, 1)]).z.tolist()
        [1.5]
        """
        from . import surface

        return surface.surface_info(self, geometries, reference_z, progress=progress)


def raster_grid(bounds, cell_size, snap=False, crs=None):
    """A :class:`Raster` laid over ``bounds`` (values not yet filled in).

    With ``snap``, the bounds grow outwards to whole multiples of the cell
    size (grids of neighbouring runs then line up).  A grid that would not
    fit in memory (``RASTER_BYTES_PER_CELL`` per cell: its float64 values
    and the float32 copy written to GeoTIFF) raises an :class:`InputError`
    giving its size, before anything is allocated.

    Examples
    --------
    >>> raster_grid((0, 0, 10, 5), 2.5).values.shape
    (2, 4)
    """
    xmin, ymax, rows, cols = raster_shape(bounds, cell_size, snap)
    return Raster(np.empty((rows, cols)), xmin, ymax, float(cell_size), crs)


def raster_shape(bounds, cell_size, snap=False):
    """``(west, north, rows, cols)`` of :func:`raster_grid`, checked that it
    fits in memory, without allocating it.

    Examples
    --------
    >>> raster_shape((0, 0, 10, 5), 2.5)
    (0.0, 5.0, 2, 4)
    """
    xmin, ymax, rows, cols = raster_layout(bounds, cell_size, snap)
    _require_raster_memory(rows, cols, cell_size)
    return xmin, ymax, rows, cols


def _require_raster_memory(rows, cols, cell_size):
    _memory.require_memory(rows * cols * RASTER_BYTES_PER_CELL,
                           f"raster: {rows:,} x {cols:,} cells ({rows * cols:,}) of "
                           f"{float(cell_size):g}")


def raster_layout(bounds, cell_size, snap=False):
    """``(west, north, rows, cols)`` of a grid over ``bounds``, whatever its size.

    As :func:`raster_shape`, without the memory check: for grids sampled
    window by window (:class:`RasterPlan`).

    Examples
    --------
    >>> raster_layout((0, 0, 1e6, 1e6), 0.01)
    (0.0, 1000000.0, 100000000, 100000000)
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
    return float(xmin), float(ymax), rows, cols


def sample_raster(grid, sample, progress=None):
    """Fill ``grid.values`` with ``sample(x, y)`` at the cell centres, a
    block of rows at a time (``CHUNK_CELLS`` cells), calling ``progress``
    between blocks: the memory beyond the grid stays small, and a cancel
    (an exception from ``progress``) acts within a block."""
    rows, cols = grid.values.shape
    plan = RasterPlan(grid.x0, grid.y0, grid.cell_size, rows, cols, sample)
    _fill_by_rows(grid.values, plan.window, progress)
    return grid


def _fill_by_rows(values, window, progress):
    rows, cols = values.shape
    step = max(CHUNK_CELLS // max(cols, 1), 1)
    for r0 in range(0, rows, step):
        if progress is not None:
            progress(r0 / rows, "raster")
        r1 = min(r0 + step, rows)
        values[r0:r1] = window(r0, r1, 0, cols)


class _Rasterizer:
    """The cells of a TIN's grid, window by window, from its triangles
    (``kernels.rasterize_window``, or ``rasterize_window_method`` for a
    smooth ``surface``): the values ``Tin.interpolate`` gives at the cell
    centres, bit for bit.  The triangles are listed by block of cells on
    the first window."""

    BLOCK = 512
    # Natural neighbours read the triangles around each cell's: in smaller
    # blocks those stay in the cache from one triangle to the next (a cubic
    # reads only the cell's own).
    NATURAL_BLOCK = 64

    def __init__(self, tin, x0, y0, cell_size, rows, cols, surface=None):
        self.tin, self.grid = tin, (x0, y0, cell_size, rows, cols)
        self.surface = surface
        natural = surface is not None and surface.code == METHODS.index("natural")
        self.block = self.NATURAL_BLOCK if natural else self.BLOCK
        self.arrays = None
        self.listing = threading.Lock()         # windows are sampled on threads

    def __call__(self, row0, row1, col0, col1):
        with self.listing:
            if self.arrays is None:
                self.arrays = self._listed()
        s = self.surface
        if s is None or not s.code:
            return kernels.rasterize_window(*self.arrays, *self.grid, self.block,
                                            row0, row1, col0, col1)
        xy, z, tri, half, start, items = self.arrays
        return kernels.rasterize_window_method(
            s.code, xy, z, tri, half, s.barrier, s.grad, start, items, *self.grid,
            self.block, row0, row1, col0, col1)

    def _listed(self):
        tin = self.tin
        xy = np.ascontiguousarray(tin.points, dtype=np.float64)
        tri = np.ascontiguousarray(tin.triangles, dtype=np.int64).ravel()
        half = np.ascontiguousarray(tin.halfedges, dtype=np.int64)
        blocks = kernels.triangle_blocks(xy, tri, *self.grid, self.block)
        return (xy, np.ascontiguousarray(tin.z, dtype=np.float64), tri, half, *blocks)


def interval_levels(lo, hi, interval, base=0.0, max_levels=MAX_LEVELS):
    """The contour levels ``base + k * interval`` in ``lo .. hi``; more than
    ``max_levels`` raise an :class:`InputError` giving the count.

    Examples
    --------
    >>> interval_levels(0.0, 10.0, 2.5).tolist()
    [0.0, 2.5, 5.0, 7.5, 10.0]
    """
    interval = float(interval)
    if not (math.isfinite(interval) and interval > 0):
        raise InputError(f"contours: interval must be > 0, got {interval!r}")
    first, last = math.ceil((lo - base) / interval), math.floor((hi - base) / interval)
    if last - first + 1 > max_levels:
        raise InputError(f"contours: interval {interval:g} gives {last - first + 1:,} "
                         f"levels over z {lo:g} .. {hi:g}, more than max_levels="
                         f"{max_levels:,}; choose a larger interval (or raise max_levels)")
    return base + np.arange(first, last + 1) * interval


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


# --- replace and tag polygons (ArcGIS's replace and value-fill surface types) ---
#
# A replace polygon makes the TIN flat at its z: the points it covers are
# dropped, the hard breaklines are cut at its ring, and the ring becomes a
# hard breakline at the z.  Where replace polygons overlap, the later one
# wins (input order: the layers in order, the features in order): each acts
# only on its part not covered by later ones, and on a ring shared with a
# later one that one's z holds.  A tag polygon gives its value to the
# triangles inside it; its ring is inserted as a soft breakline (the
# surface is unchanged), so that every triangle lies wholly in one tag
# polygon or outside them all.

EDGE_RULES = ("hard", "soft")
TAG_EDGE_RULES = ("soft", "hard", "none")


def _check_choice(value, choices, what):
    if value not in choices:
        raise InputError(f"{what} must be one of {', '.join(choices)}; got {value!r}")
    return value


def _polygon_features(layer, role):
    """The present polygons of a layer and their positions, each checked valid."""
    _require_types(layer, _POLYGON_TYPES, role)
    keep = np.flatnonzero(_present(layer.geometries))
    geoms = layer.geometries[keep]
    invalid = np.flatnonzero(~shapely.is_valid(geoms))
    if len(invalid):
        i = invalid[0]
        raise InputError(f"layer '{layer.name}', feature {int(layer.fid[keep[i]])}: invalid "
                         f"{role} polygon ({shapely.is_valid_reason(geoms[i])}); repair it "
                         "first (e.g. QGIS's Fix geometries, or shapely.make_valid)")
    return geoms, keep


def _flat_z(layer, geoms, keep):
    """One z per replace polygon: the layer's z field, else its vertices' one z."""
    if layer.z is not None:
        z = layer.z[keep]
        bad = np.flatnonzero(~np.isfinite(z))
        if len(bad):
            raise InputError(f"layer '{layer.name}', feature {int(layer.fid[keep[bad[0]]])}: "
                             "the replace z is missing or not finite")
        return z
    z = np.empty(len(geoms))
    for i, g in enumerate(geoms):
        where = f"layer '{layer.name}', feature {int(layer.fid[keep[i]])}"
        if not shapely.has_z(g):
            raise InputError(f"{where}: a replace polygon needs a z: give the layer a z "
                             "field (Layer(..., z=...); on the command line |zfield=F or "
                             "|z=VALUE) or PolygonZ geometries at one z")
        vertex_z = shapely.get_coordinates(g, include_z=True)[:, 2]
        if not np.isfinite(vertex_z).all():
            raise InputError(f"{where}: a vertex of the replace polygon has z NaN")
        if np.ptp(vertex_z) > 0:
            raise InputError(f"{where}: the replace polygon's vertices have different z "
                             f"({vertex_z.min():g} to {vertex_z.max():g}); it is flat at "
                             "one z: give the layer a z field")
        z[i] = vertex_z[0]
    return z


class _ReplaceAreas:
    """Replace polygons as they act: each feature's part not covered by a
    later one (``polygons``, with its ``z``), and the rings to insert."""

    def __init__(self, layers, extent):
        geoms, z, fid, layer_of = [], [], [], []
        for k, layer in enumerate(layers):
            g, keep = _polygon_features(layer, "replace")
            geoms.append(g)
            z.append(_flat_z(layer, g, keep))
            fid.append(layer.fid[keep])
            layer_of.append(np.full(len(keep), k))
        self.layers = layers
        self.z, self.fid = np.concatenate(z), np.concatenate(fid)
        self.layer_of = np.concatenate(layer_of)
        self.eps = 1e-9 * extent
        originals = shapely.force_2d(np.concatenate(geoms))
        later = self._later_covers(originals)
        self.polygons = shapely.difference(originals, later)
        self._rings = shapely.difference(shapely.boundary(self.polygons), later)
        self.union = shapely.union_all(originals)
        shapely.prepare(self.union)
        self._tree = shapely.STRtree(self.polygons)

    @staticmethod
    def _later_covers(originals):
        """Per polygon, the union of the later ones that meet it (empty if none)."""
        a, b = shapely.STRtree(originals).query(originals, predicate="intersects")
        later = b > a
        a, b = a[later], b[later]
        out = np.array([shapely.Polygon()] * len(originals), dtype=object)
        for i in np.unique(a):
            out[i] = shapely.union_all(originals[b[a == i]])
        return out

    def covers(self, xy, tolerance=0.0):
        """Which points ``xy`` lie inside or on a replace polygon, or within
        ``tolerance`` of one (they would merge with its ring): to be dropped."""
        out = np.zeros(len(xy), bool)
        x0, y0, x1, y1 = self.union.bounds
        near = np.flatnonzero((xy[:, 0] >= x0 - tolerance) & (xy[:, 0] <= x1 + tolerance)
                              & (xy[:, 1] >= y0 - tolerance) & (xy[:, 1] <= y1 + tolerance))
        if tolerance > 0:
            out[near] = shapely.dwithin(self.union, shapely.points(xy[near]), tolerance)
        else:
            out[near] = shapely.intersects_xy(self.union, xy[near, 0], xy[near, 1])
        return out

    def z_at(self, xy):
        """The z of the latest replace polygon at (within rounding of) each
        point, NaN where there is none."""
        out = np.full(len(xy), np.nan)
        p, g = self._tree.query(shapely.points(xy), predicate="dwithin", distance=self.eps)
        if len(p):
            last = np.full(len(xy), -1, np.int64)
            np.maximum.at(last, p, g)
            found = last >= 0
            out[found] = self.z[last[found]]
        return out

    def cut(self, line_sets):
        """The hard breaklines cut away inside the replace polygons (a piece
        ending on a ring takes the ring's z there); the soft ones are kept,
        as the flat surface gives them their z.  Returns the line sets and
        the ends made on the rings."""
        out, ends = [], []
        for layer, (parts, geoms) in line_sets:
            if all(np.isnan(z).all() for _, z, _ in parts):
                out.append((layer, (parts, geoms)))
                continue
            kept = []
            touching = shapely.intersects(geoms, self.union)
            for k, (xy, z, fid) in enumerate(parts):
                if not touching[k] or np.isnan(z).all():
                    kept.append((xy, z, fid))
                    continue
                pieces = _cut_one(xy, z, fid, self.union)
                for coords, zz, _ in pieces:
                    for i, ring_z in zip((0, -1), self.z_at(coords[[0, -1]])):
                        if np.isfinite(ring_z):
                            zz[i] = ring_z
                            ends.append(coords[i])
                kept.extend(pieces)
            out.append((layer, (kept, np.array([shapely.LineString(xy) for xy, _, _ in kept],
                                               dtype=object))))
        return out, ends

    def ring_sets(self, ends):
        """The rings as hard breakline layers at their polygons' z, one a
        replace layer; each passes exactly through ``ends`` near it (where
        cut lines end on it), and each end of a ring piece cut by a later
        polygon takes that polygon's z."""
        pieces, owner = shapely.get_parts(shapely.line_merge(self._rings), return_index=True)
        pieces = np.asarray(pieces, dtype=object)
        piece_ends = [shapely.get_coordinates(p)[i] for p in pieces
                      if not p.is_closed for i in (0, -1)]
        snap_to = np.asarray(list(ends) + piece_ends, dtype=np.float64).reshape(-1, 2)
        if len(snap_to):
            pieces = shapely.snap(pieces, shapely.multipoints(snap_to), self.eps)
        out = []
        for k, layer in enumerate(self.layers):
            mine = np.flatnonzero(self.layer_of[owner] == k)
            ring_layer = Layer(pieces[mine], fid=self.fid[owner[mine]], name=layer.name,
                               z=self.z[owner[mine]])
            parts, geoms = _line_parts(ring_layer, soft=False)
            for xy, z, _ in parts:
                for i, ring_z in zip((0, -1), self.z_at(xy[[0, -1]])):
                    if np.isfinite(ring_z):
                        z[i] = ring_z
            out.append((ring_layer, (parts, geoms)))
        return out

    def flatten(self, tin):
        """Every vertex inside or on a replace polygon gets its z exactly
        (the latest polygon's where they overlap).  Its z from the rules and
        the flat surface is that already up to rounding; the points there
        were dropped, so only the other vertices need looking at."""
        candidates = np.flatnonzero(tin.vertex_kind != POINT)
        z = self.z_at(tin.points[candidates])
        inside = np.isfinite(z)
        if inside.any():
            tin.z = np.asarray(tin.z, dtype=np.float64).copy()
            tin.z[candidates[inside]] = z[inside]


def _cut_one(xy, z, fid, area):
    """The pieces of a line outside ``area`` (shapely's difference), z along the line."""
    line = shapely.LineString(xy)
    pieces = [p for p in shapely.get_parts(shapely.line_merge(shapely.difference(line, area)))
              if isinstance(p, shapely.LineString) and len(shapely.get_coordinates(p)) >= 2]
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    return [(coords, np.interp(shapely.line_locate_point(line, shapely.points(coords)),
                               along, z), fid)
            for coords in (shapely.get_coordinates(p) for p in pieces)]


class _TagAreas:
    """Tag polygons: a value each; the later one wins where they overlap."""

    def __init__(self, layers):
        geoms, values = [], []
        for layer in layers:
            if layer.values is None:
                raise InputError(f"layer '{layer.name}': tag polygons need a value each "
                                 "(Layer(..., values=...); on the command line |field=F)")
            g, keep = _polygon_features(layer, "tag")
            v = layer.values[keep]
            missing = np.flatnonzero([_is_null(x) for x in v])
            if len(missing):
                raise InputError(f"layer '{layer.name}', feature "
                                 f"{int(layer.fid[keep[missing[0]]])}: the tag value is null")
            geoms.append(g)
            values.append(v)
        self.layers = layers
        self.polygons = shapely.force_2d(np.concatenate(geoms))
        self.values = _common_values(values)

    def ring_sets(self):
        """The tag rings as soft breakline layers."""
        out = []
        for layer in self.layers:
            g, keep = _polygon_features(layer, "tag")
            rings = Layer(shapely.force_2d(shapely.boundary(g)), fid=layer.fid[keep],
                          name=layer.name)
            out.append((rings, _line_parts(rings, soft=True)))
        return out

    def of_triangles(self, tin):
        """Per triangle the value of the last tag polygon holding its centroid,
        as a masked array (masked: in none)."""
        centroid = tin.points[tin.triangles].mean(axis=1)
        # Centroids sorted by x: each polygon tests only those in its box's
        # x range (a shapely point per triangle and a tree of them took
        # 8 s for 2 million triangles).
        order = np.argsort(centroid[:, 0], kind="stable")
        xs = centroid[order, 0]
        last = np.full(len(centroid), -1, np.int64)
        for k, (polygon, (x0, y0, x1, y1)) in enumerate(zip(self.polygons,
                                                            shapely.bounds(self.polygons))):
            near = order[np.searchsorted(xs, x0, "left"):np.searchsorted(xs, x1, "right")]
            near = near[(centroid[near, 1] >= y0) & (centroid[near, 1] <= y1)]
            shapely.prepare(polygon)
            last[near[shapely.intersects_xy(polygon, centroid[near, 0], centroid[near, 1])]] = k
        # (Under the mask: the first polygon's value, to keep the dtype.)
        return np.ma.masked_array(self.values[np.maximum(last, 0)], mask=last < 0)


def _is_null(value):
    return value is None or (isinstance(value, float) and math.isnan(value)) or \
        (isinstance(value, np.floating) and np.isnan(value))


def _common_values(values):
    """The tag values of all layers in one array: int64 if all are whole
    numbers, float64 if all are numbers, else text (object)."""
    flat = [v for part in values for v in part.tolist()]
    if all(isinstance(v, (bool, int, np.integer)) for v in flat):
        return np.asarray(flat, dtype=np.int64)
    if all(isinstance(v, (bool, int, float, np.integer, np.floating)) for v in flat):
        return np.asarray(flat, dtype=np.float64)
    return np.asarray([str(v) for v in flat], dtype=object)


def _relabel_edges(tin, layer_ids, kind):
    """The edges along the rings of layers ``layer_ids`` get edge kind ``kind``."""
    if not len(layer_ids):
        return
    on = np.isin(tin.edge_layer, layer_ids) & (tin.edge_kind >= 0)
    if on.any():
        edge_kind = np.asarray(tin.edge_kind).copy()
        edge_kind[on] = kind
        tin.edge_kind = edge_kind


# --- build_tin ----------------------------------------------------------------

def build_tin(points, *, z=None, breaklines=(), soft_breaklines=(), boundary=None, holes=(),
              replace=None, tag=None, replace_edges="hard", tag_edges="soft",
              crossing_z="min", merge_z="mean", z_tolerance=0.0, max_edge=None,
              min_angle=None, max_area=None, max_steiner=None, tolerance=0.0, progress=None):
    """Build a TIN from elevation points and breaklines.

    Parameters
    ----------
    points : array (n, 3) or (n, 2), sequence of shapely Points, Layer, or PointLayer
        Elevation points (PointZ geometries, or z from ``z`` / a Layer's z),
        or what :func:`geotri.io.read_points` returns (arrays ``xy``, ``z``,
        ``fid`` and a ``name``).
    z : array (n,), optional
        z of the points, when ``points`` has none (or to replace it).
    breaklines : Layer, LineString(s), or sequence of Layers
        Hard breaklines: their z (from the geometry, or the Layer's z field)
        is kept along them.  A feature without z is a soft breakline.
    soft_breaklines : as ``breaklines``
        Lines whose shape is kept as edges but whose z comes from the
        surface of the points and hard breaklines (beyond it: the nearest
        point's or hard breakline vertex's z, with a warning).
    boundary : Polygon(s) or Layer, optional
        The TIN covers only the inside (clipping points and lines).  Its
        vertices take z from the surface of the points and hard breaklines
        (also those outside it), as soft breaklines do.
    holes : Polygon(s) or Layers, optional
        Areas removed from the TIN (lakes); also without a boundary.
    replace : Layer(s) of polygons, or PolygonZ geometries, optional
        Areas made flat (ArcGIS's replace polygons: lake levels, building
        pads), each at its z: the Layer's ``z`` (one per feature), else its
        PolygonZ vertices' one z.  The points inside or on a replace
        polygon are dropped; hard breaklines are cut away inside it, and a
        piece ending on its ring takes the replace z there (it runs
        straight from its last vertex outside to the ring); soft
        breaklines, tag rings and the boundary stay (the flat surface gives
        them its z).  The ring (and the rings of its islands) becomes a
        breakline at the z, so every vertex inside or on it, and the linear
        surface anywhere inside it, has exactly the z.  Where replace
        polygons overlap or touch, the later one (layers in order, then
        features) wins: on its ring too, so the earlier one's triangles
        that reach that ring climb to it (a TIN has no vertical wall).
        Invalid polygons are refused (repair them first).
    tag : Layer(s) of polygons with ``values``, optional
        Areas whose value the triangles inside them take (ArcGIS's value
        fill): :attr:`Tin.tags`, masked outside every tag polygon; where tag
        polygons overlap the later one wins.  A triangle's tag is that of
        the polygon holding its centroid.
    replace_edges : {"hard", "soft"}
        The kind of the replace rings' edges (``Tin.edge_kind``): ``hard``
        (ArcGIS's hard replace) makes them seams that ``cubic``
        interpolation is only C0 across; ``soft`` lets it be smooth across
        them (then only the linear surface is exactly flat inside).
    tag_edges : {"soft", "hard", "none"}
        How the tag rings enter the TIN: as soft breaklines (the default:
        the surface is unchanged, their z coming from it, and every
        triangle lies wholly in one tag polygon or outside all), as the
        same edges marked hard (``cubic`` is C0 across them), or not at all
        (the triangles are the untagged TIN's and one may straddle a ring).
    crossing_z : {"min", "max", "mean", "first", "last", "error"}
        z of a vertex where a hard breakline meets another z: breaklines
        crossing or overlapping there, a line's vertex on another line, a
        point on a line or at a line's vertex.  Each line offers its own z
        there (interpolated inside a segment), each point and line vertex
        its own.  "first"/"last": by input order (points, then the
        breakline layers in order, so "last" lets a breakline win over a
        point); "error" raises if the values differ by more than
        ``z_tolerance`` (within it, the first value is kept).
    merge_z : same choices
        z of a vertex where only points meet: exact duplicates, or points
        merged by ``tolerance``.
    z_tolerance : float
        Differences up to this are not conflicts: not reported, and no
        error for the "error" rule.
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
        rules, a replace polygon without one finite z, a tag polygon
        without a value, an invalid replace or tag polygon; the message
        names the layer and feature.  Also a boundary
        (or holes) leaving no vertex with z from the data: holding none of
        the points and no hard breakline, and lying outside their convex
        hull, every z would be invented.
    GeotriError
        ``crossing_z="error"`` / ``merge_z="error"`` with conflicting z;
        the message gives the count and the first few places, naming the
        layers and features.
    DegenerateInputError
        Fewer than 3 distinct points, or all collinear.

    Warns
    -----
    ExtrapolatedZWarning
        Vertices without z of their own (boundary, holes, soft breaklines)
        outside the convex hull of the points and hard breaklines: they
        take the z of the nearest point or hard breakline vertex (a
        constant, not an extrapolated slope).  The warning names each
        layer with its count and the first few places.

    Examples
    --------
    Four corners and a ridge line across them at z = 10:

    >>> import shapely
    >>> corners = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]]
    >>> ridge = shapely.LineString([(0, 5, 10), (10, 5, 10)])
    >>> tin = build_tin(corners, breaklines=[ridge]).validate()
    >>> float(tin.interpolate(5, 5)), len(tin)
    (10.0, 4)

    A pond at z = 2 and a field tagged 7:

    >>> pond = Layer([shapely.box(2, 2, 4, 4)], z=[2.0], name="ponds")
    >>> field = Layer([shapely.box(5, 0, 10, 10)], values=[7], name="fields")
    >>> tin = build_tin(corners, breaklines=[ridge], replace=pond, tag=field).validate()
    >>> float(tin.interpolate(3, 3)), sorted(set(tin.tags.compressed().tolist()))
    (2.0, [7])
    """
    with _memory.lean_pages():
        _check_rule(crossing_z, "crossing_z")
        _check_rule(merge_z, "merge_z")
        z_tolerance = _non_negative(z_tolerance, "z_tolerance")
        refine = {k: v for k, v in (("min_angle", min_angle), ("max_area", max_area),
                                    ("max_steiner", max_steiner)) if v is not None}
        _check_choice(replace_edges, EDGE_RULES, "replace_edges")
        _check_choice(tag_edges, TAG_EDGE_RULES, "tag_edges")
        rows = _Rows()
        pxy, pz, pfid, pname = _point_layer(points, z)
        hard_layers = _as_layers(breaklines, "breaklines")
        soft_layers = _as_layers(soft_breaklines, "soft_breaklines")
        boundary_layers = _as_layers(boundary, "boundary")
        hole_layers = _as_layers(holes, "holes")
        line_sets = [(layer, _line_parts(layer, soft=False)) for layer in hard_layers] + \
                    [(layer, _line_parts(layer, soft=True)) for layer in soft_layers]
        replace_layers, tag_layers = _as_layers(replace, "replace"), _as_layers(tag, "tag")
        areas = _ReplaceAreas(replace_layers, _extent(pxy, line_sets, replace_layers)) \
            if _present_geometries(replace_layers) else None
        tags = _TagAreas(tag_layers) if _present_geometries(tag_layers) else None
        ring_sets = []
        if areas is not None:           # points and hard lines inside give way
            keep = ~areas.covers(pxy, _non_negative(tolerance, "tolerance"))
            pxy, pz, pfid = pxy[keep], pz[keep], np.broadcast_to(pfid, keep.shape)[keep]
            line_sets, cut_ends = areas.cut(line_sets)
            ring_sets = areas.ring_sets(cut_ends)
        rows.add(pxy, pz, POINT, rows.add_layer(pname), pfid)
        tag_sets = tags.ring_sets() if tags is not None and tag_edges != "none" else []
        line_sets = line_sets + ring_sets + tag_sets
        line_xy = [xy for _, (parts, _) in line_sets for xy, _, _ in parts]
        data_xy = np.concatenate([pxy] + line_xy) if line_xy else pxy
        domain = _domain(boundary_layers, hole_layers, data_xy)
        extent = float(np.ptp(data_xy, axis=0).max()) if domain is not None else None
        del data_xy, line_xy
        first_ring = len(rows.names) + len(line_sets) - len(ring_sets) - len(tag_sets)
        all_ends = _add_lines(rows, line_sets, domain)
        if domain is not None:
            domain = _ring_through(domain, all_ends, extent)
            _add_rings(rows, domain, boundary_layers, hole_layers)
        tin = _build(rows, domain, boundary_layers, hole_layers, crossing_z, merge_z,
                     z_tolerance, max_edge, tolerance, progress, refine, n_points=len(pxy))
        ring_ids = np.arange(first_ring, first_ring + len(ring_sets))
        tag_ids = np.arange(first_ring + len(ring_sets), first_ring + len(ring_sets)
                            + len(tag_sets))
        if areas is not None:
            areas.flatten(tin)
            _relabel_edges(tin, ring_ids, HARD if replace_edges == "hard" else SOFT)
        if tags is not None:
            _relabel_edges(tin, tag_ids, HARD if tag_edges == "hard" else SOFT)
            tin.tags = tags.of_triangles(tin)
        return tin


def _extent(pxy, line_sets, polygon_layers):
    """The largest side of the extent of the points, lines and polygons."""
    parts = [pxy] + [xy for _, (parts, _) in line_sets for xy, _, _ in parts] + \
        [shapely.get_coordinates(layer.geometries) for layer in polygon_layers]
    lo = np.min([p.min(axis=0) for p in parts if len(p)], axis=0)
    hi = np.max([p.max(axis=0) for p in parts if len(p)], axis=0)
    return float((hi - lo).max())


def _add_lines(rows, line_sets, domain):
    """The line parts of each layer as rows and segments, clipped to the
    domain; returns the ends of the clipped pieces."""
    all_ends = []
    for layer, (parts, geoms) in line_sets:
        index = rows.add_layer(layer.name)
        clipped, ends = _clip_parts(geoms, parts, domain)
        all_ends.extend(ends)
        for xy, zz, fid in clipped:
            kind = np.where(np.isfinite(zz), HARD, SOFT).astype(np.int8)
            rows.add_chain(xy, zz, kind, index, fid, HARD if (kind == HARD).all() else SOFT)
    return all_ends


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


def _build(rows, domain, boundary_layers, hole_layers, crossing_z, merge_z, z_tolerance,
           max_edge, tolerance, progress, refine, n_points, prepared=None, keep_surface=False):
    """The TIN of the rows (``n_points`` points first, then lines and rings).

    ``prepared``: the lines' :func:`prepare_lines`, if already made (it is
    a function of the rows after the points alone).  ``keep_surface``: keep
    the surface that gave the soft vertices their z (``tin._soft_surface``).
    """
    xy, z, kind, layer, fid, seg, seg_kind = rows.arrays()
    tolerance = _non_negative(tolerance, "tolerance")
    if tolerance == 0 and len(seg) == 0 and domain is None:
        tri, cluster_of_row, first_row = _points_delaunay(xy, progress)
        cseg, seg_kind, seg_rows = _cluster_segments(cluster_of_row, seg, seg_kind)
    elif tolerance == 0:
        # Crossings are found among the lines alone, so that they do not
        # depend on the points (a tile of geotri.tiled sees only some).
        cluster_of_row, first_row = _pslg.merge_vertices(xy, 0.0)
        cseg, seg_kind, seg_rows = _cluster_segments(cluster_of_row, seg, seg_kind)
        if prepared is None:
            prepared = prepare_lines(xy[n_points:], seg - n_points)
        seeds = _hole_seeds(domain, xy[first_row]) if domain is not None else None
        tri = _prepared_triangulation(xy, cluster_of_row, first_row, n_points, seg, prepared,
                                      seeds, domain is not None, progress)
    else:
        cluster_of_row, first_row = _pslg.merge_vertices(xy, tolerance)
        cseg, seg_kind, seg_rows = _cluster_segments(cluster_of_row, seg, seg_kind)
        cxy = xy[first_row]
        seeds = _hole_seeds(domain, cxy) if domain is not None else None
        tri = _triangulate(cxy, cseg, seeds, domain is not None, progress)
    g = _Graph(xy, z, kind, layer, fid, rows.names, cluster_of_row, first_row, cseg, seg_kind,
               seg_rows, tolerance)
    if len(tri) == 0:
        raise DegenerateInputError("no TIN: fewer than 3 distinct points, or all collinear")
    tin = Tin.__new__(Tin)
    tin._adopt(tri)
    _set_identity(tin, tri, first_row, cluster_of_row, kind, layer, fid, rows.names)
    _mark_crossings(tin, tri)
    far = _set_z(tin, tri, g, crossing_z, merge_z, z_tolerance, keep_surface)
    _check_far_vertices(tin, tri, g, far, boundary_layers, hole_layers)
    _set_edges(tin, seg_kind, seg_rows[:, 0], layer, fid)
    if boundary_layers:
        tin.region = _regions(tin, boundary_layers)
    if max_edge is not None:
        _peel(tin, _non_negative(max_edge, "max_edge"))
    if refine:
        tin = _refined(tin, refine, seg_kind, seg_rows[:, 0], layer, fid, progress)
    return tin


def _set_z(tin, tri, g, crossing_z, merge_z, z_tolerance, keep_surface=False):
    """Every vertex's z: the rules over its claims, else the hard-data surface.

    Sets ``tin.z``, ``tin.crossings`` and ``tin.merges``; raises for an
    ``"error"`` rule with conflicts.  Returns the vertices that lie beyond
    the surface (their z is the nearest hard vertex's).
    """
    n_vertices = len(tin.points)
    if tri._source_index is None:       # no vertex made: vertex i is cluster (site) i
        site_of_vertex, n_sites = None, g.n_clusters
    else:
        made = tri.source_index < 0
        site_of_vertex = np.where(made, g.n_clusters + np.arange(n_vertices), tri.source_index)
        n_sites = g.n_clusters + n_vertices
    claims = _joined(_own_claims(g), _line_claims(tin, tri, g, site_of_vertex))
    site_z, groups = _resolve_z(claims, n_sites, crossing_z, merge_z, z_tolerance)
    z = site_z if site_of_vertex is None else site_z[site_of_vertex]
    del site_of_vertex
    soft = np.flatnonzero(np.isnan(z))
    tin.crossings, tin.merges = _conflict_reports(groups, claims, site_z, tri, tin.points, g)
    _raise_for_error_rules(tin.crossings, tin.merges, crossing_z, merge_z)
    tin.z = z
    if len(soft) == 0:                  # points alone, say: every vertex has its z
        return soft
    hard_xy, hard_z, hard_seg = _hard_data(tin, tri, g, z, site_z)
    z[soft], outside, surface = _surface_z(hard_xy, hard_z, hard_seg, tin.points[soft])
    if keep_surface:
        tin._soft_surface = (soft, *surface)
    return soft[outside]


def _hard_data(tin, tri, g, z, site_z):
    """The vertices and segments of the surface of the hard data.

    Its vertices are those with z: the TIN's (points, hard breakline
    vertices, and every vertex on a hard breakline: its crossings), and the
    clusters with z cut away with the exterior; its segments the TIN's hard
    breakline edges, which cross nothing.  So the surface is the same
    wherever a part of the data holds all of it around a place (the tiles
    of geotri.tiled).
    """
    with_z = np.flatnonzero(np.isfinite(z))
    cut = np.zeros(0, np.int64)
    if tri._vertex_of_input is not None:
        cut = np.flatnonzero((tri.vertex_of_input[:g.n_clusters] < 0)
                             & np.isfinite(site_z[:g.n_clusters]))
    hard_xy = np.concatenate([tin.points[with_z], g.xy[g.first_row[cut]]])
    hard_z = np.concatenate([z[with_z], site_z[cut]])
    if tri._edge_segment is None or not (g.seg_kind == HARD).any():
        return hard_xy, hard_z, np.zeros((0, 2), np.int64)
    es = edge_segments(tri)
    e = np.flatnonzero(es >= 0)
    e = e[(g.seg_kind[es[e]] == HARD) & ((tri.halfedges[e] < 0) | (e < tri.halfedges[e]))]
    ends = np.stack([tri._tri[e], tri._tri[e - e % 3 + (e % 3 + 1) % 3]], axis=1)
    member = np.zeros(len(tin.points), bool)
    member[with_z] = True
    return hard_xy, hard_z, _segments_within(ends, member, with_z)


def _check_far_vertices(tin, tri, g, far, boundary_layers, hole_layers):
    """Warn about vertices with extrapolated z; refuse a TIN made only of them."""
    if len(far) == 0:
        return
    if len(far) == len(tin.points):
        n = int((g.kind == POINT).sum())
        raise InputError(f"{_domain_label(boundary_layers, hole_layers)} holds none of the "
                         f"{n} points and no hard breakline, and lies beyond them (outside "
                         "their convex hull), so every z of the TIN would be invented; is "
                         "the layer in the right place and CRS?")
    layers = _layers_of_far_vertices(tin, tri, g, far, boundary_layers, hole_layers)
    where = ", ".join(f"{count} on layer '{name}' ({role})" for name, role, count in layers)
    first = "; ".join(f"({x:.6g}, {y:.6g})" for x, y in tin.points[far[:_SHOWN]])
    warnings.warn(ExtrapolatedZWarning(
        f"{len(far)} TIN vertices lie beyond the points and hard breaklines (outside their "
        f"convex hull) and take the z of the nearest of them: {where}; first at {first}",
        len(far), layers, [tuple(p) for p in tin.points[far[:_SHOWN]].tolist()]),
        stacklevel=4)


def _domain_label(boundary_layers, hole_layers):
    names = (lambda layers: ", ".join(f"'{layer.name}'" for layer in layers))
    if boundary_layers and hole_layers:
        return f"boundary {names(boundary_layers)} minus holes {names(hole_layers)}"
    if boundary_layers:
        return f"boundary {names(boundary_layers)}"
    return f"holes {names(hole_layers)}"


def _layers_of_far_vertices(tin, tri, g, far, boundary_layers, hole_layers):
    """``[(layer, role, count)]``: the soft lines and rings the vertices ``far`` lie on."""
    is_far = np.zeros(len(tin.points), bool)
    is_far[far] = True
    # Input vertices: their rows without z; made ones: the segments through them.
    vertex_of_row = tri.vertex_of_input[g.cluster_of_row]
    far_row = (vertex_of_row >= 0) & is_far[np.maximum(vertex_of_row, 0)]
    # A ring vertex that is also a soft line's (a clipped end, a corner of
    # the hull that stands in for a missing boundary) is the line's.
    on_soft = np.zeros(len(tin.points), bool)
    on_soft[vertex_of_row[far_row & (g.kind == SOFT)]] = True
    rows = np.flatnonzero(far_row & ((g.kind == SOFT) | (
        (g.kind == BOUNDARY) & ~on_soft[np.maximum(vertex_of_row, 0)])))
    v, s = _vertices_on_segments(tri, np.ones(len(g.seg), bool))
    on = is_far[v] & (tri.source_index[v] < 0)
    vertex = np.concatenate([vertex_of_row[rows], v[on]])
    row = np.concatenate([rows, g.seg_rows[s[on], 0]])
    names = np.array([g.names[i] for i in g.layer[row]], dtype=object)
    roles = np.where(g.kind[row] == BOUNDARY, "", "soft breakline").astype(object)
    ring = np.flatnonzero(g.kind[row] == BOUNDARY)
    if len(ring):
        names[ring], roles[ring] = _ring_layers(tin.points[vertex[ring]], boundary_layers,
                                                hole_layers)
    counts = {}
    for key in set(zip(names.tolist(), roles.tolist(), vertex.tolist())):
        counts[key[:2]] = counts.get(key[:2], 0) + 1
    return [(name, role, n) for (name, role), n in sorted(counts.items())]


def _ring_layers(xy, boundary_layers, hole_layers):
    """The boundary or hole layer whose outline is nearest to each ring vertex."""
    layers = [layer for layer in boundary_layers + hole_layers if _present_geometries([layer])]
    outlines = [shapely.boundary(shapely.union_all(shapely.make_valid(
        np.array(_present_geometries([layer]), dtype=object)))) for layer in layers]
    points = shapely.points(xy)
    nearest = np.argmin([shapely.distance(line, points) for line in outlines], axis=0)
    names = np.array([layer.name for layer in layers], dtype=object)
    roles = np.array(["boundary" if any(layer is b for b in boundary_layers) else "hole"
                      for layer in layers], dtype=object)
    return names[nearest], roles[nearest]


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
    out.crossing_index = np.concatenate([tin.crossing_index, np.full(added, -1, np.int64)])
    out.crossings, out.merges, out.crs = tin.crossings, tin.merges, tin.crs
    _set_edges(out, seg_kind, seg_row, layer, fid)
    return out


def _triangulate(xyz, seg, seeds, clip, progress):
    """``geotri.triangulate`` of vertices (xy or xyz) + segments; plain
    Delaunay without any.

    (Without segments the two are the same triangulation; ``delaunay`` also
    sidesteps triangulate's segment-row lookup, which fails on zero segments
    in the version this was written against.)
    """
    if len(seg) == 0 and not clip:
        from .delaunay import delaunay
        return delaunay(xyz, progress=progress)
    return triangulate(xyz, seg, holes=seeds, exterior="remove" if clip else "keep",
                       progress=progress)


# --- breaklines cut where they cross, from the lines alone --------------------------

class PreparedLines(NamedTuple):
    """Line segments (breaklines, rings) cut where they cross, found from
    the lines alone (no points), by the CDT kernel on the line vertices.

    ``crossing_xy`` are the vertices made where segments cross, in the
    order the kernel made them (``Tin.crossing_index`` numbers them so);
    each of ``pieces`` joins two line rows (indices below ``n_rows``) or a
    line row and the crossing ``c`` (index ``n_rows + c``), and lies on the
    segment ``piece_segment`` (a row of the segments given).  The pieces
    cross nothing, so a triangulation of points and pieces makes no vertex:
    where breaklines cross does not depend on the points, nor on which of
    them a tile of :mod:`geotri.tiled` sees.
    """

    n_rows: int
    crossing_xy: np.ndarray
    pieces: np.ndarray
    piece_segment: np.ndarray


def prepare_lines(xy, seg):
    """The :class:`PreparedLines` of line rows ``xy`` (r, 2) and their
    segments ``seg`` (k, 2) (row pairs).

    Examples
    --------
    >>> lines = prepare_lines(np.array([[0., 0], [2, 2], [0, 2], [2, 0]]),
    ...                       np.array([[0, 1], [2, 3]]))
    >>> lines.crossing_xy.tolist(), len(lines.pieces)
    ([[1.0, 1.0]], 4)
    """
    from ._cdt import constrained_mesh, distinct_delaunay

    xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
    seg = np.asarray(seg, np.int64).reshape(-1, 2)
    vertex_of_row, first_row = _pslg.merge_vertices(xy, 0.0)
    vseg = vertex_of_row[seg]
    keep = np.flatnonzero(vseg[:, 0] != vseg[:, 1])
    none = np.zeros((0, 2))
    if len(keep) == 0:
        return PreparedLines(len(xy), none, np.zeros((0, 2), np.int64), np.zeros(0, np.int64))
    lxy = xy[first_row]
    _, _, dt = distinct_delaunay(lxy, 0.0, len(keep))
    if dt is None:                  # all on one line: nothing crosses
        return PreparedLines(len(xy), none, seg[keep], keep)
    mesh = constrained_mesh(lxy, vseg[keep], keep, dt)
    e = np.flatnonzero(mesh.edge_constraint >= 0)
    twin = mesh.halfedges[e]
    e = e[(twin < 0) | (e < twin)]
    ends = np.stack([mesh.triangles[e], mesh.triangles[e - e % 3 + (e % 3 + 1) % 3]], axis=1)
    n = len(lxy)
    rows = np.where(ends < n, first_row[np.minimum(ends, n - 1)], len(xy) + ends - n)
    return PreparedLines(len(xy), mesh.points[n:].copy(), rows.astype(np.int64),
                         mesh.edge_constraint[e].astype(np.int64))


def _prepared_triangulation(xy, cluster_of_row, first_row, n_points, seg, prepared, seeds,
                            clip, progress):
    """``_triangulate`` of the clusters and the prepared pieces of ``seg``,
    as ``_triangulate`` of the clusters and segments would return it (a
    crossing is a made vertex, source index -1; edges name the segments of
    ``_cluster_segments``), with ``crossing_index`` per vertex."""
    nc = len(first_row)
    # A crossing exactly at a point (or another line's vertex) is that vertex.
    vertex_of_crossing = _clusters_at(xy, first_row, prepared.crossing_xy)
    new = np.flatnonzero(vertex_of_crossing < 0)
    vertex_of_crossing[new] = nc + np.arange(len(new))
    vxy = np.empty((nc + len(new), 2))
    np.take(xy, first_row, axis=0, out=vxy[:nc])
    vxy[nc:] = prepared.crossing_xy[new]
    ends = prepared.pieces
    is_row = ends < prepared.n_rows
    row_end = cluster_of_row[n_points + np.where(is_row, ends, 0)]
    crossing_end = vertex_of_crossing[np.where(is_row, 0, ends - prepared.n_rows)] \
        if len(vertex_of_crossing) else row_end
    pieces = np.where(is_row, row_end, crossing_end)
    cseg_of_seg = np.full(len(seg), -1, np.int64)
    vseg = cluster_of_row[seg] if len(seg) else np.zeros((0, 2), np.int64)
    nonzero = vseg[:, 0] != vseg[:, 1]
    cseg_of_seg[nonzero] = np.arange(int(nonzero.sum()))
    piece_seg = cseg_of_seg[prepared.piece_segment]
    keep = pieces[:, 0] != pieces[:, 1]
    tri = _triangulate(vxy, np.ascontiguousarray(pieces[keep]), seeds, clip, progress)
    source = tri.source_index
    made = source >= nc
    tri._crossing_index = np.where(made, new[np.where(made, source - nc, 0)] if len(new) else -1,
                                   -1).astype(np.int64)
    tri._source_index = np.where(made, -1, source).astype(np.int64)
    tri._vertex_of_input = np.ascontiguousarray(tri.vertex_of_input[:nc])
    es = tri.edge_segment
    tri._edge_segment = np.where(es >= 0, piece_seg[keep][np.maximum(es, 0)],
                                 -1).astype(np.int64)
    return tri


def _clusters_at(xy, first_row, query):
    """The cluster (``xy[first_row]`` row) exactly at each query point, or -1;
    without sorting the clusters (a TIN's points may be 10**7)."""
    out = np.full(len(query), -1, np.int64)
    if len(query) == 0:
        return out
    xs = np.sort(query[:, 0])
    cx = xy[first_row, 0]
    candidates = np.flatnonzero(xs[np.minimum(np.searchsorted(xs, cx), len(xs) - 1)] == cx)
    where = {p: k for k, p in enumerate(map(tuple, query.tolist()))}   # -0.0 == 0.0
    for c in candidates.tolist():
        k = where.get(tuple(xy[first_row[c]].tolist()))
        if k is not None:
            out[k] = c
    return out


class LineRows(NamedTuple):
    """Breaklines as the rows :func:`build_tin` makes of them (after its
    points: ``layer`` counts the points' layer as 0), and their
    :class:`PreparedLines`; what :mod:`geotri.tiled` hands every tile."""

    names: list
    xy: np.ndarray
    z: np.ndarray
    kind: np.ndarray
    layer: np.ndarray
    fid: np.ndarray
    seg: np.ndarray           # (k, 2) row pairs
    seg_kind: np.ndarray
    prepared: PreparedLines

    @property
    def vertex_xy(self):
        """Every vertex the lines bring: their rows, then their crossings."""
        return np.concatenate([self.xy, self.prepared.crossing_xy])


def line_rows(breaklines=(), soft_breaklines=()):
    """The :class:`LineRows` of hard and soft breaklines (as :func:`build_tin`
    takes them), or None without any line.

    Examples
    --------
    >>> import shapely
    >>> lines = line_rows([shapely.LineString([(0, 0, 1), (2, 2, 1)])],
    ...                   [shapely.LineString([(0, 2), (2, 0)])])
    >>> lines.prepared.crossing_xy.tolist(), lines.names
    ([[1.0, 1.0]], ['breaklines', 'soft_breaklines'])
    """
    hard_layers = _as_layers(breaklines, "breaklines")
    soft_layers = _as_layers(soft_breaklines, "soft_breaklines")
    line_sets = [(layer, _line_parts(layer, soft=False)) for layer in hard_layers] + \
                [(layer, _line_parts(layer, soft=True)) for layer in soft_layers]
    rows = _Rows()
    rows.add_layer("points")
    _add_lines(rows, line_sets, None)
    if rows.count == 0:
        return None
    xy, z, kind, layer, fid, seg, seg_kind = rows.arrays()
    return LineRows(rows.names[1:], xy, z, kind, np.array(layer), fid, seg, seg_kind,
                    prepare_lines(xy, seg))


def _tile_tin(points, lines, *, crossing_z, merge_z, z_tolerance):
    """:func:`build_tin` of points (n, 3) and ``lines`` (:class:`LineRows`),
    keeping the soft vertices' surface: a tile of :mod:`geotri.tiled`."""
    rows = _Rows()
    rows.add(points[:, :2], points[:, 2], POINT, rows.add_layer("points"),
             np.arange(len(points), dtype=np.int64))
    first = rows.count
    rows.names.extend(lines.names)
    rows.xy.append(lines.xy)
    rows.z.append(lines.z)
    rows.kind.append(lines.kind)
    rows.layer.append(lines.layer)
    rows.fid.append(lines.fid)
    rows.count += len(lines.xy)
    rows.seg.append(lines.seg + first)
    rows.seg_kind.append(lines.seg_kind)
    return _build(rows, None, [], [], crossing_z, merge_z, z_tolerance, None, 0.0, None, {},
                  n_points=first, prepared=lines.prepared, keep_surface=True)


def _points_delaunay(xy, progress):
    """The Delaunay triangulation of points alone, whose sweep finds the
    exact duplicates in its own sort (no sort of the rows before it).

    Returns ``(tri, cluster_of_row, first_row)`` as ``_triangulate`` and
    ``merge_vertices`` would: ``tri`` over the distinct points, numbered in
    order of their first rows.
    """
    from .delaunay import delaunay
    tri = delaunay(xy, progress=progress)
    if tri._vertex_of_input is None:                        # all distinct
        cluster_of_row = first_row = np.arange(len(xy), dtype=np.int64)
    else:
        cluster_of_row, first_row = tri.vertex_of_input, tri.source_index
    tri.source_index = tri.vertex_of_input = None          # vertex i is cluster i
    return tri, cluster_of_row, first_row


def _cluster_segments(cluster_of_row, seg, seg_kind):
    """Segments in cluster indices, their kind and the rows they join (the
    first gives layer and feature); zero-length ones (both ends merged)
    dropped."""
    cseg = cluster_of_row[seg] if len(seg) else np.zeros((0, 2), np.int64)
    keep = cseg[:, 0] != cseg[:, 1]
    return np.ascontiguousarray(cseg[keep]), seg_kind[keep], seg[keep].reshape(-1, 2)


def _segments_within(seg, member, ids):
    """Segments whose both ends are members, renumbered to positions in ``ids``."""
    both = member[seg].all(axis=1) if len(seg) else np.zeros(0, bool)
    position = np.full(len(member), -1, np.int64)
    position[ids] = np.arange(len(ids))
    return position[seg[both]].reshape(-1, 2)


def _set_identity(tin, tri, first_row, cluster_of_row, kind, layer, fid, names):
    if tri._source_index is None and tri._vertex_of_input is None:  # vertex i is cluster i
        # Nothing made: the arrays come straight from the rows (no -1 masks).
        tin.vertex_of_input, tin.source_index = cluster_of_row, first_row
        tin.layers = list(names)
        tin.vertex_layer, tin.vertex_fid = layer[first_row], fid[first_row]
        tin.vertex_kind = kind[first_row].astype(np.int8, copy=False)
        return
    cluster = tri.source_index
    made = cluster < 0
    row = np.where(made, -1, first_row[np.maximum(cluster, 0)])
    tin.vertex_of_input = tri.vertex_of_input[cluster_of_row]
    tin.source_index = row
    tin.layers = list(names)
    tin.vertex_layer = np.where(made, -1, layer[np.maximum(row, 0)])
    tin.vertex_fid = np.where(made, -1, fid[np.maximum(row, 0)])
    tin.vertex_kind = np.where(made, STEINER, kind[np.maximum(row, 0)]).astype(np.int8)


def _mark_crossings(tin, tri):
    """Vertices geotri made where two or more segments meet have kind CROSSING."""
    if tri._source_index is None:       # none made (reading it would make an arange)
        return
    v, _ = _vertices_on_segments(tri, None)
    made = v[tri.source_index[v] < 0]
    counts = np.bincount(made, minlength=len(tin.points))
    tin.vertex_kind[counts >= 2] = CROSSING


def _vertices_on_segments(tri, segment_mask):
    """Distinct (vertex, segment) pairs: the vertices of each segment's chain
    of edges (its ends included), for the segments in ``segment_mask``
    (all if None)."""
    if tri._edge_segment is None:              # no segments (not even made)
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    es = edge_segments(tri)
    e = np.flatnonzero(es >= 0)
    if segment_mask is not None:
        e = e[segment_mask[es[e]]]
    v = np.concatenate([tri._tri[e], tri._tri[e - e % 3 + (e % 3 + 1) % 3]])
    s = np.concatenate([es[e], es[e]])
    return _distinct_pairs(v, s)


def _distinct_pairs(v, s):
    """The distinct (v, s) pairs, sorted by v then s."""
    if len(v) == 0:
        return v, s
    width = np.int64(s.max()) + 1
    key = np.unique(v.astype(np.int64) * width + s)
    return key // width, key % width


def _parameter(p, a, b):
    """Position of ``p`` along a -> b, clipped to [0, 1]."""
    d = b - a
    length2 = (d * d).sum(axis=1)
    t = ((p - a) * d).sum(axis=1) / np.where(length2 > 0, length2, 1.0)
    return np.clip(t, 0.0, 1.0)


def _set_edges(tin, seg_kind, seg_row, layer, fid):
    """Kind, layer and feature of the breakline or ring along each half-edge."""
    tin._edge_count = tin._tri.size
    if tin._edge_segment is None:          # no segments: all -1, made when asked for
        tin.edge_kind = tin.edge_layer = tin.edge_fid = None
        return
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


# Cut and fill between two TINs lives with the other surface products.
from .surface import cut_fill  # noqa: E402  (surface uses this module's names)
