"""The example notebooks (docs/examples/) run from top to bottom, and are kept without outputs.

Each notebook is executed in a fresh Jupyter kernel (nbclient, the engine behind
``jupyter nbconvert --execute``) with this checkout first on the path; a cell that raises,
including the notebooks' own asserts on what they compute, fails the test with the cell's
error. The copies in git carry no outputs or execution counts, so diffs stay readable.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "docs" / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))


def test_the_three_notebooks_are_there_and_stripped():
    names = {p.stem for p in NOTEBOOKS}
    assert {"quick_start", "custom_friction", "stability_map"} <= names
    for path in NOTEBOOKS:
        book = nbformat.read(path, as_version=4)
        nbformat.validate(book)
        for cell in book.cells:
            if cell.cell_type == "code":
                assert cell.outputs == [], f"{path.name}: outputs left in a cell"
                assert cell.execution_count is None, f"{path.name}: execution count left"


@pytest.mark.slow  # a kernel per notebook and real simulations: about 40 s in all
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    # The kernel is a child process: it inherits this environment, with this checkout's
    # mjtraction ahead of any installed one. (No MPLBACKEND: the kernel's own inline
    # backend is headless, and it is what puts the figures into the outputs.)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    book = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        book,
        timeout=120,  # per cell [s]
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},  # anything written lands there
    )
    t0 = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - t0
    errors = [
        out
        for cell in book.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if out.output_type == "error"
    ]
    assert not errors
    # Every code cell ran (an execution count each) and the plots came out as images.
    code = [c for c in book.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code)
    assert any("image/png" in out.get("data", {}) for c in code for out in c.outputs)
    assert elapsed < 90, f"{path.name} took {elapsed:.0f} s: keep the examples small"
