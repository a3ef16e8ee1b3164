"""QGIS features <-> numpy arrays and shapely geometries, and the working CRS.

The only module of the plugin that knows both worlds.  Geometries cross as
WKB: QGIS writes it in C++, shapely reads a whole layer in one call, so no
Python loop over vertices runs in either direction.  Reprojection happens
here, with QgsCoordinateTransform, before geotri sees any coordinate.
"""
import importlib
import math
import os
import re
import sys
import threading
import warnings
from itertools import islice

import numpy as np
from qgis.core import (QgsApplication, QgsCoordinateReferenceSystem, QgsCoordinateTransform,
                       QgsCsException, QgsFeature, QgsFeatureRequest, QgsFeatureSink,
                       QgsGeometry, QgsPointXY, QgsProcessingException, QgsRectangle,
                       QgsWkbTypes)

INSTALL_HINT = (
    "Install geotri into a Python that QGIS can use (numpy < 2), then tell the plugin "
    "where it is, for example:\n"
    "  /usr/bin/python3 -m venv --system-site-packages ~/geotri-venv\n"
    "  ~/geotri-venv/bin/pip install 'numpy<2' geotri\n"
    "  ~/geotri-venv/bin/geotri qgis-install\n"
    "(qgis-install copies this plugin into your QGIS profile and records the venv's "
    "site-packages in its geotri_site.txt; or set GEOTRI_SITE=<site-packages>.)")

_SITE_FILE = os.path.join(os.path.dirname(__file__), "geotri_site.txt")
_geotri = None
_import_error = None


class Canceled(Exception):
    """Raised from inside a geotri progress callback when the user cancels."""


# --- importing geotri -----------------------------------------------------------

def _extra_sites():
    """Folders to put in front of sys.path: GEOTRI_SITE, then geotri_site.txt."""
    paths = [p for p in os.environ.get("GEOTRI_SITE", "").split(os.pathsep) if p]
    if os.path.exists(_SITE_FILE):
        with open(_SITE_FILE, encoding="utf-8") as f:
            paths += [line.strip() for line in f if line.strip() and not line.startswith("#")]
    return paths


def _add_sites(paths):
    import site
    for path in reversed(paths):
        if os.path.isdir(path) and path not in sys.path:
            # In front, so the venv's numpy/shapely win over older system copies;
            # addsitedir then runs its .pth files (editable installs live there).
            sys.path.insert(0, path)
            site.addsitedir(path)


def geotri_module():
    """The geotri package, or None (then ``import_error()`` says why)."""
    global _geotri, _import_error
    if _geotri is None and _import_error is None:
        _add_sites(_extra_sites())
        os.environ.setdefault("NUMBA_CACHE_DIR", kernel_cache_dir())
        # QGIS has already loaded the system GEOS into the process's global symbol
        # scope; a shapely wheel's own (newer) GEOS would then get its calls
        # resolved half to the system copy (GEOSException on the first call that
        # only the newer one has).  RTLD_DEEPBIND makes the wheel's libraries
        # prefer their own dependencies.
        flags = sys.getdlopenflags()
        if hasattr(os, "RTLD_DEEPBIND"):
            sys.setdlopenflags(flags | os.RTLD_DEEPBIND)
        try:
            _geotri = importlib.import_module("geotri")
            importlib.import_module("geotri.tin")
        except Exception as exc:   # ImportError, or numba failing on a numpy it cannot use
            _import_error = f"{type(exc).__name__}: {exc}"
        finally:
            sys.setdlopenflags(flags)
    return _geotri


def kernel_cache_dir():
    """numba's cache of compiled kernels: ``NUMBA_CACHE_DIR``, else in the QGIS
    profile (site-packages may be read-only); ``geotri qgis-install`` fills it."""
    return os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        QgsApplication.qgisSettingsDirPath(), "geotri", "numba-cache")


def kernels_cached():
    """Whether compiled kernels are in the cache (if not, the first run compiles them)."""
    return any(name.endswith(".nbi")
               for _, _, files in os.walk(kernel_cache_dir()) for name in files)


def import_error():
    """Why geotri cannot be used in this QGIS, with how to fix it; None if it can."""
    if geotri_module() is not None:
        return None
    return f"geotri (or numba, numpy, shapely) cannot be imported: {_import_error}\n{INSTALL_HINT}"


def require_geotri():
    geotri = geotri_module()
    if geotri is None:
        raise QgsProcessingException(import_error())
    return geotri


def optional_module(name):
    """``geotri.<name>`` if this geotri has it, else None (modules still being written)."""
    try:
        return importlib.import_module(f"geotri.{name}")
    except ImportError:
        return None


# --- working CRS ----------------------------------------------------------------

def utm_crs(extent, crs, context):
    """The UTM zone (UPS near the poles) of the centre of ``extent`` given in ``crs``."""
    wgs84 = QgsCoordinateReferenceSystem("EPSG:4326")
    to_wgs = QgsCoordinateTransform(crs, wgs84, context.transformContext())
    centre = to_wgs.transform(QgsPointXY(extent.center()))
    lon, lat = centre.x(), centre.y()
    if lat > 84:
        return QgsCoordinateReferenceSystem("EPSG:5041")
    if lat < -80:
        return QgsCoordinateReferenceSystem("EPSG:5042")
    zone = min(int(math.floor((lon + 180) / 6)) + 1, 60)
    return QgsCoordinateReferenceSystem(f"EPSG:{(32600 if lat >= 0 else 32700) + zone}")


def crs_label(crs):
    """``EPSG:4978 (WGS 84)``: how messages name a CRS."""
    return f"{crs.authid() or 'custom CRS'} ({crs.description()})"


def not_projected(crs):
    """Why ``crs`` cannot be a working CRS ("geographic ...", "geocentric ..."), or None.

    QGIS calls a geocentric CRS not geographic, so its PROJ string decides.
    """
    if crs.isGeographic():
        return "geographic (degrees)"
    if "+proj=geocent" in crs.toProj() or \
            crs.toWkt(QgsCoordinateReferenceSystem.WKT2_2019).startswith("GEODCRS"):
        return "geocentric (Earth-centred X, Y, Z)"
    return None


def working_crs(requested, first_source, context, feedback):
    """The projected CRS to triangulate in.

    ``requested`` (the WORKING_CRS parameter) when valid; else the first layer's
    CRS when projected, or its UTM zone when geographic: triangle quality and
    areas only mean something when the axes are lengths.  A geographic or
    geocentric WORKING_CRS is refused, and so is a geocentric layer without one.
    """
    if requested is not None and requested.isValid():
        problem = not_projected(requested)
        if problem:
            raise QgsProcessingException(
                f"WORKING_CRS {crs_label(requested)} is {problem}; choose a projected CRS, "
                "or leave it empty for the UTM zone")
        if not first_source.sourceCrs().isValid():
            feedback.pushWarning(f"INPUT has no CRS; assuming WORKING_CRS, {crs_label(requested)}")
        return requested
    crs = first_source.sourceCrs()
    if not crs.isValid():
        raise QgsProcessingException(
            "the input layer has no valid CRS: set one on the layer or pass WORKING_CRS")
    problem = not_projected(crs)
    if problem is None:
        return crs
    if not crs.isGeographic():
        raise QgsProcessingException(
            f"the input layer's CRS {crs_label(crs)} is {problem}; pass a projected "
            "WORKING_CRS")
    extent = first_source.sourceExtent()
    if extent.isEmpty() and extent.width() == 0 and extent.height() == 0 and extent.isNull():
        raise QgsProcessingException("the input layer is empty")
    utm = utm_crs(extent, crs, context)
    feedback.pushInfo(f"Working CRS: {utm.authid()} ({utm.description()}), the UTM zone of "
                      f"the input, which is in degrees ({crs.authid()})")
    return utm


def layer_crs(source, name, assumed, feedback):
    """The CRS of ``source``; ``assumed`` (with a warning) when the layer has none.

    A layer without a CRS next to an INPUT with one is taken to be in the
    INPUT's CRS (QGIS itself takes an unknown CRS to be the project's).
    """
    crs = source.sourceCrs()
    if crs.isValid() or assumed is None or not assumed.isValid():
        return crs
    feedback.pushWarning(f"{name} has no CRS; assuming the INPUT's, {crs_label(assumed)}")
    return assumed


# --- messages -------------------------------------------------------------------
# geotri warns with Python's warnings, whose state is process-wide; QGIS runs
# several algorithms at once on worker threads.  So one showwarning hook,
# installed once, hands each geotri warning to the RunLog of the run on the
# thread that issued it (warnings.catch_warnings would catch every thread's).

_current = threading.local()
_previous_showwarning = None
_hook_lock = threading.Lock()


class RunLog:
    """The log of one algorithm run: geotri warnings issued on its thread go to
    its feedback, with geotri's list positions turned into QGIS feature ids.

    ``positions`` (set by the algorithm when it hands geotri one list of
    geometries from several layers) is, per list position, the text that
    names it, e.g. ``INPUT 'parcels' fid 7``; ``reported`` a tuple of
    warning classes not passed on, because the algorithm reports the same
    thing itself with the QGIS ids.
    """

    def __init__(self, feedback, category):
        self.feedback, self.category, self.positions = feedback, category, None
        self.reported = ()     # warning classes the algorithm reports itself, with fids

    def __enter__(self):
        _install_hook(self.category)
        self.outer = getattr(_current, "log", None)
        _current.log = self
        return self

    def __exit__(self, *exc):
        _current.log = self.outer
        return False

    def warn(self, text, category=None):
        if category is None or not issubclass(category, self.reported):
            self.feedback.pushWarning(self.named(text))

    def named(self, text):
        """``text`` with "feature 3, 5" (geotri's list positions) as QGIS feature ids."""
        if self.positions is None:
            return text
        return _FEATURES.sub(lambda m: self._names(m.group(1).split(", ")) + m.group(2), text)

    def _names(self, positions):
        labels = [self.positions[int(p)] if 0 <= int(p) < len(self.positions) else f"#{p}"
                  for p in positions]
        return ", ".join(labels)


_FEATURES = re.compile(r"\bfeature (\d+(?:, \d+)*)((?:, \.\.\. \(\d+ in all\))?)")


def _install_hook(category):
    global _previous_showwarning
    with _hook_lock:
        # Shown every time (not once per code line), so that every run hears of them.
        warnings.filterwarnings("always", category=category)
        if warnings.showwarning is not _show_warning:
            _previous_showwarning = warnings.showwarning
            warnings.showwarning = _show_warning


def _show_warning(message, category, filename, lineno, file=None, line=None):
    log = getattr(_current, "log", None)
    if log is not None and issubclass(category, log.category):
        log.warn(str(message), category)
    elif _previous_showwarning is not None:
        _previous_showwarning(message, category, filename, lineno, file, line)


def position_names(layers):
    """Per list position, ``"<layer> fid <id>"``, for layers (:class:`Features`) in list order."""
    return [f"{f.name} fid {int(fid)}" for f in layers for fid in f.fids]


# --- reading --------------------------------------------------------------------

class Features:
    """The geometries of one layer in the working CRS, as shapely, with feature ids."""

    def __init__(self, geoms, fids, name):
        self.geoms, self.fids, self.name = geoms, fids, name

    def __len__(self):
        return len(self.geoms)


# --- point clouds (LAS/LAZ) ---------------------------------------------------------
# QGIS 3.22 has no point-cloud parameter this plugin can use (no PDAL provider
# on Debian's build), so a LAS/LAZ path given as INPUT is read here, by geotri's
# reader, into the same Features a point layer gives.

def cloud_path(value):
    """The path of ``value`` when it is a text naming a .las/.laz file, else None."""
    if isinstance(value, str) and value.split("|")[0].lower().endswith((".las", ".laz")):
        return value.split("|")[0]
    return None


class CloudSource:
    """A LAS/LAZ file read (filtered) at once, answering what the algorithms ask
    of a feature source: its CRS (from the file's WKT or GeoTIFF keys, read by
    QGIS's PROJ), extent, name and count."""

    def __init__(self, path, classes=None, returns=None):
        _import_laspy_without_pyproj()
        from geotri.io.las import crs_text, read_las_arrays

        self.path = path
        self.xy, self.z, self.fids, self.attributes, _ = read_las_arrays(
            path, classes=classes, returns=returns, with_crs=False)
        text = crs_text(path)
        self.crs = QgsCoordinateReferenceSystem() if text is None else \
            QgsCoordinateReferenceSystem.fromWkt(text) if not text.startswith("EPSG:") else \
            QgsCoordinateReferenceSystem(text)

    def sourceCrs(self):
        return self.crs

    def sourceExtent(self):
        lo, hi = self.xy.min(axis=0), self.xy.max(axis=0)
        return QgsRectangle(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def sourceName(self):
        return os.path.basename(self.path)

    def featureCount(self):
        return len(self.xy)

    def features(self, crs, context, name):
        """The points as shapely PointZ geometries in ``crs``, with their file index as fid."""
        import shapely

        xy = self.xy
        # A file without a CRS is in the WORKING_CRS (working_crs has warned so).
        if self.crs.isValid() and self.crs != crs:
            xy = _transformed(QgsCoordinateTransform(self.crs, crs, context.transformContext()),
                              xy, name)
        return Features(shapely.points(np.column_stack([xy, self.z])), self.fids, name)


def _transformed(xform, xy, name):
    out = np.empty_like(xy)
    try:
        for i, (x, y) in enumerate(xy.tolist()):
            p = xform.transform(QgsPointXY(x, y))
            out[i] = p.x(), p.y()
    except QgsCsException:
        raise QgsProcessingException(f"{name}: point {i} cannot be reprojected") from None
    if not np.isfinite(out).all():
        raise QgsProcessingException(f"{name}: some points cannot be reprojected")
    return out


def _import_laspy_without_pyproj():
    """laspy imports pyproj when it can; pyproj's PROJ beside QGIS's crashes
    qgis_process at its exit.  geotri reads the CRS as text here, so laspy is
    imported with pyproj kept out (unless something loaded it already)."""
    if "laspy" in sys.modules or "pyproj" in sys.modules:
        return
    sys.modules["pyproj"] = None      # import pyproj -> ModuleNotFoundError
    try:
        import laspy  # noqa: F401
    finally:
        del sys.modules["pyproj"]


def read_features(source, crs, context, feedback, name, progress=None, chunk=5000,
                  assumed_crs=None):
    """Every non-empty geometry of ``source``, reprojected to ``crs``.

    Null and empty geometries are skipped and reported with their feature ids.
    Curves are segmentized (see :func:`_linear_from_wkb`).  Invalid geometries fail,
    are skipped or pass as the invalid-feature setting says (see
    :func:`check_validity`).  Features come in chunks with no attributes; in
    the usual case (the layer already in ``crs``) each one costs two calls,
    and shapely parses the whole layer's WKB at once.  A layer without a CRS
    is taken to be in ``assumed_crs`` (see :func:`layer_crs`); a feature that
    cannot be reprojected (an exception, or coordinates that are not finite:
    latitude 95) is an error naming the layer and its ids.
    """
    import shapely

    if isinstance(source, CloudSource):
        return source.features(crs, context, name)
    xform = QgsCoordinateTransform(layer_crs(source, name, assumed_crs, feedback), crs,
                                   context.transformContext())
    same_crs = xform.isShortCircuited()
    total = max(source.featureCount(), 1)
    request = QgsFeatureRequest().setFlags(QgsFeatureRequest.NoFlags).setNoAttributes()
    features = unchecked_features(source, request)
    fids, wkbs, failed = [], [], []

    def reprojected(feature):
        geom = feature.geometry()
        if geom.isNull():
            return b""
        try:
            ok = geom.transform(xform) == 0
        except QgsCsException:
            ok = False
        if not ok:
            failed.append(feature.id())
            return b""
        return geom.asWkb().data()

    while True:
        if feedback.isCanceled():
            raise Canceled()
        batch = list(islice(features, chunk))
        if not batch:
            break
        fids += [f.id() for f in batch]
        wkbs += ([f.geometry().asWkb().data() for f in batch] if same_crs
                 else [reprojected(f) for f in batch])
        if progress is not None:
            progress(len(fids) / total)
    fids = np.array(fids, dtype=np.int64)
    present = np.array([len(w) > 0 for w in wkbs], dtype=bool)
    geoms = np.empty(len(wkbs), dtype=object)
    if present.any():
        geoms[present] = _linear_from_wkb(np.array(wkbs, dtype=object)[present],
                                          fids[present], name, feedback)
    if not same_crs:
        failed += fids[present][~_finite_features(geoms[present])].tolist()
    if failed:
        raise QgsProcessingException(
            f"{name}: {len(failed)} feature(s) cannot be reprojected to {crs.authid()}: "
            f"ids {_ids(sorted(failed))}")
    keep = present.copy()
    keep[present] = ~shapely.is_empty(geoms[present])
    if not keep.all():
        skipped = fids[~keep]
        feedback.pushWarning(f"{name}: skipped {len(skipped)} feature(s) with no geometry: "
                             f"ids {_ids(skipped)}")
    geoms, fids = geoms[keep], fids[keep]
    valid = check_validity(geoms, fids, invalid_geometry_check(source, context),
                           _layer_label(name, source), feedback)
    return Features(geoms[valid], fids[valid], name)


def unchecked_features(source, request):
    """``source.getFeatures(request)`` without QGIS's own invalid-geometry check.

    Under "stop when a geometry is invalid" QGIS throws a C++ exception from
    inside the iterator's ``nextFeature``.  The Python binding of
    ``QgsFeatureIterator.__next__`` does not catch it (and has released the
    GIL), so from a Python algorithm it unwinds through the interpreter's own
    C frames up to the ``catch`` in QgsProcessingAlgorithm::runPrepared,
    skipping their cleanup: afterwards Python runs on a broken frame stack
    (``SystemError: unknown opcode``, segfaults).  So geotri iterates
    unchecked and decides validity itself, in :func:`check_validity`.
    """
    from qgis.core import QgsProcessingFeatureSource
    if isinstance(source, QgsProcessingFeatureSource):
        return source.getFeatures(request,
                                  QgsProcessingFeatureSource.FlagSkipGeometryValidityChecks)
    return source.getFeatures(request.setInvalidGeometryCheck(QgsFeatureRequest.GeometryNoCheck))


def _layer_label(name, source):
    """``name`` with the layer's name when it has none yet: "INPUT 'roads'"."""
    layer = source.sourceName()
    return f"{name} '{layer}'" if layer and "'" not in name else name


def invalid_geometry_check(source, context):
    """The invalid-feature setting for ``source``: its own override, else the context's."""
    check = getattr(source, "geotri_invalid_check", None)
    return context.invalidGeometryCheck() if check is None else check


def check_validity(geoms, fids, check, name, feedback):
    """A mask of the geometries to keep under the invalid-feature setting ``check``.

    GEOS validity, as QGIS's own check, but of the geometry geotri gets (in
    the working CRS, curves segmentized).  "Stop" raises naming the features
    and why, "skip" drops them with a warning, "do not check" keeps them
    (geotri's own validation then decides).
    """
    import shapely

    keep = np.ones(len(geoms), dtype=bool)
    if check == QgsFeatureRequest.GeometryNoCheck or len(geoms) == 0:
        return keep
    keep = shapely.is_valid(geoms)
    if keep.all():
        return keep
    bad = np.flatnonzero(~keep)
    if check == QgsFeatureRequest.GeometrySkipInvalid:
        feedback.pushWarning(f"{name}: skipped {len(bad)} feature(s) with an invalid geometry: "
                             f"ids {_ids(fids[bad])}")
        return keep
    reasons = shapely.is_valid_reason(geoms[bad[:3]])
    detail = "; ".join(f"feature {int(fids[i])}: {r}" for i, r in zip(bad, reasons))
    raise QgsProcessingException(
        f"{name}: {len(bad)} feature(s) with an invalid geometry (ids {_ids(fids[bad])}): "
        f"{detail}. Repair them (Fix geometries), or set Processing's invalid feature "
        "filtering to skip them or not to check")


def _finite_features(geoms):
    """Per geometry: are all its x, y (and z) finite?"""
    import shapely
    coords, index = shapely.get_coordinates(geoms, include_z=True, return_index=True)
    bad = ~np.isfinite(coords[:, :2]).all(axis=1)
    finite = np.ones(len(geoms), dtype=bool)
    finite[index[bad]] = False
    return finite


def _linear_from_wkb(wkbs, fids, name, feedback):
    """shapely geometries of WKB records; curves, which shapely cannot hold,
    become QGIS's straight-segment approximation, with one warning naming them.

    Layers without curves pay nothing: the curves are looked for only when
    shapely refuses the batch.
    """
    import shapely

    try:
        return shapely.from_wkb(wkbs)
    except NotImplementedError:
        pass
    curved = []
    for i, wkb in enumerate(wkbs):
        geom = QgsGeometry()
        geom.fromWkb(wkb)
        if QgsWkbTypes.isCurvedType(geom.wkbType()):
            curved.append(int(fids[i]))
            wkbs[i] = QgsGeometry(geom.constGet().segmentize()).asWkb().data()
    feedback.pushWarning(f"{name}: {len(curved)} curved feature(s) segmentized into straight "
                         "line segments (QGIS's segmentize, at most 1 degree of arc each): "
                         f"ids {_ids(curved)}")
    return shapely.from_wkb(wkbs)


def points_of(features, z_field_values=None):
    """(xy (n,2), z (n,) or None, fid (n,)) of all vertices of point features.

    Z comes from ``z_field_values`` (one per feature) when given, else from the
    geometry; None when no geometry has Z.
    """
    import shapely

    coords, index = shapely.get_coordinates(features.geoms, include_z=True, return_index=True)
    xy = np.ascontiguousarray(coords[:, :2])
    if z_field_values is not None:
        z = np.asarray(z_field_values, dtype=np.float64)[index]
    else:
        z = coords[:, 2]
        z = None if np.isnan(z).all() else z
    return xy, z, features.fids[index]


def field_values(source, field, name):
    """The numeric ``field`` of every feature with a geometry, keyed by feature id."""
    if isinstance(source, CloudSource):
        raise QgsProcessingException(f"{name}: a LAS/LAZ file has its own z; leave Z_FIELD "
                                     "empty")
    return {fid: _number(v) for fid, v in attribute_values(source, field, name).items()}


def _number(value):
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def attribute_values(source, field, name):
    """Any ``field`` of every feature, keyed by feature id: Python values, None
    for NULL."""
    idx = source.fields().lookupField(field)
    if idx < 0:
        raise QgsProcessingException(f"{name}: no field named {field!r}")
    values = {}
    request = QgsFeatureRequest().setFlags(QgsFeatureRequest.NoGeometry) \
        .setSubsetOfAttributes([idx])
    for feature in unchecked_features(source, request):
        v = feature.attribute(idx)
        values[feature.id()] = None if v is None or (hasattr(v, "isNull") and v.isNull()) \
            else v
    return values


def z_from_field(features, values, field):
    """One z per feature from ``values``; a clear error naming features without one."""
    z = np.array([values.get(int(f), math.nan) for f in features.fids], dtype=np.float64)
    bad = features.fids[~np.isfinite(z)]
    if len(bad):
        raise QgsProcessingException(
            f"{features.name}: field {field!r} is empty or not a number in "
            f"{len(bad)} feature(s): ids {_ids(bad)}")
    return z


def _ids(ids, limit=10):
    ids = [int(i) for i in ids]
    text = ", ".join(map(str, ids[:limit]))
    return text + (f" … ({len(ids) - limit} more)" if len(ids) > limit else "")


# --- writing --------------------------------------------------------------------
# Output geometries are made as WKB by numpy: one fixed-size record per feature
# (a triangle's ring, an edge's two points, a node), so a whole chunk of
# features is one MultiPolygon/MultiLineString/MultiPoint WKB that QGIS parses
# in one call and splits with asGeometryCollection().  Attributes are one
# object table (Python scalars, None for NaN) whose rows go to setAttributes.
# What is left per feature is QgsFeature(), setGeometry and setAttributes.

class Records:
    """Fixed-size WKB records of single-part geometries of one type."""

    def __init__(self, array, wkb_type):
        self.array, self.wkb_type = array, wkb_type

    def __len__(self):
        return len(self.array)

    def geometries(self, start, stop):
        """QgsGeometry of records ``start:stop``, parsed by QGIS in one call."""
        part = self.array[start:stop]
        multi = QgsWkbTypes.multiType(self.wkb_type)
        head = np.zeros(1, dtype=[("order", "u1"), ("type", "<u4"), ("n", "<u4")])
        head["order"], head["type"], head["n"] = 1, int(multi), len(part)
        geom = QgsGeometry()
        geom.fromWkb(head.tobytes() + part.tobytes())
        return geom.asGeometryCollection()

    def wkb(self, i):
        """The WKB of record ``i`` (tests and debugging)."""
        return self.array[i:i + 1].tobytes()


def _records(kind_2d, kind_3d, coords, z, count_fields):
    """Records of ``coords`` (m, k, 2) (and ``z`` (m, k)) with the given count fields."""
    dims = 2 if z is None else 3
    m, k = coords.shape[:2]
    fields = [("order", "u1"), ("type", "<u4")] + [(f, "<u4") for f in count_fields]
    fields.append(("xyz", "<f8", (k, dims)))
    rec = np.zeros(m, dtype=fields)
    rec["order"] = 1
    wkb_type = kind_2d if z is None else kind_3d
    rec["type"] = int(wkb_type)
    for f in count_fields:
        rec[f] = 1 if f == "rings" else k
    rec["xyz"] = coords if z is None else np.concatenate([coords, z[..., None]], axis=2)
    return Records(rec, wkb_type)


def triangle_records(points, z, triangles):
    """Each triangle as a Polygon(Z) with one closed ring of 4 points."""
    corners = np.asarray(triangles)[:, [0, 1, 2, 0]]
    return _records(QgsWkbTypes.Polygon, QgsWkbTypes.PolygonZ, points[corners],
                    None if z is None else z[corners], ("rings", "n"))


def segment_records(points, z, ends):
    """Each vertex pair ``ends`` (m, 2) as a two-point LineString(Z)."""
    return _records(QgsWkbTypes.LineString, QgsWkbTypes.LineStringZ, points[ends],
                    None if z is None else z[ends], ("n",))


def point_records(points, z):
    """Each vertex as a Point(Z)."""
    dims = 2 if z is None else 3
    rec = np.zeros(len(points), dtype=[("order", "u1"), ("type", "<u4"),
                                       ("xyz", "<f8", (dims,))])
    rec["order"] = 1
    wkb_type = QgsWkbTypes.Point if z is None else QgsWkbTypes.PointZ
    rec["type"] = int(wkb_type)
    rec["xyz"] = points if z is None else np.column_stack([points, z])
    return Records(rec, wkb_type)


def attribute_table(*columns):
    """An (m, k) object array of Python scalars from equal-length columns.

    Numeric numpy columns become Python ints/floats in one assignment each;
    NaN becomes None (a NULL attribute).  Lists (of strings) are taken as is.
    """
    m = len(columns[0]) if columns else 0
    table = np.empty((m, len(columns)), dtype=object)
    for j, col in enumerate(columns):
        col = np.asarray(col) if not isinstance(col, np.ndarray) else col
        table[:, j] = col
        if col.dtype.kind == "f":
            nan = np.isnan(col)
            if nan.any():
                table[nan, j] = None
    return table


def write_features(sink, geometries, table, feedback, progress=None, chunk=10000):
    """Add one feature per geometry with its attribute row; honours cancel.

    ``geometries`` is :class:`Records` or a list of WKB bytes (geometries of
    varying size, such as contour lines); ``table`` an :func:`attribute_table`.
    A file sink (``outputs.StagedSink``) is closed at the end: that is when a
    GeoPackage builds its spatial index, a good part of the writing time,
    which so counts in this step's progress rather than after 100 %.
    """
    if sink is None:
        return
    close = getattr(sink, "close", None)
    share = 1.0 if close is None else WRITE_SHARE
    total = len(geometries)
    for start in range(0, total, chunk):
        if feedback.isCanceled():
            raise Canceled()
        stop = min(start + chunk, total)
        if isinstance(geometries, Records):
            geoms = geometries.geometries(start, stop)
        else:
            geoms = [_from_wkb(w) for w in geometries[start:stop]]
        batch = []
        append = batch.append
        for geom, row in zip(geoms, table[start:stop].tolist()):
            f = QgsFeature()
            f.setGeometry(geom)
            f.setAttributes(row)
            append(f)
        if not sink.addFeatures(batch, QgsFeatureSink.FastInsert):
            raise QgsProcessingException(f"could not write to the output: {sink.lastError()}")
        if progress is not None:
            progress(share * stop / total)
    if close is not None:
        close()
        if progress is not None:
            progress(1.0)


# The part of a file sink's writing time spent adding features; closing took
# the other 40-60 % for GeoPackages of 0.2-0.6 M features (buildtin, 200 000
# points: OUTPUT 38 s + 25 s, EDGES 28 s + 30 s, NODES 7 s + 11 s).
WRITE_SHARE = 0.5


def _from_wkb(wkb):
    geom = QgsGeometry()
    geom.fromWkb(wkb)
    return geom


def geometries_wkb(geoms):
    """WKB of shapely geometries (with z when they have it)."""
    import shapely
    return [bytes(w) for w in shapely.to_wkb(geoms, output_dimension=3, byte_order=1)]


def triangle_areas_and_angles(points, triangles):
    """Area and smallest interior angle (degrees) of each triangle."""
    p = points[triangles]
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    angles = []
    for u, v, w in ((a, b, c), (b, c, a), (c, a, b)):
        e1, e2 = v - u, w - u
        cos = (e1 * e2).sum(1) / np.maximum(np.hypot(*e1.T) * np.hypot(*e2.T), 1e-300)
        angles.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return area, np.min(angles, axis=0)


def vertex_fids(fid_of_row, source_index):
    """Source feature id of each output vertex; -1 for vertices geotri made."""
    return np.where(source_index >= 0, fid_of_row[np.maximum(source_index, 0)], -1)


def make_fields(spec):
    """QgsFields from ``[(name, "int" | "double" | "string"), ...]``."""
    from qgis.core import QgsField, QgsFields
    from qgis.PyQt.QtCore import QVariant
    types = {"int": QVariant.LongLong, "double": QVariant.Double, "string": QVariant.String}
    fields = QgsFields()
    for name, kind in spec:
        fields.append(QgsField(name, types[kind]))
    return fields


# --- TIN files ------------------------------------------------------------------
# Rasters are written here with QGIS's own GDAL rather than geotri.io, which
# needs rasterio: a wheel that brings a second GDAL into the QGIS process.
# (Meshes are written by geotri.io.mesh, which needs no GDAL.)

NODATA = -9999.0

# Elevation raster formats by file extension: GDAL driver and creation options.
RASTER_FORMATS = {"tif": ("GTiff", ["COMPRESS=DEFLATE"]), "tiff": ("GTiff", ["COMPRESS=DEFLATE"]),
                  "asc": ("AAIGrid", [])}


def raster_format(path, name):
    """(GDAL driver, options) for the extension of ``path``; an error for any other.

    Checked before any work, so that a ``.png`` is refused rather than
    written as a GeoTIFF under that name.
    """
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in RASTER_FORMATS:
        raise QgsProcessingException(
            f"{name}: cannot write an elevation raster as '.{ext}' ({path}); use .tif "
            "(GeoTIFF) or .asc (Arc/Info ASCII grid)")
    return RASTER_FORMATS[ext]


def write_geotiff(path, raster, crs, name="OUTPUT"):
    """A float32 raster of a ``geotri.tin.Raster`` (NaN cells become nodata), in
    the format its extension names (:data:`RASTER_FORMATS`)."""
    from osgeo import gdal
    driver, options = raster_format(path, name)
    values = np.where(np.isfinite(raster.values), raster.values, NODATA).astype(np.float32)
    rows, cols = values.shape
    # Built in memory, then copied: some drivers (AAIGrid) can only CreateCopy.
    mem = gdal.GetDriverByName("MEM").Create("", cols, rows, 1, gdal.GDT_Float32)
    mem.SetGeoTransform(raster.transform)
    mem.SetProjection(crs.toWkt())
    band = mem.GetRasterBand(1)
    band.SetNoDataValue(NODATA)
    band.WriteArray(values)
    ds = gdal.GetDriverByName(driver).CreateCopy(path, mem, 0, options)
    if ds is None:
        raise QgsProcessingException(f"{name}: cannot create the raster {path}")
    ds.FlushCache()
    ds = None
    return path
