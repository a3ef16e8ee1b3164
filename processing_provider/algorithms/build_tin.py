"""geotri:buildtin — points + breaklines to a TIN and its products (geotri.tin.build_tin)."""
import math

import numpy as np
from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingOutputNumber,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterFileDestination,
                       QgsProcessingParameterRasterDestination, QgsWkbTypes)

from .. import bridge
from . import tin_inputs
from .base import WORKING_CRS_HELP, GeotriAlgorithm, Phases

TRIANGLE_FIELDS = [("tri_id", "int"), ("fid_a", "int"), ("fid_b", "int"), ("fid_c", "int"),
                   ("area", "double"), ("slope", "double"), ("aspect", "double"),
                   ("min_angle", "double")]
EDGE_FIELDS = [("edge_id", "int"), ("kind", "string"), ("layer", "string"), ("src_fid", "int")]
NODE_FIELDS = [("node_id", "int"), ("kind", "string"), ("layer", "string"), ("src_fid", "int"),
               ("z", "double")]
CONTOUR_FIELDS = [("contour_id", "int"), ("level", "double")]


class BuildTinAlgorithm(GeotriAlgorithm):
    NAME = "buildtin"
    DISPLAY = "Build TIN"
    HELP = (
        "A triangulated irregular network from elevation points and breaklines "
        "(geotri.tin.build_tin): breaklines are kept as edges (crossings get a shared "
        "vertex), the boundary's outside and the holes are removed.\n\n" + tin_inputs.HELP +
        tin_inputs.POLYGON_HELP +
        "<b>MIN_ANGLE</b>, <b>MAX_AREA</b>, <b>MAX_STEINER</b> (optional): quality "
        "refinement; empty means none (MAX_STEINER, 0 or more, only bounds the refinement "
        "MIN_ANGLE or MAX_AREA asks for).\n"
        + WORKING_CRS_HELP +
        "<b>OUTPUT</b>: PolygonZ triangles with tri_id, fid_a/fid_b/fid_c (source feature "
        "id of each corner, -1 for made vertices), area, slope and aspect (degrees), "
        "min_angle, and with TAG the tag field (NULL outside the tag polygons).\n"
        "<b>EDGES</b> (optional): LineStringZ edges with kind (breakline, soft breakline, "
        "boundary or empty), layer and src_fid of the line they follow.\n"
        "<b>NODES</b> (optional): PointZ vertices with kind, layer, src_fid and z.\n"
        "<b>MESH</b> (optional): a .2dm mesh file (it stores no CRS: set it on the mesh "
        "layer to WORKING_CRS).\n"
        "<b>RASTER</b> (optional): the TIN's elevation as GeoTIFF (.tif) or Arc/Info ASCII "
        "grid (.asc), cell size "
        "<b>CELL_SIZE</b> (default: the mean point spacing).\n"
        "<b>CONTOURS</b> (optional): LineStringZ contour lines every "
        "<b>CONTOUR_INTERVAL</b> (default: a round tenth of the z range).")

    def initAlgorithm(self, config=None):
        tin_inputs.add_parameters(self)
        tin_inputs.add_polygon_edits(self)
        self.add_optional_number("MIN_ANGLE", "Minimum angle, degrees (optional refinement)")
        self.add_optional_number("MAX_AREA", "Maximum triangle area (optional refinement)")
        self.add_optional_number("MAX_STEINER", "Maximum number of Steiner points (optional)",
                                 integer=True)
        self.add_working_crs()
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", "TIN triangles", QgsProcessing.TypeVectorPolygon))
        for name, text, kind in (("EDGES", "TIN edges", QgsProcessing.TypeVectorLine),
                                 ("NODES", "TIN nodes", QgsProcessing.TypeVectorPoint)):
            self.addParameter(QgsProcessingParameterFeatureSink(
                name, text, kind, optional=True, createByDefault=False))
        self.addParameter(QgsProcessingParameterFileDestination(
            "MESH", "2DM mesh", "2DM mesh (*.2dm)", optional=True, createByDefault=False))
        self.addParameter(QgsProcessingParameterRasterDestination(
            "RASTER", "Elevation raster", optional=True, createByDefault=False))
        self.add_optional_number("CELL_SIZE", "Raster cell size (optional)")
        self.addParameter(QgsProcessingParameterFeatureSink(
            "CONTOURS", "Contours", QgsProcessing.TypeVectorLine, optional=True,
            createByDefault=False))
        self.add_optional_number("CONTOUR_INTERVAL", "Contour interval (optional)")
        for name, text in (("TRIANGLES", "Number of triangles"), ("VERTICES", "Number of vertices"),
                           ("CROSSINGS", "Breakline crossings with different z")):
            self.addOutput(QgsProcessingOutputNumber(name, text))

    def compute(self, geotri, parameters, context, feedback):
        from geotri import tin as tinmod

        refine = self.refinement(parameters, context)
        # Every option is checked before the (long) build.
        cell = self.optional_number(parameters, "CELL_SIZE", context)
        interval = self.optional_number(parameters, "CONTOUR_INTERVAL", context)
        raster = self.raster_output(parameters, "RASTER", context)
        # Writing EDGES and NODES to a GeoPackage takes about as long as OUTPUT.
        phases = Phases(feedback, [2, 6, 2, 2, 1, 2, 2])
        source, crs, kwargs = tin_inputs.read(self, geotri, parameters, context, feedback,
                                              phases.callback(0))
        kwargs.update(tin_inputs.read_polygon_edits(self, parameters, context, feedback, crs,
                                                    source.sourceCrs()))
        phases.done(0)
        tin = tinmod.build_tin(progress=phases.callback(1), **kwargs, **refine)
        phases.done(1)
        tin_inputs.report_conflicts(feedback, tin)
        t = tin.triangles
        results = {"TRIANGLES": len(t), "VERTICES": len(tin.points),
                   "CROSSINGS": len(tin.crossings)}
        results["OUTPUT"] = self.write_triangles(parameters, context, feedback, crs, tin,
                                                 phases.callback(2))
        phases.done(2)
        results.update(self.write_edges_nodes(parameters, context, feedback, crs, tin,
                                              phases.callback(3)))
        phases.done(3)
        mesh = self.parameterAsFileOutput(parameters, "MESH", context)
        if mesh:
            from geotri.io.mesh import write_2dm      # no GDAL binding, no pyproj

            results["MESH"] = write_2dm(mesh, tin, overwrite=True, progress=phases.callback(4))
        phases.done(4)
        if raster:
            cell = cell or default_cell_size(tin)
            feedback.pushInfo(f"Raster cell size {cell:g}")
            results["RASTER"] = bridge.write_geotiff(
                raster, tin.to_raster(cell, progress=phases.callback(5)), crs, "RASTER")
        phases.done(5)
        contours = self.write_contours(parameters, context, feedback, crs, tin, interval,
                                       phases.callback(6))
        if contours:
            results["CONTOURS"] = contours
        phases.done(6)
        feedback.pushInfo(f"TIN: {len(t)} triangles, {len(tin.points)} vertices")
        return results

    def write_triangles(self, parameters, context, feedback, crs, tin, progress):
        fields, tags = TRIANGLE_FIELDS, ()
        if tin.tags is not None:
            kind = {"i": "int", "f": "double"}.get(tin.tags.dtype.kind, "string")
            fields = fields + [("tag", kind)]
            tags = (np.where(tin.tags.mask, None, tin.tags.data.astype(object)),)
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context,
                                          bridge.make_fields(fields),
                                          QgsWkbTypes.PolygonZ, crs)
        if sink is None:
            raise QgsProcessingException(self.invalidSinkError(parameters, "OUTPUT"))
        t = tin.triangles
        corner = tin.vertex_fid[t]
        area, angle = bridge.triangle_areas_and_angles(tin.points, t)
        table = bridge.attribute_table(np.arange(len(t)), corner[:, 0], corner[:, 1],
                                       corner[:, 2], area, tin.slope, tin.aspect, angle, *tags)
        bridge.write_features(sink, bridge.triangle_records(tin.points, tin.z, t), table,
                              feedback, progress)
        return dest

    def write_edges_nodes(self, parameters, context, feedback, crs, tin, progress):
        """EDGES and NODES, each made only when its sink was asked for.

        ``progress`` goes from 0 to 0.75 over the edges (three for every two
        triangles) and on to 1 over the nodes.
        """
        from geotri.tin import KIND_NAMES
        out = {}
        # Index -1 (no kind, no layer) picks the trailing "".
        kinds = np.array(list(KIND_NAMES) + [""], dtype=object)
        layers = np.array(list(tin.layers) + [""], dtype=object)

        sink, dest = self.parameterAsSink(parameters, "EDGES", context,
                                          bridge.make_fields(EDGE_FIELDS),
                                          QgsWkbTypes.LineStringZ, crs)
        if sink is not None:
            tri = tin.triangles.ravel()
            # Each edge once: the half-edge whose twin has a smaller index, or none.
            e = np.flatnonzero(tin.halfedges < np.arange(tin.halfedges.size))
            ends = np.stack([tri[e], tri[e - e % 3 + (e + 1) % 3]], axis=1)
            table = bridge.attribute_table(np.arange(len(e)), kinds[tin.edge_kind[e]],
                                           layers[tin.edge_layer[e]], tin.edge_fid[e])
            bridge.write_features(sink, bridge.segment_records(tin.points, tin.z, ends),
                                  table, feedback, lambda f: progress(0.75 * f))
            out["EDGES"] = dest
        sink, dest = self.parameterAsSink(parameters, "NODES", context,
                                          bridge.make_fields(NODE_FIELDS),
                                          QgsWkbTypes.PointZ, crs)
        if sink is not None:
            n = len(tin.points)
            table = bridge.attribute_table(np.arange(n), kinds[tin.vertex_kind],
                                           layers[tin.vertex_layer], tin.vertex_fid, tin.z)
            bridge.write_features(sink, bridge.point_records(tin.points, tin.z), table,
                                  feedback, lambda f: progress(0.75 + 0.25 * f))
            out["NODES"] = dest
        return out

    def write_contours(self, parameters, context, feedback, crs, tin, interval, progress):
        sink, dest = self.parameterAsSink(parameters, "CONTOURS", context,
                                          bridge.make_fields(CONTOUR_FIELDS),
                                          QgsWkbTypes.LineStringZ, crs)
        if sink is None:
            return None
        interval = interval or default_interval(tin.z)
        feedback.pushInfo(f"Contour interval {interval:g}")
        c = tin.contours(interval=interval, progress=progress)
        table = bridge.attribute_table(np.arange(len(c.lines)), np.asarray(c.levels, float))
        bridge.write_features(sink, bridge.geometries_wkb(c.lines), table, feedback)
        return dest


def default_cell_size(tin):
    """The mean point spacing: the side of a square of the TIN's area per vertex."""
    return float(math.sqrt(abs(tin.areas.sum()) / max(len(tin.points), 1)))


def default_interval(z):
    """A round number (1, 2 or 5 times a power of ten) near a tenth of the z range."""
    span = float(np.nanmax(z) - np.nanmin(z))
    if not span > 0:
        return 1.0
    step = 10 ** math.floor(math.log10(span / 10))
    return next(m * step for m in (1, 2, 5, 10) if m * step >= span / 10 / 1.5)
