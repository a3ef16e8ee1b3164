"""Build a TIN from files: read each layer, move it to one working CRS, build.

Layers are named by a path, optionally with QGIS-style options:
``rivers.gpkg|layername=rivers|zfield=elev``.  The points layer decides the
working CRS (its own if projected, else the UTM zone of its centre) unless
one is given; every other layer is reprojected into it with its own
transformer.  Nothing is triangulated in degrees.
"""
from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass

import numpy as np
import pyproj
import shapely

from geotri._memory import format_bytes
from geotri._validate import column_bounds
from geotri.errors import InputError
from geotri.io.read import LINES, POLYGONS, read_features, read_points
from geotri.io.reproject import as_crs, project_features, project_layer
from geotri.tin import Layer, RasterPlan, build_tin, raster_layout

__all__ = ["LayerSpec", "TinInputs", "parse_layer_spec", "read_tin_inputs",
           "build_tin_from_files", "build_tin_from_inputs", "raster_in_crs",
           "raster_plan_in_crs", "check_raster_size"]

_OPTIONS = ("layername", "zfield")
# The options of a replace layer (a z field or one z for all) and of a tag
# layer (the field whose value the triangles take).
REPLACE_OPTIONS = ("layername", "zfield", "z")
TAG_OPTIONS = ("layername", "field")
ANY_OPTIONS = ("layername", "zfield", "z", "field")


@dataclass(frozen=True)
class LayerSpec:
    """A layer of a file: path, layer name, z field, and for replace and tag
    layers one z for all features and a value field (all optional)."""

    path: str
    layer: str | None = None
    z_field: str | None = None
    z: float | None = None
    field: str | None = None


def parse_layer_spec(text, z_field=None, options=_OPTIONS):
    """Parse ``path[|layername=L][|zfield=F]`` into a :class:`LayerSpec`.

    ``options``: the keys allowed (``REPLACE_OPTIONS`` adds ``z=VALUE``,
    ``TAG_OPTIONS`` is ``layername`` and ``field=F``).

    Examples
    --------
    >>> spec = parse_layer_spec("sample_data/rhine_basin/boundary.gpkg|layername=basin_outline")
    >>> spec.path, spec.layer, spec.z_field
    ('sample_data/rhine_basin/boundary.gpkg', 'basin_outline', None)
    >>> parse_layer_spec("lakes.gpkg|z=212.5", options=REPLACE_OPTIONS).z
    212.5
    """
    if isinstance(text, LayerSpec):
        return text
    path, *parts = os.fspath(text).split("|")
    values = {}
    for option in parts:
        key, sep, value = option.partition("=")
        if not sep or key not in options or not value:
            raise InputError(f"{text}: cannot read the option '{option}'; write "
                             f"PATH{''.join(f'|{k}={_OPTION_WORDS[k]}' for k in options)}")
        values[key] = value
    z = values.get("z")
    if z is not None:
        try:
            z = float(z)
        except ValueError:
            z = math.nan
        if not math.isfinite(z):
            raise InputError(f"{text}: z={values['z']} is not a finite number")
        if "zfield" in values:
            raise InputError(f"{text}: give zfield= or z=, not both")
    return LayerSpec(path, values.get("layername"), values.get("zfield", z_field), z,
                     values.get("field"))


_OPTION_WORDS = {"layername": "NAME", "zfield": "FIELD", "z": "VALUE", "field": "FIELD"}


def _specs(value, options=_OPTIONS):
    if value is None:
        return []
    if isinstance(value, (str, os.PathLike, LayerSpec)):
        return [parse_layer_spec(value, options=options)]
    return [parse_layer_spec(v, options=options) for v in value]


@dataclass(frozen=True)
class TinInputs:
    """All layers of a TIN, read and moved into the working CRS."""

    points: object            # PointLayer
    breaklines: list          # [geotri.tin.Layer] with z
    soft_breaklines: list     # [geotri.tin.Layer]
    boundary: list
    holes: list
    crs: object               # the working CRS
    replace: list = ()        # [geotri.tin.Layer] of polygons with z
    tag: list = ()            # [geotri.tin.Layer] of polygons with values


def read_tin_inputs(points, *, z_field=None, breaklines=(), soft_breaklines=(), boundary=None,
                    holes=(), replace=(), tag=(), assume_crs=None, working_crs=None,
                    classes=None, returns=None, progress=None):
    """Read and reproject every layer of a TIN (see :func:`build_tin_from_files`).

    Breakline layers with z (3D geometries or a ``zfield``) are hard; those
    without are soft.  ``classes``, ``returns`` and ``progress`` are for a
    LAS/LAZ points input (see :func:`geotri.io.read_points`).
    """
    assumed = as_crs(assume_crs, "--crs")
    point_spec = parse_layer_spec(points, z_field)
    raw = read_points(point_spec.path, point_spec.layer, point_spec.z_field,
                      classes=classes, returns=returns, progress=progress, attributes=False)
    if raw.z is None:
        raise InputError(f"{raw.where}: the points have no z (2D "
                         "geometries) and no z field was given (--z-field / zfield=)")
    projected = project_layer(raw, working=as_crs(working_crs, "--working-crs"),
                              assume_crs=assumed)
    crs = projected.crs

    hard, soft = read_breaklines(breaklines, soft_breaklines, crs, assumed)
    areas = {}
    for role, value in (("boundary", boundary), ("holes", holes)):
        areas[role] = [project_features(read_features(s.path, s.layer, None, POLYGONS, role),
                                        crs, assumed).to_tin_layer() for s in _specs(value)]
    return TinInputs(projected, hard, soft, areas["boundary"], areas["holes"], crs,
                     [_replace_layer(s, crs, assumed) for s in _specs(replace, REPLACE_OPTIONS)],
                     [_tag_layer(s, crs, assumed) for s in _specs(tag, TAG_OPTIONS)])


def _replace_layer(spec, crs, assumed):
    """A replace layer: z from its zfield, its z=, or its PolygonZ geometries."""
    features = project_features(read_features(spec.path, spec.layer, spec.z_field, POLYGONS,
                                              "replace"), crs, assumed)
    layer = features.to_tin_layer()
    if spec.z is not None:
        layer = Layer(layer.geometries, layer.fid, layer.name, np.full(len(layer), spec.z))
    return layer


def _tag_layer(spec, crs, assumed):
    """A tag layer: polygons and the values of its ``field``."""
    if spec.field is None:
        raise InputError(f"{spec.path}: a tag layer needs the field of its values: "
                         f"write {spec.path}|field=FIELD")
    features = project_features(read_features(spec.path, spec.layer, None, POLYGONS, "tag"),
                                crs, assumed)
    values = read_field_values(spec.path, features.name, spec.field, features.fid)
    return Layer(features.geometries, features.fid, features.name, values=values)


def read_field_values(path, layer, field, fids):
    """The values of one attribute ``field`` of the features ``fids`` of a layer.

    Examples
    --------
    >>> read_field_values("sample_data/rhine_basin/water.gpkg", "river_lakes", "level",
    ...                   [1]).tolist()
    [0.3]
    """
    from pyogrio import read_info
    from pyogrio.raw import read

    where = f"{path}, layer '{layer}'"
    names = [str(n) for n in read_info(path, layer=layer)["fields"]]
    if field not in names:
        raise InputError(f"{where}: field '{field}' not found; fields: "
                         f"{', '.join(repr(n) for n in names) or 'none'}")
    _, all_fids, _, columns = read(path, layer=layer, columns=[field], read_geometry=False,
                                   return_fids=True)
    order = np.argsort(all_fids)
    at = order[np.searchsorted(np.asarray(all_fids)[order], np.asarray(fids))]
    return np.asarray(columns[0], dtype=object)[at]


def read_breaklines(breaklines, soft_breaklines, crs, assume_crs=None):
    """``(hard, soft)``: the breakline layers read and moved into ``crs``, as
    :class:`geotri.tin.Layer` lists (a breakline layer without z is soft).

    Examples
    --------
    >>> hard, soft = read_breaklines(["rivers.gpkg"], [], "EPSG:32632")  # doctest: +SKIP
    """
    def lines(specs):
        for spec in _specs(specs):
            layer = read_features(spec.path, spec.layer, spec.z_field, LINES, "breaklines")
            yield project_features(layer, crs, assume_crs)

    hard, soft = [], []
    for layer in lines(breaklines):
        (hard if layer.has_z else soft).append(layer.to_tin_layer())
    soft.extend(layer.to_tin_layer() for layer in lines(soft_breaklines))
    return hard, soft


def build_tin_from_files(points, *, z_field=None, breaklines=(), soft_breaklines=(),
                         boundary=None, holes=(), replace=(), tag=(), assume_crs=None,
                         working_crs=None, classes=None, returns=None, **options):
    """Build a TIN from vector files.

    Parameters
    ----------
    points : str, path or LayerSpec
        Elevation points (PointZ, or z from ``z_field`` / ``|zfield=``), or
        a LAS/LAZ point cloud.
    z_field : str, optional
        z field of the points layer.
    breaklines, soft_breaklines : path(s) or LayerSpec(s)
        Line layers.  A breakline layer without z (2D lines and no zfield)
        is a soft breakline.
    boundary, holes : path(s) or LayerSpec(s), optional
        Polygon layers: the TIN's outline, and areas to leave out.
    replace : path(s) or LayerSpec(s), optional
        Polygon layers made flat at their z (``|zfield=F``, ``|z=VALUE``,
        or PolygonZ at one z); see :func:`geotri.tin.build_tin`.
    tag : path(s) or LayerSpec(s), optional
        Polygon layers whose ``|field=F`` value the triangles inside them
        take (``Tin.tags``, the triangles layer's ``tag``).
    assume_crs : CRS-like, optional
        CRS of layers whose files declare none (otherwise such a layer is
        an error).
    working_crs : CRS-like, optional
        Projected CRS to build in; default: the points layer's CRS if it is
        projected, else its UTM zone.
    classes, returns : optional
        Filters of a LAS/LAZ points input (see :func:`geotri.io.read_points`).
    **options
        Passed to :func:`geotri.tin.build_tin` (crossing_z, tolerance,
        max_edge, min_angle, ...).

    Returns
    -------
    geotri.tin.Tin
        With ``crs`` set to the working CRS and ``vertex_fid`` holding the
        files' feature ids.

    Examples
    --------
    >>> tin = build_tin_from_files(
    ...     "sample_data/rhine_basin/elevation_points.gpkg",
    ...     soft_breaklines="sample_data/rhine_basin/rivers.gpkg",
    ...     boundary="sample_data/rhine_basin/boundary.gpkg|layername=basin_outline")
    >>> tin.crs.to_epsg(), tin.layers[:2]
    (32632, ['elevation_points', 'rivers'])
    """
    inputs = read_tin_inputs(points, z_field=z_field, breaklines=breaklines,
                             soft_breaklines=soft_breaklines, boundary=boundary, holes=holes,
                             replace=replace, tag=tag, assume_crs=assume_crs,
                             working_crs=working_crs, classes=classes, returns=returns)
    return build_tin_from_inputs(inputs, **options)


def build_tin_from_inputs(inputs, **options):
    """:func:`geotri.tin.build_tin` on layers read by :func:`read_tin_inputs`."""
    tin = build_tin(inputs.points, breaklines=inputs.breaklines,
                    soft_breaklines=inputs.soft_breaklines,
                    boundary=inputs.boundary or None, holes=inputs.holes,
                    replace=list(inputs.replace) or None, tag=list(inputs.tag) or None,
                    **options)
    tin.crs = inputs.crs
    return tin


def raster_in_crs(tin, cell_size, output_crs=None, *, method="linear", progress=None):
    """An elevation grid of a TIN laid out in `output_crs` (default ``tin.crs``).

    The grid's rows and columns follow the output CRS and `cell_size` is in
    its units (degrees for EPSG:4326), as with ``gdal_grid``.  Each cell
    centre is transformed back into the TIN's CRS and the TIN interpolated
    there: the cells get the TIN's own values, not a resampling of a grid
    made in another CRS (what warping a finished raster would give).
    A grid too big for memory raises an :class:`InputError` before it is
    allocated; ``progress(fraction, message)`` is called between blocks of
    rows (see :meth:`geotri.tin.Tin.to_raster`).  For grids larger than
    memory, write :func:`raster_plan_in_crs` instead.  ``method``: as for
    :meth:`geotri.tin.Tin.interpolate`.

    Examples
    --------
    >>> tin = build_tin([[500_000, 0, 1], [501_000, 0, 2], [500_000, 1_000, 3]])
    >>> tin.crs = pyproj.CRS("EPSG:32632")
    >>> grid = raster_in_crs(tin, 0.001, "EPSG:4326")
    >>> grid.crs.to_epsg(), grid.values.shape
    (4326, (10, 9))
    """
    return raster_plan_in_crs(tin, cell_size, output_crs, method=method).to_raster(progress)


def raster_plan_in_crs(tin, cell_size, output_crs=None, *, method="linear"):
    """The grid of :func:`raster_in_crs` as a :class:`geotri.tin.RasterPlan`:
    sampled only window by window, so :func:`geotri.io.write_raster` writes
    it tile by tile and it never needs memory for the whole grid.

    Examples
    --------
    >>> tin = build_tin([[500_000, 0, 1], [501_000, 0, 2], [500_000, 1_000, 3]])
    >>> tin.crs = pyproj.CRS("EPSG:32632")
    >>> plan = raster_plan_in_crs(tin, 0.001, "EPSG:4326")
    >>> plan.crs.to_epsg(), plan.shape
    (4326, (10, 9))
    """
    target = as_crs(output_crs, "output CRS")
    if target is None or target == tin.crs:
        return tin.raster_plan(cell_size, method=method)
    lo, hi = column_bounds(tin.points)
    bounds = _bounds_in(tin.crs, target, *lo, *hi)
    x0, y0, rows, cols = raster_layout(bounds, cell_size, snap=True)
    backward = pyproj.Transformer.from_crs(target, tin.crs, always_xy=True)

    def sample(cx, cy):
        x, y = backward.transform(cx, cy, errcheck=False)
        values = np.full(cx.shape, np.nan)
        known = np.isfinite(x) & np.isfinite(y)
        values[known] = tin.interpolate(x[known], y[known], method=method)
        return values

    z_bound = tin.raster_plan(cell_size, method=method).z_bound
    return RasterPlan(x0, y0, float(cell_size), rows, cols, sample, target, z_bound)


def _bounds_in(crs, target, xmin, ymin, xmax, ymax):
    """The extent (xmin, ymin, xmax, ymax) in ``crs``, transformed to ``target``."""
    if target is None or target == crs:
        return xmin, ymin, xmax, ymax
    if crs is None:
        raise InputError(f"output CRS '{target.name}': the TIN has no CRS to transform from")
    forward = pyproj.Transformer.from_crs(crs, target, always_xy=True)
    # Densified edges: a straight side of the extent may bulge in the output CRS.
    bounds = forward.transform_bounds(xmin, ymin, xmax, ymax, densify_pts=21, errcheck=False)
    if not np.isfinite(bounds).all():
        raise InputError(f"raster: the TIN's extent cannot be transformed from "
                         f"'{crs.name}' to '{target.name}'; is it outside the "
                         "output CRS's area?")
    return bounds


def check_raster_size(inputs, cell_size, output_crs=None, *, path=None, cog=False):
    """Refuse, before the TIN is built, a GeoTIFF of it that the disk could
    not hold; returns ``(rows, cols)``.

    The raster is written window by window (:func:`geotri.io.write_raster`
    of a :class:`~geotri.tin.RasterPlan`), so its size is bounded by the
    disk, not by memory: refused when its largest possible file, float32
    cells uncompressed with overviews (a third more), twice for a COG
    (written as a tiled GeoTIFF first), exceeds the free space of the
    folder of `path` (the current folder by default).  The TIN's extent is
    not known yet: the extent of every vertex it can have (points,
    breaklines and boundary rings) bounds it.

    Examples
    --------
    >>> inputs = read_tin_inputs("sample_data/rhine_basin/elevation_points.gpkg")
    >>> check_raster_size(inputs, 0.001)       # doctest: +ELLIPSIS
    Traceback (most recent call last):
    geotri.errors.InputError: raster: ... cells ... could need up to ... on disk ...
    """
    lo, hi = _inputs_extent(inputs)
    bounds = _bounds_in(inputs.crs, as_crs(output_crs, "output CRS"), *lo, *hi)
    _, _, rows, cols = raster_layout(bounds, cell_size, snap=True)
    folder = os.path.dirname(os.path.abspath(os.fspath(path if path is not None else "x")))
    largest = rows * cols * 4 * 4 // 3 * (2 if cog else 1)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:         # the folder's own check reports it
        return rows, cols
    if largest > free:
        raise InputError(f"raster: {rows:,} x {cols:,} cells ({rows * cols:,}) of "
                         f"{float(cell_size):g} could need up to {format_bytes(largest)} on "
                         f"disk (float32 uncompressed, with overviews"
                         f"{', and the tiled GeoTIFF a COG is made from' if cog else ''}); "
                         f"{format_bytes(free)} is free in {folder}")
    return rows, cols


def _inputs_extent(inputs):
    """(lower-left, upper-right) of the vertices a TIN of ``inputs`` can have."""
    parts = [np.asarray(inputs.points.xy, float).reshape(-1, 2)]
    for layer in (*inputs.breaklines, *inputs.soft_breaklines, *inputs.boundary,
                  *inputs.replace):
        parts.append(shapely.get_coordinates(layer.geometries))
    bounds = [column_bounds(xy) for xy in parts if len(xy)]
    return (np.min([lo for lo, _ in bounds], axis=0), np.max([hi for _, hi in bounds], axis=0))
