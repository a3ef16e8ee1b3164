"""The plugin object QGIS creates: registers the provider; in the GUI, on a first
load with an empty kernel cache, compiles the kernels in a background task."""
from qgis.core import QgsApplication, QgsTask

from . import bridge
from .provider import GeotriProvider

COMPILING = "compiling kernels (first run only)..."


class GeotriPlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None
        self.warmup_task = None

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
        if bridge.geotri_module() is not None and not bridge.kernels_cached():
            self.iface.messageBar().pushInfo("geotri", COMPILING)
            self.warmup_task = warmup_task()
            QgsApplication.taskManager().addTask(self.warmup_task)

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None


def warmup_task():
    """A QgsTask that compiles every kernel (``geotri.warmup``) into the cache."""
    return QgsTask.fromFunction(f"geotri: {COMPILING}", _warm_up)


def _warm_up(task):
    # Not geotri's quiet warm-up: its catch_warnings would silence, and then
    # unhook, the warnings of algorithms running meanwhile on other threads.
    # The tiny inputs' warnings of this thread go to a log nobody reads.
    geotri = bridge.geotri_module()
    with bridge.RunLog(_Unread(), geotri.GeotriWarning):
        geotri.warmup(lambda fraction, message: task.setProgress(100 * fraction), quiet=False)


class _Unread:
    """The feedback of the warm-up: its warnings are those of degenerate tiny inputs."""

    def pushWarning(self, text):
        pass
