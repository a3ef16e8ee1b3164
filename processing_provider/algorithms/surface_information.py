"""geotri:surfaceinformation — z, lengths, slopes, areas and volumes of features
on a TIN (Tin.surface_info)."""
from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterFeatureSink,
                       QgsProcessingParameterNumber)

from .. import bridge
from . import surface_common, tin_inputs
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases

FIELDS = {"point": ("z",),
          "line": ("z_min", "z_max", "z_mean", "length_3d", "avg_slope"),
          "polygon": ("z_min", "z_max", "z_mean", "area_3d", "volume_above", "volume_below")}


class SurfaceInformationAlgorithm(GeotriAlgorithm):
    NAME = "surfaceinformation"
    DISPLAY = "Surface information"
    HELP = (
        "Surface measures of features on a TIN (geotri.tin.Tin.surface_info; ArcGIS's Add "
        "Surface Information), exact for the piecewise-linear surface.\n\n"
        + tin_inputs.HELP + surface_common.FEATURES_HELP +
        "<b>REFERENCE_Z</b>: the level of the polygons' volumes (default 0).\n"
        + WORKING_CRS_HELP +
        "<b>OUTPUT</b>: the features (in WORKING_CRS) with src_fid and, for points, z; for "
        "lines z_min, z_max, z_mean (along the line), length_3d and avg_slope (degrees, "
        "weighted by length); for polygons z_min, z_max, z_mean (over the area), area_3d, "
        "volume_above and volume_below (between the surface and REFERENCE_Z). Only the "
        "parts on the TIN count; NULL for a feature wholly off it.")

    def initAlgorithm(self, config=None):
        surface_common.add_parameters(self)
        self.addParameter(QgsProcessingParameterNumber(
            "REFERENCE_Z", "Reference z of the volumes", QgsProcessingParameterNumber.Double,
            defaultValue=0.0))
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "Surface information", QgsProcessing.TypeVectorAnyGeometry))

    def compute(self, geotri, parameters, context, feedback):
        phases = Phases(feedback, [2, 5, 1, 2])
        tin, features, crs = surface_common.tin_and_features(self, parameters, context,
                                                             feedback, phases)
        kind = surface_common.family(features.geoms)
        reference = self.parameterAsDouble(parameters, "REFERENCE_Z", context)
        info = tin.surface_info(features.geoms, reference_z=reference,
                                progress=phases.callback(2))
        phases.done(2)
        names = FIELDS[kind]
        geoms, wkb_type = surface_common.as_multi(features.geoms, kind, z=False)
        sink, dest = self.parameterAsSink(
            parameters, "OUTPUT", context,
            bridge.make_fields([("src_fid", "int")] + [(n, "double") for n in names]),
            wkb_type, crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        table = bridge.attribute_table(features.fids, *(getattr(info, n) for n in names))
        import shapely

        bridge.write_features(sink, bridge.geometries_wkb(shapely.force_2d(geoms)), table,
                              feedback, phases.callback(3))
        return {"OUTPUT": dest}
