"""Files of the surface products: draped features, surface information,
profiles (CSV and PNG) and cut/fill polygons.

Every writer is atomic (a temporary file renamed into place, see
:mod:`geotri.io.outputs`); geometries are written in the CRS given, or
moved to ``output_crs``.
"""
from __future__ import annotations

import csv
import os

import numpy as np
import shapely

from geotri.io.outputs import atomic_path, write_errors, write_failure
from geotri.io.read import LINES, POLYGONS
from geotri.io.reproject import reproject, reproject_geometries
from geotri.io.reproject import output_target
from geotri.io.write import _write_layer

__all__ = ["FEATURES", "write_features", "write_profile", "plot_profile",
           "write_cut_fill_polygons"]

#: Geometry types the surface commands read.
FEATURES = ("Point", "MultiPoint") + LINES + POLYGONS

_CHUNK = 65_536
# More profiles than this in one picture get no legend (it would hide them).
_LEGEND_LINES = 10


def write_features(path, geometries, fields, crs, *, output_crs=None, overwrite=False,
                   layer=None):
    """Write geometries with attribute columns; NaN values are written as null.

    Parameters
    ----------
    path : str or os.PathLike
        .gpkg, .shp, .geojson or .fgb.
    geometries : sequence of shapely geometries (None rows are left out)
    fields : dict of name -> array
        Integer, float or string columns, one value per geometry.
    crs, output_crs
        CRS of the geometries; the one to write them in (default ``crs``).
    layer : str, optional
        Layer name (default: the file's name).

    Returns
    -------
    str
        `path`.

    Examples
    --------
    >>> write_features("out/spots.gpkg", [shapely.Point(500000, 0, 3)],
    ...                {"src_fid": np.array([7])}, "EPSG:32632", overwrite=True)
    'out/spots.gpkg'
    """
    geoms = np.empty(len(geometries), dtype=object)
    geoms[:] = list(geometries)
    present = np.array([g is not None and not g.is_empty for g in geoms], dtype=bool)
    geoms = geoms[present]
    columns = {name: np.asarray(values)[present] for name, values in fields.items()}
    target = output_target(crs, output_crs)
    if output_crs is not None and len(geoms):
        geoms = reproject_geometries(geoms, crs, target,
                                     name=f"{os.fspath(path)}: output coordinates")
    schema = {"geometry": _geometry_type(geoms),
              "properties": {name: _field_type(values) for name, values in columns.items()}}
    records = [{"geometry": shapely.geometry.mapping(g),
                "properties": {name: _value(columns[name][i]) for name in columns}}
               for i, g in enumerate(geoms)]
    chunks = (records[i:i + _CHUNK] for i in range(0, max(len(records), 1), _CHUNK))
    layer = layer or os.path.splitext(os.path.basename(os.fspath(path)))[0]
    return _write_layer(path, schema, target, layer, None, overwrite, chunks)


def _geometry_type(geoms):
    """The layer type: the family's Multi- form if any feature is multi, 3D if any has z."""
    kinds = {g.geom_type.replace("LinearRing", "LineString") for g in geoms}
    families = {k.replace("Multi", "") for k in kinds}
    if len(families) != 1:
        return "Unknown" if kinds else "Point"
    family = families.pop()
    kind = f"Multi{family}" if any(k.startswith("Multi") for k in kinds) else family
    return f"3D {kind}" if any(g.has_z for g in geoms) else kind


def _field_type(values):
    if values.dtype.kind in "iu":
        return "int"
    if values.dtype.kind == "f":
        return "float"
    return "str"


def _value(v):
    if isinstance(v, (float, np.floating)):
        return None if np.isnan(v) else float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def write_profile(path, fids, profiles, crs=None, *, output_crs=None, overwrite=False):
    """Write profiles as CSV: ``src_fid, part, distance, x, y, z`` per row.

    ``profiles``: :class:`geotri.surface.Profile` of each line (``fids``),
    x and y in ``crs``, moved to ``output_crs`` if given; z empty where
    there is none.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])
    >>> p = tin.profile(shapely.LineString([(0, 1), (2, 1)]))
    >>> write_profile("out/profile.csv", [1], [p], overwrite=True)
    'out/profile.csv'
    """
    path = os.fspath(path)
    target = output_target(crs, output_crs)
    with atomic_path(path, overwrite) as tmp:
        try:
            with open(tmp, "w", newline="") as f:
                out = csv.writer(f)
                out.writerow(["src_fid", "part", "distance", "x", "y", "z"])
                for fid, p in zip(fids, profiles):
                    xy = np.column_stack([p.x, p.y])
                    if output_crs is not None and len(xy):
                        xy = reproject(xy, crs, target, name=f"{path}: output coordinates")
                    for k in range(len(p.distance)):
                        out.writerow([int(fid), int(p.part[k]), repr(float(p.distance[k])),
                                      repr(float(xy[k, 0])), repr(float(xy[k, 1])),
                                      "" if np.isnan(p.z[k]) else repr(float(p.z[k]))])
        except write_errors() as exc:
            raise write_failure(path, exc) from exc
    return path


def plot_profile(path, fids, profiles, title=None, overwrite=False, dpi=150):
    """Save a PNG of profiles: z against distance, one line per feature.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [2, 0, 2], [0, 2, 0], [2, 2, 2]])
    >>> p = tin.profile(shapely.LineString([(0, 1), (2, 1)]))
    >>> plot_profile("out/profile.png", [1], [p], overwrite=True)
    'out/profile.png'
    """
    from geotri.io.plot import _matplotlib, save_png

    figure_class, _ = _matplotlib()
    figure = figure_class(figsize=(10, 4), dpi=dpi, layout="constrained")
    axes = figure.add_subplot()
    for fid, p in zip(fids, profiles):
        label = f"feature {int(fid)}"
        for k in np.unique(p.part):
            on = p.part == k
            axes.plot(p.distance[on], p.z[on], linewidth=1.0, color=f"C{int(fid) % 10}",
                      label=label)
            label = None
    axes.set_xlabel("distance")
    axes.set_ylabel("z")
    axes.set_title(title or "profile")
    axes.ticklabel_format(useOffset=False, style="plain")
    if 1 < len(profiles) <= _LEGEND_LINES:
        axes.legend(loc="best", fontsize="small")
    return save_png(figure, path, overwrite)


def write_cut_fill_polygons(path, result, *, output_crs=None, overwrite=False):
    """Write the cut, fill and unchanged ground of a :class:`geotri.surface.CutFill`:
    one (multi)polygon feature each, with ``kind``, ``area`` and ``volume``
    (measured in the TINs' CRS).

    Examples
    --------
    >>> from geotri.tin import build_tin, cut_fill
    >>> square = [[0, 0], [2, 0], [0, 2], [2, 2]]
    >>> r = cut_fill(build_tin([[x, y, 1.0] for x, y in square]),
    ...              build_tin([[x, y, float(x)] for x, y in square]))
    >>> write_cut_fill_polygons("out/cutfill.gpkg", r, overwrite=True)
    'out/cutfill.gpkg'
    """
    rows = [(kind, shapely.MultiPolygon(list(shapely.get_parts(g))), area, volume)
            for kind, g, area, volume in result.polygons()]
    return write_features(path, [r[1] for r in rows],
                          {"kind": np.array([r[0] for r in rows], dtype=object),
                           "area": np.array([r[2] for r in rows]),
                           "volume": np.array([r[3] for r in rows])},
                          result.crs, output_crs=output_crs, overwrite=overwrite,
                          layer="cut_fill")
