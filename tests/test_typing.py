"""The package type-checks: mypy with pyproject's [tool.mypy] configuration exits 0."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # a cold mypy run over the package: about 15-30 s here
@pytest.mark.skipif(
    importlib.util.find_spec("mypy") is None,
    reason="mypy is not installed (pip install '.[test]')",
)
def test_mypy_is_clean_on_the_package(tmp_path):
    # A fresh cache directory: the result must not lean on a cache from another tree.
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(tmp_path / "mypy_cache"),
            "mjtraction",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Success: no issues found" in res.stdout


def test_py_typed_marks_the_package_and_ships_in_it():
    # PEP 561: without the marker (installed with the package), type checkers ignore the
    # package's annotations.
    assert (ROOT / "mjtraction" / "py.typed").is_file()
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "py.typed" in setup["package-data"]["mjtraction"]
