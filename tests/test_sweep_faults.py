"""Sweep fault handling: Dask retries really rerun, a dying worker blames only its own
chunk, Ctrl-C keeps finished chunks and exits 130, workers die with their parent."""

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import mjtraction.studies.sweep.run as sweep_run
from mjtraction import Case
from mjtraction.studies.sweep import Grid, SerialExecutor, SweepError, run_chunk, sweep

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'

REAL_RUN_CHUNK = run_chunk
BASE = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
# as tests/test_sweep.py: every case far from the critical step (no borderline outcome)
GRID = Grid.of({"controller.G2": [1.0, 3.0], "x_r": [1.0, 4.5, 8.0]})
COUNTER = None  # a file: one line per real execution (set by the tests)


@pytest.fixture(scope="module")
def serial():
    return sweep(BASE, GRID, executor=SerialExecutor(), chunk_size=2, progress=False)


def _fail_first_time(chunk, engine, options, window, tol):
    """run_chunk, logging every execution; chunk 1's first execution raises."""
    counter = Path(COUNTER)
    with counter.open("a") as fh:
        fh.write(f"{chunk.index}\n")
    if chunk.index == 1 and counter.read_text().split().count("1") == 1:
        raise RuntimeError("transient failure")
    return REAL_RUN_CHUNK(chunk, engine, options, window, tol)


def test_dask_retry_really_executes_again(serial, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(sweep_run, "run_chunk", _fail_first_time)
    monkeypatch.setitem(globals(), "COUNTER", str(tmp_path / "runs"))
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        ds = sweep(BASE, GRID, scheduler=client, chunk_size=2, retries=2, progress=False)
    runs = (tmp_path / "runs").read_text().split()
    # chunk 1 ran twice for real (a cached exception would show one run and "failed 3 times")
    assert sorted(runs) == ["0", "1", "1", "2"] and ds.attrs["chunk_retries"] == 1
    np.testing.assert_array_equal(ds["outcome"].values, serial["outcome"].values)
    np.testing.assert_array_equal(ds["peak_u"].values, serial["peak_u"].values)


def _die_in_chunk_2(chunk, engine, options, window, tol):
    """run_chunk, except that chunk 2 kills its worker process, every time."""
    if chunk.index == 2:
        os._exit(1)
    return REAL_RUN_CHUNK(chunk, engine, options, window, tol)


@pytest.mark.parametrize("retries", [0, 1])
def test_dying_worker_blames_only_its_own_chunk(serial, monkeypatch, retries):
    monkeypatch.setattr(sweep_run, "run_chunk", _die_in_chunk_2)
    with pytest.raises(SweepError) as info:
        sweep(BASE, GRID, workers=2, chunk_size=1, retries=retries, progress=False)
    (failed,) = info.value.failed  # chunks 0, 1, 3, 4, 5 were innocent
    assert failed["chunk"] == 2 and failed["cases"] == [2]
    assert failed["attempts"] == retries + 1 and "worker process died" in failed["error"]


def test_thread_pool_mujoco_per_case_equals_serial():
    base = BASE.replace(dt=0.002, duration=20.0)
    grid = Grid.of({"controller.G2": [1.0, 3.0], "x_r": [1.0, 2.0, 4.5, 8.0]})
    ref = sweep(base, grid, engine="mujoco-per-case", executor=SerialExecutor(), progress=False)
    with ThreadPoolExecutor(2) as ex:
        ds = sweep(base, grid, engine="mujoco-per-case", executor=ex, chunk_size=1, progress=False)
    # the same runs in another thread: identical to the last bit
    np.testing.assert_array_equal(ds["outcome"].values, ref["outcome"].values)
    for k in ("settling_time", "overshoot", "peak_slip", "peak_u", "final_error"):
        np.testing.assert_array_equal(ds[k].values, ref[k].values)


# --------------------------------------------------------------------------- signals
def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        out |= {int(p) for p in (task / "children").read_text().split()}
    return out


def _gone(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    return "\nState:\tZ" in status  # a zombie has exited


def _start_sweep(tmp_path: Path) -> subprocess.Popen:
    # 20 cases of 60 s in 2-case chunks: seconds on 2 workers
    cmd = [
        sys.executable, "-m", "mjtraction.cli", "sweep", "--grid", "controller.G2=1:3:2",
        "--grid", "x_r=1:3:10", "--duration", "60", "--workers", "2", "--chunk-size", "2",
        "--store", str(tmp_path / "store"), "--out", str(tmp_path / "m.csv"), "--no-progress",
    ]  # fmt: skip
    return subprocess.Popen(
        cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, start_new_session=True
    )


def _wait_for_chunks(proc, store: Path, n: int = 1, limit: float = 120.0) -> None:
    t0 = time.monotonic()
    while len(list(store.glob("chunk-*.npz"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < limit, "no chunk finished"
        time.sleep(0.05)


needs_proc = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")


@needs_proc
def test_sigint_keeps_finished_chunks_and_exits_130(tmp_path):
    proc = _start_sweep(tmp_path)
    _wait_for_chunks(proc, tmp_path / "store")
    workers = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C does: to the parent and its workers
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted after" in lines[0], err
    assert "rerun to resume" in lines[0]
    held = sorted(p.name for p in (tmp_path / "store").glob("chunk-*.npz"))
    assert held and len(held) < 10 and not (tmp_path / "m.csv").exists()
    assert all(_gone(p) for p in workers)
    # the rerun reuses every saved chunk and finishes
    proc = _start_sweep(tmp_path)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "of 20 cases" in out


@needs_proc
def test_workers_do_not_outlive_a_killed_parent(tmp_path):
    proc = _start_sweep(tmp_path)
    _wait_for_chunks(proc, tmp_path / "store")
    workers = _children(proc.pid)
    assert workers
    proc.kill()
    proc.communicate(timeout=60)
    t0 = time.monotonic()
    while not all(_gone(p) for p in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert all(_gone(p) for p in workers), "pool workers outlived the sweep's process"
