"""geotri:drape — features on a TIN's surface as 3-D geometries (Tin.drape)."""
import numpy as np
from qgis.core import QgsProcessing, QgsProcessingException, QgsProcessingParameterFeatureSink

from .. import bridge
from . import surface_common, tin_inputs
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases


class DrapeAlgorithm(GeotriAlgorithm):
    NAME = "drape"
    DISPLAY = "Drape features on a TIN"
    HELP = (
        "3-D geometries on the surface of a TIN (geotri.tin.Tin.drape): lines get a "
        "vertex wherever they cross a TIN edge, so they follow the surface exactly, and "
        "are cut where they leave the TIN; points get the surface z; polygons are "
        "clipped to the TIN and their rings draped. Features off the TIN are left out "
        "(the log says how many).\n\n" + tin_inputs.HELP + surface_common.FEATURES_HELP
        + WORKING_CRS_HELP +
        "<b>OUTPUT</b>: the draped features (MultiPointZ, MultiLineStringZ or "
        "MultiPolygonZ) with src_fid, the id of the feature each comes from.")

    def initAlgorithm(self, config=None):
        surface_common.add_parameters(self)
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "Draped", QgsProcessing.TypeVectorAnyGeometry))

    def compute(self, geotri, parameters, context, feedback):
        phases = Phases(feedback, [2, 5, 1, 2])
        tin, features, crs = surface_common.tin_and_features(self, parameters, context,
                                                             feedback, phases)
        kind = surface_common.family(features.geoms)
        draped = tin.drape(features.geoms, progress=phases.callback(2))
        phases.done(2)
        on = np.array([g is not None for g in draped], dtype=bool)
        if not on.any():
            raise QgsProcessingException("FEATURES: no feature lies on the TIN")
        if not on.all():
            feedback.pushWarning(f"FEATURES: {int((~on).sum())} feature(s) off the TIN "
                                 "left out")
        geoms, wkb_type = surface_common.as_multi(draped[on], kind, z=True)
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context,
                                          bridge.make_fields([("src_fid", "int")]), wkb_type,
                                          crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        bridge.write_features(sink, bridge.geometries_wkb(geoms),
                              bridge.attribute_table(features.fids[on]), feedback,
                              phases.callback(3))
        feedback.pushInfo(f"{int(on.sum())} feature(s) draped on a TIN of {len(tin)} "
                          "triangles")
        return {"OUTPUT": dest}
