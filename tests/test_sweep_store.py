"""The resume store: swapped, foreign and corrupt chunks are recomputed, never reused;
bad store paths are refused before any work; a failed save loses nothing."""

import json
import logging
import shutil
from concurrent.futures import Executor

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.studies.sweep import Grid, SerialExecutor, SweepError, sweep

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'

BASE = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
# as tests/test_sweep.py: every case far from the critical step (no borderline outcome)
GRID = Grid.of({"controller.G2": [1.0, 3.0], "x_r": [1.0, 4.5, 8.0]})
GRID_B = Grid.of({"controller.G2": [1.0, 2.0], "x_r": [1.0, 4.5, 8.0]})


class Counting(Executor):
    """Serial, recording the index of every chunk it is given."""

    def __init__(self):
        self.inner, self.calls = SerialExecutor(), []

    def submit(self, fn, /, *args, **kwargs):
        self.calls.append(args[0].index)
        return self.inner.submit(fn, *args, **kwargs)


def run(store, grid=GRID, **kw):
    ex = Counting()
    ds = sweep(BASE, grid, executor=ex, chunk_size=kw.pop("chunk_size", 2), store=store,
               progress=False, **kw)  # fmt: skip
    return ds, ex.calls


@pytest.fixture(scope="module")
def fresh():
    return {
        "A": sweep(BASE, GRID, executor=SerialExecutor(), chunk_size=2, progress=False),
        "B": sweep(BASE, GRID_B, executor=SerialExecutor(), chunk_size=3, progress=False),
    }


def same(ds, ref):
    np.testing.assert_array_equal(ds["outcome"].values, ref["outcome"].values)
    for k in ("settling_time", "overshoot", "peak_slip", "peak_u", "final_error"):
        np.testing.assert_array_equal(ds[k].values, ref[k].values)


def test_resume_reuses_verified_chunks(tmp_path, fresh):
    _, calls = run(tmp_path / "s")
    assert calls == [0, 1, 2]
    ds, calls = run(tmp_path / "s")
    assert calls == [] and ds.attrs["chunks_resumed"] == 3 and ds.attrs["chunks_rejected"] == 0
    same(ds, fresh["A"])


def test_swapped_chunks_are_recomputed(tmp_path, fresh, caplog):
    store = tmp_path / "s"
    run(store)
    a, b = store / "chunk-00000.npz", store / "chunk-00001.npz"
    a.rename(tmp_path / "x")
    b.rename(a)
    (tmp_path / "x").rename(b)
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store)
    assert calls == [0, 1] and ds.attrs["chunks_rejected"] == 2
    assert "foreign or swapped" in caplog.text
    same(ds, fresh["A"])


def test_no_manifest_foreign_grid_chunk_is_not_relabelled(tmp_path, fresh, caplog):
    # The store holds G2 = 1 and G2 = 3 rows; without the manifest, a sweep over G2 = 1, 2
    # may reuse the G2 = 1 row (the same cases) but must recompute G2 = 2.
    store = tmp_path / "s"
    run(store, chunk_size=3)
    (store / "manifest.json").unlink()
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store, GRID_B, chunk_size=3)
    assert calls == [1] and ds.attrs["chunks_resumed"] == 1
    assert "no manifest" in caplog.text and "foreign or swapped" in caplog.text
    same(ds, fresh["B"])
    held = json.loads((store / "manifest.json").read_text())
    assert held["grid"][0] == ["controller.G2", [1.0, 2.0]]  # the manifest is rewritten


def _truncate(p):
    p.write_bytes(p.read_bytes()[:100])


def _empty(p):
    p.write_bytes(b"")


def _no_key(p):
    with np.load(p) as z:
        data = {k: z[k] for k in z.files if k != "key"}
    with open(p, "wb") as fh:
        np.savez(fh, **data)


def _short(p):
    with np.load(p) as z:
        data = {k: z[k][:1] if z[k].ndim else z[k] for k in z.files}  # key etc.: 0-d
    with open(p, "wb") as fh:
        np.savez(fh, **data)


def _folder(p):
    p.unlink()
    p.mkdir()


@pytest.mark.parametrize("corrupt", [_truncate, _empty, _no_key, _short, _folder])
def test_corrupt_chunk_is_recomputed(tmp_path, fresh, caplog, corrupt):
    store = tmp_path / "s"
    run(store)
    corrupt(store / "chunk-00001.npz")
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store)
    assert calls == [1] and ds.attrs["chunks_rejected"] == 1
    assert "chunk-00001.npz is unreadable" in caplog.text and "recomputing chunk 1" in caplog.text
    same(ds, fresh["A"])
    _, calls = run(store)  # the recomputed chunk was saved whole in its place
    assert calls == []


def test_bad_manifest_is_rewritten_and_chunks_still_verified(tmp_path, fresh, caplog):
    store = tmp_path / "s"
    run(store)
    (store / "manifest.json").write_text("{not json")
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store)
    assert calls == [] and "manifest.json is unreadable" in caplog.text
    same(ds, fresh["A"])
    assert "fingerprint" in json.loads((store / "manifest.json").read_text())


def test_other_sweep_in_store_is_refused(tmp_path):
    run(tmp_path / "s")
    with pytest.raises(ValueError, match="different sweep"):
        run(tmp_path / "s", chunk_size=3)


def test_store_that_is_a_file_is_refused_before_work(tmp_path):
    (tmp_path / "s").write_text("x")
    ex = Counting()
    with pytest.raises(ValueError, match="is a file, not a folder"):
        sweep(BASE, GRID, executor=ex, store=tmp_path / "s", progress=False)
    assert ex.calls == []


def test_read_only_store_is_refused_before_work(tmp_path, monkeypatch):
    # A real read-only store: chmod is not enough for root, so the folder is made read-only
    # for everyone and the check is asked what it sees through a failing probe write.
    import os

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        writable = os.access(ro, os.W_OK)
        if writable:  # root: make the probe's temp file creation fail as EACCES would
            import mjtraction.studies.sweep.store as store_mod

            def refuse(*a, **k):
                raise PermissionError(13, "Permission denied")

            monkeypatch.setattr(store_mod.tempfile, "mkstemp", refuse)
        ex = Counting()
        with pytest.raises(ValueError, match="ro' is not writable: Permission denied"):
            sweep(BASE, GRID, executor=ex, store=ro, progress=False)
        assert ex.calls == []
    finally:
        ro.chmod(0o755)


class Blocking(Counting):
    """Counting; on its first task it puts a non-empty folder where chunk 1 must go (after
    the store was checked: a store holding anything else is refused up front)."""

    def __init__(self, store):
        super().__init__()
        self.store = store

    def submit(self, fn, /, *args, **kwargs):
        if not self.calls:
            (self.store / "chunk-00001.npz").mkdir()
            (self.store / "chunk-00001.npz" / "keep").write_text("x")
        return super().submit(fn, *args, **kwargs)


def test_failed_save_keeps_computing_and_fails_at_the_end(tmp_path, fresh):
    # A non-empty folder where chunk 1 must go: os.replace fails for real (IsADirectoryError).
    store = tmp_path / "s"
    ex = Blocking(store)
    with pytest.raises(SweepError) as info:
        sweep(BASE, GRID, executor=ex, chunk_size=2, store=store, progress=False)
    e = info.value
    assert ex.calls == [0, 1, 2] and e.failed == [] and list(e.unsaved) == [1]
    assert e.saved == [0, 2] and "holds chunks 0, 2 of 3" in str(e)
    same(e.dataset, fresh["A"])  # every chunk was computed
    shutil.rmtree(store / "chunk-00001.npz")
    ds, calls = run(store)  # and the saved ones are reused
    assert calls == [1]
    same(ds, fresh["A"])


# --------------------------------------------------------------------------- verified content
def test_tampered_chunk_is_recomputed_and_said(tmp_path, fresh, caplog):
    # The case: a chunk re-saved with changed outcomes (its key, versions and
    # checksum kept, as a careless edit would) was reused; now its checksum refuses it.
    store = tmp_path / "s"
    run(store)
    path = store / "chunk-00001.npz"
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    flip = {"converged": "diverged", "diverged": "converged", "undecided": "converged"}
    held = data["outcome"]
    data["outcome"] = np.array([flip[str(o)] for o in held])
    assert (data["outcome"] != held).all()  # every cell of the chunk now wrong
    with open(path, "wb") as fh:
        np.savez(fh, **data)
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store)
    assert calls == [1] and ds.attrs["chunks_rejected"] == 1
    lines = [r.getMessage() for r in caplog.records if "chunk-00001.npz" in r.getMessage()]
    assert len(lines) == 1 and "does not match its checksum" in lines[0]
    assert "recomputing chunk 1" in lines[0]
    same(ds, fresh["A"])
    _, calls = run(store)  # the recomputed chunk replaced it
    assert calls == []


@pytest.mark.parametrize("package", ["mjtraction", "mujoco", "numba"])
def test_chunk_of_another_build_is_recomputed_and_said(tmp_path, fresh, caplog, monkeypatch,
                                                       package):  # fmt: skip
    import mjtraction.studies.sweep.store as store_mod

    store = tmp_path / "s"
    with monkeypatch.context() as m:  # the store written by another build
        if package == "mjtraction":
            m.setattr(store_mod, "__version__", "0.0.1+other")
        else:
            real = store_mod._dist_version
            m.setattr(
                store_mod, "_dist_version", lambda n: "0.0.1+other" if n == package else real(n)
            )
        run(store)
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store)
    assert calls == [0, 1, 2] and ds.attrs["chunks_rejected"] == 3
    said = [r.getMessage() for r in caplog.records if "computed by" in r.getMessage()]
    assert len(said) == 3 and all(f"{package} 0.0.1+other" in s for s in said)
    import importlib.metadata

    import mjtraction

    v = importlib.metadata.version
    now = mjtraction.__version__ if package == "mjtraction" else v(package)
    assert "this is " in said[0] and f"{package} {now}" in said[0].split("this is ")[1]
    same(ds, fresh["A"])
    _, calls = run(store)  # recomputed by this build, now reused
    assert calls == []


def test_chunk_without_checksum_is_recomputed(tmp_path, fresh, caplog):
    # a chunk as an older mjtraction saved it: key and arrays only
    store = tmp_path / "s"
    run(store)
    path = store / "chunk-00002.npz"
    with np.load(path) as z:
        data = {k: z[k] for k in z.files if k not in ("checksum", "versions")}
    with open(path, "wb") as fh:
        np.savez(fh, **data)
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        ds, calls = run(store)
    assert calls == [2] and "no checksum" in caplog.text and "recomputing chunk 2" in caplog.text
    same(ds, fresh["A"])


def test_store_holding_anything_else_is_refused_untouched(tmp_path):
    # a user's folder, and an unmarked store (an older mjtraction's, or a copy): nothing in
    # either is written or removed, and no chunk runs
    store = tmp_path / "s"
    store.mkdir()
    (store / "thesis.txt").write_text("mine")
    ex = Counting()
    with pytest.raises(ValueError, match=r"holds 'thesis.txt' and no mjtraction marker"):
        sweep(BASE, GRID, executor=ex, store=store, progress=False)
    assert ex.calls == [] and sorted(p.name for p in store.iterdir()) == ["thesis.txt"]
    run(tmp_path / "t")
    (tmp_path / "t" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"holds the file 'notes.txt', which 'mjtraction sweep"):
        run(tmp_path / "t")


def test_a_killed_saves_temp_file_does_not_refuse_the_store(tmp_path, fresh):
    from mjtraction.files.atomic import TEMP_MARK

    store = tmp_path / "s"
    run(store)
    (store / f".chunk-00001.npz{TEMP_MARK}abcdef-999999999-0123abcd.npz").write_bytes(b"half")
    ds, calls = run(store)
    assert calls == []
    same(ds, fresh["A"])
