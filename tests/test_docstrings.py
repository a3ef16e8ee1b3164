"""The examples in geotri's docstrings run and print what they show.

They are written as a user would type them in a checkout: sample data under
``sample_data/`` and outputs into an existing ``out/`` folder.  Here they run
in a scratch folder set up that way, so they write nothing into the checkout.
"""
import doctest
import importlib
import os
import pkgutil
from pathlib import Path

import pytest

import geotri

REPO = Path(__file__).resolve().parents[1]
# geotri.__main__ runs the command line when imported.
MODULES = sorted(["geotri"] + [info.name for info in pkgutil.walk_packages(
    geotri.__path__, "geotri.") if info.name != "geotri.__main__"])


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, tmp_path, monkeypatch, capsys):
    module = importlib.import_module(name)
    (tmp_path / "out").mkdir()
    (tmp_path / "sample_data").symlink_to(REPO / "sample_data")
    monkeypatch.chdir(tmp_path)
    failures, _ = doctest.testmod(module, report=False)
    assert failures == 0, capsys.readouterr().out        # doctest's report of each failure
    assert sorted(os.listdir(tmp_path)) == ["out", "sample_data"]    # writes go to out/
