"""What every geotri algorithm shares: group, errors, progress and cancel."""
import math

from qgis.core import (QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingFeatureSourceDefinition, QgsProcessingParameterCrs,
                       QgsProcessingParameterNumber, QgsProcessingParameterString, QgsProperty)

from .. import bridge, outputs

_compiled_message_shown = False

CLOUD_HELP = (
    "A LAS/LAZ file (LAS 1.0-1.4, LAZ, COPC) can be given as INPUT by its path "
    "(e.g. INPUT=/data/tile.laz with qgis_process, or typed into the INPUT field); its "
    "points are read by geotri, with their z, the file's CRS and the index of each "
    "point in the file as fid.\n"
    "<b>CLASSES</b> (optional, LAS/LAZ input only): classification codes to keep, e.g. 2 "
    "(ground) or 2,9.\n"
    "<b>RETURNS</b> (optional, LAS/LAZ input only): first, last, single, or return "
    "numbers such as 1,2.\n")

WORKING_CRS_HELP = (
    "<b>WORKING_CRS</b> (optional): the projected CRS geotri works in (a geographic or "
    "geocentric one is refused); default the input layer's CRS, or its UTM zone when that "
    "is in degrees. Every output is in it.\n")


class Phases:
    """Maps the fraction of one phase onto the feedback's 0..100 bar.

    ``phases.callback(k)`` is the ``progress(fraction, message=None)`` that
    geotri calls between its bounded steps; it raises ``bridge.Canceled`` once
    the user cancels, which unwinds geotri (it holds no state worth keeping).
    """

    def __init__(self, feedback, weights):
        self.feedback = feedback
        total = float(sum(weights))
        self.starts, acc = [], 0.0
        for w in weights:
            self.starts.append((100 * acc / total, 100 * w / total))
            acc += w

    def callback(self, k):
        start, width = self.starts[k]

        def progress(fraction=0.0, message=None):
            if self.feedback.isCanceled():
                raise bridge.Canceled()
            self.feedback.setProgress(start + width * min(max(float(fraction), 0.0), 1.0))
        return progress

    def done(self, k):
        self.callback(k)(1.0)


class GeotriAlgorithm(QgsProcessingAlgorithm):
    """Subclasses define ``NAME``, ``DISPLAY``, ``HELP``, ``initAlgorithm`` and ``compute``."""

    NAME = DISPLAY = HELP = ""

    @classmethod
    def available(cls):
        return True

    def name(self):
        return self.NAME

    def displayName(self):
        return self.DISPLAY

    def group(self):
        return "Triangulation"

    def groupId(self):
        return "triangulation"

    def shortHelpString(self):
        return self.HELP

    def createInstance(self):
        return type(self)()

    def canExecute(self):
        problem = bridge.import_error()
        return (problem is None, problem or "")

    def processAlgorithm(self, parameters, context, feedback):
        geotri = bridge.require_geotri()
        global _compiled_message_shown
        if not _compiled_message_shown and not bridge.kernels_cached():
            feedback.pushInfo("geotri: compiling kernels (first run only)...")
        _compiled_message_shown = True
        # geotri's warnings reach this run's log as they come (bridge.RunLog).
        self.log = bridge.RunLog(feedback, geotri.GeotriWarning)
        try:
            with self.log:
                return self.compute_into_outputs(geotri, parameters, context, feedback)
        except bridge.Canceled:
            raise QgsProcessingException("Canceled") from None
        except geotri.GeotriError as exc:
            raise QgsProcessingException(f"{self.DISPLAY}: {self.log.named(str(exc))}") from None

    # --- outputs ----------------------------------------------------------------
    # While compute runs, the parameterAs* calls for outputs return staged sinks
    # and paths (outputs.py): nothing reaches an output's path unless the whole
    # run succeeds, and a failed or canceled run leaves no file behind.

    _outputs = None

    def compute_into_outputs(self, geotri, parameters, context, feedback):
        """``compute`` with every file output checked first and written aside."""
        staged = outputs.Outputs(self, parameters, context)
        staged.check()
        self._outputs = staged
        try:
            result = self.compute(geotri, parameters, context, feedback)
            staged.commit()
        except OSError as exc:
            where = staged.final(exc.filename) or "an output"
            raise QgsProcessingException(f"cannot write {where}: {exc.strerror}") from None
        finally:
            self._outputs = None
            staged.discard()
        return {key: staged.final(value) for key, value in result.items()}

    def parameterAsSink(self, parameters, name, context, *args, **kwargs):
        if self._outputs is None:
            return super().parameterAsSink(parameters, name, context, *args, **kwargs)
        return self._outputs.sink(super().parameterAsSink, parameters, name, context,
                                  *args, **kwargs)

    def parameterAsFileOutput(self, parameters, name, context):
        path = super().parameterAsFileOutput(parameters, name, context)
        return self._outputs.staged_file(path) if self._outputs and path else path

    def parameterAsOutputLayer(self, parameters, name, context):
        path = super().parameterAsOutputLayer(parameters, name, context)
        return self._outputs.staged_file(path) if self._outputs and path else path

    # --- parameter helpers ------------------------------------------------------

    def add_working_crs(self):
        # Optional: qgis_process 3.22 rejects an omitted CRS parameter even with
        # a default, so None means "the first layer's CRS, or its UTM zone".
        self.addParameter(QgsProcessingParameterCrs(
            "WORKING_CRS", "Working CRS (projected; default: the input's CRS, or its UTM "
            "zone when the input is in degrees)", optional=True))

    def add_optional_number(self, name, text, integer=False, minimum=0.0):
        kind = QgsProcessingParameterNumber.Integer if integer else \
            QgsProcessingParameterNumber.Double
        self.addParameter(QgsProcessingParameterNumber(
            name, text, kind, defaultValue=None, optional=True, minValue=minimum))

    def optional_number(self, parameters, name, context, integer=False):
        """The value of an optional number parameter, or None when not given.

        One rule for every algorithm: a real number > 0, or for ``integer``
        ones (MAX_STEINER) a whole number >= 0.  Text that is no number is
        refused as written (QGIS would read 'abc' as 0), and 0 is never
        replaced by a default.
        """
        raw = parameters.get(name)
        if raw is None or (isinstance(raw, str) and not raw.strip()):
            return None
        if isinstance(raw, QgsProperty):      # data-defined in a model: QGIS evaluates it
            raw = self.parameterAsDouble(parameters, name, context)
        rule = "a whole number >= 0" if integer else "a number > 0"
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise QgsProcessingException(f"{name} must be {rule}, got {raw!r}") from None
        if integer:
            if not (math.isfinite(value) and value >= 0 and value == int(value)):
                raise QgsProcessingException(f"{name} must be {rule}, got {raw!r}")
            return int(value)
        if not (math.isfinite(value) and value > 0):
            raise QgsProcessingException(f"{name} must be {rule}, got {raw!r}")
        return value

    def refinement(self, parameters, context):
        """``{min_angle, max_area, max_steiner}`` keywords of the options given.

        MAX_STEINER only bounds the refinement that MIN_ANGLE or MAX_AREA ask
        for (0: none may be added), so alone it is refused.
        """
        refine = refinement_keywords({
            "min_angle": self.optional_number(parameters, "MIN_ANGLE", context),
            "max_area": self.optional_number(parameters, "MAX_AREA", context),
            "max_steiner": self.optional_number(parameters, "MAX_STEINER", context, True),
        })
        if "max_steiner" in refine and len(refine) == 1:
            raise QgsProcessingException(
                "MAX_STEINER limits the refinement that MIN_ANGLE or MAX_AREA asks for; "
                "give one of them too, or leave MAX_STEINER empty")
        return refine

    def raster_output(self, parameters, name, context):
        """The path of raster output ``name`` (None if not asked for), its format checked."""
        path = self.parameterAsOutputLayer(parameters, name, context)
        if path:
            bridge.raster_format(path, name)
        return path or None

    def working_crs(self, parameters, context, feedback, first_source):
        crs = None
        if parameters.get("WORKING_CRS") not in (None, ""):
            crs = self.parameterAsCrs(parameters, "WORKING_CRS", context)
            if not crs.isValid():
                raise QgsProcessingException(
                    f"WORKING_CRS {parameters['WORKING_CRS']!r} is not a valid CRS")
        return bridge.working_crs(crs, first_source, context, feedback)

    def source(self, parameters, name, context, required=True):
        cloud = self.cloud_input(parameters, name)
        if cloud is not None:
            return self.cloud_source(cloud, parameters, context)
        src = self.parameterAsSource(parameters, name, context)
        if src is None and required:
            raise QgsProcessingException(self.invalidSourceError(parameters, name))
        if src is not None:
            # The parameter's own invalid-feature setting (the dialog's per-input
            # option), which bridge.read_features applies itself.
            value = parameters.get(name)
            override = QgsProcessingFeatureSourceDefinition.FlagOverrideDefaultGeometryCheck
            if isinstance(value, QgsProcessingFeatureSourceDefinition) and \
                    value.flags & override:
                src.geotri_invalid_check = value.geometryCheck
        return src

    def add_cloud_filters(self):
        """CLASSES and RETURNS: the filters of a LAS/LAZ file given as INPUT."""
        self.addParameter(QgsProcessingParameterString(
            "CLASSES", "LAS/LAZ input: keep these classes (e.g. 2 or 2,9; optional)",
            optional=True))
        self.addParameter(QgsProcessingParameterString(
            "RETURNS", "LAS/LAZ input: keep these returns (first, last, single, or "
            "numbers such as 1,2; optional)", optional=True))

    def cloud_input(self, parameters, name="INPUT"):
        """The LAS/LAZ path given as INPUT to an algorithm that reads clouds, else None."""
        if name != "INPUT" or self.parameterDefinition("CLASSES") is None:
            return None
        return bridge.cloud_path(parameters.get(name))

    def checkParameterValues(self, parameters, context):
        # QGIS would try to load a LAS/LAZ INPUT as a vector layer and fail; such
        # an INPUT is checked by geotri when it is read, every other parameter here.
        cloud = self.cloud_input(parameters)
        if cloud is None:
            return super().checkParameterValues(parameters, context)
        for definition in self.parameterDefinitions():
            name = definition.name()
            if name != "INPUT" and not definition.checkValueIsAcceptable(
                    parameters.get(name), context):
                return False, f"Incorrect parameter value for {name}"
        return True, ""

    def cloud_source(self, path, parameters, context):
        """INPUT given as a LAS/LAZ path: the file read with the CLASSES/RETURNS filters."""
        filters = {}
        for name, key, named in (("CLASSES", "classes", ()),
                                 ("RETURNS", "returns", ("first", "last", "single"))):
            text = (self.parameterAsString(parameters, name, context) or "").strip() \
                if self.parameterDefinition(name) is not None else ""
            if not text:
                continue
            if text in named:
                filters[key] = text
                continue
            try:
                filters[key] = [int(word) for word in text.split(",")]
            except ValueError:
                raise QgsProcessingException(
                    f"{name} must be whole numbers separated by commas"
                    + (f" or one of {', '.join(named)}" if named else "")
                    + f", got {text!r}") from None
        return bridge.CloudSource(path, **filters)

    def sources(self, parameters, name, context):
        """The layers of a multiple-layer parameter (each as a feature source)."""
        from qgis.core import QgsProcessingFeatureSource
        layers = self.parameterAsLayerList(parameters, name, context) or []
        return [(layer.name(), QgsProcessingFeatureSource(layer, context)) for layer in layers]


def refinement_keywords(values):
    """``{keyword: value}`` of the refinement options the user set."""
    return {k: v for k, v in values.items() if v is not None}