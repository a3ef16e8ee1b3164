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
        "<b>INPUT</b>: polygon layer (any CRS); rings must be simple and disjoint.\n"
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
        import shapely
        polygon = bridge.optional_module("polygon")
        if polygon is None:
            raise QgsProcessingException("this geotri has no geotri.polygon module yet")
        method = METHODS[self.parameterAsEnum(parameters, "METHOD", context)][0]
        source = self.source(parameters, "INPUT", context)
        crs = self.working_crs(parameters, context, feedback, source)
        phases = Phases(feedback, [1, 4, 1])
        feats = bridge.read_features(source, crs, context, feedback, "INPUT", phases.callback(0))
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context,
                                          bridge.make_fields(FIELDS), QgsWkbTypes.Polygon, crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        progress = phases.callback(1)
        # All parts' vertices and triangles, written at the end in one pass.
        xys, tris, fids, parts, offset = [], [], [], [], 0
        for i, (geom, fid) in enumerate(zip(feats.geoms, feats.fids.tolist())):
            def within_feature(fraction=0.0, message=None, i=i):
                progress((i + fraction) / max(len(feats), 1))
            within_feature()
            for part, poly in enumerate(shapely.get_parts(geom)):
                try:
                    tri = polygon.triangulate(poly, method=method, progress=within_feature)
                except KeyError:
                    raise QgsProcessingException(
                        f"method {method!r} is not available in this geotri yet") from None
                except geotri.GeotriError as exc:
                    raise QgsProcessingException(f"INPUT feature {fid}: {exc}") from None
                xy = polygon.vertices(poly)
                xys.append(xy)
                tris.append(np.asarray(tri, dtype=np.int64).reshape(-1, 3) + offset)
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
            bridge.write_features(sink, bridge.triangle_records(xy, None, tri), table,
                                  feedback, phases.callback(2))
        phases.done(2)
        return {"OUTPUT": dest, "TRIANGLES": total}
