"""Generated numba modules, compiled once and cached on disk: shared by the compiled loops.

The three compiled loops (:mod:`.compiled`: the per-case MuJoCo loop;
:mod:`.analytic_compiled`: the batched analytic ROS2 step; :mod:`.cart_batch_compiled`:
the batched MuJoCo loop) each depend on a *structure*: which kernels a case calls (the
friction model's, the law's, the observer's) and a few branches (a friction state, an
observer, a stick correction, ...). numba's ``cache=True`` cannot cache a closure over the
kernels' dispatchers: it keys a closure on its pickled cells, which differ in every process
(tried: every process wrote a new cache entry and none loaded one). So the source of a
loop is generated per structure, the branches written into it as constants and the
kernels bound in its namespace before it runs, into a file under :func:`cache_dir`, and
compiled with ``cache=True``: numba's index beside that file serves every later process
(a fresh process's first result 0.35-0.45 s after its imports instead of 0.9-1.9 s:
``scripts/bench_sweep.py --only startup``).

numba checks only the file's own time stamp, not what the file calls, so the file name
carries everything the machine code depends on: the sha256 of the generated source, of
each kernel's identity (:func:`identity`: module, name and the source of every module of
its top-level package, so an edit of a kernel compiles anew) and of mjtraction's own
source (the templates, the helpers they import). A kernel without an importable module
file (defined in ``__main__``, a notebook, or a closure whose constants are in no file)
has no identity: its loop is compiled in this process only, nothing written to disk.
So is any loop when the cache folder cannot be written (a read-only home, a path under a
file): the run goes on, compiled in-process.

Concurrent processes may build the same entry: the source is written to a private
temporary file and renamed into place (atomic on POSIX), rewritten only when missing or
different (an unchanged file keeps the stamp numba's index holds), and numba writes its
index and data files the same way.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import inspect
import linecache
import os
import sys
import types
from collections.abc import Callable, Mapping
from pathlib import Path

from mjtraction.files.atomic import write_text

__all__ = ["BEGIN", "END", "cache_dir", "identity", "load", "specialise"]

BEGIN, END = "# <structure>", "# </structure>"
"""The lines that enclose a template's structure block (see :func:`specialise`)."""


def cache_dir() -> Path:
    """Where the generated loop sources and numba's cache live: ``MJTRACTION_CACHE_DIR``,
    else ``$XDG_CACHE_HOME/mjtraction/numba``, else ``~/.cache/mjtraction/numba``."""
    root = os.environ.get("MJTRACTION_CACHE_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "mjtraction" / "numba"


def identity(fn: Callable) -> str | None:
    """A stable identity of ``fn``: module:qualname and the hash of every module file of its
    top-level package (a helper it calls may live in another module); None for a function
    without one (``__main__``, a notebook, a closure, a namespace package)."""
    mod = inspect.getmodule(fn)
    if mod is None or getattr(mod, "__file__", None) is None or mod.__name__ == "__main__":
        return None
    if "<locals>" in fn.__qualname__:
        return None
    h = _package_hash(mod.__name__.split(".")[0])
    return None if h is None else f"{mod.__name__}:{fn.__qualname__}:{h}"


_hashes: dict[str, str | None] = {}


def _package_hash(top: str) -> str | None:
    """sha256 of the .py files of package ``top`` on disk (its folder; one file for a
    top-level module), computed once per process: the same in every process. None when
    ``top`` has no file (a namespace package)."""
    if top not in _hashes:
        file = getattr(sys.modules.get(top), "__file__", None)
        if not file:
            _hashes[top] = None
            return None
        path = Path(file)
        files = sorted(path.parent.rglob("*.py")) if path.name == "__init__.py" else [path]
        h = hashlib.sha256()
        for f in files:
            h.update(str(f.relative_to(path.parent)).encode())
            h.update(f.read_bytes())
        _hashes[top] = h.hexdigest()
    return _hashes[top]


@functools.cache
def _template(path: Path) -> tuple[str, str, frozenset[str]]:
    """A template's text before and after its structure block; the names the block assigns."""
    lines = path.read_text().splitlines(keepends=True)
    starts = [i for i, x in enumerate(lines) if x.startswith(BEGIN)]
    ends = [i for i, x in enumerate(lines) if x.startswith(END)]
    if len(starts) != 1 or len(ends) != 1 or ends[0] < starts[0]:
        raise RuntimeError(f"{path} needs one {BEGIN} ... {END} block")
    b, e = starts[0], ends[0]
    names = set()
    for node in ast.parse("".join(lines[b + 1 : e])).body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
    return "".join(lines[:b]), "".join(lines[e + 1 :]), frozenset(names)


def specialise(template: Path, constants: Mapping[str, bool | int | float]) -> str:
    """The source of ``template`` (a module of this package) for one structure: its
    structure block (between the lines :data:`BEGIN` and :data:`END`, defaults that only
    make the template importable on its own) replaced by ``constants``, one ``NAME = value``
    line each. Every name must be one the block assigns."""
    head, tail, names = _template(template)
    unknown = sorted(set(constants) - names)
    if unknown:
        raise ValueError(f"{template.name}: {unknown} are not in its structure block")
    lines = "".join(f"{k} = {v!r}\n" for k, v in constants.items())
    return f"{head}{BEGIN} (generated: one structure)\n{lines}{END}\n{tail}"


def load(prefix: str, src: str, names: Mapping[str, Callable]) -> types.ModuleType:
    """Run the generated module ``src`` with ``names`` (its kernels) bound in it first, and
    ``CACHE`` (bool: whether its functions may use numba's disk cache) too; return it.

    Cached (see module doc): written to ``cache_dir()/<prefix>_<hash>.py`` and imported
    from there. In-process only (a kernel without :func:`identity`, or no writable cache
    folder): run from memory, ``CACHE`` False.
    """
    ids = [f"{k}={identity(f)}" for k, f in sorted(names.items())]
    cacheable = all(not i.endswith("=None") for i in ids)
    parts = [src, *ids, _package_hash(__name__.split(".")[0]) or ""]
    tag = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:20]
    modname = f"_mjtraction_{prefix}_{tag}"
    path = None
    if cacheable:
        try:
            path = _write(cache_dir() / f"{prefix}_{tag}.py", src)
        except OSError:  # no writable cache folder: compile in this process only
            path = None
    if path is None:
        mod = types.ModuleType(modname)
        filename = f"<mjtraction generated {prefix}_{tag}>"
        linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
        mod.__dict__.update(names, CACHE=False)
        exec(compile(src, filename, "exec"), mod.__dict__)
        return mod
    spec = importlib.util.spec_from_file_location(modname, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    mod.__dict__.update(names, CACHE=True)
    sys.modules[modname] = mod  # numba's cache re-imports the module of a cached function
    spec.loader.exec_module(mod)
    return mod


def _write(path: Path, src: str) -> Path:
    """``src`` at ``path``, written atomically (:func:`mjtraction.files.atomic.write_text`) when it
    is not there already (see module doc)."""
    if not path.exists() or path.read_text() != src:
        write_text(path, src)
    return path
