"""geotri:delaunay — points to Delaunay triangles (geotri.delaunay)."""
import numpy as np
from qgis.core import (QgsProcessing, QgsProcessingException,
                       QgsProcessingOutputNumber,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterField, QgsWkbTypes)

from .. import bridge
from .base import CLOUD_HELP, WORKING_CRS_HELP, GeotriAlgorithm, Phases

FIELDS = [("tri_id", "int"), ("fid_a", "int"), ("fid_b", "int"), ("fid_c", "int"),
          ("area", "double"), ("min_angle", "double")]


class DelaunayAlgorithm(GeotriAlgorithm):
    NAME = "delaunay"
    DISPLAY = "Delaunay triangulation"
    HELP = (
        "Delaunay triangulation of the points of a layer, with exact predicates "
        "(geotri.delaunay). Multipoints contribute every part; exact duplicate points "
        "become one vertex.\n\n"
        "<b>INPUT</b>: point layer (any CRS), or the path of a LAS/LAZ file.\n"
        "<b>Z_FIELD</b> (optional): numeric field giving each point's z; otherwise the "
        "geometry's Z is used when it has one. With z the triangles are PolygonZ.\n"
        + CLOUD_HELP + WORKING_CRS_HELP +
        "Duplicate points with different z (a LAS file's returns) keep the first one's z "
        "(in file order); the log lists them.\n"
        "<b>OUTPUT</b>: triangles with tri_id, fid_a/fid_b/fid_c (source feature id of "
        "each corner), area (CRS units²) and min_angle (degrees).")

    def initAlgorithm(self, config=None):
        self.addParameter(QgsProcessingParameterFeatureSource(
            "INPUT", "Points", [QgsProcessing.TypeVectorPoint]))
        self.addParameter(QgsProcessingParameterField(
            "Z_FIELD", "Z field (optional)", parentLayerParameterName="INPUT",
            type=QgsProcessingParameterField.Numeric, optional=True))
        self.add_cloud_filters()
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "Triangles", QgsProcessing.TypeVectorPolygon))
        self.addOutput(QgsProcessingOutputNumber("TRIANGLES", "Number of triangles"))
        self.addOutput(QgsProcessingOutputNumber("VERTICES", "Number of vertices"))

    def compute(self, geotri, parameters, context, feedback):
        source = self.source(parameters, "INPUT", context)
        crs = self.working_crs(parameters, context, feedback, source)
        phases = Phases(feedback, [2, 5, 3])
        feats = bridge.read_features(source, crs, context, feedback, "INPUT",
                                     phases.callback(0))
        z_field = self.parameterAsString(parameters, "Z_FIELD", context)
        z_values = None
        if z_field:
            values = bridge.field_values(source, z_field, "INPUT")
            z_values = bridge.z_from_field(feats, values, z_field)
        xy, z, fid = bridge.points_of(feats, z_values)
        require_finite(xy, z, fid, source.sourceName())
        if len(xy) < 3:
            raise QgsProcessingException(f"INPUT: {len(xy)} point(s); a triangulation "
                                         "needs at least 3")
        feedback.pushInfo(f"Triangulating {len(xy)} points in {crs.authid()}")
        phases.done(0)
        # geotri's own warning of duplicate z names rows; report_duplicate_z names fids.
        self.log.reported = tuple(w for w in [getattr(geotri, "ZConflictWarning", None)] if w)
        tri = geotri.delaunay(xy if z is None else np.column_stack([xy, z]),
                              progress=phases.callback(1))
        phases.done(1)
        if len(tri) == 0:
            raise QgsProcessingException("INPUT: no triangles: the points are all "
                                         "collinear or fewer than 3 are distinct")
        report_duplicate_z(feedback, tri, z, fid)
        wkb_type = QgsWkbTypes.Polygon if tri.z is None else QgsWkbTypes.PolygonZ
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context,
                                          bridge.make_fields(FIELDS), wkb_type, crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        t = tri.triangles
        corner_fid = bridge.vertex_fids(fid, tri.source_index)[t]
        area, angle = bridge.triangle_areas_and_angles(tri.points, t)
        table = bridge.attribute_table(np.arange(len(t)), corner_fid[:, 0], corner_fid[:, 1],
                                       corner_fid[:, 2], area, angle)
        bridge.write_features(sink, bridge.triangle_records(tri.points, tri.z, t), table,
                              feedback, phases.callback(2))
        phases.done(2)
        feedback.pushInfo(f"{len(t)} triangles, {len(tri.points)} vertices")
        return {"OUTPUT": dest, "TRIANGLES": len(t), "VERTICES": len(tri.points)}


def require_finite(xy, z, fid, layer):
    """An error naming the layer and fids of points with a coordinate (or z, when
    the others have one) that is not finite; geotri would name only a row."""
    bad = ~np.isfinite(xy).all(axis=1)
    if z is not None:
        bad |= ~np.isfinite(z)
    if bad.any():
        raise QgsProcessingException(
            f"INPUT '{layer}': {int(bad.sum())} point(s) with a coordinate that is not finite"
            + ("" if z is None else " or without z") + f": fids {bridge._ids(np.unique(fid[bad]))}")


def report_duplicate_z(feedback, tri, z, fid, shown=3):
    """Warn of points at one place with different z (the vertex keeps the first
    one's z): how many places, and the first few with their z and fids."""
    if z is None or len(tri.vertex_of_input) == len(tri.points):
        return
    vertex = tri.vertex_of_input
    low = np.full(len(tri.points), np.inf)
    high = np.full(len(tri.points), -np.inf)
    np.minimum.at(low, vertex, z)
    np.maximum.at(high, vertex, z)
    places = np.flatnonzero(high > low)
    if len(places) == 0:
        return
    first = []
    for v in places[:shown]:
        rows = np.flatnonzero(vertex == v)
        x, y = tri.points[v]
        first.append(f"({x:.3f}, {y:.3f}): z {', '.join(f'{h:g}' for h in z[rows])} from "
                     f"fids {', '.join(str(int(f)) for f in fid[rows])} -> {tri.z[v]:g}")
    more = f" (and {len(places) - shown} more)" if len(places) > shown else ""
    feedback.pushWarning(f"INPUT: {len(places)} place(s) with duplicate points of different z; "
                         f"each keeps the first point's z; first: {'; '.join(first)}{more}")
