"""Each module of a package imported alone, as a fresh interpreter would import it, in
forked children (used by tests/test_imports.py; run as a script: ``python -W
error::DeprecationWarning tests/import_alone.py PACKAGE``, one line per module on stdout:
``ok NAME`` or ``FAIL NAME: error``).

A fresh interpreter's ``import p.a.b`` first imports ``p``, then ``p.a``, whole, then runs
``b``: the parents are always in ``sys.modules`` before a module's own code runs, and
nothing else of the package is unless they imported it. So the packages form a tree of
forks: one process imports ``p`` and forks a child per module and subpackage of ``p``; a
subpackage's child imports it and forks in turn. Each module is thus imported exactly as it
would be first thing in a fresh interpreter (the same modules loaded before it, the same
warning filters), without paying every parent's and library's import again per module
(113 fresh interpreters took 158 s on 2 cores; this tree takes a few seconds)."""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
import traceback

JOBS = max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 2)


def _children(package: str) -> list[tuple[str, bool]]:
    pkg = sys.modules[package]
    return [
        (f"{package}.{m.name}", m.ispkg)
        for m in pkgutil.iter_modules(pkg.__path__)
        if m.name != "__main__"
    ]


def _import(name: str, out: int) -> bool:
    """Import ``name``; write 'ok NAME' or 'FAIL NAME: the error' as one line to ``out``
    (one write under PIPE_BUF, so that lines of concurrent children do not interleave)."""
    try:
        importlib.import_module(name)
        line = f"ok {name}"
    except BaseException:  # what failed, in one line, for the report
        line = f"FAIL {name}: {traceback.format_exc().strip().splitlines()[-1]}"[:4000]
    os.write(out, (line + "\n").encode())
    return line.startswith("ok ")


def _tree(package: str, out: int) -> int:
    """Fork a child per module and subpackage of the (imported) ``package``; at most JOBS
    at a time. Returns how many children failed."""
    running: set[int] = set()
    failed = 0

    def reap() -> None:
        nonlocal failed
        pid, status = os.wait()
        running.discard(pid)
        failed += status != 0

    for name, ispkg in _children(package):
        while len(running) >= JOBS:
            reap()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: import, recurse into a subpackage, and leave at once
            code = 1
            try:
                if _import(name, out):
                    code = 1 if ispkg and _tree(name, out) else 0
            finally:
                os._exit(code)
        running.add(pid)
    while running:
        reap()
    return failed


def main(package: str) -> int:
    out = sys.stdout.fileno()
    if not _import(package, out):
        return 1
    return 1 if _tree(package, out) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
