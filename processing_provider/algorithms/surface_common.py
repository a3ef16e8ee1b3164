"""What geotri:drape and geotri:surfaceinformation share: the TIN, the features
layer read into its working CRS, and the sink type of its geometries."""
import numpy as np
from qgis.core import (QgsProcessing, QgsProcessingException,
                       QgsProcessingParameterFeatureSource, QgsWkbTypes)

from .. import bridge
from . import tin_inputs

FEATURES_HELP = (
    "<b>FEATURES</b>: points, lines or polygons (any CRS; read in WORKING_CRS).\n")

# Each family is written in its multi-part type, which every feature fits.
_MULTI = {"point": ("MultiPoint", QgsWkbTypes.MultiPoint, QgsWkbTypes.MultiPointZ),
          "line": ("MultiLineString", QgsWkbTypes.MultiLineString,
                   QgsWkbTypes.MultiLineStringZ),
          "polygon": ("MultiPolygon", QgsWkbTypes.MultiPolygon, QgsWkbTypes.MultiPolygonZ)}
_FAMILY = {"Point": "point", "MultiPoint": "point", "LineString": "line",
           "MultiLineString": "line", "Polygon": "polygon", "MultiPolygon": "polygon"}


def add_parameters(alg):
    tin_inputs.add_parameters(alg)
    alg.addParameter(QgsProcessingParameterFeatureSource(
        "FEATURES", "Features (points, lines or polygons)",
        [QgsProcessing.TypeVectorAnyGeometry]))


def tin_and_features(alg, parameters, context, feedback, phases):
    """``(tin, features, crs)``: the TIN built and FEATURES read in its working CRS."""
    from geotri.tin import build_tin

    source, crs, kwargs = tin_inputs.read(alg, bridge.require_geotri(), parameters, context,
                                          feedback, phases.callback(0))
    tin = build_tin(progress=phases.callback(1), **kwargs)
    phases.done(1)
    tin_inputs.report_conflicts(feedback, tin)
    layer = alg.source(parameters, "FEATURES", context)
    features = bridge.read_features(layer, crs, context, feedback, "FEATURES",
                                    assumed_crs=source.sourceCrs())
    if len(features) == 0:
        raise QgsProcessingException("FEATURES: no features with a geometry")
    return tin, features, crs


def family(geoms):
    """point, line or polygon: the one kind of geometry of a layer."""
    kinds = {_FAMILY.get(g.geom_type) for g in geoms if g is not None}
    if None in kinds or len(kinds) != 1:
        raise QgsProcessingException("FEATURES: give one layer of points, lines or polygons")
    return kinds.pop()


def as_multi(geoms, kind, z):
    """The geometries in their family's multi-part type, and that type's QGIS code."""
    import shapely

    name, flat, with_z = _MULTI[kind]
    maker = getattr(shapely, name)
    out = np.empty(len(geoms), dtype=object)
    out[:] = [g if g.geom_type == name else maker([g]) for g in geoms]
    return out, (with_z if z else flat)
