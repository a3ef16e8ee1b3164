"""geotri:cutfill — cut and fill between two surfaces (geotri.tin.cut_fill)."""
from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingOutputNumber,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterField, QgsProcessingParameterMultipleLayers,
                       QgsProcessingParameterNumber, QgsProcessingParameterRasterDestination,
                       QgsWkbTypes)

from .. import bridge
from . import tin_inputs
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases

NUMBERS = (("CUT", "Cut volume", "cut"), ("FILL", "Fill volume", "fill"),
           ("CUT_AREA", "Cut area", "cut_area"), ("FILL_AREA", "Fill area", "fill_area"),
           ("UNCHANGED_AREA", "Unchanged area", "unchanged_area"))


class CutFillAlgorithm(GeotriAlgorithm):
    NAME = "cutfill"
    DISPLAY = "Cut and fill"
    HELP = (
        "Cut and fill between two surfaces, each the TIN of a layer of elevation points "
        "(geotri.tin.cut_fill). The two TINs are overlaid (a constrained triangulation of "
        "both edge sets) and their linear difference integrated on each piece: the "
        "volumes and areas are exact for the two surfaces, not counted by raster cell. "
        "Only ground on both TINs (and inside POLYGON) counts.\n\n"
        "<b>BEFORE</b>, <b>AFTER</b>: elevation points (any CRS) of the surface before "
        "and after, z from <b>BEFORE_Z_FIELD</b> / <b>AFTER_Z_FIELD</b> or the PointZ "
        "geometries; <b>BEFORE_BREAKLINES</b> / <b>AFTER_BREAKLINES</b> (optional): hard "
        "breaklines of each surface (a design's feature lines), as in geotri:buildtin.\n"
        "<b>POLYGON</b> (optional): count only inside these polygons.\n"
        "<b>Z_TOLERANCE</b>: ground changed by at most this counts as unchanged (default "
        "0: only where the surfaces agree exactly); the volumes do not depend on it.\n"
        + WORKING_CRS_HELP.replace("the input layer's CRS", "BEFORE's CRS") +
        "<b>OUTPUT</b>: MultiPolygons of the cut (AFTER below BEFORE), fill (above) and "
        "unchanged ground, with kind, area and volume.\n"
        "<b>DIFFERENCE</b> (optional): AFTER - BEFORE as GeoTIFF (.tif) or Arc/Info ASCII "
        "grid (.asc), cell size <b>CELL_SIZE</b> (needed with it).\n"
        "Results CUT, FILL, CUT_AREA, FILL_AREA and UNCHANGED_AREA are the totals (CRS "
        "units).")

    def initAlgorithm(self, config=None):
        for name, when in (("BEFORE", "before"), ("AFTER", "after")):
            self.addParameter(QgsProcessingParameterFeatureSource(
                name, f"Elevation points {when}", [QgsProcessing.TypeVectorPoint]))
            self.addParameter(QgsProcessingParameterField(
                f"{name}_Z_FIELD", f"Z field {when} (optional; default the geometry's Z)",
                parentLayerParameterName=name, type=QgsProcessingParameterField.Numeric,
                optional=True))
            self.addParameter(QgsProcessingParameterMultipleLayers(
                f"{name}_BREAKLINES", f"Hard breaklines {when} (optional)",
                QgsProcessing.TypeVectorLine, optional=True))
        self.addParameter(QgsProcessingParameterFeatureSource(
            "POLYGON", "Area (optional)", [QgsProcessing.TypeVectorPolygon], optional=True))
        self.addParameter(QgsProcessingParameterNumber(
            "Z_TOLERANCE", "Unchanged within", QgsProcessingParameterNumber.Double,
            defaultValue=0.0, minValue=0.0))
        self.add_optional_number("CELL_SIZE", "Cell size of the difference raster")
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "Cut and fill", QgsProcessing.TypeVectorPolygon))
        self.addParameter(QgsProcessingParameterRasterDestination(
            "DIFFERENCE", "Difference (after - before)", optional=True,
            createByDefault=False))
        for name, text, _ in NUMBERS:
            self.addOutput(QgsProcessingOutputNumber(name, text))

    def compute(self, geotri, parameters, context, feedback):
        import shapely

        from geotri.tin import build_tin, cut_fill

        raster = self.raster_output(parameters, "DIFFERENCE", context)
        cell = self.optional_number(parameters, "CELL_SIZE", context)
        if raster and cell is None:
            raise QgsProcessingException("DIFFERENCE needs a CELL_SIZE > 0")
        phases = Phases(feedback, [1, 3, 3, 2, 1])
        before_source = self.source(parameters, "BEFORE", context)
        crs = self.working_crs(parameters, context, feedback, before_source)
        tins = []
        for name in ("BEFORE", "AFTER"):
            points = tin_inputs.point_layer(self, parameters, context, feedback, crs, name,
                                            f"{name}_Z_FIELD", phases.callback(0))
            lines = tin_inputs.line_layers(self, parameters, context, feedback, crs,
                                           f"{name}_BREAKLINES", before_source.sourceCrs())
            tins.append(build_tin(points, breaklines=lines, progress=phases.callback(1)))
            tin_inputs.report_conflicts(feedback, tins[-1])
        phases.done(1)
        polygon = None
        area = self.source(parameters, "POLYGON", context, required=False)
        if area is not None:
            polygons = bridge.read_features(area, crs, context, feedback, "POLYGON",
                                            assumed_crs=before_source.sourceCrs())
            if len(polygons) == 0:
                raise QgsProcessingException("POLYGON: no polygon features with a geometry")
            polygon = shapely.union_all(polygons.geoms)
        tolerance = self.parameterAsDouble(parameters, "Z_TOLERANCE", context)
        result = cut_fill(tins[0], tins[1], polygon, z_tolerance=tolerance,
                          progress=phases.callback(2))
        phases.done(2)
        results = {"OUTPUT": self.write_polygons(parameters, context, feedback, crs, result,
                                                 phases.callback(3))}
        phases.done(3)
        if raster:
            results["DIFFERENCE"] = bridge.write_geotiff(
                raster, result.raster_plan(cell).to_raster(progress=phases.callback(4)), crs,
                "DIFFERENCE")
        phases.done(4)
        for name, _, attribute in NUMBERS:
            results[name] = float(getattr(result, attribute))
        feedback.pushInfo(f"cut {result.cut:.6g}, fill {result.fill:.6g} (volume); cut "
                          f"{result.cut_area:.6g}, fill {result.fill_area:.6g}, unchanged "
                          f"{result.unchanged_area:.6g} (area)")
        return results

    def write_polygons(self, parameters, context, feedback, crs, result, progress):
        import shapely

        sink, dest = self.parameterAsSink(
            parameters, "OUTPUT", context,
            bridge.make_fields([("kind", "string"), ("area", "double"), ("volume", "double")]),
            QgsWkbTypes.MultiPolygon, crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        rows = [(kind, shapely.MultiPolygon(list(shapely.get_parts(g))), a, v)
                for kind, g, a, v in result.polygons() if a > 0]
        wkb = [bytes(shapely.to_wkb(r[1], output_dimension=2, byte_order=1)) for r in rows]
        table = bridge.attribute_table([r[0] for r in rows], [r[2] for r in rows],
                                       [r[3] for r in rows])
        bridge.write_features(sink, wkb, table, feedback, progress)
        return dest
