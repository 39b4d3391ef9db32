"""Waits that end: a dead scheduler, a scheduler with no worker (at the start or after all
were lost), a FIFO, a device or an oversized file each fail within a stated time with one
line; none of these tests can hang (each runs under an alarm: a regression fails it)."""

from __future__ import annotations

import contextlib
import logging
import os
import re
import signal
import socket
import threading
import time
from concurrent.futures import Future

import pytest

from mjtraction import Case
from mjtraction.cli import main
from mjtraction.errors import SchedulerError
from mjtraction.files.inputfile import read_input
from mjtraction.road import MAX_TABLE_BYTES
from mjtraction.specstrings import SpecError, make_road
from mjtraction.studies.cluster import Cluster, open_cluster
from mjtraction.studies.sweep import Grid, SerialExecutor, sweep
from mjtraction.studies.sweep import run as sweep_run

BOUND = 60  # [s] the most any test here may take: far above each one's own timeout

needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")


class Hung(Exception):
    """The test ran past BOUND: the wait it tests did not end."""


@pytest.fixture(autouse=True)
def bounded():
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def hung(signum, frame):
        raise Hung(f"still waiting after {BOUND} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(BOUND)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def free_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def empty_scheduler():
    """A Dask scheduler on 127.0.0.1 with no worker."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1", dashboard_address=":0"
    ) as cluster:
        yield cluster


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --------------------------------------------------------------------------- a dead scheduler
def test_dead_address_fails_within_connect_timeout():
    pytest.importorskip("distributed")
    addr = f"tcp://127.0.0.1:{free_port()}"
    t0 = time.monotonic()
    msg = re.escape(f"cannot reach the Dask scheduler at '{addr}' within 0.5 s")
    with pytest.raises(ValueError, match=msg):
        open_cluster(addr, connect_timeout=0.5)
    # 0.5 s of trying plus Dask's own start-up; it waited 30 s before (bench-control)
    assert time.monotonic() - t0 < 10


def test_bench_control_dead_scheduler_exits_2_in_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    addr = f"tcp://127.0.0.1:{free_port()}"
    out = tmp_path / "b.csv"
    argv = ["bench-control", "--scheduler", addr, "--connect-timeout", "0.5"]
    t0 = time.monotonic()
    rc = main([*argv, "--out", str(out), "--scenarios", "hill-start", "--no-progress"])
    assert rc == 2 and time.monotonic() - t0 < 10
    line = one_line(capsys.readouterr().err)
    assert addr in line and "within 0.5 s" in line and not out.exists()


# --------------------------------------------------------------------------- no worker
def test_no_worker_fails_within_worker_timeout(empty_scheduler):
    distributed = pytest.importorskip("distributed")
    addr = empty_scheduler.scheduler_address
    t0 = time.monotonic()
    with pytest.raises(SchedulerError, match=r"has no worker: none joined within 0\.5 s"):
        open_cluster(addr, worker_timeout=0.5)
    assert 0.5 <= time.monotonic() - t0 < 10  # it did wait for one, then gave up
    with distributed.Client(addr) as client:  # a Client given is checked, and left open
        with pytest.raises(SchedulerError, match="has no worker"):
            open_cluster(client, worker_timeout=0.5)
        assert client.status == "running"


def test_sweep_cli_no_worker_exits_1_in_one_line(empty_scheduler, tmp_path, capsys):
    addr = empty_scheduler.scheduler_address
    out, store = tmp_path / "m.csv", tmp_path / "store"
    argv = ["sweep", "--grid", "x_r=1,2", "--scheduler", addr, "--worker-timeout", "1"]
    rc = main([*argv, "--store", str(store), "--out", str(out), "--no-progress"])
    line = one_line(capsys.readouterr().err)
    assert rc == 1 and addr in line and "none joined within 1 s" in line
    assert not out.exists() and not store.exists()  # refused before the store is made


def test_bench_control_no_worker_exits_1_in_one_line(empty_scheduler, tmp_path, capsys):
    addr = empty_scheduler.scheduler_address
    out = tmp_path / "b.csv"
    argv = ["bench-control", "--scheduler", addr, "--worker-timeout", "0.5"]
    rc = main([*argv, "--out", str(out), "--scenarios", "hill-start", "--no-progress"])
    line = one_line(capsys.readouterr().err)
    assert rc == 1 and addr in line and "none joined within 0.5 s" in line and not out.exists()


@pytest.mark.parametrize("command", ["sweep", "bench-control"])
@pytest.mark.parametrize("flag, value", [("--worker-timeout", "0"), ("--connect-timeout", "inf")])
def test_bad_timeouts_exit_2_naming_the_option(command, flag, value, tmp_path, capsys):
    argv = [command, "--scheduler", "tcp://127.0.0.1:1", flag, value]
    argv += ["--grid", "x_r=1,2"] if command == "sweep" else []
    assert main([*argv, "--out", str(tmp_path / "o.csv"), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err)
    assert f"{flag} must be a finite number > 0 [s], got {float(value):g}" in line


class _NoWorkers:
    """A stand-in Client whose scheduler has no worker."""

    def nthreads(self):
        return {}

    def get_executor(self, pure):
        return SerialExecutor()


def test_watch_gives_up_after_worker_timeout_of_no_worker():
    cluster = Cluster(_NoWorkers(), own=False, where="'stub'", worker_timeout=0.4)
    never: Future = Future()  # a task that no worker will ever run
    t0 = time.monotonic()
    with pytest.raises(SchedulerError, match=r"has had no worker for 0\.4 s"):
        cluster.result(never)
    # the first empty look starts the clock, at most one poll (0.1 s) after the wait began
    assert 0.4 <= time.monotonic() - t0 < 5


def test_a_cancelled_task_is_the_scheduler_gone():
    cluster = Cluster(_NoWorkers(), own=False, where="'stub'", worker_timeout=5.0)
    fut: Future = Future()
    fut.cancel()  # what Dask does to a Client's futures when its scheduler goes away
    with pytest.raises(SchedulerError, match="went away"):
        cluster.result(fut)


BASE = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
REAL_RUN_CHUNK = sweep_run.run_chunk
GONE = threading.Event()  # set once the only worker is closed


def _hold_after_chunk_0(chunk, *args):
    """run_chunk, except that chunks after 0 wait (at most BOUND) for the worker to go."""
    if chunk.index > 0:
        GONE.wait(BOUND)
    return REAL_RUN_CHUNK(chunk, *args)


@pytest.mark.slow
def test_sweep_whose_workers_are_all_lost_ends_and_keeps_its_chunks(tmp_path, monkeypatch):
    """The only worker leaves after chunk 0: the rest wait for a worker, for 1 s, then the
    sweep fails naming what the store holds (Dask would hold those tasks forever)."""
    distributed = pytest.importorskip("distributed")
    GONE.clear()
    monkeypatch.setattr(sweep_run, "run_chunk", _hold_after_chunk_0)
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):

        def close_worker_after_chunk_0():
            while not (tmp_path / "store" / "chunk-00000.npz").exists():
                time.sleep(0.05)
            for w in list(cluster.workers.values()):
                client.sync(w.close, executor_wait=False)  # chunk 1 is held: no wait
            GONE.set()

        threading.Thread(target=close_worker_after_chunk_0, daemon=True).start()
        grid = Grid.of({"x_r": [1.0, 2.0, 3.0]})
        with pytest.raises(SchedulerError, match="had no worker for 1 s") as err:
            sweep(BASE, grid, scheduler=client, chunk_size=1, store=tmp_path / "store",
                  worker_timeout=1.0, progress=False)  # fmt: skip
    assert "holds chunks 0 (rerun to resume)" in str(err.value)


# --------------------------------------------------------------------------- file inputs
@needs_fifo
def test_a_fifo_road_table_is_refused_unread(tmp_path, capsys):
    fifo = tmp_path / "road.csv"
    os.mkfifo(fifo)  # no writer: an open() for reading would block forever
    with pytest.raises(SpecError, match=f"road file '{fifo}' is a FIFO"):
        make_road(f"table:file={fifo}")
    out = tmp_path / "o.csv"
    assert main(["simulate", "--road", f"table:file={fifo}", "--out", str(out)]) == 2
    assert "is a FIFO (named pipe), not a regular file" in one_line(capsys.readouterr().err)
    assert not out.exists()


@pytest.mark.parametrize(
    "path, kind",
    [("/dev/zero", "a character device"), ("/", "a folder")],
)
def test_devices_and_folders_are_refused_unread(path, kind):
    if not os.path.exists(path):
        pytest.skip(f"no {path} here")
    # /dev/zero read until MemoryError before: it never ends
    with pytest.raises(SpecError, match=f"road file '{path}' is {kind}, not a regular file"):
        make_road(f"table:file={path}")


def test_an_oversized_road_table_is_refused_before_reading(tmp_path):
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # sparse: the size is there, no data is written
        fh.truncate(MAX_TABLE_BYTES + 1)
    with pytest.raises(SpecError, match=f"is {MAX_TABLE_BYTES + 1} bytes, over the limit"):
        make_road(f"table:file={big}")


def test_a_file_larger_than_its_reported_size_is_cut_at_the_limit():
    path = "/proc/self/status"  # a regular file whose size reads as 0, holding ~1 kB
    if not os.path.exists(path) or os.path.getsize(path) != 0:
        pytest.skip("no /proc/self/status of size 0 here")
    with pytest.raises(ValueError, match="status' holds over 64 bytes"):
        read_input(path, limit=64, what="status")
    assert len(read_input(path, limit=2**20, what="status")) > 64  # it was not empty


@needs_fifo
@pytest.mark.slow
def test_a_fifo_in_the_store_is_recomputed_not_waited_on(tmp_path, caplog):
    grid = Grid.of({"x_r": [1.0, 2.0, 3.0]})
    kw = dict(executor=SerialExecutor(), chunk_size=1, store=tmp_path / "s", progress=False)
    first = sweep(BASE, grid, **kw)
    chunk, manifest = tmp_path / "s" / "chunk-00001.npz", tmp_path / "s" / "manifest.json"
    for path in (chunk, manifest):
        path.unlink()
        os.mkfifo(path)
    with caplog.at_level(logging.WARNING, logger="mjtraction.studies.sweep"):
        again = sweep(BASE, grid, **kw)
    text = caplog.text
    assert "chunk-00001.npz' is a FIFO" in text and "manifest.json' is a FIFO" in text
    assert again.attrs["chunks_resumed"] == 2 and again.attrs["chunks_rejected"] == 1
    assert (again["outcome"].values == first["outcome"].values).all()
    with contextlib.suppress(FileNotFoundError):
        assert chunk.is_file()  # recomputed and saved over the FIFO


@needs_fifo
@pytest.mark.parametrize("suffix", [".csv", ".npz", ".nc", ".parquet"])
def test_the_readers_of_runs_and_sweeps_refuse_a_fifo(tmp_path, suffix):
    from mjtraction.case import Trajectory
    from mjtraction.studies.sweep import load_results

    fifo = tmp_path / f"r{suffix}"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match=f"run file '{fifo}' is a FIFO"):
        Trajectory.load_columns(fifo)
    if suffix != ".npz":  # not a sweep file's suffix
        with pytest.raises(ValueError, match=f"sweep file '{fifo}' is a FIFO"):
            load_results(fifo)
