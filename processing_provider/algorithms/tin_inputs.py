"""Reading the inputs buildtin and tininterpolation share into geotri.tin.Layer objects."""
from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterEnum,
                       QgsProcessingParameterFeatureSource, QgsProcessingParameterField,
                       QgsProcessingParameterMultipleLayers)

from .. import bridge
from .base import CLOUD_HELP

CROSSING_RULES = ["min", "max", "mean", "first", "last", "error"]

HELP = (
    "<b>INPUT</b>: elevation points (any CRS); z from Z_FIELD or the geometry's Z; or "
    "the path of a LAS/LAZ file.\n"
    "<b>Z_FIELD</b> (optional): numeric field with each point's elevation.\n" + CLOUD_HELP +
    "<b>BREAKLINES</b> (optional): hard breakline layers (LineStringZ: rivers, roads, "
    "contours); their z is kept along them; a feature without Z acts as a soft one.\n"
    "<b>SOFT_BREAKLINES</b> (optional): lines kept as edges whose z comes from the "
    "surface of the points and hard breaklines.\n"
    "<b>BOUNDARY</b> (optional): polygons; the TIN covers only their inside.\n"
    "<b>HOLES</b> (optional): polygon layers removed from the TIN (lakes).\n"
    "<b>CROSSING_Z</b>: z where a hard breakline meets another z: a crossing or "
    "overlapping line, a point on it (min, max, mean, first, last, or error: fail when "
    "they differ).\n"
    "<b>MERGE_Z</b>: z where points alone coincide (duplicates); the same choices, "
    "default mean.\n"
    "Every such place with different z is reported in the log (the count and the first "
    "few places).\n"
    "A BREAKLINES, SOFT_BREAKLINES, BOUNDARY or HOLES layer without a CRS is taken to be "
    "in the INPUT's CRS (with a warning).\n")


def add_parameters(alg, crossing=True):
    alg.addParameter(QgsProcessingParameterFeatureSource(
        "INPUT", "Elevation points", [QgsProcessing.TypeVectorPoint]))
    alg.addParameter(QgsProcessingParameterField(
        "Z_FIELD", "Z field (optional; default the geometry's Z)", parentLayerParameterName="INPUT",
        type=QgsProcessingParameterField.Numeric, optional=True))
    alg.add_cloud_filters()
    alg.addParameter(QgsProcessingParameterMultipleLayers(
        "BREAKLINES", "Hard breaklines (optional)", QgsProcessing.TypeVectorLine, optional=True))
    alg.addParameter(QgsProcessingParameterMultipleLayers(
        "SOFT_BREAKLINES", "Soft breaklines (optional)", QgsProcessing.TypeVectorLine,
        optional=True))
    alg.addParameter(QgsProcessingParameterFeatureSource(
        "BOUNDARY", "Boundary polygons (optional)", [QgsProcessing.TypeVectorPolygon],
        optional=True))
    alg.addParameter(QgsProcessingParameterMultipleLayers(
        "HOLES", "Hole polygons (optional)", QgsProcessing.TypeVectorPolygon, optional=True))
    if crossing:
        alg.addParameter(QgsProcessingParameterEnum(
            "CROSSING_Z", "Z where a hard breakline meets another z", CROSSING_RULES,
            defaultValue=0))
    alg.addParameter(QgsProcessingParameterEnum(
        "MERGE_Z", "Z where points alone coincide", CROSSING_RULES,
        defaultValue=CROSSING_RULES.index("mean"), optional=True))


def read(alg, geotri, parameters, context, feedback, progress):
    """``(source, crs, keywords for geotri.tin.build_tin)`` from the parameters."""
    from geotri.tin import Layer

    source = alg.source(parameters, "INPUT", context)
    crs = alg.working_crs(parameters, context, feedback, source)
    points = point_layer(alg, parameters, context, feedback, crs, "INPUT", "Z_FIELD", progress)
    assumed = source.sourceCrs()

    def layers(name):
        return line_layers(alg, parameters, context, feedback, crs, name, assumed)

    kwargs = {"breaklines": layers("BREAKLINES"), "soft_breaklines": layers("SOFT_BREAKLINES"),
              "holes": layers("HOLES")}
    boundary = alg.source(parameters, "BOUNDARY", context, required=False)
    if boundary is not None:
        b = bridge.read_features(boundary, crs, context, feedback, "BOUNDARY",
                                 assumed_crs=assumed)
        if len(b) == 0:
            raise QgsProcessingException("BOUNDARY: no polygon features with a geometry")
        kwargs["boundary"] = Layer(b.geoms, b.fids, "BOUNDARY")
    for name in ("CROSSING_Z", "MERGE_Z"):
        if alg.parameterDefinition(name) is not None:
            kwargs[name.lower()] = CROSSING_RULES[alg.parameterAsEnum(parameters, name,
                                                                      context)]
    kwargs["points"] = points
    return source, crs, kwargs


def point_layer(alg, parameters, context, feedback, crs, name, z_field_name, progress=None):
    """The elevation points of parameter `name` as a Layer, z from the field
    named by parameter `z_field_name` or from the geometries."""
    from geotri.tin import Layer

    source = alg.source(parameters, name, context)
    points = bridge.read_features(source, crs, context, feedback, name, progress)
    if len(points) == 0:
        raise QgsProcessingException(f"{name}: no point features with a geometry")
    z = None
    z_field = alg.parameterAsString(parameters, z_field_name, context)
    if z_field:
        z = bridge.z_from_field(points, bridge.field_values(source, z_field, name), z_field)
    elif bridge.points_of(points)[1] is None:
        raise QgsProcessingException(f"{name}: the points have no Z; choose a {z_field_name} "
                                     "or use PointZ geometries")
    return Layer(points.geoms, points.fids, source.sourceName() or name, z=z)


def line_layers(alg, parameters, context, feedback, crs, name, assumed):
    """The layers of the multiple-layer parameter `name` as Layers (empty ones left out)."""
    from geotri.tin import Layer

    return [Layer(f.geoms, f.fids, f.name)
            for f in (bridge.read_features(src, crs, context, feedback, f"{name} '{title}'",
                                           assumed_crs=assumed)
                      for title, src in alg.sources(parameters, name, context))
            if len(f)]


EDGE_RULES = ["hard", "soft"]
TAG_EDGE_RULES = ["soft", "hard", "none"]

POLYGON_HELP = (
    "<b>REPLACE</b> (optional): polygons made flat at their z (lakes, building pads), z "
    "from <b>REPLACE_Z_FIELD</b> or, left empty, from PolygonZ vertices at one z; the "
    "points inside are dropped, hard breaklines are cut at the ring, which becomes a "
    "breakline at the z; the later polygon wins where they overlap.  "
    "<b>REPLACE_EDGES</b>: the rings' edges hard (cubic interpolation is only C0 across "
    "them) or soft.\n"
    "<b>TAG</b> (optional): polygons whose <b>TAG_FIELD</b> value the triangles inside "
    "them take (the triangles' tag field, NULL outside; the later polygon wins where they "
    "overlap).  <b>TAG_EDGES</b>: the rings inserted as soft edges (every triangle in one "
    "polygon, the surface unchanged), as hard edges, or not at all (tagged by the "
    "triangle's centroid).\n")


def add_polygon_edits(alg):
    """REPLACE, REPLACE_Z_FIELD, REPLACE_EDGES, TAG, TAG_FIELD and TAG_EDGES."""
    alg.addParameter(QgsProcessingParameterFeatureSource(
        "REPLACE", "Replace polygons (optional; flat at their z)",
        [QgsProcessing.TypeVectorPolygon], optional=True))
    alg.addParameter(QgsProcessingParameterField(
        "REPLACE_Z_FIELD", "Replace z field (optional; default the polygons' Z)",
        parentLayerParameterName="REPLACE", type=QgsProcessingParameterField.Numeric,
        optional=True))
    alg.addParameter(QgsProcessingParameterEnum(
        "REPLACE_EDGES", "Replace ring edges", EDGE_RULES, defaultValue=0, optional=True))
    alg.addParameter(QgsProcessingParameterFeatureSource(
        "TAG", "Tag polygons (optional)", [QgsProcessing.TypeVectorPolygon], optional=True))
    alg.addParameter(QgsProcessingParameterField(
        "TAG_FIELD", "Tag field", parentLayerParameterName="TAG", optional=True))
    alg.addParameter(QgsProcessingParameterEnum(
        "TAG_EDGES", "Tag ring edges", TAG_EDGE_RULES, defaultValue=0, optional=True))


def read_polygon_edits(alg, parameters, context, feedback, crs, assumed):
    """The ``replace``, ``tag``, ``replace_edges`` and ``tag_edges`` keywords."""
    from geotri.tin import Layer

    kwargs = {"replace_edges": EDGE_RULES[alg.parameterAsEnum(parameters, "REPLACE_EDGES",
                                                              context)],
              "tag_edges": TAG_EDGE_RULES[alg.parameterAsEnum(parameters, "TAG_EDGES",
                                                              context)]}
    source = alg.source(parameters, "REPLACE", context, required=False)
    if source is not None:
        f = bridge.read_features(source, crs, context, feedback, "REPLACE", assumed_crs=assumed)
        field = alg.parameterAsString(parameters, "REPLACE_Z_FIELD", context)
        z = bridge.z_from_field(f, bridge.field_values(source, field, "REPLACE"), field) \
            if field else None
        kwargs["replace"] = Layer(f.geoms, f.fids, source.sourceName() or "REPLACE", z=z)
    source = alg.source(parameters, "TAG", context, required=False)
    if source is not None:
        field = alg.parameterAsString(parameters, "TAG_FIELD", context)
        if not field:
            raise QgsProcessingException("TAG: choose the TAG_FIELD whose value the "
                                         "triangles take")
        f = bridge.read_features(source, crs, context, feedback, "TAG", assumed_crs=assumed)
        values = bridge.attribute_values(source, field, "TAG")
        kwargs["tag"] = Layer(f.geoms, f.fids, source.sourceName() or "TAG",
                              values=[values.get(int(i)) for i in f.fids])
    return kwargs


def report_conflicts(feedback, tin, shown=3):
    """Warn of the places where different z met in the TIN (a breakline crossing
    or touching another z, merged points): how many, and the first few with
    their z and sources, as the CLI does."""
    for what, items in (("place(s) where a hard breakline meets a different z "
                         "(CROSSING_Z chose the z)", tin.crossings),
                        ("merged point(s) with different z (MERGE_Z chose the z)",
                         tin.merges)):
        if not items:
            continue
        places = "; ".join(_place(c) for c in items[:shown])
        more = f" (and {len(items) - shown} more)" if len(items) > shown else ""
        feedback.pushWarning(f"{len(items)} {what}; first: {places}{more}")


def _place(conflict):
    """``(x, y): z 10, 30 from <layer> fid 3, <layer> fid 8 -> 30`` (and its kind, if told)."""
    kind = getattr(conflict, "kind", None)
    return (f"({conflict.x:.3f}, {conflict.y:.3f})" + (f" {kind}" if kind else "") + ": z "
            + ", ".join(f"{v:g}" for v in conflict.z_values) + " from "
            + ", ".join(f"{layer} fid {fid}" for layer, fid in zip(conflict.layers, conflict.fids))
            + f" -> {conflict.z:g}")
