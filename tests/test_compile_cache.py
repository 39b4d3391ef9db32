"""The compiled loops' disk cache (mjtraction.engines.codegen): a later process loads what an
earlier one compiled, and gets the same numbers; an edited kernel compiles anew; a kernel
without a module file, or a cache folder that cannot be written, compiles in-process.

Each check that needs a fresh process runs tests/cache_probe.py in a subprocess. "Loaded"
is numba's own account (the dispatcher's cache hits and misses) and the cache folder's
files, names, sizes and modification times, unchanged by the loading process. Results are
compared bit for bit (NaN equal to NaN): the same machine code on the same inputs, and the
reference path (compiled=False) in the same process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from mjtraction import Case, Controller, simulate_batch
from mjtraction.engines import analytic_compiled, codegen, compiled
from mjtraction.engines.cart import Cart

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "tests" / "cache_probe.py"
SIGNALS = ("x", "v", "v_s", "u", "f")


def probe(engine: str, cache: Path, out: Path, *extra: str, path: str = "") -> dict:
    env = dict(os.environ, MJTRACTION_CACHE_DIR=str(cache), PYTHONDONTWRITEBYTECODE="1")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (path, str(ROOT)) if p)
    res = subprocess.run(
        [sys.executable, str(PROBE), engine, str(out), *extra],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def files(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``folder``: relative name -> (size, mtime in ns)."""
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in folder.rglob("*")
        if p.is_file()
    }


def assert_same(a, b, prefix_a: str, prefix_b: str) -> None:
    for k in SIGNALS:
        np.testing.assert_array_equal(a[f"{prefix_a}_{k}"], b[f"{prefix_b}_{k}"], err_msg=k)


@pytest.mark.parametrize("engine", ["analytic", "cart", "batch"])
def test_a_fresh_process_loads_the_compiled_loop(engine, tmp_path):
    cache = tmp_path / "cache"
    first = probe(engine, cache, tmp_path / "1.npz")
    # the first process compiled: numba missed its disk cache and wrote the entry
    assert first["built"] == 1 and first["misses"] >= 1 and first["hits"] == 0, first
    assert all(Path(p).resolve().parent == cache.resolve() for p in first["paths"]), first
    prefix = {"analytic": "analytic_", "cart": "cartstep_", "batch": "batchstep_"}[engine]
    assert len(list(cache.glob(f"{prefix}*.py"))) == 1
    before = files(cache)
    second = probe(engine, cache, tmp_path / "2.npz")
    # the second loaded every signature from disk and compiled none, writing nothing
    assert second["built"] == 1 and second["hits"] >= 1 and second["misses"] == 0, second
    assert files(cache) == before
    a, b = np.load(tmp_path / "1.npz"), np.load(tmp_path / "2.npz")
    assert_same(b, a, "fast", "fast")  # loaded = compiled, bit for bit
    assert_same(b, b, "fast", "ref")  # and the reference path's numbers
    assert np.nanmax(np.abs(a["fast_x"])) > 0.5  # the carts moved: not a match of zeros


LAW = """
from dataclasses import dataclass
from typing import ClassVar

from mjtraction import Controller


def edited_law(G1, G2, x_r, x, v, v_s):
    return G1 * (x_r - x) - {gain} * G2 * v


@dataclass(frozen=True)
class EditedLaw(Controller):
    G1: float = 1.0
    G2: float = 1.414
    u_max: float | None = None

    name: ClassVar[str] = "edited"
    law_kernel: ClassVar = staticmethod(edited_law)
    kernel_fields: ClassVar[tuple[str, ...]] = ("G1", "G2")
"""


@pytest.mark.parametrize("engine", ["analytic", pytest.param("cart", marks=pytest.mark.slow)])
def test_an_edited_kernel_compiles_anew(engine, tmp_path):
    # A law kernel in a module of the user's (outside the package): the cache entry is
    # keyed on that module's source, so editing it must give a new entry with the new
    # law's numbers, never the stale entry's.
    src = tmp_path / "src"
    src.mkdir()
    module = src / "cache_probe_law.py"
    cache = tmp_path / "cache"
    prefix = {"analytic": "analytic_", "cart": "cartstep_"}[engine]
    runs = []
    for gain in ("1.0", "3.0"):
        module.write_text(LAW.format(gain=gain))
        out = tmp_path / f"{gain}.npz"
        stats = probe(engine, cache, out, "cache_probe_law:EditedLaw", path=str(src))
        assert stats["misses"] >= 1 and stats["hits"] == 0, stats  # compiled, not loaded
        runs.append(np.load(out))
    assert len(list(cache.glob(f"{prefix}*.py"))) == 2  # a second entry beside the first
    for r in runs:
        assert_same(r, r, "fast", "ref")  # each run's compiled loop is its law's
    assert not np.array_equal(runs[0]["fast_x"], runs[1]["fast_x"])  # the edit mattered
    # and the first law, restored, loads its own entry again
    module.write_text(LAW.format(gain="1.0"))
    again = probe(engine, cache, tmp_path / "again.npz", "cache_probe_law:EditedLaw", path=str(src))
    assert again["hits"] >= 1 and again["misses"] == 0, again
    assert_same(np.load(tmp_path / "again.npz"), runs[0], "fast", "fast")


@pytest.mark.slow  # three fresh processes, two compiling at once
def test_concurrent_processes_build_one_entry(tmp_path):
    # Two processes compile the same structure into an empty cache at the same time: both
    # finish with the same numbers, one source file is left (no temporary file), and a
    # third process loads it.
    cache = tmp_path / "cache"
    env = dict(os.environ, MJTRACTION_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    procs = [
        subprocess.Popen(
            [sys.executable, str(PROBE), "analytic", str(tmp_path / f"{i}.npz")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-3000:]
    assert [p.name for p in cache.iterdir() if p.is_file()] == [
        next(cache.glob("analytic_*.py")).name
    ]
    third = probe("analytic", cache, tmp_path / "2.npz")
    assert third["hits"] >= 1 and third["misses"] == 0, third
    outs = [np.load(tmp_path / f"{i}.npz") for i in range(3)]
    for o in outs[1:]:
        assert_same(o, outs[0], "fast", "fast")


def _case(**kw) -> Case:
    return Case.from_specs(friction="coulomb", controller="pd", duration=2.0, output_dt=0.01, **kw)


def _fresh_tables(monkeypatch) -> None:
    monkeypatch.setattr(analytic_compiled, "_steppers", {})
    monkeypatch.setattr(compiled, "_loops", {})


def test_unwritable_cache_folder_compiles_in_process(tmp_path, monkeypatch):
    # As root, chmod does not stop a write: a folder under a regular file cannot be made.
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("MJTRACTION_CACHE_DIR", str(blocker / "cache"))
    _fresh_tables(monkeypatch)
    cases = [_case(x_r=x) for x in (1.0, 3.0)]
    fast = simulate_batch(cases, compiled=True)
    ref = simulate_batch(cases, compiled=False)
    np.testing.assert_array_equal(fast.x, ref.x)
    a, b = Cart(cases[0], compiled=True).run(), Cart(cases[0], compiled=False).run()
    np.testing.assert_array_equal(a.x, b.x)
    tables = [*analytic_compiled._steppers.values(), *compiled._loops.values()]
    assert len(tables) == 2 and all(fn.stats.cache_path is None for fn in tables)
    assert blocker.read_text() == "" and not (blocker / "cache").exists()


def test_a_kernel_without_a_module_file_is_not_cached(tmp_path, monkeypatch):
    # A law defined in a function: its class and kernel have no stable identity (their
    # source is in no importable file of their own), so nothing is written to the cache.
    def law(G1, G2, x_r, x, v, v_s):
        return G1 * (x_r - x) - 2.0 * G2 * v

    @dataclass(frozen=True)
    class LocalLaw(Controller):
        G1: float = 1.0
        G2: float = 1.414
        u_max: float | None = None

        name: ClassVar[str] = "local"
        law_kernel: ClassVar = staticmethod(law)
        kernel_fields: ClassVar[tuple[str, ...]] = ("G1", "G2")

    assert codegen.identity(law) is None
    cache = tmp_path / "cache"
    monkeypatch.setenv("MJTRACTION_CACHE_DIR", str(cache))
    _fresh_tables(monkeypatch)
    cases = [_case(x_r=x).replace(controller=LocalLaw()) for x in (1.0, 3.0)]
    fast = simulate_batch(cases, compiled=True)
    np.testing.assert_array_equal(fast.x, simulate_batch(cases, compiled=False).x)
    a = Cart(cases[0], compiled=True).run()
    np.testing.assert_array_equal(a.x, Cart(cases[0], compiled=False).run().x)
    assert not cache.exists() or not any(cache.iterdir())


def test_identity_of_kernels():
    # A kernel in a package module: module, name and the package's source hash; the same
    # function twice gives the same identity (the file name of its cache entry).
    from mjtraction.control.laws import pd_law
    from mjtraction.friction.kernels import _coulomb_force

    ident = codegen.identity(pd_law)
    assert ident is not None and ident.startswith("mjtraction.control.laws:pd_law:")
    assert codegen.identity(pd_law) == ident != codegen.identity(_coulomb_force.py)


def test_specialise_checks_the_structure_block(tmp_path):
    t = tmp_path / "template.py"
    t.write_text("import math\n# <structure>\nA, B = 1, 2\n# </structure>\nC = A + B\n")
    src = codegen.specialise(t, {"A": 5, "B": True})
    ns: dict = {}
    exec(src, ns)
    assert (ns["A"], ns["B"], ns["C"]) == (5, True, 6)
    with pytest.raises(ValueError, match=r"\['D'\] are not in its structure block"):
        codegen.specialise(t, {"D": 1})
    bad = tmp_path / "bad.py"
    bad.write_text("A = 1\n")
    with pytest.raises(RuntimeError, match=r"needs one # <structure> \.\.\. # </structure> block"):
        codegen.specialise(bad, {"A": 1})


def test_the_source_file_is_rewritten_only_when_it_differs(tmp_path):
    # numba's index holds the source file's modification time: a process that finds the
    # entry's file as it would write it must leave it alone (else every later process
    # would recompile), and no temporary file may be left behind.
    path = tmp_path / "sub" / "entry.py"
    codegen._write(path, "x = 1\n")
    stamp = path.stat().st_mtime_ns
    os.utime(path, ns=(stamp - 10**9, stamp - 10**9))  # a second older: a rewrite would show
    codegen._write(path, "x = 1\n")
    assert path.stat().st_mtime_ns == stamp - 10**9
    codegen._write(path, "x = 2\n")
    assert path.read_text() == "x = 2\n"
    assert sorted(p.name for p in path.parent.iterdir()) == ["entry.py"]
