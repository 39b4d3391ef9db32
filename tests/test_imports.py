"""The package's shape: no import cycle, every module imports on its own, no module too big."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import mjtraction

ROOT = Path(mjtraction.__file__).parent
HERE = Path(__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        rel = p.relative_to(ROOT).with_suffix("")
        parts = [x for x in rel.parts if x != "__init__"]
        out[".".join(["mjtraction", *parts])] = p
    return out


def _top_level_imports(name: str, path: Path) -> set[str]:
    """Modules of the package imported at module level (imports inside functions are lazy
    and cannot form a cycle at import time)."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("mjtraction"):
                found.add(mod)
                for a in node.names:  # "from . import callback" imports a submodule
                    found.add(f"{mod}.{a.name}")
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("mjtraction")}
    return found


def test_no_import_cycle():
    mods = _modules()
    graph = {
        m: {d for d in _top_level_imports(m, p) if d in mods and d != m} for m, p in mods.items()
    }
    # An import of a package runs its __init__ first; a submodule importing its own package
    # is not a cycle of modules, so edges to a parent package are dropped.
    for m in graph:
        graph[m] = {d for d in graph[m] if not m.startswith(d + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in graph[m]:
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*stack[stack.index(d) :], d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def _imports_alone(package: str, path: str) -> tuple[int, dict[str, str]]:
    """tests/import_alone.py run on ``package`` (found on ``path``) in a fresh interpreter
    with DeprecationWarnings as errors: (exit status, {module: 'ok' or its error})."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([path, os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run(
        [sys.executable, "-W", "error::DeprecationWarning", str(HERE / "import_alone.py"), package],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    seen = {}
    for line in res.stdout.splitlines():
        status, _, rest = line.partition(" ")
        name, _, err = rest.partition(": ")
        seen[name] = "ok" if status == "ok" else err
    return res.returncode, seen


@pytest.mark.slow  # ~12 s of CPU: 113 imports, each in its own child
@pytest.mark.skipif(not hasattr(os, "fork"), reason="the fork tree of import_alone.py")
def test_every_module_imports_alone():
    # Each module imported as first thing in a fresh interpreter would import it (after its
    # parent packages only), so that no module relies on another having been imported
    # before it: a tree of forks, not a fresh interpreter per module (import_alone.py says
    # why that is the same; 11 s of CPU instead of 158 s).
    code, seen = _imports_alone("mjtraction", str(ROOT.parent))
    bad = {m: e for m, e in seen.items() if e != "ok"}
    assert code == 0 and not bad, bad
    assert set(seen) == set(_modules()) - {"mjtraction.__main__", "mjtraction.cli.__main__"}


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the fork tree of import_alone.py")
def test_a_module_that_needs_another_imported_first_fails_alone(tmp_path):
    # the failure side: b reads a sibling that only a's import loads; c imports a module
    # that warns DeprecationWarning at import; a and d are fine on their own
    pkg = tmp_path / "fakepkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("X = 1\n")
    (pkg / "b.py").write_text("import fakepkg\nY = fakepkg.a.X\n")
    (pkg / "c.py").write_text("import warnings\nwarnings.warn('old', DeprecationWarning)\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "d.py").write_text("from fakepkg import a\n")
    code, seen = _imports_alone("fakepkg", str(tmp_path))
    assert code == 1
    assert seen["fakepkg.a"] == seen["fakepkg.sub.d"] == seen["fakepkg.sub"] == "ok"
    assert "has no attribute 'a'" in seen["fakepkg.b"]
    assert "DeprecationWarning" in seen["fakepkg.c"] or "old" in seen["fakepkg.c"], seen


def test_no_module_over_500_lines():
    big = {m: n for m, p in _modules().items() if (n := len(p.read_text().splitlines())) > 500}
    assert not big, big


def test_importing_render_does_not_load_mujoco():
    """MuJoCo reads MUJOCO_GL once, at its import: mjtraction.render must be importable
    (and use_gl callable) before mujoco loads, or the videos cannot pick their backend.
    A module-level import of the engines in render/ once broke `mjtraction reproduce`'s
    videos from a fresh clone."""
    import subprocess
    import sys

    code = "import sys, mjtraction.render, mjtraction.paper; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_every_package_folder_is_shipped():
    """pyproject.toml lists the packages by name: a folder missing from the list is left out of
    a non-editable install (``pip install .``), which an editable checkout would not show."""
    import tomllib

    conf = tomllib.loads((ROOT.parent / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(conf["tool"]["setuptools"]["packages"])
    folders = {
        ".".join(("mjtraction", *p.parent.relative_to(ROOT).parts))
        for p in ROOT.rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert folders - listed == set()
