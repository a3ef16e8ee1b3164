"""geotri:constraineddelaunay — polygons (holes honoured) and lines to CDT triangles."""
import numpy as np
from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingOutputNumber,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterMultipleLayers, QgsWkbTypes)

from .. import bridge
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases

FIELDS = [("tri_id", "int"), ("region_fid", "int"), ("area", "double"),
          ("min_angle", "double")]


class ConstrainedDelaunayAlgorithm(GeotriAlgorithm):
    NAME = "constraineddelaunay"
    DISPLAY = "Constrained Delaunay triangulation"
    HELP = (
        "Constrained Delaunay triangulation of polygons (geotri.triangulate): every "
        "polygon edge is kept, holes stay empty, the outside is removed. Lines from "
        "BREAKLINES are kept as edges too; where they cross each other or a polygon edge "
        "a shared vertex is made.\n\n"
        "<b>INPUT</b>: polygon layer (any CRS); overlapping polygons are allowed "
        "(a triangle belongs to the first).\n"
        "<b>BREAKLINES</b> (optional): line layers to keep as constraint edges.\n"
        "<b>MIN_ANGLE</b>, <b>MAX_AREA</b>, <b>MAX_STEINER</b> (optional): quality "
        "refinement (smallest triangle angle in degrees, largest triangle area in CRS "
        "units², most Steiner points added: 0 or more, only with MIN_ANGLE or MAX_AREA); "
        "empty means no refinement.\n"
        "A BREAKLINES layer without a CRS is taken to be in the INPUT's CRS.\n"
        + WORKING_CRS_HELP +
        "<b>OUTPUT</b>: triangles with tri_id, region_fid (feature id of the polygon the "
        "triangle lies in), area and min_angle (degrees).")

    def initAlgorithm(self, config=None):
        self.addParameter(QgsProcessingParameterFeatureSource(
            "INPUT", "Polygons", [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterMultipleLayers(
            "BREAKLINES", "Constraint lines (optional)", QgsProcessing.TypeVectorLine,
            optional=True))
        self.add_optional_number("MIN_ANGLE", "Minimum angle, degrees (optional refinement)")
        self.add_optional_number("MAX_AREA", "Maximum triangle area (optional refinement)")
        self.add_optional_number("MAX_STEINER", "Maximum number of Steiner points (optional)",
                                 integer=True)
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "Triangles", QgsProcessing.TypeVectorPolygon))
        self.addOutput(QgsProcessingOutputNumber("TRIANGLES", "Number of triangles"))
        self.addOutput(QgsProcessingOutputNumber("VERTICES", "Number of vertices"))

    def compute(self, geotri, parameters, context, feedback):
        source = self.source(parameters, "INPUT", context)
        refine = self.refinement(parameters, context)
        crs = self.working_crs(parameters, context, feedback, source)
        lines = self.sources(parameters, "BREAKLINES", context)
        phases = Phases(feedback, [2, 1, 6, 2])
        polygons = bridge.read_features(source, crs, context, feedback, "INPUT",
                                        phases.callback(0))
        if len(polygons) == 0:
            raise QgsProcessingException("INPUT: no polygon features with a geometry")
        line_sets = [bridge.read_features(src, crs, context, feedback, f"BREAKLINES '{name}'",
                                          assumed_crs=source.sourceCrs())
                     for name, src in lines]
        phases.done(1)
        geoms = np.concatenate([polygons.geoms] + [ls.geoms for ls in line_sets])
        # geotri names features by their place in this list; the log shows fids.
        self.log.positions = bridge.position_names([polygons] + line_sets)
        feedback.pushInfo(f"Triangulating {len(polygons)} polygon(s) and "
                          f"{sum(map(len, line_sets))} line(s) in {crs.authid()}"
                          + (f" with refinement {refine}" if refine else ""))
        tri = geotri.triangulate(list(geoms), progress=phases.callback(2), **refine)
        phases.done(2)
        if len(tri) == 0:
            raise QgsProcessingException("INPUT: no triangles (degenerate polygons)")
        wkb_type = QgsWkbTypes.Polygon if tri.z is None else QgsWkbTypes.PolygonZ
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context,
                                          bridge.make_fields(FIELDS), wkb_type, crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        t = tri.triangles
        # region indexes the geometry list, whose first entries are the polygons.
        region_fid = np.where((tri.region >= 0) & (tri.region < len(polygons)),
                              polygons.fids[np.clip(tri.region, 0, len(polygons) - 1)], -1)
        area, angle = bridge.triangle_areas_and_angles(tri.points, t)
        table = bridge.attribute_table(np.arange(len(t)), region_fid, area, angle)
        bridge.write_features(sink, bridge.triangle_records(tri.points, tri.z, t), table,
                              feedback, phases.callback(3))
        phases.done(3)
        feedback.pushInfo(f"{len(t)} triangles, {len(tri.points)} vertices")
        return {"OUTPUT": dest, "TRIANGLES": len(t), "VERTICES": len(tri.points)}
