"""Write triangulations to vector files (through fiona), atomically.

Every writer fills a fresh temporary folder next to the output and, only
when the whole file is complete, commits it (:mod:`geotri.io.outputs`: an
exclusive claim of a new name, a replace only with ``overwrite``).  So a
reader never sees half a file, an existing output is never damaged by a
failed run, and nothing is left behind when writing fails.  Inside
``with output_set():`` the files of several writers are committed together.
"""
from __future__ import annotations

import contextlib
import functools
import itertools
import os
import warnings
from typing import NamedTuple

import fiona
import numpy as np

from geotri._kernels import deferred
from geotri import _progress
from geotri._parallel import check_stop, in_order, together
from geotri._validate import column_bounds
from geotri.errors import GeotriError, GeotriWarning, InputError
from geotri.io.outputs import (SHAPEFILE_PARTS, atomic_path, check_target,
                               check_writable_folder, gdal_messages, output_set,
                               write_errors, write_failure)
from geotri.io.reproject import (as_crs, moved_coordinates, output_target,
                                 reproject_geometries)

__all__ = ["write_triangles", "write_points", "driver_for", "check_output",
           "check_file_output", "atomic_path", "output_set", "write_tin", "write_raster", "write_contours",
           "tin_layer_paths", "MULTI_LAYER_DRIVERS"]

# Drivers that hold several layers in one file; the others get one file per layer.
MULTI_LAYER_DRIVERS = ("GPKG",)

# GeoParquet is written by pyarrow itself (geotri.io.parquet), not by GDAL.
PARQUET = "Parquet"

DRIVERS_BY_EXTENSION = {
    ".gpkg": "GPKG",
    ".shp": "ESRI Shapefile",
    ".geojson": "GeoJSON",
    ".json": "GeoJSON",
    ".fgb": "FlatGeobuf",
    ".parquet": PARQUET,
}
# Records (and Arrow batches, and GeoParquet row groups) are built and handed
# on in chunks of this many features, so that memory stays bounded for
# millions of triangles.
_CHUNK = 65_536


def write_triangles(path, tri, crs, layer="triangles", driver=None,
                    overwrite=False, output_crs=None):
    """Write the triangles of a triangulation as polygon features.

    Each triangle becomes a Polygon (PolygonZ when ``tri.z`` is not None)
    with the attributes ``id`` (row in ``tri.triangles``), ``area`` (planar,
    in CRS units squared), ``min_angle`` (degrees) and ``v0``, ``v1``,
    ``v2`` (input row of each vertex, from ``tri.source_index``; -1 for a
    Steiner point).

    Parameters
    ----------
    path : str or os.PathLike
        Output file.  Its extension picks the driver unless `driver` is
        given: ``.gpkg``, ``.shp``, ``.geojson``/``.json``, ``.fgb``, and
        ``.parquet`` (driver ``"Parquet"``): GeoParquet 1.1 written by
        pyarrow, one layer per file (see :mod:`geotri.io.parquet`).
    tri : Triangulation
    crs : pyproj.CRS, str or None
        CRS of ``tri.points``.
    layer : str
        Layer name (GeoPackage, GeoJSON, FlatGeobuf; a shapefile's layer is
        named after the file).
    driver : str, optional
        OGR driver name, e.g. ``"GPKG"``.
    overwrite : bool
        Replace an existing output (the whole file, all its layers).
    output_crs : CRS-like, optional
        Write the geometry in this CRS instead of `crs` (one pyproj
        ``Transformer(always_xy=True)`` over all vertices; z unchanged).
        ``area`` and ``min_angle`` stay measured in `crs`, the projected
        CRS the triangulation was made in.

    Returns
    -------
    str
        `path`.

    Raises
    ------
    geotri.errors.InputError
        The output exists and `overwrite` is False, its folder does not
        exist, the driver is unknown, `output_crs` is not a CRS, or a
        vertex has no position in it.
    geotri.errors.GeotriError
        GDAL or the operating system failed to write the file.

    Examples
    --------
    >>> import geotri
    >>> tri = geotri.delaunay([[0, 0], [1, 0], [0, 1], [1, 1]])
    >>> write_triangles("out/square.gpkg", tri, "EPSG:32632", overwrite=True)
    'out/square.gpkg'
    """
    has_z = tri.z is not None
    schema = {"geometry": "3D Polygon" if has_z else "Polygon",
              "properties": {"id": "int", "area": "float", "min_angle": "float",
                             "v0": "int", "v1": "int", "v2": "int"}}
    triangles = np.asarray(tri.triangles, dtype=np.int64)
    vertices = _vertex_coordinates(tri)
    target = output_target(crs, output_crs)
    drawn = moved_coordinates(vertices, crs, target, path)
    if driver_for(path, driver) == PARQUET:
        return _write_parquet_layer(path, _triangle_layer(vertices, drawn, triangles,
                                                          tri.source_index), target, overwrite)
    chunks = (_triangle_records(vertices, drawn, triangles, tri.source_index, start)
              for start in range(0, len(triangles), _CHUNK))
    return _write_layer(path, schema, target, layer, driver, overwrite, chunks)


def write_points(path, tri, crs, fid=None, layer="nodes", driver=None,
                 overwrite=False, output_crs=None):
    """Write the vertices of a triangulation as point features.

    Each vertex becomes a Point (PointZ when ``tri.z`` is not None) with the
    attributes ``id`` (row in ``tri.points``), ``src_row`` (input row,
    ``tri.source_index``; -1 for a Steiner point) and, when `fid` is given,
    ``src_fid`` (the input feature id, -1 for a Steiner point).

    Parameters
    ----------
    path, crs, layer, driver, overwrite, output_crs
        As for :func:`write_triangles`.
    tri : Triangulation
    fid : array_like of int, optional
        Feature id of each input row (``PointLayer.fid``).

    Returns
    -------
    str
        `path`.

    Examples
    --------
    >>> import geotri
    >>> tri = geotri.delaunay([[0, 0, 5], [1, 0, 6], [0, 1, 7]])
    >>> write_points("out/nodes.gpkg", tri, "EPSG:32632", overwrite=True)
    'out/nodes.gpkg'
    """
    has_z = tri.z is not None
    properties = {"id": "int", "src_row": "int"}
    if fid is not None:
        properties["src_fid"] = "int"
    schema = {"geometry": "3D Point" if has_z else "Point",
              "properties": properties}
    target = output_target(crs, output_crs)
    vertices = moved_coordinates(_vertex_coordinates(tri), crs, target, path)
    source = np.asarray(tri.source_index, dtype=np.int64)
    source_fid = None if fid is None else _lookup(np.asarray(fid, np.int64), source)
    if driver_for(path, driver) == PARQUET:
        return _write_parquet_layer(path, _point_layer(vertices, source, source_fid),
                                    target, overwrite)
    chunks = (_point_records(vertices, source, source_fid, start)
              for start in range(0, len(vertices), _CHUNK))
    return _write_layer(path, schema, target, layer, driver, overwrite, chunks)


def driver_for(path, driver=None):
    """OGR driver for an output path: `driver` if given, else by extension.

    Examples
    --------
    >>> driver_for("mesh.fgb")
    'FlatGeobuf'
    """
    if driver is not None:
        if driver == PARQUET:
            return driver
        if "w" not in fiona.supported_drivers.get(driver, ""):
            writable = sorted(d for d, m in fiona.supported_drivers.items() if "w" in m)
            raise InputError(f"driver '{driver}' cannot write here; "
                             f"writable drivers: {', '.join(writable)}")
        return driver
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in DRIVERS_BY_EXTENSION:
        known = ", ".join(DRIVERS_BY_EXTENSION)
        raise InputError(f"{os.fspath(path)}: cannot tell the format from the "
                         f"extension '{ext}'; use one of {known} or name a driver")
    return DRIVERS_BY_EXTENSION[ext]


def check_output(path, overwrite=False, driver=None):
    """Raise :class:`InputError` unless `path` can be written.

    Call this before long work so that a run fails early, not after minutes
    of triangulating.  The checks: a known driver, an existing folder that
    can be written to (tried), and no existing output unless `overwrite`;
    for a shapefile no member of its file set (``.dbf``, ``.prj``, ...).

    Examples
    --------
    >>> check_output("out/new_mesh.gpkg", overwrite=True)
    """
    path = os.fspath(path)
    check_target(path, overwrite, _vector_parts(path, driver))
    check_writable_folder(path)


def check_file_output(path, overwrite=False):
    """:func:`check_output` for a one-file output of any format (.2dm, .tif, .png).

    Examples
    --------
    >>> check_file_output("out/new_mesh.2dm", overwrite=True)
    """
    check_target(path, overwrite)
    check_writable_folder(path)


def _vector_parts(path, driver=None):
    """The file-set extensions of a vector output (checking its driver)."""
    driver = driver_for(path, driver)
    if driver != "ESRI Shapefile":
        return ()
    if not os.fspath(path).lower().endswith(".shp"):
        raise InputError(f"{os.fspath(path)}: a shapefile output must end in .shp")
    return SHAPEFILE_PARTS


def _write_layer(path, schema, crs, layer, driver, overwrite, chunks):
    path = os.fspath(path)
    driver = driver_for(path, driver)
    parts = _vector_parts(path, driver)
    crs_text = _crs_text(crs)
    with atomic_path(path, overwrite, parts) as tmp, gdal_messages() as logged:
        try:
            with fiona.open(tmp, "w", driver=driver, schema=schema, crs=crs_text,
                            layer=layer) as dst:
                for records in chunks:
                    dst.writerecords(records)
        except write_errors() as exc:
            raise write_failure(path, exc, logged) from exc
    return path


def _crs_text(crs):
    if crs is None:
        return None
    return as_crs(crs, "output CRS").to_wkt()


def _vertex_coordinates(tri):
    points = np.asarray(tri.points, dtype=np.float64)
    if tri.z is None:
        return points
    return np.column_stack([points, np.asarray(tri.z, dtype=np.float64)])


def _triangle_records(vertices, drawn, triangles, source_index, start):
    """Records of one chunk: rings from `drawn`, measures from `vertices`."""
    tris = triangles[start:start + _CHUNK]
    # Closed rings (first vertex repeated) for the whole chunk in one numpy
    # step; tolist() then makes the nested lists fiona wants in C speed.
    rings = drawn[np.concatenate([tris, tris[:, :1]], axis=1)].tolist()
    ids = range(start, start + len(tris))
    area = _triangle_areas(vertices, tris).tolist()
    min_angle = _min_angles_degrees(vertices, tris).tolist()
    v0, v1, v2 = np.asarray(source_index, dtype=np.int64)[tris].T.tolist()
    return [{"geometry": {"type": "Polygon", "coordinates": [ring]},
             "properties": {"id": i, "area": a, "min_angle": m,
                            "v0": s0, "v1": s1, "v2": s2}}
            for ring, i, a, m, s0, s1, s2 in zip(rings, ids, area, min_angle,
                                                  v0, v1, v2)]


def _triangle_layer(vertices, drawn, triangles, source_index):
    """The features of :func:`write_triangles` as a :class:`_Layer` (GeoParquet)."""
    source_index = np.asarray(source_index, dtype=np.int64)

    def chunk(start, stop):
        tris = triangles[start:stop]
        v0, v1, v2 = source_index[tris].T
        fields = {"id": np.arange(start, stop, dtype=np.int64),
                  "area": _triangle_areas(vertices, tris),
                  "min_angle": _min_angles_degrees(vertices, tris), "v0": v0, "v1": v1,
                  "v2": v2}
        return _Wkb(drawn, tris, _WKB_POLYGON, close_ring=True), fields

    return _Layer(_geometry_type("Polygon", vertices), len(triangles),
                  _extent(drawn, _used(triangles, len(drawn))), chunk)


def _point_layer(vertices, source, source_fid):
    """The features of :func:`write_points` as a :class:`_Layer` (GeoParquet)."""
    def chunk(start, stop):
        fields = {"id": np.arange(start, stop, dtype=np.int64), "src_row": source[start:stop]}
        if source_fid is not None:
            fields["src_fid"] = source_fid[start:stop]
        return _Wkb(vertices, _rows(start, stop), _WKB_POINT), fields

    return _Layer(_geometry_type("Point", vertices), len(vertices), _extent(vertices), chunk)


def _point_records(vertices, source, source_fid, start):
    stop = min(start + _CHUNK, len(vertices))
    coords = vertices[start:stop].tolist()
    rows = source[start:stop].tolist()
    fids = source_fid[start:stop].tolist() if source_fid is not None else None
    records = []
    for k, (xyz, row) in enumerate(zip(coords, rows)):
        properties = {"id": start + k, "src_row": row}
        if fids is not None:
            properties["src_fid"] = fids[k]
        records.append({"geometry": {"type": "Point", "coordinates": xyz},
                        "properties": properties})
    return records


def _triangle_areas(vertices, tris):
    a, b, c = (vertices[tris[:, k], :2] for k in range(3))
    return 0.5 * _cross(b - a, c - a)


def _min_angles_degrees(vertices, tris):
    a, b, c = (vertices[tris[:, k], :2] for k in range(3))
    # atan2(|cross|, dot) stays accurate for needle-thin triangles where
    # arccos of a cosine near 1 would not.
    angles = [np.arctan2(np.abs(_cross(q - p, r - p)), _dot(q - p, r - p))
              for p, q, r in ((a, b, c), (b, c, a), (c, a, b))]
    return np.degrees(np.minimum.reduce(angles))


def _cross(u, v):
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _dot(u, v):
    return u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]


def _lookup(values, index):
    """values[index], with -1 (no source) passed through."""
    out = np.full(len(index), -1, dtype=np.int64)
    has_source = index >= 0
    out[has_source] = values[index[has_source]]
    return out


# --- TINs ---------------------------------------------------------------------

def write_tin(path, tin, crs=None, driver=None, overwrite=False,
              layers=("triangles", "edges", "nodes"), output_crs=None, progress=None):
    """Write a TIN's triangles, edges and nodes as three layers.

    * ``triangles``: PolygonZ with ``id``, ``area``, ``slope`` (degrees),
      ``aspect`` (degrees clockwise from north; NaN flat), ``min_angle``
      (degrees), ``region`` (boundary feature id, -1 none) and, for a TIN
      with ``tags`` (``build_tin(tag=...)``), ``tag`` (null outside every
      tag polygon).
    * ``edges``: LineStringZ, each edge once, with ``breakline`` (1 on a
      hard or soft breakline, else 0), ``kind`` ("breakline", "soft
      breakline", "boundary" or ""), ``layer`` and ``src_fid`` of the line.
    * ``nodes``: PointZ with ``id``, ``kind`` ("point", "breakline", ...,
      "crossing", "steiner"), ``layer``, ``src_fid`` (-1 for made vertices)
      and ``src_row``.

    A GeoPackage gets all three layers in one file; for one-layer formats
    (.shp, .geojson, .fgb, .parquet) each goes to its own file,
    ``<stem>_<layer><ext>`` (see :func:`tin_layer_paths`).  Written
    atomically: every file goes to a temporary file first and all are
    renamed into place only when all are complete (a failure leaves none of
    them).  Geometries are built as WKB by numpy, 65,536 features at a
    time, and handed on as Arrow batches: to GDAL (``pyogrio.write_arrow``;
    without pyarrow, ``pyogrio.raw.write``; a GeoPackage gets an R-tree
    index), or to pyarrow's Parquet writer for GeoParquet.
    The ``breakline`` flag is a 16-bit integer.

    Parameters
    ----------
    path : str or os.PathLike
    tin : geotri.tin.Tin
    crs : CRS-like, optional
        CRS of the TIN's coordinates; defaults to ``tin.crs``.
    driver, overwrite
        As for :func:`write_triangles`.
    layers : sequence of str
        Which of the three layers to write.  The edges layer is by far the
        largest (about three edges per vertex) and its lines are the
        triangles' sides again; leave it out unless its breakline flags
        are wanted.
    output_crs : CRS-like, optional
        Write the geometry in this CRS (x and y by one pyproj
        ``Transformer(always_xy=True)`` over all vertices; z unchanged).
        ``area``, ``slope``, ``aspect`` and ``min_angle`` stay measured in
        the TIN's projected CRS: area in its units squared, aspect from its
        grid north.
    progress : callable(fraction, message), optional
        Called as the features are made (from the writing threads).

    Returns
    -------
    list of str
        The files written.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 1], [10, 0, 2], [0, 10, 3]])
    >>> write_tin("out/tiny_tin.gpkg", tin, "EPSG:32632", overwrite=True)
    ['out/tiny_tin.gpkg']
    """
    crs = getattr(tin, "crs", None) if crs is None else crs
    makers = {"triangles": _tin_triangle_layer, "edges": _tin_edge_layer,
              "nodes": _tin_node_layer}
    unknown = [name for name in layers if name not in makers]
    if unknown:
        raise InputError(f"write_tin: unknown layer(s) {unknown}; choose from {list(makers)}")
    path = os.fspath(path)
    driver = driver_for(path, driver)
    targets = tin_layer_paths(path, layers, driver)
    for target in targets:
        check_output(target, overwrite, driver)
    if driver in MULTI_LAYER_DRIVERS:
        groups = [(path, list(layers))]
    else:
        groups = [(target, [name]) for target, name in zip(targets, layers)]
    target_crs = output_target(crs, output_crs)
    vertices = _vertex_coordinates(tin)
    drawn = moved_coordinates(vertices, crs, target_crs, path)
    advance = _progress.rows(progress, sum(_tin_layer_size(tin, name) for name in layers),
                             "writing")
    _write_arrays([(target, [(name, _counted(functools.partial(makers[name], tin, vertices,
                                                               drawn), advance))
                             for name in names]) for target, names in groups],
                  target_crs, driver, overwrite)
    return targets


def _tin_layer_size(tin, name):
    """The number of features of a TIN layer."""
    if name == "triangles":
        return len(tin.triangles)
    if name == "nodes":
        return len(tin.points)
    half = np.asarray(tin.halfedges)
    return (half.size + int((half < 0).sum())) // 2      # interior edges twice, hull once


def _counted(maker, advance):
    """`maker`, whose layer reports the rows of each chunk made to `advance`."""
    if advance is None:
        return maker

    def counted():
        layer = maker()

        def chunk(start, stop):
            made = layer.chunk(start, stop)
            advance(stop - start)
            return made

        return layer._replace(chunk=chunk)

    return counted


def tin_layer_paths(path, layers=("triangles", "edges", "nodes"), driver=None):
    """The files :func:`write_tin` writes for ``path``.

    Examples
    --------
    >>> tin_layer_paths("out/tin.shp")
    ['out/tin_triangles.shp', 'out/tin_edges.shp', 'out/tin_nodes.shp']
    >>> tin_layer_paths("out/tin.gpkg")
    ['out/tin.gpkg']
    """
    path = os.fspath(path)
    if driver_for(path, driver) in MULTI_LAYER_DRIVERS:
        return [path]
    stem, ext = os.path.splitext(path)
    return [f"{stem}_{name}{ext}" for name in layers]


class _Layer(NamedTuple):
    """One layer's features, made a chunk of rows at a time.

    ``chunk(start, stop)`` returns ``(geometries, fields)`` of those rows: a
    :class:`_Wkb` and ``{name: array or _Strings}``.  Only one chunk's
    geometries exist at a time, so memory stays bounded for any size.
    ``bounds`` is the extent of all geometries (None when there are none).
    """

    geometry_type: str
    count: int
    bounds: tuple | None
    chunk: object

    def chunks(self):
        """Every chunk of `_CHUNK` rows in order; one empty chunk for an empty layer.

        The next chunk is made on a thread while the caller writes this one
        (its kernels release the GIL, as the writers do): the layers of
        ``geotri tin`` are written beside each other, so one chunk ahead
        is enough to keep the cores busy."""
        yield from in_order(lambda start: self.chunk(start, min(start + _CHUNK, self.count)),
                            range(0, max(self.count, 1), _CHUNK), ahead=1)


def _extent(drawn, used=None):
    """(xmin, ymin, xmax, ymax) of the rows `used` of `drawn` (all by default)."""
    xy = drawn[:, :2] if used is None else drawn[used, :2]
    if len(xy) == 0:
        return None
    lo, hi = column_bounds(xy)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _used(triangles, n):
    """Mask of the vertices that some triangle uses."""
    mask = np.zeros(n, dtype=bool)
    mask[np.asarray(triangles).ravel()] = True
    return mask


def _tin_triangle_layer(tin, vertices, drawn):
    """The triangles layer: rings from `drawn` (the output CRS), measures from `vertices`."""
    triangles = np.asarray(tin.triangles, dtype=np.int64)
    region = np.asarray(tin.region, np.int64)
    tags = getattr(tin, "tags", None)

    def chunk(start, stop):
        rows = triangles[start:stop]
        fields = {"id": np.arange(start, stop, dtype=np.int64),
                  **_chunk_measures(tin, vertices, rows, start, stop)._asdict(),
                  "region": region[start:stop]}
        if tags is not None:
            fields["tag"] = _Nullable(tags[start:stop])
        return _Wkb(drawn, rows, _WKB_POLYGON, close_ring=True), fields

    return _Layer(_geometry_type("Polygon", vertices), len(triangles),
                  _extent(drawn, _used(triangles, len(drawn))), chunk)


def _chunk_measures(tin, vertices, rows, start, stop):
    """The measures of triangles start..stop (corners `rows`): the TIN's own
    if it has them, else made here, a chunk at a time (a TIN of 10**7
    points would hold another 380 MB of them)."""
    from geotri.tin import TriangleMeasures

    if tin._measures is not None:
        return TriangleMeasures(*(values[start:stop] for values in tin._measures))
    measures = TriangleMeasures(*(np.empty(stop - start) for _ in TriangleMeasures._fields))
    tin_kernels.corner_measures(vertices, rows, *measures)
    return measures


def _rows(start, stop):
    """The index of point geometries start..stop: one vertex each."""
    return np.arange(start, stop, dtype=np.int64)[:, None]


_EDGE_KIND_NAMES = ("", "breakline", "soft breakline", "boundary")
_VERTEX_KIND_NAMES = ("point", "breakline", "soft breakline", "boundary",
                      "crossing", "steiner")


class _Strings:
    """A string column as codes into a short list of names (code -1: "").

    Millions of edges share a handful of layer names: they are handed to
    the writer as a dictionary (Arrow) or one object array made by a single
    fancy index, never built string by string.
    """

    def __init__(self, codes, names):
        self.names = [str(n) for n in names]
        codes = np.asarray(codes, dtype=np.int64)
        self.codes = np.where(codes >= 0, codes, len(self.names)).astype(np.int32)

    def __getitem__(self, rows):
        part = _Strings([], self.names)
        part.codes = self.codes[rows]
        return part

    def to_numpy(self):
        return np.array(self.names + [""], dtype=object)[self.codes]

    def to_arrow(self, pa):
        return pa.DictionaryArray.from_arrays(
            pa.array(self.codes), pa.array(self.names + [""], pa.string())).dictionary_decode()


class _Nullable:
    """A column with nulls, from a numpy masked array (masked: null)."""

    def __init__(self, values):
        self.values = np.ma.asarray(values)

    def to_numpy(self):
        data = self.values.data.astype(object if self.values.dtype.kind in "OUS" else
                                       np.float64)
        data[np.ma.getmaskarray(self.values)] = None if data.dtype == object else np.nan
        return data

    def to_arrow(self, pa):
        data = self.values.data
        if data.dtype == object:
            data = data.astype(str)
        return pa.array(data, mask=np.ma.getmaskarray(self.values))


def _tin_edge_layer(tin, vertices, drawn):
    """Each edge once, with only its flag, kind, source layer and feature id."""
    half = np.asarray(tin.halfedges)
    once = np.flatnonzero(half < np.arange(half.size))        # each edge once
    tri = np.asarray(tin.triangles, dtype=np.int64).ravel()
    ends = np.stack([tri[once], tri[once - once % 3 + (once % 3 + 1) % 3]], axis=1)
    kind = np.asarray(tin.edge_kind)[once].astype(np.int64)
    fields = {"breakline": ((kind == 1) | (kind == 2)).astype(np.int16),
              "kind": _Strings(np.maximum(kind, 0), _EDGE_KIND_NAMES),
              "layer": _Strings(np.asarray(tin.edge_layer)[once], tin.layers),
              "src_fid": np.asarray(tin.edge_fid, np.int64)[once]}

    def chunk(start, stop):
        return (_Wkb(drawn, ends[start:stop], _WKB_LINESTRING),
                {name: values[start:stop] for name, values in fields.items()})

    return _Layer(_geometry_type("LineString", drawn), len(ends),
                  _extent(drawn, _used(tin.triangles, len(drawn))), chunk)


def _tin_node_layer(tin, vertices, drawn):
    def chunk(start, stop):             # fields made a chunk at a time, as the points
        rows = slice(start, stop)
        fields = {"id": np.arange(start, stop, dtype=np.int64),
                  "kind": _Strings(np.asarray(tin.vertex_kind[rows], np.int64),
                                   _VERTEX_KIND_NAMES),
                  "layer": _Strings(tin.vertex_layer[rows], tin.layers),
                  "src_fid": np.asarray(tin.vertex_fid[rows], np.int64),
                  "src_row": np.asarray(tin.source_index[rows], np.int64)}
        return _Wkb(drawn, _rows(start, stop), _WKB_POINT), fields

    return _Layer(_geometry_type("Point", drawn), len(drawn), _extent(drawn), chunk)


def _geometry_type(name, vertices):
    return f"{name} Z" if vertices.shape[1] == 3 else name


# ISO WKB geometry type codes (+1000 for Z).
_WKB_POINT, _WKB_LINESTRING, _WKB_POLYGON = 1, 2, 3


class _Wkb:
    """Little-endian ISO WKB of m simple geometries, built in one pass.

    Geometry g has the vertices ``points[index[g]]``: one point (index is
    (m, 1)), a k-point line string, or a polygon with one ring of k points,
    closed (first point repeated) unless `close_ring` asks for that to be
    done here; `points` is (n, d), d 2 or 3.  Every geometry has the same
    byte size, so the whole column is one packed record array (header
    fields and coordinates) whose bytes are the concatenated WKB; a kernel
    fills its coordinates and each geometry's extent.
    """

    def __init__(self, points, index, kind, close_ring=False):
        points = np.asarray(points, dtype=np.float64)
        index = np.asarray(index, dtype=np.int64)
        (n, k), d = index.shape, points.shape[1]
        size = k + 1 if close_ring else k
        header = [("order", "u1"), ("type", "<u4")]
        if kind == _WKB_POLYGON:
            header.append(("rings", "<u4"))
        if kind != _WKB_POINT:
            header.append(("count", "<u4"))
        shape = (d,) if kind == _WKB_POINT else (size, d)
        dtype = np.dtype(header + [("xyz", "<f8", shape)])     # packed, no padding
        records = np.empty(n, dtype)
        records["order"] = 1
        records["type"] = kind + (1000 if d == 3 else 0)
        if kind == _WKB_POLYGON:
            records["rings"] = 1
        if kind != _WKB_POINT:
            records["count"] = size
        self._bounds = tuple(np.empty(n) for _ in range(4))
        wkb_kernels.gather_coordinates(points, index, close_ring,
                                       records["xyz"].reshape(n, size, d), *self._bounds)
        self.size = dtype.itemsize
        self.count = n
        self.data = records.view(np.uint8)

    @classmethod
    def of_coordinates(cls, coords, kind, close_ring=False):
        """The WKB of geometries given by their coordinates, (m, k, d)."""
        coords = np.asarray(coords, dtype=np.float64)
        m, k, d = coords.shape
        return cls(coords.reshape(m * k, d), np.arange(m * k).reshape(m, k), kind, close_ring)

    def bounds(self):
        """``(xmin, ymin, xmax, ymax)``: arrays of each geometry's extent."""
        return self._bounds

    def to_numpy(self):
        """Object array of one ``bytes`` per geometry (pyogrio.raw.write)."""
        return np.frombuffer(self.data, dtype=f"V{self.size}").astype(object)

    def to_arrow(self, pa):
        total = self.count * self.size
        large = total > np.iinfo(np.int32).max
        offsets = np.arange(self.count + 1, dtype=np.int64 if large else np.int32) * self.size
        return pa.Array.from_buffers(pa.large_binary() if large else pa.binary(), self.count,
                                     [None, pa.py_buffer(offsets), pa.py_buffer(self.data)])


class _GeosWkb:
    """ISO WKB of shapely geometries of any size (contour lines), with the
    :class:`_Wkb` interface."""

    def __init__(self, geometries, dimension=3):
        import shapely

        geometries = np.asarray(geometries, dtype=object)
        self.wkb = shapely.to_wkb(geometries, flavor="iso", output_dimension=dimension,
                                  byte_order=1)
        self._bounds = shapely.bounds(geometries).reshape(-1, 4)

    def bounds(self):
        return tuple(self._bounds[:, k] for k in range(4))

    def to_numpy(self):
        return self.wkb

    def to_arrow(self, pa):
        return pa.array(self.wkb, type=pa.binary())


def _arrow_columns(pa, geometries, fields, bbox=False):
    """``{name: pyarrow array}`` of one chunk: fields, ``geometry`` (and ``bbox``)."""
    from geotri.io.parquet import bbox_column

    columns = {key: value.to_arrow(pa) if isinstance(value, (_Strings, _Nullable))
               else pa.array(value)
               for key, value in fields.items()}
    columns["geometry"] = geometries.to_arrow(pa)
    if bbox:
        columns["bbox"] = bbox_column(pa, *geometries.bounds())
    return columns


def _write_geoparquet(tmp, layer, crs):
    """`layer` as a GeoParquet file at `tmp`, one row group per chunk."""
    from geotri.io.parquet import geo_metadata, write_batches

    pa = _parquet_arrow()

    def batches():
        for geometries, fields in layer.chunks():
            check_stop()
            yield pa.record_batch(_arrow_columns(pa, geometries, fields, bbox=True))

    write_batches(tmp, batches(), geo_metadata(layer.geometry_type, as_crs(crs), layer.bounds))


def _parquet_arrow():
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise GeotriError("GeoParquet output needs pyarrow: pip install pyarrow") from None
    return pyarrow


def _write_parquet_layer(path, layer, crs, overwrite):
    """Write one layer as a GeoParquet file, atomically."""
    path = os.fspath(path)
    check_output(path, overwrite, PARQUET)
    with atomic_path(path, overwrite) as tmp:
        try:
            _write_geoparquet(tmp, layer, crs)
        except write_errors() as exc:
            raise write_failure(path, exc) from exc
    return path


# For the temporary file only: it is renamed into place when complete and
# deleted on any failure, so skipping SQLite's fsyncs cannot cost a file
# anyone sees.  A larger SQLite page cache (MB; it only grows as needed)
# keeps a GeoPackage's R-tree in memory while it is built: about a quarter
# less CPU for a million nodes.
_TEMPORARY_FILE_CONFIG = {"OGR_SQLITE_SYNCHRONOUS": "OFF", "OGR_SQLITE_CACHE": "512"}


@contextlib.contextmanager
def _gdal_config(options):
    import pyogrio

    before = {key: pyogrio.get_gdal_config_option(key) for key in options}
    pyogrio.set_gdal_config_options(options)
    try:
        yield
    finally:
        pyogrio.set_gdal_config_options(before)


def _arrow():
    """pyarrow, or None: without it the layers go through pyogrio.raw.write."""
    try:
        import pyarrow
        from pyogrio import write_arrow  # noqa: F401  (pyogrio >= 0.8, GDAL >= 3.8)
    except ImportError:
        return None
    return pyarrow


def _write_arrays(files, crs, driver, overwrite):
    """Write ``[(path, [(layer name, maker)])]``: all files or none.

    ``maker()`` returns a :class:`_Layer`; each layer is made just before it
    is written, and its features a chunk at a time, so memory stays bounded
    by one chunk's geometries.  GeoParquet goes through pyarrow
    (:mod:`geotri.io.parquet`).  For GDAL's formats, with pyarrow, each
    layer is one stream of Arrow batches through ``pyogrio.write_arrow``
    (GDAL's columnar write: no per-feature Python); without it, one
    ``pyogrio.raw.write`` of the whole layer.  Either way in one
    transaction per layer; a GeoPackage (and a FlatGeobuf) gets its
    spatial index.

    Every file is written to its own temporary folder; only when all of them
    are complete are they committed, together (one :func:`output_set`), so a
    failure in the last layer of a shapefile TIN leaves none of its files.
    """
    parts = _vector_parts(files[0][0], driver)
    current = files[0][0]
    with output_set(), contextlib.ExitStack() as stack:
        temporary = [stack.enter_context(atomic_path(path, overwrite, parts))
                     for path, _ in files]
        try:
            if driver == PARQUET:       # one layer a file, all files at once
                together([functools.partial(_write_named_geoparquet, tmp, path, maker(), crs)
                          for tmp, (path, specs) in zip(temporary, files)
                          for _, maker in specs])
            else:
                _write_gdal_layers(stack, temporary, files, crs, driver)
        except write_errors() as exc:
            raise write_failure(current, exc) from exc


def _write_named_geoparquet(tmp, path, layer, crs):
    try:
        _write_geoparquet(tmp, layer, crs)
    except write_errors() as exc:
        raise write_failure(path, exc) from exc


def _write_gdal_layers(stack, temporary, files, crs, driver):
    try:
        import pyogrio
        import pyogrio.errors  # noqa: F401  (write_errors() names its classes)
    except ImportError:
        raise GeotriError("writing TINs needs pyogrio: pip install pyogrio") from None
    pa = _arrow()
    crs_text = _crs_text(crs)
    layer_options = {"SPATIAL_INDEX": "YES"} if driver in ("GPKG", "FlatGeobuf") else None
    stack.enter_context(_gdal_config(_TEMPORARY_FILE_CONFIG))
    for tmp, (path, specs) in zip(temporary, files):
        for name, maker in specs:
            layer = maker()
            options = dict(layer=name, driver=driver, crs=crs_text,
                           geometry_type=layer.geometry_type, layer_options=layer_options)
            try:
                if pa is not None:
                    pyogrio.write_arrow(_arrow_stream(pa, layer), tmp,
                                        geometry_name="geometry", **options)
                else:
                    _write_raw(tmp, layer, options)
            except write_errors() as exc:
                raise write_failure(path, exc) from exc


def _arrow_stream(pa, layer):
    """A RecordBatchReader of `layer`'s chunks: GDAL pulls them one by one."""
    batches = (pa.record_batch(_arrow_columns(pa, geometries, fields))
               for geometries, fields in layer.chunks())
    first = next(batches)
    return pa.RecordBatchReader.from_batches(first.schema, itertools.chain([first], batches))


def _write_raw(tmp, layer, options):
    """The whole layer in one ``pyogrio.raw.write`` (pyogrio without Arrow)."""
    from pyogrio.raw import write as write_raw

    geometries, columns = [], {}
    for wkb, fields in layer.chunks():
        geometries.append(wkb.to_numpy())
        for key, value in fields.items():
            columns.setdefault(key, []).append(
                value.to_numpy() if isinstance(value, (_Strings, _Nullable)) else value)
    values = [np.concatenate(parts) for parts in columns.values()]
    write_raw(tmp, np.concatenate(geometries), values, list(columns),
              promote_to_multi=False, **options)


def write_contours(path, contours, crs, layer="contours", driver=None, overwrite=False,
                   output_crs=None):
    """Write contour lines (:meth:`geotri.tin.Tin.contours`) as LineStringZ
    features with the attribute ``level``.

    `crs` is the CRS of the lines; with `output_crs` they are written in
    that one instead (x and y transformed, z = level unchanged).

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
    >>> write_contours("out/contours.gpkg", tin.contours(interval=1), "EPSG:32632",
    ...                overwrite=True)
    'out/contours.gpkg'
    """
    import shapely

    schema = {"geometry": "3D LineString", "properties": {"level": "float"}}
    target = output_target(crs, output_crs)
    lines = contours.lines
    if output_crs is not None:
        lines = reproject_geometries(lines, crs, target,
                                     name=f"{os.fspath(path)}: output coordinates")
    if driver_for(path, driver) == PARQUET:
        return _write_parquet_layer(path, _contour_layer(lines, contours.levels), target,
                                    overwrite)
    coords = [shapely.get_coordinates(g, include_z=True).tolist() for g in lines]
    records = [{"geometry": {"type": "LineString", "coordinates": c},
                "properties": {"level": float(v)}}
               for c, v in zip(coords, np.asarray(contours.levels).tolist())]
    chunks = (records[i:i + _CHUNK] for i in range(0, len(records), _CHUNK))
    return _write_layer(path, schema, target, layer, driver, overwrite, chunks)


def _contour_layer(lines, levels):
    """Contour lines as a :class:`_Layer`: WKB by GEOS, one call per chunk."""
    import shapely

    lines = np.asarray(lines, dtype=object)
    levels = np.asarray(levels, dtype=np.float64)
    bounds = None
    if len(lines):
        lo = shapely.bounds(lines)
        bounds = (float(lo[:, 0].min()), float(lo[:, 1].min()), float(lo[:, 2].max()),
                  float(lo[:, 3].max()))

    def chunk(start, stop):
        return _GeosWkb(lines[start:stop]), {"level": levels[start:stop]}

    return _Layer("LineString Z", len(lines), bounds, chunk)


tin_kernels = deferred("tin")
wkb_kernels = deferred("wkb")


# GeoTIFF layout: 512 x 512 tiles, DEFLATE with the floating-point predictor
# (PREDICTOR=3: it differences the bytes of neighbouring floats, which DEFLATE
# then packs about twice as well), internal overviews averaged 2x, 4x, ...
# until the smallest fits one tile.
RASTER_BLOCK = 512
# Columns of one window of writing: 512 rows x 1024 columns, two tiles, about
# 14 MB of float64 work arrays whatever the raster's size.
_WINDOW_COLUMNS = 2 * RASTER_BLOCK
# GDAL's block cache (MB) while writing: the tiles waiting to be compressed,
# and the source rows of the overviews.  Its default, 5 % of RAM, would hold a
# whole 10,000 x 10,000 grid.  GDAL reads it once per process, at its first
# raster; later runs in a process that used rasters before keep that size.
_GDAL_CACHE_MB = 32


def write_raster(path, raster, crs=None, overwrite=False, dtype="float32", *, cog=False,
                 progress=None):
    """Write an elevation grid as a tiled, compressed GeoTIFF with overviews.

    `raster` is a :class:`geotri.tin.Raster` (:meth:`geotri.tin.Tin.to_raster`,
    values in memory) or a :class:`geotri.tin.RasterPlan`
    (:meth:`geotri.tin.Tin.raster_plan`, :func:`geotri.io.raster_plan_in_crs`),
    which is sampled and written one window (512 rows x 1024 columns) at a
    time: the whole grid is never in memory, whatever its size.  Either way
    the file has the same cells.

    The GeoTIFF: 512 x 512 tiles, DEFLATE compression with the
    floating-point predictor (``PREDICTOR=3``), internal overviews
    (averages over 2 x 2, 4 x 4, ... cells, down to one tile), BigTIFF
    when it could pass 4 GB.  NaN cells are nodata (the nodata value is
    NaN); the CRS is ``raster.crs`` unless `crs` is given.  Needs rasterio.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.tif`` or ``.tiff`` file.
    raster : Raster or RasterPlan
    crs : CRS-like, optional
    overwrite : bool
        Replace an existing file.
    dtype : str
        Cell type; a z beyond float32's range makes it float64 (with a
        warning).
    cog : bool
        Write a Cloud Optimized GeoTIFF (GDAL's COG driver): the same
        tiles, compression and overviews, laid out so that readers over
        HTTP fetch only the tiles they show.  Made from a tiled GeoTIFF
        written first next to it, so it needs twice the disk while written.
    progress : callable(fraction, message), optional
        Called before each window; an exception it raises (a cancel) stops
        the writing and propagates, and nothing is written.

    Returns
    -------
    str
        `path`.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 0], [4, 0, 4], [0, 4, 0], [4, 4, 4]])
    >>> write_raster("out/dem.tif", tin.to_raster(1.0), "EPSG:32632", overwrite=True)
    'out/dem.tif'
    >>> write_raster("out/dem_cog.tif", tin.raster_plan(0.01), "EPSG:32632", cog=True,
    ...              overwrite=True)
    'out/dem_cog.tif'
    """
    path = os.fspath(path)
    if not path.lower().endswith((".tif", ".tiff")):
        raise InputError(f"{path}: the raster must be a GeoTIFF (.tif)")
    rasterio = _rasterio()
    import rasterio.enums
    import rasterio.shutil

    crs = raster.crs if crs is None else crs
    source = _RasterSource(raster)
    dtype = _raster_dtype(dtype, source.largest(), path)
    profile = _geotiff_profile(raster, source.shape, dtype, crs)
    with atomic_path(path, overwrite) as tmp, gdal_messages() as logged, \
            rasterio.Env(GDAL_CACHEMAX=_GDAL_CACHE_MB):
        tiled = os.path.join(os.path.dirname(tmp), "tiled." + os.path.basename(tmp)) \
            if cog else tmp
        try:
            with rasterio.open(tiled, "w", **profile) as dst:
                _write_windows(dst, source, dtype, progress)
                factors = _overview_factors(*source.shape)
                if factors:
                    dst.build_overviews(factors, rasterio.enums.Resampling.average)
                    dst.update_tags(ns="rio_overview", resampling="average")
            if cog:
                rasterio.shutil.copy(tiled, tmp, driver="COG", **_COG_OPTIONS)
                os.remove(tiled)
        except write_errors() as exc:
            raise write_failure(path, exc, logged) from exc
        if logged:      # a failure GDAL only logged (a worker thread, the final flush)
            raise write_failure(path, GeotriError(f"GDAL: {logged[0]}"), logged)
        if progress is not None:
            progress(1.0, "raster")
    return path


_COG_OPTIONS = {"BLOCKSIZE": RASTER_BLOCK, "COMPRESS": "DEFLATE",
                "PREDICTOR": "FLOATING_POINT", "OVERVIEWS": "AUTO", "RESAMPLING": "AVERAGE",
                "BIGTIFF": "IF_SAFER", "NUM_THREADS": "ALL_CPUS"}


class _RasterSource:
    """The cells of a Raster (in memory) or a RasterPlan (sampled), by window."""

    def __init__(self, raster):
        self.raster = raster
        self.planned = not hasattr(raster, "values")
        self.shape = raster.shape if self.planned else np.shape(raster.values)

    def window(self, row0, row1, col0, col1):
        if self.planned:
            return self.raster.window(row0, row1, col0, col1)
        return np.asarray(self.raster.values)[row0:row1, col0:col1]

    def largest(self):
        """The largest abs(z) the cells can have (NaN cells aside)."""
        if self.planned:
            return self.raster.z_bound
        values = np.asarray(self.raster.values)
        return float(np.nanmax(np.abs(values), initial=0.0)) if values.size else 0.0


def _raster_dtype(dtype, largest, path):
    """`dtype`, or float64 where z would overflow a float32 to inf."""
    dtype = np.dtype(dtype)
    # A margin of a millionth: interpolation may round a hair above the
    # largest vertex z.
    if dtype.kind == "f" and np.isfinite(largest) and \
            largest * (1 + 1e-6) > float(np.finfo(dtype).max):
        warnings.warn(f"{path}: z up to {largest:.3g} does not fit {dtype.name}; the "
                      "raster is written as float64", GeotriWarning, stacklevel=3)
        dtype = np.dtype(np.float64)
    return dtype


def _geotiff_profile(raster, shape, dtype, crs):
    from rasterio.transform import Affine

    rows, cols = shape
    transform = Affine(raster.cell_size, 0.0, raster.x0, 0.0, -raster.cell_size, raster.y0)
    return {"driver": "GTiff", "width": cols, "height": rows, "count": 1,
            "dtype": dtype.name, "nodata": float("nan"), "transform": transform,
            "crs": None if crs is None else _crs_text(crs), "tiled": True,
            "blockxsize": RASTER_BLOCK, "blockysize": RASTER_BLOCK, "compress": "deflate",
            "predictor": 3 if dtype.kind == "f" else 2, "BIGTIFF": "IF_SAFER",
            "NUM_THREADS": "ALL_CPUS"}


def _write_windows(dst, source, dtype, progress):
    """Sample and write the raster one window (a row of tiles, in part) at a time."""
    from rasterio.windows import Window

    rows, cols = source.shape
    windows = [(r, min(r + RASTER_BLOCK, rows), c, min(c + _WINDOW_COLUMNS, cols))
               for r in range(0, rows, RASTER_BLOCK) for c in range(0, cols, _WINDOW_COLUMNS)]

    def cells(window):
        return source.window(*window).astype(dtype, copy=False)

    # The next windows are sampled on the other cores while one is written.
    for k, ((r0, r1, c0, c1), values) in enumerate(zip(windows, in_order(cells, windows))):
        if progress is not None:
            progress(k / len(windows), "raster")
        dst.write(values, 1, window=Window(c0, r0, c1 - c0, r1 - r0))


def _overview_factors(rows, cols):
    """2, 4, 8, ... until the overview fits one tile (none for a one-tile raster)."""
    factors = []
    while max(rows, cols) > RASTER_BLOCK * (factors[-1] if factors else 1):
        factors.append(2 * factors[-1] if factors else 2)
    return factors


def _rasterio():
    # Imported on use: only raster output needs it.
    try:
        import rasterio
        import rasterio.errors
    except ImportError:
        raise GeotriError("raster output needs rasterio: pip install rasterio") from None
    return rasterio
