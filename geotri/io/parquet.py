"""GeoParquet 1.1 files, written by pyarrow from arrays (no GDAL involved).

A GeoParquet file is a Parquet file with a WKB geometry column and a ``geo``
key in its metadata describing it (https://geoparquet.org, version 1.1.0):

* ``primary_column``: ``"geometry"``; ``encoding``: ``"WKB"`` (ISO WKB,
  little-endian, as :class:`geotri.io.write._Wkb` builds it);
* ``geometry_types``: the one type of the layer, e.g. ``"Polygon Z"``;
* ``crs``: the CRS as PROJJSON (``pyproj.CRS.to_json_dict()``), or JSON
  ``null`` for data without a CRS (a missing key would mean OGC:CRS84);
* ``bbox``: the extent of all geometries, ``[xmin, ymin, xmax, ymax]``;
* ``covering``: the ``bbox`` struct column of each feature's extent
  (``xmin``, ``ymin``, ``xmax``, ``ymax``, float64), whose row-group
  statistics let readers skip the row groups outside a query window.

Each batch handed in becomes one row group.  Strings are dictionary-encoded;
the columns are zstd-compressed; statistics are kept for every column but
the geometry (min/max of WKB bytes would help nobody).  The writers in
:mod:`geotri.io.write` call this inside their atomic staging: a failed write
leaves nothing.
"""
from __future__ import annotations

import itertools
import json

import numpy as np

__all__ = ["GEOPARQUET_VERSION", "geo_metadata", "bbox_column", "write_batches"]

GEOPARQUET_VERSION = "1.1.0"
_BBOX_FIELDS = ("xmin", "ymin", "xmax", "ymax")


def geo_metadata(geometry_type, crs, bounds):
    """The ``geo`` metadata of one WKB column named ``geometry``.

    Parameters
    ----------
    geometry_type : str
        E.g. ``"Polygon Z"``.
    crs : pyproj.CRS or None
    bounds : (xmin, ymin, xmax, ymax) or None
        None for a layer with no features (the key is then left out).

    Examples
    --------
    >>> meta = geo_metadata("Point", None, (0.0, 0.0, 1.0, 2.0))
    >>> meta["columns"]["geometry"]["crs"], meta["columns"]["geometry"]["bbox"]
    (None, [0.0, 0.0, 1.0, 2.0])
    """
    column = {"encoding": "WKB", "geometry_types": [geometry_type],
              "crs": None if crs is None else crs.to_json_dict()}
    if bounds is not None:
        column["bbox"] = [float(b) for b in bounds]
    column["covering"] = {"bbox": {name: ["bbox", name] for name in _BBOX_FIELDS}}
    return {"version": GEOPARQUET_VERSION, "primary_column": "geometry",
            "columns": {"geometry": column}}


def bbox_column(pa, xmin, ymin, xmax, ymax):
    """The ``bbox`` covering column: a struct of four float64 arrays.

    Examples
    --------
    >>> import pyarrow as pa
    >>> bbox_column(pa, [0.0], [1.0], [2.0], [3.0]).to_pylist()
    [{'xmin': 0.0, 'ymin': 1.0, 'xmax': 2.0, 'ymax': 3.0}]
    """
    arrays = [pa.array(np.asarray(v, dtype=np.float64)) for v in (xmin, ymin, xmax, ymax)]
    return pa.StructArray.from_arrays(arrays, names=list(_BBOX_FIELDS))


def write_batches(path, batches, metadata):
    """Write pyarrow RecordBatches (one schema) as a Parquet file with `metadata`.

    `batches` must yield at least one batch (an empty one for no features);
    `metadata` is the ``geo`` dict (:func:`geo_metadata`).  Each batch is
    one row group.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    batches = iter(batches)
    first = next(batches)
    schema = first.schema.with_metadata({"geo": json.dumps(metadata)})
    leaves = _leaf_columns(schema)
    strings = [path for path, arrow_type in leaves if _is_string(arrow_type)]
    with pq.ParquetWriter(path, schema, compression="zstd", use_dictionary=strings,
                          write_statistics=[path for path, _ in leaves
                                            if path != "geometry"]) as writer:
        for batch in itertools.chain([first], batches):
            writer.write_batch(batch.replace_schema_metadata(schema.metadata))
    # Arrow's allocator keeps what the batches freed, for reuse; the rest of
    # a run (a 2DM, a raster) allocates through numpy instead.
    pa.default_memory_pool().release_unused()


def _leaf_columns(schema):
    """``[(column path, arrow type)]`` of the Parquet leaf columns: ``bbox.xmin``, ..."""
    import pyarrow as pa

    leaves = []
    for field in schema:
        if pa.types.is_struct(field.type):
            leaves += [(f"{field.name}.{child.name}", child.type) for child in field.type]
        else:
            leaves.append((field.name, field.type))
    return leaves


def _is_string(arrow_type):
    import pyarrow as pa

    return pa.types.is_string(arrow_type) or pa.types.is_large_string(arrow_type)
