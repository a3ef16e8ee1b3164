"""What every geotri algorithm shares: group, errors, progress and cancel."""
import warnings

from qgis.core import (QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingParameterCrs, QgsProcessingParameterNumber)

from .. import bridge

_compiled_message_shown = False

WORKING_CRS_HELP = (
    "<b>WORKING_CRS</b> (optional): the projected CRS geotri works in; default the "
    "input layer's CRS, or its UTM zone when that is in degrees. Every output is in it.\n")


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
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                result = self.compute(geotri, parameters, context, feedback)
        except bridge.Canceled:
            raise QgsProcessingException("Canceled") from None
        except geotri.GeotriError as exc:
            raise QgsProcessingException(f"{self.DISPLAY}: {exc}") from None
        for w in caught:
            if issubclass(w.category, geotri.GeotriWarning):
                feedback.pushWarning(str(w.message))
        return result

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
        """The value of an optional number parameter, or None when not given."""
        if parameters.get(name) in (None, ""):
            return None
        if integer:
            return self.parameterAsInt(parameters, name, context)
        return self.parameterAsDouble(parameters, name, context)

    def working_crs(self, parameters, context, feedback, first_source):
        crs = None
        if parameters.get("WORKING_CRS") not in (None, ""):
            crs = self.parameterAsCrs(parameters, "WORKING_CRS", context)
            if not crs.isValid():
                raise QgsProcessingException(
                    f"WORKING_CRS {parameters['WORKING_CRS']!r} is not a valid CRS")
        return bridge.working_crs(crs, first_source, context, feedback)

    def source(self, parameters, name, context, required=True):
        src = self.parameterAsSource(parameters, name, context)
        if src is None and required:
            raise QgsProcessingException(self.invalidSourceError(parameters, name))
        return src

    def sources(self, parameters, name, context):
        """The layers of a multiple-layer parameter (each as a feature source)."""
        from qgis.core import QgsProcessingFeatureSource
        layers = self.parameterAsLayerList(parameters, name, context) or []
        return [(layer.name(), QgsProcessingFeatureSource(layer, context)) for layer in layers]


def refinement_keywords(values):
    """``{keyword: value}`` of the refinement options the user set."""
    return {k: v for k, v in values.items() if v is not None}