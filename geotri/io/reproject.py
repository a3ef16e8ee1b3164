"""Choose a metric working CRS and move coordinate arrays into it (pyproj).

Triangulation quality (angles, circumcircles, areas) only means something in
a CRS whose axes are lengths, so geographic (degree) inputs are always moved
to a projected CRS first: by default the UTM zone of the data's centre.
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pyproj

from geotri.errors import GeotriWarning, InputError

__all__ = ["as_crs", "working_crs", "reproject", "project_layer", "project_features",
           "reproject_geometries"]

# Past this longitude span one UTM zone stretches distances noticeably
# (about 1 % at 9 degrees from the central meridian on the equator).
_WIDE_SPAN_DEGREES = 18.0
# UTM is defined from 80 S to 84 N; beyond that the polar stereographic
# (UPS) systems take over.
_UTM_NORTH_LIMIT = 84.0
_UTM_SOUTH_LIMIT = -80.0
_UPS_NORTH = 5041
_UPS_SOUTH = 5042


def as_crs(value, what="CRS"):
    """Turn anything pyproj understands into a :class:`pyproj.CRS`.

    Parameters
    ----------
    value : pyproj.CRS, str, int or None
        ``"EPSG:32632"``, ``32632``, WKT, PROJ string, a CRS, or None.
    what : str
        How to call the value in an error message (e.g. ``"--crs"``).

    Returns
    -------
    pyproj.CRS or None

    Examples
    --------
    >>> as_crs("EPSG:32632").name
    'WGS 84 / UTM zone 32N'
    """
    if value is None or isinstance(value, pyproj.CRS):
        return value
    try:
        return pyproj.CRS.from_user_input(value)
    except pyproj.exceptions.CRSError:
        raise InputError(f"{what}: {value!r} is not a CRS pyproj knows "
                         "(try an authority code such as EPSG:32632)") from None


def working_crs(crs, xy, *, name="the input"):
    """Pick the projected CRS to triangulate in.

    Parameters
    ----------
    crs : pyproj.CRS or None
        CRS of `xy`.
    xy : array_like, shape (n, 2)
        Coordinates in `crs` (longitude first for geographic CRSs).
    name : str
        What to call the data in error messages, e.g. ``"layer 'points'"``.

    Returns
    -------
    pyproj.CRS
        `crs` itself when it is projected; for geographic data the WGS 84 /
        UTM zone (EPSG:326zz north, 327zz south) containing the centre of
        the data's bounding box, or UPS beyond the UTM latitude limits.

    Raises
    ------
    geotri.errors.InputError
        `crs` is None, is neither projected nor geographic, or geographic
        coordinates are out of range (often a wrongly declared CRS).

    Warns
    -----
    geotri.errors.GeotriWarning
        The data spans so much longitude that one UTM zone distorts it.

    Examples
    --------
    >>> working_crs(pyproj.CRS("EPSG:4326"), [[7.0, 50.0], [8.0, 51.0]]).to_epsg()
    32632
    """
    if crs is None:
        raise InputError(f"{name} has no CRS; pass --crs / assume_crs=... "
                         "to say which CRS its coordinates are in")
    crs = as_crs(crs)
    if crs.is_projected:
        return crs
    if not crs.is_geographic:
        raise InputError(f"{name}: CRS '{crs.name}' is neither projected nor "
                         "geographic; pass --working-crs / working=... explicitly")
    lon, lat = _geographic_centre(np.asarray(xy, dtype=np.float64), name)
    return pyproj.CRS.from_epsg(_utm_or_ups_epsg(lon, lat))


def reproject(xy, src_crs, dst_crs, *, fid=None, name="the input"):
    """Transform an (n, 2) coordinate array from one CRS to another.

    One :class:`pyproj.Transformer` (``always_xy=True``) transforms the whole
    array at once.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Coordinates, x (easting/longitude) first.
    src_crs, dst_crs : pyproj.CRS or anything :func:`as_crs` accepts
    fid : array_like of int, shape (n,), optional
        Feature id of each row, used to name bad points in errors.
    name : str
        What to call the data in error messages.

    Returns
    -------
    ndarray of float64, shape (n, 2)
        A new array (also when the two CRSs are equal).

    Raises
    ------
    geotri.errors.InputError
        A point has no image in `dst_crs` (non-finite result).

    Examples
    --------
    >>> xy = reproject([[9.0, 0.0]], "EPSG:4326", "EPSG:32632")
    >>> xy.round(3).tolist()
    [[500000.0, 0.0]]
    """
    xy = np.array(xy, dtype=np.float64, copy=True)
    src, dst = as_crs(src_crs), as_crs(dst_crs)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(f"{name}: coordinates must have shape (n, 2), got {xy.shape}")
    if src == dst:
        return xy
    transformer = pyproj.Transformer.from_crs(src, dst, always_xy=True)
    x, y = transformer.transform(xy[:, 0], xy[:, 1], errcheck=False)
    out = np.column_stack([x, y])
    _check_transformed(out, fid, src, dst, name)
    return out


def project_layer(layer, working=None, assume_crs=None):
    """Move a :class:`~geotri.io.read.PointLayer` into its working CRS.

    Parameters
    ----------
    layer : PointLayer
    working : CRS-like, optional
        Target CRS; by default :func:`working_crs` of the layer.  Must be a
        projected CRS: triangulating in degrees is never what you want.
    assume_crs : CRS-like, optional
        CRS of a layer whose file declares none.  It must agree with the
        layer's own CRS if it has one.

    Returns
    -------
    PointLayer
        Same points, fids and z, with projected `xy` and `crs`.

    Examples
    --------
    >>> from geotri.io.read import read_points
    >>> pts = project_layer(read_points("sample_data/rhine_basin/elevation_points.gpkg"))
    >>> pts.crs.to_epsg()
    32632
    """
    name = layer.where
    src = _source_crs(layer.crs, as_crs(assume_crs, "assumed CRS"), name)
    dst = as_crs(working, "working CRS")
    if dst is None:
        dst = working_crs(src, layer.xy, name=name)
    elif not dst.is_projected:
        raise InputError(f"working CRS '{dst.name}' is not projected; "
                         "triangulate in a CRS measured in metres or feet")
    xy = reproject(layer.xy, src, dst, fid=layer.fid, name=name)
    return layer.with_coordinates(xy, dst)


def project_features(layer, working, assume_crs=None):
    """Move a :class:`~geotri.io.read.FeatureLayer` into the working CRS.

    Parameters
    ----------
    layer : FeatureLayer
    working : CRS-like
        The projected CRS to move to (usually that of the points layer).
    assume_crs : CRS-like, optional
        CRS of a layer whose file declares none.

    Returns
    -------
    FeatureLayer
        Same features, ids and z; x and y transformed by one
        ``Transformer(always_xy=True)`` over all coordinates at once.

    Examples
    --------
    >>> from geotri.io.read import read_features
    >>> rivers = read_features("sample_data/rhine_basin/rivers.gpkg")
    >>> project_features(rivers, "EPSG:32632").crs.to_epsg()
    32632
    """
    name = f"{layer.path}, layer '{layer.name}'"
    src = _source_crs(layer.crs, as_crs(assume_crs, "assumed CRS"), name)
    dst = as_crs(working, "working CRS")
    if not dst.is_projected:
        raise InputError(f"working CRS '{dst.name}' is not projected; "
                         "triangulate in a CRS measured in metres or feet")
    moved = reproject_geometries(layer.geometries, src, dst, name=name)
    return layer.with_geometries(moved, dst)


def reproject_geometries(geometries, src_crs, dst_crs, *, name="the input"):
    """Transform shapely geometries (x and y; z kept) from one CRS to another.

    Examples
    --------
    >>> import shapely
    >>> g = reproject_geometries([shapely.Point(9, 0, 5)], "EPSG:4326", "EPSG:32632")
    >>> [round(c, 3) for c in g[0].coords[0]]
    [500000.0, 0.0, 5.0]
    """
    import shapely

    geoms = np.empty(len(geometries), dtype=object)
    geoms[:] = list(geometries)
    src, dst = as_crs(src_crs), as_crs(dst_crs)
    if src == dst:
        return geoms

    def move(coords):
        out = coords.copy()
        out[:, :2] = reproject(coords[:, :2], src, dst, name=name)
        return out

    return shapely.transform(geoms, move, include_z=True)


def _source_crs(declared, assumed, name):
    if declared is None:
        if assumed is None:
            raise InputError(f"{name} has no CRS; pass --crs / assume_crs=... "
                             "to say which CRS its coordinates are in")
        return assumed
    if assumed is not None and assumed != declared:
        raise InputError(f"{name} already declares CRS '{declared.name}'; "
                         f"--crs / assume_crs ('{assumed.name}') is only for "
                         "inputs without one (use --working-crs to choose "
                         "the CRS to triangulate in)")
    return declared


def _geographic_centre(xy, name):
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise InputError(f"{name}: need (n, 2) coordinates, got shape {xy.shape}")
    lon, lat = xy[:, 0], xy[:, 1]
    if not (np.isfinite(xy).all() and np.abs(lat).max() <= 90.0
            and np.abs(lon).max() <= 360.0):
        raise InputError(f"{name}: coordinates are not longitude/latitude "
                         f"degrees (x {lon.min():g}..{lon.max():g}, y "
                         f"{lat.min():g}..{lat.max():g}) although the CRS is "
                         "geographic; is the declared CRS wrong?")
    centre_lon, span = _longitude_centre_and_span(lon)
    if span > _WIDE_SPAN_DEGREES:
        warnings.warn(f"{name} spans {span:.0f} degrees of longitude; a single "
                      "UTM zone distorts it; choose a working CRS that suits "
                      "the whole area", GeotriWarning, stacklevel=3)
    return centre_lon, 0.5 * (lat.min() + lat.max())


def _longitude_centre_and_span(lon):
    """Bounding-box centre and width of longitudes, across the antimeridian
    when that gives the narrower box (e.g. Fiji: 177 E .. 178 W)."""
    lon = (lon + 180.0) % 360.0 - 180.0
    shifted = lon % 360.0
    span = lon.max() - lon.min()
    span_shifted = shifted.max() - shifted.min()
    if span_shifted < span:
        centre = 0.5 * (shifted.min() + shifted.max())
        return (centre + 180.0) % 360.0 - 180.0, span_shifted
    return 0.5 * (lon.min() + lon.max()), span


def _utm_or_ups_epsg(lon, lat):
    if lat > _UTM_NORTH_LIMIT:
        return _UPS_NORTH
    if lat < _UTM_SOUTH_LIMIT:
        return _UPS_SOUTH
    zone = int(math.floor((lon + 180.0) / 6.0)) % 60 + 1
    return (32600 if lat >= 0.0 else 32700) + zone


def _check_transformed(out, fid, src, dst, name):
    bad = ~np.isfinite(out).all(axis=1)
    if not bad.any():
        return
    rows = np.flatnonzero(bad)
    ids = rows if fid is None else np.asarray(fid)[rows]
    label = "row" if fid is None else "feature"
    shown = ", ".join(str(i) for i in ids[:10].tolist())
    raise InputError(f"{name}: {len(rows)} point(s) cannot be transformed from "
                     f"'{src.name}' to '{dst.name}' ({label} {shown}); "
                     "are they outside the target CRS's area?")


def output_target(crs, output_crs):
    """The CRS a file is written in: `output_crs` if named, else `crs`.

    Checked before anything is written, so a bad CRS leaves no file.
    """
    target = as_crs(output_crs, "output CRS")
    if target is None:
        return crs
    if crs is None:
        raise InputError(f"output CRS '{target.name}': the data has no CRS to "
                         "transform from; say which CRS its coordinates are in")
    return target


def moved_coordinates(vertices, crs, target, path):
    """(n, 2 or 3) coordinates moved from `crs` to `target`; z is not touched.

    Only geometry moves: attributes such as areas and angles are measured
    before, in the projected working CRS (in degrees they would mean nothing).
    """
    if target is None or as_crs(crs) == as_crs(target):
        return vertices
    moved = np.array(vertices, dtype=np.float64, copy=True)
    moved[:, :2] = reproject(vertices[:, :2], crs, target,
                             name=f"{os.fspath(path)}: output coordinates")
    return moved
