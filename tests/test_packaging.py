"""pyproject.toml: metadata in the forms current setuptools accepts without deprecation."""
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_license_is_an_spdx_expression_and_setuptools_can_read_it():
    meta = tomllib.loads(PYPROJECT.read_text())
    assert meta["project"]["license"] == "MIT"    # a table ({text = ...}) is deprecated
    setuptools = [r for r in meta["build-system"]["requires"] if r.startswith("setuptools")]
    assert setuptools == ["setuptools>=77"]       # the first to read SPDX expressions (PEP 639)
