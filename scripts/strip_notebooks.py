"""Remove outputs, execution counts and run metadata from notebooks before committing them.

    python scripts/strip_notebooks.py [docs/examples/*.ipynb]

tests/test_notebooks.py refuses a notebook in docs/examples/ that carries outputs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat


def strip(path: Path) -> bool:
    """Strip one notebook in place; True if it changed."""
    book = nbformat.read(path, as_version=4)
    before = nbformat.writes(book)
    for cell in book.cells:
        cell.metadata.pop("execution", None)
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
    after = nbformat.writes(book)
    if after != before:
        path.write_text(after, encoding="utf-8")
    return after != before


def main() -> None:
    root = Path(__file__).resolve().parent.parent
    paths = [Path(p) for p in sys.argv[1:]] or sorted((root / "docs" / "examples").glob("*.ipynb"))
    for p in paths:
        print(f"{'stripped' if strip(p) else 'clean   '} {p}")


if __name__ == "__main__":
    main()
