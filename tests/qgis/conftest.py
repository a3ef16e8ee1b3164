"""Tests of the QGIS Processing provider, in a real QGIS (no mocks).

They need QGIS's Python bindings and numpy < 2, so they run only when
GEOTRI_QGIS_TESTS=1 (scripts/test.sh step 3 sets it and runs them under
.venv-np1); then a missing QGIS is an error, never a skip.
"""
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ENABLED = os.environ.get("GEOTRI_QGIS_TESTS") == "1"
if not ENABLED:
    collect_ignore_glob = ["test_*.py"]


def pytest_report_header(config):
    if not ENABLED:
        return "tests/qgis: not collected (set GEOTRI_QGIS_TESTS=1, or run scripts/test.sh)"
    return None


@pytest.fixture(scope="session")
def plugins_dir(tmp_path_factory):
    """A plugin folder holding the provider under its installed name.

    QGIS_PLUGINPATH must name the parent of the plugin package, and the
    package must not be called ``geotri`` (that is the library).
    """
    root = tmp_path_factory.mktemp("plugins")
    (root / "geotri_processing").symlink_to(REPO / "processing_provider")
    return root


@pytest.fixture(scope="session")
def qgis_app(plugins_dir):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    sys.path.insert(0, "/usr/share/qgis/python/plugins")    # the 'processing' package
    sys.path.insert(0, str(plugins_dir))
    from qgis.core import QgsApplication
    QgsApplication.setPrefixPath("/usr", True)
    app = QgsApplication([], False)
    app.initQgis()
    from processing.core.Processing import Processing
    Processing.initialize()
    from geotri_processing.provider import GeotriProvider
    provider = GeotriProvider()     # keep the reference: see QGIS.md pitfall 7
    assert QgsApplication.processingRegistry().addProvider(provider)
    yield app
    # Looked up again: a test may have replaced the provider.
    QgsApplication.processingRegistry().removeProvider(
        QgsApplication.processingRegistry().providerById("geotri"))
    app.exitQgis()


def pytest_sessionfinish(session, exitstatus):
    session.config.geotri_exit_status = int(exitstatus)


def pytest_unconfigure(config):
    """Leave with pytest's status before the interpreter tears QGIS down.

    QGIS 3.22 (PyQt5) can crash with a segmentation fault while Python frees
    its remaining Qt objects after ``exitQgis`` — after every test has
    passed and the summary is printed — which would turn a green run red.
    """
    if ENABLED and hasattr(config, "geotri_exit_status"):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config.geotri_exit_status)


@pytest.fixture
def recording_feedback(qgis_app):
    """A factory of feedback objects that record what a run reports.

    ``recording_feedback()`` is a QgsProcessingFeedback keeping ``values``
    (progress), ``infos``, ``warnings`` and ``errors``;
    ``recording_feedback(cancel_when)`` also cancels the run at the first
    progress value for which ``cancel_when(value)`` is true.
    """
    from qgis.core import QgsProcessingFeedback

    class Recording(QgsProcessingFeedback):
        def __init__(self, cancel_when=None):
            super().__init__()
            self.cancel_when = cancel_when
            self.values, self.infos, self.warnings, self.errors = [], [], [], []

        def setProgress(self, value):
            self.values.append(value)
            super().setProgress(value)
            if self.cancel_when is not None and self.cancel_when(value):
                self.cancel()

        def pushInfo(self, text):
            self.infos.append(text)
            super().pushInfo(text)

        def pushWarning(self, text):
            self.warnings.append(text)
            super().pushWarning(text)

        def reportError(self, text, fatal=False):
            self.errors.append(text)
            super().reportError(text, fatal)

    return Recording
