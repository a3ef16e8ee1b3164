"""Fixtures shared by the test modules of tests/ (tests/qgis has its own too)."""
import contextlib
import os
import shutil
import subprocess
import sys

import pytest


def _mounted_tmpfs(folder, options):
    """Mount a tmpfs with ``options`` on ``folder``; False where that cannot be done."""
    return os.geteuid() == 0 and shutil.which("mount") is not None and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", os.fspath(folder)],
        capture_output=True).returncode == 0


def _unmount(folder):
    # lazily: GDAL may still hold the deleted temporary of a failed write open
    subprocess.run(["umount", "-l", os.fspath(folder)], check=True)


@pytest.fixture
def tiny_disk(tmp_path):
    """A 1 MB file system (tmpfs; needs root) to fill up."""
    folder = tmp_path / "disk"
    folder.mkdir()
    if not _mounted_tmpfs(folder, "size=1m"):
        pytest.skip("cannot mount a small tmpfs here")
    yield folder
    _unmount(folder)


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder nobody may write into: a read-only tmpfs as root, else mode 555."""
    folder = tmp_path / "locked"
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
        return
    if not _mounted_tmpfs(folder, "ro,size=64k"):
        pytest.skip("cannot make a read-only folder here")
    yield folder
    _unmount(folder)


# Holds an exclusive SQLite transaction on argv[1] until its stdin closes.
_LOCK_HOLDER = """
import sqlite3, sys
db = sqlite3.connect(sys.argv[1], isolation_level=None)
db.execute("BEGIN EXCLUSIVE")
print("locked", flush=True)
sys.stdin.read()
"""


@pytest.fixture
def locked_by_another_program():
    """``with locked_by_another_program(path):`` — ``path`` (a GeoPackage) is
    held in an exclusive write transaction by another process meanwhile.

    Another process, not a connection of this one: POSIX locks do not keep a
    process out of its own locks, so GDAL here would read right through them.
    """
    @contextlib.contextmanager
    def hold(path):
        holder = subprocess.Popen([sys.executable, "-c", _LOCK_HOLDER, os.fspath(path)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            assert holder.stdout.readline() == "locked\n"
            yield path
        finally:
            holder.stdin.close()
            holder.wait(timeout=60)
    return hold


class StopAt:
    """A progress callback that raises on its k-th call (a user's cancel);
    ``StopAt(0)`` never raises and counts the calls."""

    class Canceled(Exception):
        pass

    def __init__(self, k):
        self.k, self.calls = k, 0

    def __call__(self, fraction, message=None):
        assert 0.0 <= fraction <= 1.0
        self.calls += 1
        if self.calls == self.k:
            raise self.Canceled


@pytest.fixture
def stop_at():
    """:class:`StopAt`: ``stop_at(k)`` is a progress callback raising
    ``stop_at.Canceled`` on its k-th call."""
    return StopAt


@pytest.fixture
def write_cloud():
    """``write_cloud(path, xyz, classification=None, crs="EPSG:32632")``: a LAS
    1.2 (or, by the suffix, LAZ) cloud of point format 3 with centimetre
    coordinates; returns the path as a string."""
    import laspy
    import numpy as np
    import pyproj

    def write(path, xyz, classification=None, crs="EPSG:32632"):
        header = laspy.LasHeader(point_format=3, version="1.2")
        header.scales = [0.01, 0.01, 0.01]
        header.offsets = np.floor(xyz.min(axis=0))
        if crs is not None:
            header.add_crs(pyproj.CRS(crs))
        las = laspy.LasData(header)
        las.x, las.y, las.z = xyz.T
        if classification is not None:
            las.classification = classification
        las.write(path)
        return os.fspath(path)

    return write

