"""The Processing provider: id ``geotri``, its algorithms, and the import check."""
import os

from qgis.core import Qgis, QgsMessageLog, QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from . import bridge
from .algorithms import ALGORITHMS


class GeotriProvider(QgsProcessingProvider):
    def id(self):
        return "geotri"

    def name(self):
        return "geotri"

    def longName(self):
        geotri = bridge.geotri_module()
        version = getattr(geotri, "__version__", None)
        return f"geotri {version}" if version else "geotri (not installed: see the log)"

    def icon(self):
        return QIcon(os.path.join(os.path.dirname(__file__), "icon.svg"))

    def supportedOutputRasterLayerExtensions(self):
        # What bridge.write_geotiff writes; others are refused (bridge.raster_format).
        return ["tif", "asc"]

    def loadAlgorithms(self):
        # Algorithms are listed even without geotri, so the Toolbox and
        # qgis_process show them; running one then fails with the install hint.
        problem = bridge.import_error()
        if problem:
            QgsMessageLog.logMessage(problem, "geotri", Qgis.Warning)
        for cls in ALGORITHMS:
            if cls.available():
                self.addAlgorithm(cls())
