"""geotri:triangulatepolygons — each polygon by a chosen classic algorithm (geotri.polygon)."""
import numpy as np
from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingOutputNumber,
                       QgsProcessingParameterEnum, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterFeatureSource, QgsWkbTypes)

from .. import bridge
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases

# Fixed order: scripts pass the index (METHOD=3).
METHODS = [("earclip", "Ear clipping"), ("monotone", "Monotone sweep"),
           ("seidel", "Seidel trapezoidation"), ("optimal", "Minimum weight (dynamic programming)"),
           ("greedy", "Greedy (shortest diagonal first)"),
           ("delaunay", "Constrained Delaunay")]
FIELDS = [("tri_id", "int"), ("src_fid", "int"), ("part", "int"), ("area", "double"),
          ("min_angle", "double")]


class TriangulatePolygonsAlgorithm(GeotriAlgorithm):
    NAME = "triangulatepolygons"
    DISPLAY = "Triangulate polygons"
    HELP = (
        "Triangulates every polygon (each part of a multipolygon on its own) with one of "
        "the classic algorithms of geotri.polygon, using only the polygon's own vertices "
        "(n + 2h − 2 triangles for n vertices and h holes).\n\n"
        "<b>INPUT</b>: polygon layer (any CRS); rings must be simple, and may touch one "
        "another at single points (any valid polygon). "
        "Overlapping parts of one multipolygon are merged into their union first (with a "
        "warning naming the feature). With PolygonZ input the triangles are PolygonZ with "
        "the input's z at its vertices.\n"
        "<b>METHOD</b>: 0 ear clipping, 1 monotone sweep, 2 Seidel, 3 minimum weight "
        "(no holes), 4 greedy, 5 constrained Delaunay.\n"
        + WORKING_CRS_HELP +
        "<b>OUTPUT</b>: triangles with tri_id, src_fid (source feature id), part (part "
        "of a multipolygon), area and min_angle.")

    def initAlgorithm(self, config=None):
        self.addParameter(QgsProcessingParameterFeatureSource(
            "INPUT", "Polygons", [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterEnum(
            "METHOD", "Method", [label for _, label in METHODS], defaultValue=0))
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "Triangles", QgsProcessing.TypeVectorPolygon))
        self.addOutput(QgsProcessingOutputNumber("TRIANGLES", "Number of triangles"))

    def compute(self, geotri, parameters, context, feedback):
        polygon = bridge.optional_module("polygon")
        if polygon is None:
            raise QgsProcessingException("this geotri has no geotri.polygon module yet")
        method = METHODS[self.parameterAsEnum(parameters, "METHOD", context)][0]
        source = self.source(parameters, "INPUT", context)
        crs = self.working_crs(parameters, context, feedback, source)
        phases = Phases(feedback, [1, 4, 1])
        feats = bridge.read_features(source, crs, context, feedback, "INPUT", phases.callback(0))
        has_z = QgsWkbTypes.hasZ(source.wkbType())
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context,
                                          bridge.make_fields(FIELDS),
                                          QgsWkbTypes.PolygonZ if has_z else QgsWkbTypes.Polygon,
                                          crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        progress = phases.callback(1)
        # All parts' vertices and triangles, written at the end in one pass.
        xys, zs, tris, fids, parts, offset = [], [], [], [], [], 0
        every_part = list(polygon_parts(feats, feedback))
        pieces = (_delaunay_pieces(geotri, every_part, progress, self.log) if method == "delaunay"
                  else _classic_pieces(geotri, polygon, method, every_part, progress))
        for xy, z, tri, fid, part in pieces:
            xys.append(xy)
            zs.append(z)
            tris.append(tri + offset)
            fids.append(np.full(len(tri), fid, dtype=np.int64))
            parts.append(np.full(len(tri), part, dtype=np.int64))
            offset += len(xy)
        phases.done(1)
        xy = np.concatenate(xys) if xys else np.zeros((0, 2))
        tri = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
        total = len(tri)
        if total:
            area, angle = bridge.triangle_areas_and_angles(xy, tri)
            table = bridge.attribute_table(np.arange(total), np.concatenate(fids),
                                           np.concatenate(parts), area, angle)
            z = np.concatenate(zs) if has_z else None
            bridge.write_features(sink, bridge.triangle_records(xy, z, tri), table,
                                  feedback, phases.callback(2))
        phases.done(2)
        return {"OUTPUT": dest, "TRIANGLES": total}


def parts_without_overlap(geom, fid, feedback):
    """The polygon parts of ``geom``; those of their union (with a warning) when
    parts overlap, so that no area is triangulated twice."""
    import shapely
    parts = shapely.get_parts(geom)
    if len(parts) < 2 or not shapely.is_valid(parts).all():
        # Invalid parts passed "do not check": GEOS cannot union them, and
        # geotri judges each one (the even-odd rule, or a refusal).
        return parts
    total = float(shapely.area(parts).sum())
    union = shapely.union_all(parts)
    overlap = total - union.area
    if overlap <= 1e-9 * total:
        return parts
    feedback.pushWarning(f"INPUT fid {fid}: its parts overlap (by {overlap:g} CRS units²); "
                         "triangulated their union")
    return shapely.get_parts(union)


def vertex_z(poly):
    """z of the vertices of ``poly`` in geotri.polygon.vertices' order (NaN if none)."""
    import shapely
    rings = [poly.exterior, *poly.interiors]
    return np.concatenate([shapely.get_coordinates(r, include_z=True)[:-1, 2] for r in rings])


def polygon_parts(feats, feedback):
    """(polygon, fid, part number) of every feature's parts, overlapping ones unioned."""
    for geom, fid in zip(feats.geoms, feats.fids.tolist()):
        for part, poly in enumerate(parts_without_overlap(geom, fid, feedback)):
            yield poly, fid, part


def _classic_pieces(geotri, polygon, method, every_part, progress):
    """(vertices, z, triangles, fid, part) of every polygon part, one call each."""
    for i, (poly, fid, part) in enumerate(every_part):
        def within_part(fraction=0.0, message=None, i=i):
            progress((i + fraction) / max(len(every_part), 1))
        within_part()
        try:
            tri = polygon.triangulate(poly, method=method, progress=within_part)
        except KeyError:
            raise QgsProcessingException(
                f"method {method!r} is not available in this geotri yet") from None
        except geotri.GeotriError as exc:
            raise QgsProcessingException(f"INPUT feature {fid}: {exc}") from None
        yield (polygon.vertices(poly), vertex_z(poly),
               np.asarray(tri, dtype=np.int64).reshape(-1, 3), fid, part)


def _delaunay_pieces(geotri, every_part, progress, log):
    """As ``_classic_pieces``, by ``geotri.triangulate_each`` calls over batches
    of parts (one call per part cost more in Python than in the kernels; a
    batch is bounded so that cancel acts between batches).

    Validity was decided by the bridge under the run's invalid-feature
    setting; what passes "do not check" is geotri's to judge (even-odd rule).
    ``log`` (the run's :class:`bridge.RunLog`) names geotri's batch positions
    in warnings and errors by the parts' feature ids.
    """
    done, total = 0, max(len(every_part), 1)
    for batch in _batches(every_part):
        progress(done / total)
        polys = np.array([poly for poly, _, _ in batch], dtype=object)
        log.positions = [f"INPUT fid {fid}" for _, fid, _ in batch]
        try:
            result = geotri.triangulate_each(
                polys, progress=lambda f, m=None: progress((done + f * len(batch)) / total))
        except geotri.GeotriError as exc:
            raise QgsProcessingException(log.named(str(exc))) from None
        finally:
            log.positions = None
        for tri, (_, fid, part) in zip(result, batch):
            z = np.full(len(tri.points), np.nan) if tri.z is None else np.asarray(tri.z)
            yield tri.points, z, np.asarray(tri.triangles, dtype=np.int64), fid, part
        done += len(batch)


def _batches(every_part, vertices=20_000):
    """``every_part`` in runs of about ``vertices`` vertices (at least one part each)."""
    import shapely
    batch, size = [], 0
    for item in every_part:
        batch.append(item)
        size += int(shapely.get_num_coordinates(item[0]))
        if size >= vertices:
            yield batch
            batch, size = [], 0
    if batch:
        yield batch
