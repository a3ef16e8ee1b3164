"""Read LiDAR point clouds (LAS 1.0–1.4, LAZ, COPC) into arrays, through laspy.

The header is checked here, byte by byte, before laspy sees the file: laspy
trusts the header's counts, and a damaged one (a VLR count of a billion)
makes it read for ever, or read point bytes as metadata.  Every problem
is an :class:`~geotri.errors.InputError` naming the file and what is wrong.

Points are read in chunks and filtered (classes, returns, bounds) chunk by
chunk, so that a ground-only read never holds the unfiltered cloud.  LAZ
(and COPC, which is LAZ) is decompressed by the lazrs backend.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import numpy as np

from geotri._validate import column_bounds
from geotri.errors import InputError

__all__ = ["LAS_SUFFIXES", "RETURN_CHOICES", "ChunkIndex", "LasInfo", "chunk_index",
           "is_las_path", "read_las", "read_las_arrays", "las_info", "crs_text"]

#: File name endings read as point clouds (``.copc.laz`` ends in ``.laz``).
LAS_SUFFIXES = (".las", ".laz")
#: Named return filters (besides a list of return numbers).
RETURN_CHOICES = ("first", "last", "single")

# Points decoded per step: about 35 MB of records of point format 3.
_CHUNK_POINTS = 1_000_000
# Header size each LAS 1.x minor version needs at least.
_HEADER_SIZE = {0: 227, 1: 227, 2: 227, 3: 235, 4: 375}
# Minimum record length of each point format (extra bytes may follow).
_RECORD_LENGTH = {0: 20, 1: 28, 2: 26, 3: 34, 4: 57, 5: 63, 6: 30, 7: 36, 8: 38, 9: 59,
                  10: 67}
# Points per block of a chunk index, where the file does not say (LAS, or a
# LAZ of variable chunks): LAZ's usual chunk size.
_INDEX_BLOCK = 50_000
_VLR_HEADER = 54
_EVLR_HEADER = 60
# The per-point attributes returned, where the point format has them.
_ATTRIBUTES = ("classification", "return_number", "number_of_returns", "intensity",
               "gps_time")


@dataclass(frozen=True)
class _Header:
    """What the checked header says (the fields geotri relies on)."""

    version: str
    point_format: int
    record_length: int
    point_count: int
    compressed: bool


@dataclass(frozen=True)
class LasInfo:
    """What :func:`las_info` reports about a point cloud file."""

    path: str
    version: str
    point_format: int
    compressed: bool
    count: int
    bounds: tuple | None        # (xmin, ymin, zmin, xmax, ymax, zmax) of the points
    crs: object                 # pyproj.CRS or None
    classes: dict               # class code -> number of points
    withheld: int = 0           # points flagged withheld (readers leave them out)


@dataclass(frozen=True, eq=False)
class ChunkIndex:
    """The xy box of each block of consecutive points of a file (:func:`chunk_index`).

    A LAZ file's blocks are its compressed chunks, each decompressed alone:
    a window read through the index decompresses only the chunks whose box
    meets the window.
    """

    starts: np.ndarray      # (n,) int64: the block's first point (its row in the file)
    counts: np.ndarray      # (n,) int64: its number of points
    boxes: np.ndarray       # (n, 4) float64: xmin, ymin, xmax, ymax of all its points

    @property
    def point_count(self):
        return int(self.counts.sum())

    def runs_meeting(self, box):
        """``[(start, count), ...]``: the points of the blocks whose box meets
        ``box`` (edges included), consecutive blocks joined into one run.

        Examples
        --------
        >>> index = ChunkIndex(np.array([0, 5, 10]), np.array([5, 5, 2]),
        ...                    np.array([[0, 0, 1, 1], [1, 0, 2, 1], [5, 5, 6, 6.0]]))
        >>> index.runs_meeting((0.5, 0.5, 1.5, 0.6)), index.runs_meeting((3, 3, 4, 4))
        ([(0, 10)], [])
        """
        x0, y0, x1, y1 = box
        b = self.boxes
        meets = np.flatnonzero((b[:, 0] <= x1) & (x0 <= b[:, 2])
                               & (b[:, 1] <= y1) & (y0 <= b[:, 3]))
        runs = []
        for k in meets.tolist():
            start, count = int(self.starts[k]), int(self.counts[k])
            if runs and runs[-1][0] + runs[-1][1] == start:
                runs[-1] = (runs[-1][0], runs[-1][1] + count)
            else:
                runs.append((start, count))
        return runs


def chunk_index(path):
    """Index a LAS/LAZ file's points by blocks, in one pass over the file.

    For LAZ the blocks are the file's compressed chunks (of a fixed size;
    blocks of 50,000 points where the chunks vary, as in COPC), for LAS
    blocks of 50,000 points.  Of a LAS 1.4 layered LAZ (point formats
    6-10) only x and y are decompressed.  Give the index to
    :func:`read_las_arrays` (``index=``) with ``bounds`` to read a window
    of the file without decompressing the chunks that lie outside it.

    Raises
    ------
    geotri.errors.InputError
        As :func:`read_las` for a damaged or truncated file.

    Examples
    --------
    >>> index = chunk_index("sample_data/autzen/autzen_trim.laz")
    >>> index.starts.tolist(), index.point_count
    ([0, 50000, 100000], 110000)
    """
    path = os.fspath(path)
    header = _check_header(path)
    starts, counts, boxes, seen = [], [], [], 0
    with _open(path, header, xy_only=True) as reader:
        with _laspy_errors(path):    # laspy opens the decompressor here
            block = _block_size(reader, header)
        for chunk in _chunks(reader, path, block):
            x, y = np.asarray(chunk.x, np.float64), np.asarray(chunk.y, np.float64)
            starts.append(seen)
            counts.append(len(x))
            boxes.append((x.min(), y.min(), x.max(), y.max()))
            seen += len(x)
    _check_all_read(path, header.point_count, seen)
    return ChunkIndex(np.array(starts, np.int64), np.array(counts, np.int64),
                      np.array(boxes, np.float64).reshape(-1, 4))


def _block_size(reader, header):
    """The LAZ file's chunk size where fixed, else :data:`_INDEX_BLOCK`."""
    vlr = getattr(reader.point_source, "vlr", None) if header.compressed else None
    if vlr is None or vlr.uses_variable_size_chunks() or not 0 < vlr.chunk_size() < 2**31:
        return _INDEX_BLOCK
    return int(vlr.chunk_size())


def _check_all_read(path, total, seen):
    if seen < total:
        raise InputError(f"{path}: truncated: the header declares {total:,} points but "
                         f"only {seen:,} could be read")


def is_las_path(path):
    """Whether ``path`` names a LAS/LAZ/COPC file (by its ending).

    Examples
    --------
    >>> is_las_path("tile.copc.laz"), is_las_path("points.gpkg")
    (True, False)
    """
    return os.fspath(path).lower().endswith(LAS_SUFFIXES)


def read_las(path, *, classes=None, returns=None, bounds=None, chunk_size=_CHUNK_POINTS,
             progress=None, with_crs=True, attributes=True, withheld=False, index=None):
    """Read the points of a LAS/LAZ/COPC file, filtered chunk by chunk.

    Parameters
    ----------
    path : str or os.PathLike
    classes : sequence of int, optional
        Keep only points of these classification codes (2 = ground).
    returns : {"first", "last", "single"} or sequence of int, optional
        Keep only first returns, last returns (return number equal to the
        number of returns), single returns, or these return numbers.
    bounds : (xmin, ymin, xmax, ymax), optional
        Keep only points inside (edges included), in the file's CRS.
    chunk_size : int
        Points decoded per step; the unfiltered cloud is never held whole.
    progress : callable, optional
        ``progress(fraction, message)`` after each chunk.
    with_crs : bool
        False leaves ``crs`` None without parsing it (pyproj is not used):
        for callers that read it with :func:`crs_text`, as the QGIS plugin
        does.
    attributes : bool
        False reads xyz only, leaving ``attributes`` empty: the attributes
        are not copied, nor, from a LAS 1.4 layered LAZ, decompressed (a
        TIN does not keep them).
    withheld : bool
        Keep the points flagged *withheld* (the LAS flag for points that
        "should be considered deleted"); by default they are left out, as
        every other filter leaves points out.
    index : ChunkIndex, optional
        The file's :func:`chunk_index`: with ``bounds``, only the blocks
        whose box meets the bounds are read (decompressed); the points kept
        are the same.

    Returns
    -------
    geotri.io.read.PointLayer
        ``xy`` and ``z`` as float64, ``crs`` from the file's WKT or GeoTIFF
        keys (None when it has none), ``fid`` the index of each point in
        the file, and ``attributes`` (classification, return_number,
        number_of_returns, intensity, and gps_time where the point format
        has it) for the points kept.

    Raises
    ------
    geotri.errors.InputError
        Missing file, a damaged or truncated file, no points, or no
        points left after the filters.

    Examples
    --------
    >>> ground = read_las("sample_data/autzen/autzen_trim.laz", classes=[2])
    >>> len(ground), sorted(set(ground.attributes["classification"].tolist()))
    (26107, [2])
    """
    from geotri.io.read import PointLayer

    path = os.fspath(path)
    xy, z, fid, attributes, crs = read_las_arrays(path, classes=classes, returns=returns,
                                                  bounds=bounds, chunk_size=chunk_size,
                                                  progress=progress, with_crs=with_crs,
                                                  attributes=attributes, withheld=withheld,
                                                  index=index)
    return PointLayer(xy, z, crs, fid, os.path.basename(path), path, attributes=attributes,
                      kind="las")


def read_las_arrays(path, *, classes=None, returns=None, bounds=None,
                    chunk_size=_CHUNK_POINTS, progress=None, with_crs=True, attributes=True,
                    withheld=False, index=None):
    """:func:`read_las` as plain arrays: ``(xy (n, 2), z (n,), fid (n,), attributes, crs)``.

    It needs neither fiona nor (with ``with_crs=False``) pyproj: the QGIS
    plugin reads clouds with it.

    Examples
    --------
    >>> xy, z, fid, attributes, crs = read_las_arrays("sample_data/autzen/autzen_trim.laz",
    ...                                               returns="single", with_crs=False)
    >>> xy.shape, crs
    ((90221, 2), None)
    """
    path = os.fspath(path)
    keep = _PointFilter(path, classes, returns, bounds, withheld)
    header = _check_header(path)
    if chunk_size < 1:
        raise InputError(f"chunk_size must be 1 or more, got {chunk_size}")
    total = header.point_count
    runs = [(0, total)] if index is None or keep.bounds is None else \
        _runs_of(index, keep.bounds, path, total)
    parts, wanted, seen = [], sum(count for _, count in runs), 0
    with _open(path, header, xyz_only=not attributes) as reader:
        crs = _crs(reader.header, path) if with_crs else None
        names = [n for n in _ATTRIBUTES
                 if attributes and n in reader.header.point_format.dimension_names]
        for start, chunk in _run_chunks(reader, path, chunk_size, runs):
            parts.append(_kept_part(chunk, keep, start, names))
            seen += len(chunk)
            if progress is not None:
                progress(seen / max(wanted, 1), "reading points")
    _check_all_read(path, wanted if index is not None else total, seen)
    columns = _joined(parts, ("xy", "z", "fid", *names))
    if len(columns["z"]) == 0:
        raise InputError(keep.nothing_left(total))
    attributes = {n: columns[n] for n in names}
    return columns["xy"], columns["z"], columns["fid"], attributes, crs


def _runs_of(index, bounds, path, total):
    """The runs of points of ``index``'s blocks that meet ``bounds``."""
    if index.point_count != total:
        raise InputError(f"{path}: its chunk index counts {index.point_count:,} points, but "
                         f"the file holds {total:,} (the file changed since it was indexed)")
    return index.runs_meeting(bounds)


def crs_text(path):
    """The file's CRS as text, without pyproj: its WKT, else ``"EPSG:n"`` from its
    GeoTIFF keys; None when it declares neither.

    For QGIS, which reads the text with its own PROJ.

    Examples
    --------
    >>> crs_text("sample_data/autzen/autzen_trim.laz")[:46]
    'PROJCS["NAD_1983_HARN_Lambert_Conformal_Conic"'
    """
    path = os.fspath(path)
    header = _check_header(path)
    with _open(path, header) as reader:
        vlrs = list(reader.header.vlrs) + list(getattr(reader.header, "evlrs", None) or [])
    for vlr in vlrs:
        if type(vlr).__name__ == "WktCoordinateSystemVlr" and vlr.string.strip("\0 "):
            return vlr.string.strip("\0 ")
    for vlr in vlrs:
        if type(vlr).__name__ == "GeoKeyDirectoryVlr":
            codes = {key.id: key.value_offset for key in vlr.geo_keys}
            # ProjectedCSTypeGeoKey, then GeographicTypeGeoKey; 32767 = user-defined.
            for key in (3072, 2048):
                if 0 < codes.get(key, 0) < 32767:
                    return f"EPSG:{codes[key]}"
    return None


def las_info(path, *, chunk_size=_CHUNK_POINTS):
    """Describe a LAS/LAZ/COPC file: version, point format, count, bounds, CRS, classes.

    The bounds and class counts are those of the points (read in chunks),
    not the header's summary.

    Examples
    --------
    >>> info = las_info("sample_data/autzen/autzen_trim.laz")
    >>> info.version, info.point_format, info.count, info.classes
    ('1.2', 3, 110000, {1: 83893, 2: 26107})
    """
    path = os.fspath(path)
    header = _check_header(path)
    counts = np.zeros(256, dtype=np.int64)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    withheld = 0
    with _open(path, header) as reader:
        crs = _crs(reader.header, path)
        for chunk in _chunks(reader, path, chunk_size):
            xyz = np.column_stack([np.asarray(chunk.x, np.float64),
                                   np.asarray(chunk.y, np.float64),
                                   np.asarray(chunk.z, np.float64)])
            part_lo, part_hi = column_bounds(xyz)
            lo, hi = np.minimum(lo, part_lo), np.maximum(hi, part_hi)
            counts += np.bincount(np.asarray(chunk.classification), minlength=256)
            withheld += int(_withheld(chunk).sum())
    count = int(counts.sum())
    bounds = (*lo.tolist(), *hi.tolist()) if count else None
    classes = {int(c): int(counts[c]) for c in np.flatnonzero(counts)}
    return LasInfo(path, header.version, header.point_format, header.compressed, count,
                   bounds, crs, classes, withheld)


class _PointFilter:
    """The classes/returns/bounds filter, checked once and applied per chunk."""

    def __init__(self, path, classes, returns, bounds, withheld=False):
        self.path = path
        self.withheld = bool(withheld)
        self.withheld_dropped = 0
        self.classes = None if classes is None else _class_codes(classes)
        self.returns = None if returns is None else _return_filter(returns)
        self.bounds = None if bounds is None else _bounds(bounds)

    def mask(self, chunk, x, y):
        keep = np.ones(len(x), dtype=bool)
        if not self.withheld:
            keep &= ~_withheld(chunk)
            self.withheld_dropped += len(keep) - int(keep.sum())
        if self.classes is not None:
            keep &= np.isin(np.asarray(chunk.classification), self.classes)
        if self.returns is not None:
            number = np.asarray(chunk.return_number)
            if not isinstance(self.returns, str):
                keep &= np.isin(number, self.returns)
            elif self.returns == "first":
                keep &= number == 1
            elif self.returns == "last":
                keep &= number == np.asarray(chunk.number_of_returns)
            else:
                keep &= np.asarray(chunk.number_of_returns) == 1
        if self.bounds is not None:
            xmin, ymin, xmax, ymax = self.bounds
            keep &= (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
        return keep

    def nothing_left(self, total):
        if total == 0:
            return f"{self.path}: no points to read (the file holds none)"
        asked = []
        if self.classes is not None:
            asked.append(f"classes {_listed(self.classes)}")
        if self.returns is not None:
            named = isinstance(self.returns, str)
            asked.append(f"returns {self.returns if named else _listed(self.returns)}")
        if self.bounds is not None:
            asked.append(f"bounds {self.bounds}")
        if self.withheld_dropped:
            asked.append(f"{self.withheld_dropped:,} withheld points left out")
        return (f"{self.path}: none of its {total:,} points is left by the filter "
                f"({'; '.join(asked)}); 'geotri info' lists its classes")


def _withheld(chunk):
    """The withheld flag of each point of a chunk (False where the format has none)."""
    try:
        return np.asarray(chunk.withheld, dtype=bool)
    except (AttributeError, ValueError):
        return np.zeros(len(chunk), dtype=bool)


def _listed(numbers):
    return ", ".join(str(n) for n in numbers.tolist())


def _kept_part(chunk, keep, start, names):
    """The columns (xy, z, fid: the file index, attributes) of the chunk's points
    that pass ``keep``."""
    x = np.asarray(chunk.x, dtype=np.float64)
    y = np.asarray(chunk.y, dtype=np.float64)
    rows = np.flatnonzero(keep.mask(chunk, x, y))
    part = {"xy": np.column_stack([x[rows], y[rows]]),
            "z": np.asarray(chunk.z, dtype=np.float64)[rows],
            "fid": (rows + start).astype(np.int64)}
    part.update((n, np.array(np.asarray(chunk[n])[rows])) for n in names)
    return part


def _joined(parts, names):
    """Each column of the parts joined; a part's column is let go once it is copied,
    so the peak is the kept points plus one column, not twice the kept points."""
    if not parts:
        return {"xy": np.empty((0, 2)), "z": np.empty(0), "fid": np.empty(0, np.int64),
                **{n: np.empty(0) for n in names if n not in ("xy", "z", "fid")}}
    return {n: np.concatenate([part.pop(n) for part in parts]) for n in names}


def _class_codes(classes):
    return _distinct_ints(classes, "classes", "class codes", 0, 255, " (e.g. 2 for ground)")


def _return_filter(returns):
    if isinstance(returns, str):
        if returns not in RETURN_CHOICES:
            raise InputError(f"returns: expected {', '.join(RETURN_CHOICES)} or return "
                             f"numbers, got {returns!r}")
        return returns
    return _distinct_ints(returns, "returns", "return numbers", 1, 15)


def _distinct_ints(values, option, what, lo, hi, hint=""):
    """The distinct integers ``lo..hi`` of ``values``, sorted; or an InputError
    naming ``option`` and the first bad value."""
    numbers = []
    for value in np.atleast_1d(np.asarray(values, dtype=object)).tolist():
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or not lo <= value <= hi:
            raise InputError(f"{option}: expected {what} {lo}..{hi}, got {value!r}")
        numbers.append(int(value))
    if not numbers:
        raise InputError(f"{option}: name at least one {what[:-1]}{hint}")
    return np.unique(np.array(numbers, dtype=np.int64))


def _bounds(bounds):
    try:
        values = [float(v) for v in bounds]
    except (TypeError, ValueError):
        values = []
    if len(values) != 4 or not all(np.isfinite(values)) \
            or values[0] > values[2] or values[1] > values[3]:
        raise InputError(f"bounds: expected (xmin, ymin, xmax, ymax) with min <= max, "
                         f"got {bounds!r}")
    return tuple(values)


def _check_header(path):
    """Check the header's counts and offsets against the file; return what it says.

    laspy believes the header: these are the checks that keep a damaged
    file from being read for ever or read wrong.
    """
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as file:
            head = file.read(375)
            check = _HeaderCheck(path, head, size)
            check.basics()
            check.vlrs(file)
            check.point_data()
            check.evlrs()
            return check.result()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a LAS/LAZ file") from None
    except PermissionError as exc:
        raise InputError(f"{path}: cannot read it: {exc.strerror}") from None


class _HeaderCheck:
    """The header's fields, each checked against what the file can hold."""

    def __init__(self, path, head, size):
        self.path, self.head, self.size = path, head, size

    def fail(self, problem):
        raise InputError(f"{self.path}: not a readable LAS/LAZ file: {problem}")

    def unpack(self, fmt, at):
        return struct.unpack_from("<" + fmt, self.head, at)[0]

    def basics(self):
        if len(self.head) < 227 or self.head[:4] != b"LASF":
            self.fail("no LAS header (a LAS file starts with 'LASF' and a 227-byte header)"
                      if self.head[:4] != b"LASF" else
                      f"the file ends inside its header ({self.size} bytes)")
        self.major, self.minor = self.head[24], self.head[25]
        if self.major != 1 or self.minor not in _HEADER_SIZE:
            self.fail(f"LAS version {self.major}.{self.minor} (geotri reads 1.0 to 1.4)")
        self.header_size = self.unpack("H", 94)
        if self.header_size < _HEADER_SIZE[self.minor]:
            self.fail(f"header size {self.header_size} bytes, but LAS 1.{self.minor} needs "
                      f"{_HEADER_SIZE[self.minor]}")
        if self.size < self.header_size:
            self.fail(f"the file ends inside its header ({self.size} bytes)")
        self.data_offset = self.unpack("I", 96)
        if not self.header_size <= self.data_offset <= self.size:
            self.fail(f"the point data starts at byte {self.data_offset}, outside the file "
                      f"({self.size} bytes) or inside the header")
        fmt = self.head[104]
        self.compressed = bool(fmt & 0x80)
        self.point_format = fmt & 0x3F
        self.record_length = self.unpack("H", 105)
        if self.point_format not in _RECORD_LENGTH:
            self.fail(f"unknown point format {self.point_format}")
        if self.record_length < _RECORD_LENGTH[self.point_format]:
            self.fail(f"point records of {self.record_length} bytes, but point format "
                      f"{self.point_format} needs {_RECORD_LENGTH[self.point_format]}")
        scales = struct.unpack_from("<3d", self.head, 131)
        if not all(np.isfinite(s) and s != 0 for s in scales):
            self.fail(f"scale factors {scales} (each must be a finite number other than 0)")
        self.point_count = self.unpack("I", 107)
        if self.minor == 4:
            self.point_count = self.unpack("Q", 247) or self.point_count

    def point_data(self):
        if self.compressed:
            return   # LAZ: its size is known only to the decompressor (lazrs checks it)
        needed = self.point_count * self.record_length
        held = self.size - self.data_offset
        if needed > held:
            self.fail(f"truncated: the header declares {self.point_count:,} points "
                      f"({needed:,} bytes) but the file holds {held:,} bytes of point data")

    def evlrs(self):
        if self.minor < 4:
            return
        start, count = self.unpack("Q", 235), self.unpack("I", 243)
        if count and (start < self.data_offset or start + count * _EVLR_HEADER > self.size):
            self.fail(f"the header declares {count:,} extended VLRs at byte {start:,}, "
                      f"which do not fit in the file ({self.size:,} bytes)")

    def vlrs(self, file):
        """Walk the declared VLRs: each must end before the point data."""
        count, position = self.unpack("I", 100), self.header_size
        room = self.data_offset - self.header_size
        if count * _VLR_HEADER > room:
            self.fail(f"the header declares {count:,} VLRs, which cannot fit in the "
                      f"{room:,} bytes before the point data")
        for index in range(count):
            if position + _VLR_HEADER > self.data_offset:
                self.fail(f"the header declares {count:,} VLRs, but only {index} fit before "
                          f"the point data (byte {self.data_offset:,})")
            file.seek(position + 20)   # reserved, user id, record id, then the length
            position += _VLR_HEADER + struct.unpack("<H", file.read(2))[0]
            if position > self.data_offset:
                self.fail(f"VLR {index + 1} of {count} ends at byte {position:,}, past the "
                          f"start of the point data (byte {self.data_offset:,})")

    def result(self):
        return _Header(f"{self.major}.{self.minor}", self.point_format, self.record_length,
                       self.point_count, self.compressed)


def _open(path, header, xyz_only=False, xy_only=False):
    """laspy's reader of a checked file (LAZ through lazrs, its chunks of points
    decompressed on every core).  ``xyz_only``: of a LAS 1.4 layered LAZ
    (point formats 6-10), only xyz and what the filters read (return numbers,
    classes, the withheld flag) are decompressed; the other fields read as zeros.
    ``xy_only``: only x, y (and the return numbers, in the same layer)."""
    import laspy

    backend, options = None, {}
    if header.compressed:
        backend = laspy.LazBackend.LazrsParallel
        if not backend.is_available():
            backend = laspy.LazBackend.Lazrs
        d = laspy.DecompressionSelection
        if xy_only:
            options["decompression_selection"] = d.XY_RETURNS_CHANNEL
        elif xyz_only:
            options["decompression_selection"] = (d.XY_RETURNS_CHANNEL | d.Z | d.CLASSIFICATION
                                                  | d.FLAGS)
    with _laspy_errors(path):
        return laspy.open(path, laz_backend=backend, **options)


def _chunks(reader, path, size):
    """The reader's chunks of ``size`` points; laspy's and lazrs's errors as InputError.

    Only laspy's own calls are wrapped: an error of geotri's code stays a bug.
    """
    chunks = reader.chunk_iterator(size)
    while True:
        with _laspy_errors(path):
            chunk = next(chunks, None)
        if chunk is None:
            return
        yield chunk


def _run_chunks(reader, path, size, runs):
    """``(start, chunk)``: the points of each run ``(start, count)``, in chunks of at
    most ``size`` points; a short read ends the run (the caller counts the points)."""
    for start, count in runs:
        if start:
            with _laspy_errors(path):
                reader.seek(start)
        done = 0
        while done < count:
            with _laspy_errors(path):
                chunk = reader.read_points(min(size, count - done))
            if len(chunk) == 0:
                return
            yield start + done, chunk
            done += len(chunk)


class _laspy_errors:
    """Turn laspy's and lazrs's exceptions into an InputError naming the file."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if exc is None or isinstance(exc, InputError) or not isinstance(exc, Exception):
            return False
        import laspy

        try:
            import lazrs
            lazrs_error = (lazrs.LazrsError,)
        except ImportError:
            lazrs_error = ()
        known = (laspy.errors.LaspyException, ValueError, EOFError, OSError, struct.error,
                 *lazrs_error)
        if not isinstance(exc, known):
            return False
        what = "damaged or truncated LAZ data" if lazrs_error and isinstance(exc, lazrs_error) \
            else "damaged or truncated"
        raise InputError(f"{self.path}: not a readable LAS/LAZ file: {what}: {exc}") from None


def _crs(header, path):
    """The CRS of the file's WKT or GeoTIFF-key VLRs (None when it has neither)."""
    import pyproj

    try:
        crs = header.parse_crs()
    except Exception as exc:   # laspy passes on pyproj's and its own parse errors
        raise InputError(f"{path}: cannot read its CRS (WKT or GeoTIFF keys): {exc}") from None
    if crs is None:
        return None
    # As for vector layers: the authority's own definition when it matches exactly.
    authority = crs.to_authority(min_confidence=100)
    return pyproj.CRS.from_authority(*authority) if authority else crs
