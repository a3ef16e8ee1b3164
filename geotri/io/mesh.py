"""Write TINs as 2DM mesh files (``MESH2D``: QGIS opens them as mesh layers), atomically.

This module needs no GDAL binding and no pyproj (unless the nodes are
moved to another CRS): the QGIS plugin writes its meshes with it.
"""
from __future__ import annotations

import os

import numpy as np

from geotri import _progress
from geotri._kernels import deferred
from geotri._parallel import check_stop, in_order
from geotri.errors import InputError
from geotri.io.outputs import atomic_path, write_failure

__all__ = ["write_2dm"]


def write_2dm(path, tin, overwrite=False, output_crs=None, progress=None):
    """Write a TIN as a 2DM mesh file (``MESH2D``; QGIS opens it as a mesh layer).

    Nodes are ``ND id x y z`` (1-based), triangles ``E3T id n1 n2 n3 region``
    with counter-clockwise nodes; ``region`` is the material id (region + 1,
    0 for none).  2DM stores no CRS: QGIS asks for one, or write the TIN
    layers next to it.  With `output_crs` the node coordinates are in that
    CRS (transformed from ``tin.crs``; z unchanged).  `progress`
    (``callable(fraction, message)``) is called as the lines are written.

    Examples
    --------
    >>> from geotri.tin import build_tin
    >>> tin = build_tin([[0, 0, 1], [1, 0, 2], [1, 1, 3], [0, 1, 4]])
    >>> write_2dm("out/tiny.2dm", tin, overwrite=True)
    'out/tiny.2dm'
    """
    path = os.fspath(path)
    if not path.lower().endswith(".2dm"):
        raise InputError(f"{path}: a 2DM mesh file must end in .2dm")
    crs = getattr(tin, "crs", None)
    points = np.asarray(tin.points, dtype=np.float64)
    if output_crs is not None:      # pyproj only then: it must stay out of QGIS
        from geotri.io.reproject import moved_coordinates, output_target

        points = moved_coordinates(points, crs, output_target(crs, output_crs), path)
    z = np.zeros(len(points)) if tin.z is None else np.asarray(tin.z, dtype=np.float64)
    triangles = np.asarray(tin.triangles, dtype=np.int64)
    material = np.maximum(np.asarray(tin.region, dtype=np.int64) + 1, 0)
    advance = _progress.rows(progress, len(points) + len(triangles), "writing")
    with atomic_path(path, overwrite) as tmp:
        try:
            with open(tmp, "wb") as out:
                out.write(b"MESH2D\n")
                # Coordinates that read back exactly: a mesh read back has the
                # TIN's vertices bit for bit.
                _write_blocks(out, lambda start: _node_lines(points, z, start), len(points),
                              advance)
                _write_blocks(out, lambda start: _cell_lines(triangles, material, start),
                              len(triangles), advance)
        except OSError as exc:
            raise write_failure(path, exc) from exc
    return path


def _write_blocks(out, lines, count, advance):
    """Write the lines of rows 0..count, a block of ``_TEXT_ROWS`` at a time,
    formatted ahead on threads (unless the caller gives up on this file)."""
    starts = range(0, count, _TEXT_ROWS)
    for start, text in zip(starts, in_order(lines, starts)):
        check_stop()
        out.write(text)
        if advance is not None:
            advance(min(_TEXT_ROWS, count - start))


_TEXT_ROWS = 1 << 18        # lines of a mesh file formatted at a time
text_kernels = deferred("text")


def _node_lines(points, z, start):
    stop = start + _TEXT_ROWS
    part = np.column_stack([points[start:stop], z[start:stop]])
    return _number_lines(b"ND", start + 1, np.empty((len(part), 0), np.int64), part)


def _cell_lines(triangles, material, start):
    stop = start + _TEXT_ROWS
    cells = np.column_stack([triangles[start:stop] + 1, material[start:stop]])
    return _number_lines(b"E3T", start + 1, cells, np.empty((len(cells), 0)))


def _number_lines(prefix, first_id, ints, floats):
    """The bytes of lines ``prefix id ints... floats...`` (ids from `first_id`),
    floats in the shortest text that reads back as them
    (``geotri._kernels.text``)."""
    k, d = text_kernels.short_decimals(np.ascontiguousarray(floats, np.float64).ravel())
    others = np.flatnonzero(d < 0)
    if len(others):
        import pyarrow as pa
        import pyarrow.compute

        texts = pa.compute.cast(pa.array(floats.ravel()[others]), pa.string())
        start = np.frombuffer(texts.buffers()[1], np.int32)[texts.offset:][:len(others) + 1]
        other = np.frombuffer(texts.buffers()[2], np.uint8)
    else:
        start, other = np.zeros(1, np.int64), np.zeros(0, np.uint8)
    return text_kernels.number_lines(np.frombuffer(prefix, np.uint8), first_id,
                                     np.ascontiguousarray(ints, np.int64),
                                     k.reshape(floats.shape), d.reshape(floats.shape),
                                     other, start.astype(np.int64))
