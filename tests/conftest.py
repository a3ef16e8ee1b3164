"""Fixtures shared by the test modules of tests/ (tests/qgis has its own too)."""
import contextlib
import os
import shutil
import subprocess
import sys

import pytest


@pytest.fixture
def tiny_disk(tmp_path):
    """A 1 MB file system (tmpfs; needs root) to fill up."""
    folder = tmp_path / "disk"
    folder.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None or subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", os.fspath(folder)],
            capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    yield folder
    # lazily: GDAL may still hold the deleted temporary of a failed write open
    subprocess.run(["umount", "-l", os.fspath(folder)], check=True)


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
