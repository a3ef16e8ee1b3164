"""geotri:tininterpolation — points + breaklines to an elevation raster (Tin.to_raster)."""
import numpy as np
from qgis.core import (QgsProcessingException, QgsProcessingParameterEnum,
                       QgsProcessingParameterExtent, QgsProcessingParameterNumber,
                       QgsProcessingParameterRasterDestination)

from .. import bridge
from . import tin_inputs
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases

# Fixed order: scripts pass the index (METHOD=1).
METHODS = [("linear", "Linear"), ("natural", "Natural neighbour (Sibson)"),
           ("cubic", "Cubic (Clough-Tocher)")]


class TinInterpolationAlgorithm(GeotriAlgorithm):
    NAME = "tininterpolation"
    DISPLAY = "TIN interpolation"
    HELP = (
        "Interpolation of elevation points and breaklines on a TIN "
        "(geotri.tin.build_tin, then Tin.to_raster): each cell centre gets the TIN's z "
        "there by METHOD; cells outside the TIN are nodata.\n\n" + tin_inputs.HELP +
        "<b>CELL_SIZE</b>: cell width and height in WORKING_CRS units.\n"
        "<b>METHOD</b>: 0 linear (the plane of the triangle the centre lies in), "
        "1 natural neighbour (Sibson's, from the Delaunay neighbours), 2 cubic "
        "(Clough-Tocher patches, smooth across edges, with vertex gradients fitted from "
        "the neighbours; may overshoot the data's z range). Every method passes through "
        "the vertices, keeps the hard breaklines' z along them and takes nothing from "
        "across them.\n"
        "<b>EXTENT</b> (optional): the raster's extent; default the TIN's extent grown "
        "to whole cells.\n"
        + WORKING_CRS_HELP +
        "<b>OUTPUT</b>: the raster (float32, nodata -9999), GeoTIFF (.tif) or Arc/Info "
        "ASCII grid (.asc) as its extension says.")

    def initAlgorithm(self, config=None):
        tin_inputs.add_parameters(self)
        self.addParameter(QgsProcessingParameterNumber(
            "CELL_SIZE", "Cell size", QgsProcessingParameterNumber.Double, minValue=0.0))
        self.addParameter(QgsProcessingParameterEnum(
            "METHOD", "Method", [label for _, label in METHODS], defaultValue=0))
        self.addParameter(QgsProcessingParameterExtent("EXTENT", "Extent (optional)",
                                                       optional=True))
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterRasterDestination("OUTPUT", "Interpolated"))

    def compute(self, geotri, parameters, context, feedback):
        from geotri.tin import build_tin

        cell = self.optional_number(parameters, "CELL_SIZE", context)
        if cell is None:
            raise QgsProcessingException("CELL_SIZE must be a number > 0, got nothing")
        path = self.raster_output(parameters, "OUTPUT", context)
        phases = Phases(feedback, [2, 5, 3])
        _, crs, kwargs = tin_inputs.read(self, geotri, parameters, context, feedback,
                                         phases.callback(0))
        bounds = None
        if parameters.get("EXTENT") not in (None, ""):
            extent = self.parameterAsExtent(parameters, "EXTENT", context, crs)
            bounds = (extent.xMinimum(), extent.yMinimum(), extent.xMaximum(),
                      extent.yMaximum())
        tin = build_tin(progress=phases.callback(1), **kwargs)
        phases.done(1)
        tin_inputs.report_conflicts(feedback, tin)
        method = METHODS[self.parameterAsEnum(parameters, "METHOD", context)][0]
        raster = tin.to_raster(cell, bounds, method=method, progress=phases.callback(2))
        rows, cols = raster.values.shape
        feedback.pushInfo(f"TIN of {len(tin)} triangles; raster {cols} x {rows} cells, {method}")
        if not np.isfinite(raster.values).any():
            lo, hi = tin.points.min(axis=0), tin.points.max(axis=0)
            feedback.pushWarning(
                f"EXTENT {bounds} does not overlap the TIN (x {lo[0]:g} .. {hi[0]:g}, "
                f"y {lo[1]:g} .. {hi[1]:g} in {crs.authid()}): every cell is nodata")
        bridge.write_geotiff(path, raster, crs)
        phases.done(2)
        return {"OUTPUT": path}
