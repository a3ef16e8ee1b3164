"""Input of ``geotri.triangulate``: shapely geometries or arrays -> a PSLG.

A planar straight-line graph (PSLG) here is: input rows (coordinates, one
per input vertex), segments between rows, and for the polygons among the
input their ring segments, grouped by polygon part, for the even-odd test.

Row numbering for geometry input: the rows are the coordinates of all input
geometries concatenated in input order, as ``shapely.get_coordinates(source)``
lists them (multi-parts and collections in order, a polygon's exterior ring
then its interiors, every ring with its closing coordinate).

Then ``merge_vertices`` turns rows into distinct vertices: exact duplicates
merged, and with a tolerance greedy snapping on a grid.
"""
import warnings
from typing import NamedTuple

import numpy as np
import shapely

from ._kernels import deferred
from ._validate import as_real_array, column_bounds, require_in_range
from .errors import GeotriWarning, InputError

_snap = deferred("snap")
_leaf_kernels = deferred("pslg")

POINT, LINESTRING, LINEARRING, POLYGON = 0, 1, 2, 3
_COLLECTIONS = (4, 5, 6, 7)


class Pslg(NamedTuple):
    """Rows and segments of the input, before vertices are merged."""

    xy: np.ndarray             # (N, 2) float64 input rows
    z: np.ndarray              # (N,) float64 or None (NaN where a geometry has no z)
    segments: np.ndarray       # (k, 2) int64 row pairs
    segment_feature: np.ndarray  # (k,) int64 input feature (or -1 for array input)
    segment_part: np.ndarray   # (k,) int64 polygon part of a ring segment, else -1
    part_feature: np.ndarray   # (P,) int64 input feature of each polygon part
    from_rings: np.ndarray     # (k,) bool: a piece of a ring or line (not a PSLG row pair)
    polygons: np.ndarray = None  # (P,) the polygon parts (shapely), for the crossing check
    row_feature: np.ndarray = None  # (N,) int64 input feature of each row (geometry input)


def from_input(source, segments=None):
    """Cast ``source`` (geometries, or vertices with ``segments``) to a :class:`Pslg`."""
    if segments is not None:
        return _from_arrays(source, segments)
    geoms = _as_geometries(source)
    if geoms is None:
        xy, z = _points(source)
        return _from_arrays(xy if z is None else np.column_stack([xy, z]),
                            np.zeros((0, 2), np.int64))
    return _from_geometries(geoms)


def from_each(geometries, skip=None):
    """One :class:`Pslg` per geometry of ``geometries`` (None allowed), all read and
    checked in one pass; their feature numbers are indices into ``geometries``.
    Where the mask ``skip`` is true (geometries read elsewhere) the entry is None."""
    if isinstance(geometries, (list, tuple)) and len(geometries) == 0:
        return []
    geoms = _as_geometries(geometries)
    if geoms is None:
        raise InputError("geometries: expected a sequence of shapely geometries, got "
                         f"{type(geometries).__name__} of numbers")
    if skip is None:
        skip = np.zeros(len(geoms), bool)
    elif skip.all():
        return [None] * len(geoms)
    geoms = np.where(skip, None, geoms)
    has_z = shapely.has_z(geoms)                          # False for None
    pieces = _split_features(_from_geometries(geoms, quiet=skip), has_z)
    return [None if s else piece for s, piece in zip(skip, pieces)]


def _split_features(pslg, has_z):
    """The rows, segments and parts of each feature: contiguous runs, in feature order."""
    bounds = np.arange(len(has_z) + 1)
    rows = np.searchsorted(pslg.row_feature, bounds)
    segs = np.searchsorted(pslg.segment_feature, bounds)
    parts = np.searchsorted(pslg.part_feature, bounds)
    for i in range(len(has_z)):
        (r0, r1), (s0, s1), (p0, p1) = rows[i:i + 2], segs[i:i + 2], parts[i:i + 2]
        part = pslg.segment_part[s0:s1]
        yield Pslg(pslg.xy[r0:r1], pslg.z[r0:r1] if has_z[i] and pslg.z is not None else None,
                   pslg.segments[s0:s1] - r0, pslg.segment_feature[s0:s1],
                   np.where(part >= 0, part - p0, -1), pslg.part_feature[p0:p1],
                   pslg.from_rings[s0:s1], pslg.polygons[p0:p1], pslg.row_feature[r0:r1])


def _points(source):
    from ._validate import as_points
    return as_points(source, name="source")


def _as_geometries(source):
    """An object array of geometries (None entries kept), or None if numeric."""
    if isinstance(source, shapely.Geometry):
        return np.array([source], dtype=object)
    if isinstance(source, np.ndarray) and source.dtype != object:
        return None
    try:
        arr = np.empty(len(source), dtype=object)
        arr[:] = list(source)
    except TypeError:
        raise InputError("source: expected shapely geometries or an (n, 2) / (n, 3) "
                         f"array, got {type(source).__name__}") from None
    is_geom = np.array([g is None or isinstance(g, shapely.Geometry) for g in arr], bool)
    if len(arr) and is_geom.all() and not all(g is None for g in arr):
        return arr
    if len(arr) and is_geom.any():
        bad = int(np.flatnonzero(~is_geom)[0])
        raise InputError(f"source: feature {bad} is a {type(arr[bad]).__name__}, "
                         "not a shapely geometry")
    if len(arr) and is_geom.all():
        warnings.warn("triangulate: every input geometry is None", GeotriWarning,
                      stacklevel=4)
        return arr
    return None


def _from_arrays(vertices, segments):
    """Triangle's PSLG form: (n, 2|3) vertices and (k, 2) row-index pairs."""
    xy, z = _points(vertices)
    raw = as_real_array(segments, "segments")
    try:
        seg = np.array(raw, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"segments: not an integer (k, 2) array ({exc})") from None
    if seg.size == 0:
        seg = seg.reshape(0, 2)
    if seg.ndim != 2 or seg.shape[1] != 2:
        raise InputError(f"segments: expected shape (k, 2), got {seg.shape}")
    if seg.dtype.kind == "f" and seg.size and not (np.isfinite(seg).all()
                                                   and (seg == np.round(seg)).all()):
        raise InputError("segments: indices must be integers")
    if seg.dtype.kind not in "iuf" and seg.size:
        raise InputError(f"segments: expected integer indices, got dtype {seg.dtype}")
    seg = seg.astype(np.int64, copy=False)   # a fresh copy already
    n = len(xy)
    out = (seg < 0) | (seg >= n)
    if out.any():
        row = int(np.flatnonzero(out.any(axis=1))[0])
        raise InputError(f"segments: row {row} ({seg[row].tolist()}) names a vertex "
                         f"outside 0..{n - 1}")
    k = len(seg)     # (segments joining a row to itself are dropped later, with the others
    #                   of zero length: see geotri.constrained._vertex_segments)
    return Pslg(xy, z, seg, np.full(k, -1, np.int64), np.full(k, -1, np.int64),
                np.zeros(0, np.int64), np.zeros(k, bool))


def _from_geometries(geoms, quiet=None):
    """Flatten geometries to rings/lines/points, then rows and segments."""
    leaves, feature, kind = _flatten(geoms, quiet)
    polys = kind == POLYGON
    part_of_leaf = np.full(len(leaves), -1, np.int64)
    part_of_leaf[polys] = np.arange(int(polys.sum()))
    part_feature = feature[polys]
    polygons = leaves[polys]
    leaves, (feature, part, kind) = _expand(
        leaves, polys, _rings_of, feature, part_of_leaf, kind)
    has_z = bool(shapely.has_z(leaves).any()) if len(leaves) else False
    coords, owner = shapely.get_coordinates(leaves, include_z=has_z, return_index=True)
    seg, seg_feature, seg_part, row_feature = _leaf_kernels.leaf_segments(
        owner.astype(np.int64, copy=False), kind == POINT, feature.astype(np.int64, copy=False),
        part.astype(np.int64, copy=False))
    _check_finite(coords[:, :2], row_feature)
    xy = np.ascontiguousarray(coords[:, :2], dtype=np.float64)
    require_in_range(xy, "source", feature[owner])
    z = np.ascontiguousarray(coords[:, 2], dtype=np.float64) if has_z else None
    return Pslg(xy, z, seg, seg_feature, seg_part, part_feature.astype(np.int64),
                np.ones(len(seg), bool), polygons, row_feature)


def _flatten(geoms, quiet=None):
    """Leaves (points, lines, rings, polygons) in coordinate order, with their
    feature and type id.  Missing geometries warn, except where ``quiet``."""
    feature = np.arange(len(geoms), dtype=np.int64)
    kind = shapely.get_type_id(geoms)                  # -1 for None
    if len(geoms) == 1 and 0 <= kind[0] < _COLLECTIONS[0] and not geoms[0].is_empty:
        return geoms, feature, kind           # one simple geometry: nothing to flatten
    empty = (kind < 0) | shapely.is_empty(geoms)
    idx = np.flatnonzero(empty if quiet is None else empty & ~quiet)
    if idx.size:
        warnings.warn(f"triangulate: skipped {idx.size} empty or missing geometr"
                      f"{'y' if idx.size == 1 else 'ies'} (feature {_list(idx)})",
                      GeotriWarning, stacklevel=4)
    if empty.any():
        geoms, feature, kind = geoms[~empty], feature[~empty], kind[~empty]
    expanded = False
    while True:
        multi = (kind >= _COLLECTIONS[0]) & (kind <= _COLLECTIONS[-1])   # cheaper than np.isin
        if not multi.any():
            break
        geoms, (feature,) = _expand(geoms, multi, shapely.get_parts, feature)
        kind = shapely.get_type_id(geoms)
        expanded = True
    if not expanded:              # the empty geometries are gone already
        return geoms, feature, kind
    inner_empty = shapely.is_empty(geoms)
    if inner_empty.any():
        warnings.warn("triangulate: skipped empty parts of feature "
                      f"{_list(np.unique(feature[inner_empty]))}", GeotriWarning,
                      stacklevel=4)
    return geoms[~inner_empty], feature[~inner_empty], kind[~inner_empty]


def _rings_of(polygons, return_index=True):
    """As ``shapely.get_rings(polygons, return_index=True)``, in fewer steps
    (shapely's form costs 20 us even for one polygon): polygons without
    holes are their exterior rings, a few polygons are read in Python."""
    if len(polygons) > 8:
        if not shapely.get_num_interior_rings(polygons).any():
            return shapely.get_exterior_ring(polygons), np.arange(len(polygons), dtype=np.int64)
        return shapely.get_rings(polygons, return_index=return_index)
    rings = [(r, i) for i, p in enumerate(polygons) for r in (p.exterior, *p.interiors)]
    out = np.empty(len(rings), dtype=object)
    out[:] = [r for r, _ in rings]
    return out, np.array([i for _, i in rings], dtype=np.int64)


def _expand(geoms, mask, split, *labels):
    """Replace ``geoms[mask]`` by ``split(...)`` parts in place; carry labels along."""
    if mask.all():                # one polygon, say: no reordering needed
        parts, idx = split(geoms, return_index=True)
        return parts, tuple(lab[idx] for lab in labels)
    parts, idx = split(geoms[mask], return_index=True)
    where = np.concatenate([np.flatnonzero(~mask), np.flatnonzero(mask)[idx]])
    order = np.argsort(where, kind="stable")
    out = np.concatenate([geoms[~mask], parts])[order]
    return out, tuple(np.concatenate([lab[~mask], lab[mask][idx]])[order] for lab in labels)


def warn_self_intersections(pslg, suspects=None, stacklevel=4):
    """Warn (naming features) about rings that cross themselves or each other.

    GEOS decides (``is_valid_reason``), but only for the polygon parts in
    ``suspects`` when given: the parts in which the constrained
    triangulation saw something a valid polygon cannot have (see
    ``geotri.constrained._suspect_parts``); running ``is_valid`` on every
    part cost a tenth of a whole triangulation.
    """
    polygons, part_feature = pslg.polygons, pslg.part_feature
    if polygons is None or len(polygons) == 0:
        return
    if suspects is not None:
        if len(suspects) == 0:
            return
        polygons, part_feature = polygons[suspects], part_feature[suspects]
    bad = ~shapely.is_valid(polygons)
    if bad.any():
        reasons = shapely.is_valid_reason(polygons[bad])
        crossing = np.array(["Self-intersection" in r or "Ring Self-intersection" in r
                             for r in reasons], bool)
        if crossing.any():
            feats = np.unique(part_feature[bad][crossing])
            warnings.warn(f"triangulate: polygon rings intersect themselves or each other in "
                          f"feature {_list(feats)}; the even-odd rule decides what is inside",
                          GeotriWarning, stacklevel=stacklevel)


def _check_finite(xy, feature_of_row):
    finite = np.isfinite(xy)
    if finite.all():              # (numpy's per-row all() is ten times slower)
        return
    bad = ~finite.all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"source: feature {int(feature_of_row[row])} has a coordinate "
                         f"that is not finite (row {row}: {xy[row].tolist()})")


def _list(idx, most=10):
    idx = [int(i) for i in idx]
    text = ", ".join(map(str, idx[:most]))
    return text + (f", ... ({len(idx)} in all)" if len(idx) > most else "")


def as_seeds(holes):
    """Hole seed points as an (h, 2) float64 array (h may be 0)."""
    if holes is None:
        return np.zeros((0, 2))
    arr = np.array(as_real_array(holes, "holes"), dtype=np.float64, copy=True)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"holes: expected shape (h, 2), got {arr.shape}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise InputError(f"holes: row {int(np.flatnonzero(bad)[0])} is not finite")
    require_in_range(arr, "holes")
    return arr


def merge_vertices(xy, tolerance):
    """Distinct vertices of the rows: ``(vertex_of_row, first_row)``.

    Exact duplicates always merge; with ``tolerance > 0`` rows are snapped
    greedily, in input order, to the nearest earlier cluster centre within
    ``tolerance`` (Euclidean), else start a new cluster.  A vertex takes the
    coordinates (and z) of its first row, ``first_row[v]``; vertices are
    numbered in order of first appearance.
    """
    if len(xy) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    centre = _first_of_equal(xy)
    if tolerance > 0:
        centre = _snap_rows(xy, centre, tolerance)
    return _number(centre)


def _first_of_equal(xy):
    """For each row, the first row with exactly the same coordinates.

    (A stable lexsort keeps equal rows in input order, so the first of each
    run is its smallest row; -0.0 equals 0.0.  Faster than np.unique(axis=0).)
    """
    order = np.lexsort((xy[:, 1], xy[:, 0]))
    ordered = xy[order]
    starts = np.ones(len(xy), bool)
    starts[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    group = np.cumsum(starts) - 1
    centre = np.empty(len(xy), np.int64)
    centre[order] = order[starts][group]
    return centre


def _number(centre):
    """Renumber cluster centres 0.. in order of first appearance."""
    is_first = centre == np.arange(len(centre))
    vertex = np.cumsum(is_first, dtype=np.int64) - 1
    return vertex[centre], np.flatnonzero(is_first).astype(np.int64)


def _snap_rows(xy, centre, tolerance):
    lo, hi = column_bounds(xy)
    span = float((hi - lo).max())
    if span / tolerance > 2.0 ** 52:
        raise InputError(f"tolerance {tolerance!r} is below the float64 resolution of "
                         f"coordinates spanning {span!r}")
    cells = np.floor((xy - lo) / tolerance).astype(np.int64)
    return _snap.snap_rows(xy[:, 0].copy(), xy[:, 1].copy(), cells[:, 0].copy(),
                           cells[:, 1].copy(), centre, float(tolerance))
