"""The plugin object QGIS creates: registers the provider, nothing else."""
from qgis.core import QgsApplication

from .provider import GeotriProvider


class GeotriPlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None

    def initProcessing(self):
        """Called by QGIS and by qgis_process (which never calls initGui)."""
        if self.provider is None:
            provider = GeotriProvider()
            # addProvider deletes the C++ object and returns False on a duplicate
            # id, so keep the Python reference only when it was accepted.
            if QgsApplication.processingRegistry().addProvider(provider):
                self.provider = provider

    def initGui(self):
        self.initProcessing()

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
