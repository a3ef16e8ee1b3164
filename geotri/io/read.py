"""Read point layers from vector files into arrays (through fiona).

This is the door between files and the numeric core: everything past
:func:`read_points` is plain numpy arrays plus a CRS, and every problem found
here is reported as a :class:`geotri.errors.InputError` that names the file,
the layer and, where there is one, the feature id.

Curve geometries (CircularString, CompoundCurve, CurvePolygon, MultiCurve,
MultiSurface) arrive as their straight-segment approximation: GDAL replaces
the arcs when pyogrio reads them (shapely cannot hold curves).
"""
from __future__ import annotations

import os
import pathlib
import sqlite3
import dataclasses
import warnings
from dataclasses import dataclass

import fiona
import numpy as np
import pyproj

from geotri.errors import GeotriWarning, InputError

__all__ = ["PointLayer", "LayerInfo", "FeatureLayer", "read_points", "read_features",
           "layer_info", "LINES", "POLYGONS"]

#: Geometry types accepted for breaklines and for boundaries/holes.
LINES = ("LineString", "MultiLineString")
POLYGONS = ("Polygon", "MultiPolygon")

# How many feature ids a message lists before it says "and N more".
_MAX_IDS_SHOWN = 10
# Geometry type names by shapely.get_type_id code (curves last, unknown beyond).
_TYPE_NAMES = np.array(["Point", "LineString", "LinearRing", "Polygon", "MultiPoint",
                        "MultiLineString", "MultiPolygon", "GeometryCollection",
                        "CircularString", "CompoundCurve", "CurvePolygon", "MultiCurve",
                        "MultiSurface", "an unknown geometry type"], dtype=object)


@dataclass(frozen=True, eq=False)
class PointLayer:
    """Points read from one layer of a vector file.

    Attributes
    ----------
    xy : ndarray of float64, shape (n, 2)
        Coordinates in the layer's CRS (x = easting/longitude).
    z : ndarray of float64, shape (n,), or None
        Elevation from PointZ geometries or from the requested field.
    crs : pyproj.CRS or None
        The layer's CRS; None when the file declares none.
    fid : ndarray of int64, shape (n,)
        Feature id of each point; repeated for the parts of a MultiPoint.
        For a point cloud (LAS/LAZ), the index of each point in the file.
    name : str
        Layer name (for a point cloud, the file's name).
    path : str
        File the layer was read from.
    attributes : dict of str to ndarray, or None
        Point clouds only: per-point arrays of the points read
        (classification, return_number, number_of_returns, intensity, and
        gps_time where the point format has it).
    kind : str
        "vector" (a layer of a vector file) or "las" (a LAS/LAZ point cloud).
    """

    xy: np.ndarray
    z: np.ndarray | None
    crs: pyproj.CRS | None
    fid: np.ndarray
    name: str
    path: str
    attributes: dict | None = None
    kind: str = "vector"

    def __len__(self):
        return len(self.xy)

    @property
    def where(self):
        """How messages name the layer: the file, and the layer in it for a vector file."""
        return self.path if self.kind == "las" else f"{self.path}, layer '{self.name}'"

    def with_coordinates(self, xy, crs):
        """Return a copy with new coordinates in another CRS (same z, fids, attributes)."""
        return dataclasses.replace(self, xy=xy, crs=crs)


@dataclass(frozen=True, eq=False)
class FeatureLayer:
    """Line or polygon features read from one layer of a vector file.

    Attributes
    ----------
    geometries : ndarray of shapely geometries (object), shape (n,)
        In the layer's CRS, with z where the file has it.
    fid : ndarray of int64, shape (n,)
    z : ndarray of float64, shape (n,), or None
        One value per feature from the requested z field.
    crs : pyproj.CRS or None
    name, path : str
    """

    geometries: np.ndarray
    fid: np.ndarray
    z: np.ndarray | None
    crs: pyproj.CRS | None
    name: str
    path: str

    def __len__(self):
        return len(self.geometries)

    @property
    def has_z(self):
        """Whether every feature has a z (a field, or 3D geometry)."""
        import shapely

        return self.z is not None or bool(shapely.has_z(self.geometries).all())

    def with_geometries(self, geometries, crs):
        """Return a copy with new geometries in another CRS (same ids and z)."""
        return FeatureLayer(geometries, self.fid, self.z, crs, self.name, self.path)

    def to_tin_layer(self):
        """The :class:`geotri.tin.Layer` of these features (for ``build_tin``)."""
        from geotri.tin import Layer

        return Layer(self.geometries, fid=self.fid, name=self.name, z=self.z)


@dataclass(frozen=True)
class LayerInfo:
    """What :func:`layer_info` reports about one layer."""

    name: str
    geometry: str
    crs: pyproj.CRS | None
    count: int
    fields: dict
    driver: str


def read_points(path, layer=None, z_field=None, *, classes=None, returns=None, bounds=None,
                progress=None, attributes=True, withheld=False):
    """Read the points of one layer of a vector file, or of a LAS/LAZ point cloud.

    Parameters
    ----------
    path : str or os.PathLike
        Any vector file fiona reads: GeoPackage, shapefile, GeoJSON,
        FlatGeobuf, ...; or a point cloud: a path ending in ``.las`` or
        ``.laz`` (LAS 1.0–1.4, LAZ, COPC), read by
        :func:`geotri.io.las.read_las` in chunks, filtered as it is read.
    layer : str or int, optional
        Layer name (or index).  May be omitted when the file has one layer.
        Not for point clouds.
    z_field : str, optional
        Numeric attribute to use as z.  Without it, z comes from PointZ
        geometries, or is None for 2D points.  Not for point clouds (their
        z is the points' own).
    classes : sequence of int, optional
        Point clouds only: keep the points of these classification codes
        (2 = ground).
    returns : {"first", "last", "single"} or sequence of int, optional
        Point clouds only: keep these returns (by name, or return numbers).
    bounds : (xmin, ymin, xmax, ymax), optional
        Keep only the points inside (edges included), in the file's CRS.
    progress : callable(fraction, message), optional
        Point clouds only: called after each chunk read; an exception it
        raises (a cancel) stops the reading.
    attributes : bool
        Point clouds only: False reads xyz only (faster; ``attributes``
        is then empty).
    withheld : bool
        Point clouds only: keep the points flagged withheld (left out by
        default).

    Returns
    -------
    PointLayer

    Raises
    ------
    geotri.errors.InputError
        The file is missing or unreadable, the layer does not exist, a
        feature is not a point, the layer has no points, a coordinate is
        NaN/inf, or `z_field` is missing, non-numeric or null.

    Warns
    -----
    geotri.errors.GeotriWarning
        Features without geometry are skipped; the warning lists their ids.

    Examples
    --------
    >>> pts = read_points("sample_data/rhine_basin/elevation_points.gpkg")
    >>> pts.xy.shape, pts.z.shape, pts.crs.to_epsg()
    ((38851, 2), (38851,), 4326)
    >>> ground = read_points("sample_data/autzen/autzen_trim.laz", classes=[2])
    >>> len(ground), ground.crs.is_projected, sorted(ground.attributes)[:2]
    (26107, True, ['classification', 'gps_time'])
    """
    path = os.fspath(path)
    from geotri.io.las import is_las_path, read_las

    if is_las_path(path):
        for option, value in (("layer", layer), ("z_field", z_field)):
            if value is not None:
                raise InputError(f"{path}: a LAS/LAZ file holds one point cloud with its own "
                                 f"z; {option}= does not apply to it")
        return read_las(path, classes=classes, returns=returns, bounds=bounds,
                        progress=progress, attributes=attributes, withheld=withheld)
    for option, value in (("classes", classes), ("returns", returns),
                          ("withheld", withheld or None)):
        if value is not None:
            raise InputError(f"{path}: {option}= applies to LAS/LAZ point clouds only, "
                             "not to a vector layer")
    points = _read_vector_points(path, layer, z_field)
    return points if bounds is None else _inside(points, bounds)


def _inside(points, bounds):
    """The points of a layer inside ``bounds`` (xmin, ymin, xmax, ymax)."""
    from geotri.io.las import _bounds

    xmin, ymin, xmax, ymax = _bounds(bounds)
    x, y = points.xy[:, 0], points.xy[:, 1]
    keep = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    if not keep.any():
        raise InputError(f"{points.where}: none of its {len(points):,} points is inside "
                         f"bounds {(xmin, ymin, xmax, ymax)}")
    return dataclasses.replace(points, xy=points.xy[keep],
                               z=None if points.z is None else points.z[keep],
                               fid=points.fid[keep])


def _read_vector_points(path, layer, z_field):
    import shapely

    name = _resolve_layer(path, layer)
    where = f"{path}, layer '{name}'"
    crs = _check_schema(path, name, z_field, where)
    fids, geoms, field_z = _read_columns(path, name, z_field, where)
    _require_kinds(geoms, fids, ("Point", "MultiPoint"), "expected Point or MultiPoint", where)
    coords, owner = shapely.get_coordinates(geoms, include_z=True, return_index=True)
    # Null and empty features (GeoPackage stores an empty point as NaN
    # coordinates, which shapely reads as POINT EMPTY) give no coordinates.
    used = np.zeros(len(fids), dtype=bool)
    used[owner] = True
    _warn_skipped(fids[~used].tolist(), where)
    if len(coords) == 0:
        raise InputError(f"{where}: no points to read ({_nothing_read(fids)})")
    fid = fids[owner]
    xy = np.ascontiguousarray(coords[:, :2])
    z = field_z[owner] if z_field is not None else \
        _geometry_z(geoms[used], coords, fids[used], where)
    _check_finite(xy, z, fid, where)
    return PointLayer(xy, z, crs, fid, name, path)


def read_features(path, layer=None, z_field=None, kinds=LINES, role="lines"):
    """Read the line or polygon features of one layer of a vector file.

    Parameters
    ----------
    path : str or os.PathLike
    layer : str or int, optional
        Layer name (or index); may be omitted when the file has one layer.
    z_field : str, optional
        Numeric attribute giving each feature one z (a contour's elevation).
    kinds : sequence of str
        Allowed geometry types (``LINES`` or ``POLYGONS``).
    role : str
        What the layer is for, in error messages ("breaklines", "boundary").

    Returns
    -------
    FeatureLayer

    Raises
    ------
    geotri.errors.InputError
        Missing or unreadable file, unknown layer, a feature of another
        geometry type, an empty layer, non-finite coordinates, a bad or null
        z field; the message names file, layer and feature.

    Examples
    --------
    >>> rivers = read_features("sample_data/rhine_basin/rivers.gpkg", role="breaklines")
    >>> len(rivers), rivers.crs.to_epsg(), rivers.has_z
    (64, 4326, False)
    """
    import shapely

    path = os.fspath(path)
    name = _resolve_layer(path, layer)
    where = f"{path}, layer '{name}'"
    crs = _check_schema(path, name, z_field, where)
    fids, geoms, field_z = _read_columns(path, name, z_field, where)
    _require_kinds(geoms, fids, kinds, f"{role} must be {' or '.join(kinds)}", where)
    present = _present(geoms)
    _warn_skipped(fids[~present].tolist(), where)
    if not present.any():
        raise InputError(f"{where}: no {role} to read ({_nothing_read(fids)})")
    geoms, fid = geoms[present], fids[present]
    coords, owner = shapely.get_coordinates(geoms, return_index=True)
    bad = ~np.isfinite(coords).all(axis=1)
    if bad.any():
        raise InputError(f"{where}, feature {int(fid[owner[np.flatnonzero(bad)[0]]])}: "
                         "coordinates NaN or infinite")
    z = field_z[present] if z_field is not None else None
    return FeatureLayer(geoms, fid, z, crs, name, path)


def layer_info(path):
    """Describe every layer of a vector file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    list of LayerInfo
        One entry per layer: name, geometry type, CRS, feature count,
        fields (name → type) and driver.

    Examples
    --------
    >>> [(i.name, i.geometry, i.count)
    ...  for i in layer_info("sample_data/rhine_basin/boundary.gpkg")]
    [('basin_outline', 'MultiPolygon', 1), ('raster_extent', 'Polygon', 1)]
    """
    path = os.fspath(path)
    infos = []
    for name in _list_layers(path):
        with _open(path, name) as src:
            infos.append(LayerInfo(name, src.schema["geometry"], _crs_of(src),
                                   len(src), dict(src.schema["properties"]),
                                   src.driver))
    return infos


def _list_layers(path):
    if _is_local(path) and not os.path.exists(path):
        raise InputError(f"{path}: file not found")
    try:
        return fiona.listlayers(path)
    except (fiona.errors.FionaError, OSError) as exc:
        raise _unreadable(path, path, "cannot read it as a vector file "
                          f"(not a format GDAL knows, or damaged): {exc}") from None


def _unreadable(path, where, problem):
    """The InputError of a failed read at ``where``: ``problem``, unless the
    file is an SQLite one (GeoPackage) that another program holds locked.

    GDAL's own error then says only that the dataset failed to open, which
    reads as a damaged file; it is a busy one, and a later run can read it.
    """
    if _locked_sqlite(path):
        return InputError(f"{where}: cannot read it now: another program holds a lock on "
                          "the file (an open write transaction); try again when it has finished")
    return InputError(f"{where}: {problem}")


def _locked_sqlite(path):
    """Is ``path`` a local SQLite file that another connection has locked?"""
    if not _is_local(path):
        return False
    try:
        with open(path, "rb") as file:
            if file.read(16) != b"SQLite format 3\x00":
                return False
        # Read-only and without waiting: only the lock itself is asked about.
        db = sqlite3.connect(pathlib.Path(path).absolute().as_uri() + "?mode=ro",
                             uri=True, timeout=0)
    except (OSError, sqlite3.Error):
        return False
    try:
        db.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return False
    except sqlite3.OperationalError as exc:
        return "locked" in str(exc)
    finally:
        db.close()


def _is_local(path):
    # GDAL virtual paths (/vsizip/..., /vsicurl/...) and fiona URLs
    # (zip+file://...) are left for fiona to judge.
    return not (path.startswith("/vsi") or "://" in path)


def _resolve_layer(path, layer):
    layers = _list_layers(path)
    if not layers:
        raise InputError(f"{path}: the file has no layers")
    if layer is None:
        if len(layers) > 1:
            raise InputError(f"{path} has {len(layers)} layers "
                             f"({_quoted(layers)}); choose one with layer=/--layer")
        return layers[0]
    if isinstance(layer, int) and not isinstance(layer, bool):
        if not -len(layers) <= layer < len(layers):
            raise InputError(f"{path}: no layer number {layer}; "
                             f"it has {len(layers)} ({_quoted(layers)})")
        return layers[layer]
    if layer not in layers:
        raise InputError(f"{path}: layer '{layer}' not found; "
                         f"available layers: {_quoted(layers)}")
    return layer


def _open(path, name):
    try:
        return fiona.open(path, layer=name)
    except (fiona.errors.FionaError, OSError) as exc:
        raise _unreadable(path, f"{path}, layer '{name}'", f"cannot open it: {exc}") from None


def _crs_of(src):
    wkt = src.crs_wkt
    if not wkt:
        return None
    crs = pyproj.CRS.from_wkt(wkt)
    # The authority's own definition carries more (area of use, canonical
    # name) than the WKT1 string GDAL hands over; only an exact match counts.
    authority = crs.to_authority(min_confidence=100)
    return pyproj.CRS.from_authority(*authority) if authority else crs


def _is_numeric_field(field_type):
    base = field_type.split(":")[0]
    return base.startswith("int") or base.startswith("float")


def _check_z_field(schema, z_field, where):
    fields = schema["properties"]
    if z_field not in fields:
        available = _quoted(fields) if fields else "none"
        raise InputError(f"{where}: z field '{z_field}' not found; "
                         f"fields: {available}")
    if not _is_numeric_field(fields[z_field]):
        raise InputError(f"{where}: z field '{z_field}' has type "
                         f"'{fields[z_field]}', not a number")


def _check_schema(path, name, z_field, where):
    """The layer's CRS, after checking that `z_field` is a numeric field of it."""
    with _open(path, name) as src:
        if z_field is not None:
            _check_z_field(src.schema, z_field, where)
        return _crs_of(src)


def _read_columns(path, name, z_field, where):
    """Feature ids, shapely geometries (None for null ones) and the z field.

    The whole layer is read as arrays in one GDAL call (pyogrio) and its
    WKB decoded in one shapely call: a per-feature loop through fiona
    spent 13 s of CPU on a million points.
    """
    import pyogrio.errors
    import shapely
    from pyogrio.raw import read

    columns = [] if z_field is None else [z_field]
    try:
        _, fids, wkb, fields = read(path, layer=name, columns=columns, return_fids=True)
        geoms = shapely.from_wkb(wkb)
    except (pyogrio.errors.DataSourceError, pyogrio.errors.DataLayerError,
            pyogrio.errors.FieldError, shapely.errors.GEOSException) as exc:
        raise _unreadable(path, where, f"cannot read its features: {exc}") from None
    fids = np.asarray(fids, dtype=np.int64)
    if z_field is None:
        return fids, geoms, None
    z = np.asarray(fields[0], dtype=np.float64)
    # Nulls arrive as NaN (also in integer fields); a NaN value is as unusable.
    # Features without geometry are skipped, whatever their z.
    bad = np.flatnonzero(~np.isfinite(z) & _present(geoms))
    if len(bad):
        raise InputError(f"{where}, feature {int(fids[bad[0]])}: z field '{z_field}' is "
                         "null or not a finite number")
    return fids, geoms, z


def _require_kinds(geoms, fids, kinds, expected, where):
    """Raise naming the first feature whose geometry type is not in `kinds`."""
    import shapely

    codes = shapely.get_type_id(geoms)
    names = _TYPE_NAMES[np.clip(codes, 0, len(_TYPE_NAMES) - 1)]
    wrong = np.flatnonzero((codes >= 0) & ~np.isin(names, kinds))
    if len(wrong):
        i = wrong[0]
        raise InputError(f"{where}, feature {int(fids[i])}: geometry is {names[i]}; {expected}")


def _geometry_z(geoms, coords, fids, where):
    """z of PointZ geometries; None when every point is 2D; mixed is an error."""
    import shapely

    has_z = shapely.has_z(geoms)
    if has_z.all():
        return np.ascontiguousarray(coords[:, 2])
    if not has_z.any():
        return None
    raise InputError(f"{where}, feature {int(fids[~has_z][0])}: point has no z while "
                     "other points of the layer have one (mixed 2D/3D points)")


def _present(geoms):
    import shapely

    return ~shapely.is_missing(geoms) & ~shapely.is_empty(geoms)


def _nothing_read(fids):
    return f"all {len(fids)} features have no geometry" if len(fids) else "it has no features"


def _check_finite(xy, z, fid, where):
    bad = ~np.isfinite(xy).all(axis=1)
    what = "coordinates"
    if z is not None and not bad.any():
        bad = ~np.isfinite(z)
        what = "z"
    if bad.any():
        rows = np.flatnonzero(bad)
        ids = np.unique(fid[rows]).tolist()
        label = "feature" if len(ids) == 1 else "features"
        raise InputError(f"{where}, {label} {_ids_text(ids)}: {what} NaN or "
                         f"infinite ({len(rows)} point(s) in all)")


def _warn_skipped(null_fids, where):
    if not null_fids:
        return
    warnings.warn(f"{where}: skipped {len(null_fids)} feature(s) without "
                  f"geometry (fid {_ids_text(null_fids)})", GeotriWarning,
                  stacklevel=3)


def _ids_text(ids):
    shown = ", ".join(str(i) for i in ids[:_MAX_IDS_SHOWN])
    rest = len(ids) - _MAX_IDS_SHOWN
    return shown + (f" and {rest} more" if rest > 0 else "")


def _quoted(names):
    return ", ".join(f"'{n}'" for n in names)
