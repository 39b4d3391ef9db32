"""Worker processes that die with their parent: the sweeps' pools, the reproduction's video
worker, and :func:`in_child` (one call in a forked process, for the memory it leaves behind).

Only the standard library and mjtraction.files.atomic are imported here: a worker started with
the ``spawn`` context imports its initializer's module afresh, and the video worker, a
fresh interpreter, should load only what rendering needs (scripts/bench_video.py --memory).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from mjtraction.files.atomic import process_alive

__all__ = ["background", "in_child", "kill_pool", "new_pool", "timed", "worker_init"]

T = TypeVar("T")


def _watch_parent(parent: int, ppid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != ppid or not process_alive(parent):
            os._exit(1)


def worker_init(parent: int) -> None:
    """Pool worker setup: Ctrl-C is the parent's to handle; die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    threading.Thread(target=_watch_parent, args=(parent, os.getppid()), daemon=True).start()


def new_pool(
    workers: int, context: str | None = None, max_tasks_per_child: int | None = None
) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes set up by :func:`worker_init`.

    context: the multiprocessing start method ('fork', 'spawn', 'forkserver'); None: the
    platform's default (fork on Linux up to Python 3.13). A spawned worker is a fresh
    interpreter: it holds only what its tasks import, not the parent's memory.
    max_tasks_per_child: a worker is replaced by a fresh one after this many tasks (None:
    never; not with fork), so that no task starts on what an earlier one left allocated.
    """
    ctx = None if context is None else multiprocessing.get_context(context)
    return ProcessPoolExecutor(
        workers,
        mp_context=ctx,
        initializer=worker_init,
        initargs=(os.getpid(),),
        max_tasks_per_child=max_tasks_per_child,
    )


def kill_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now, running tasks included."""
    if hasattr(pool, "terminate_workers"):  # Python >= 3.14
        pool.terminate_workers()
        return
    procs = getattr(pool, "_processes", None) or {}  # the stdlib's own record of them
    for p in list(procs.values()):
        p.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def in_child(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)`` run in a forked child process, which then exits.

    What the call imports and allocates (a simulation's SciPy and numba, matplotlib's
    figures) goes with the child, so a later phase of this process (rendering) does not
    sit on top of it. Arguments and the result travel pickled; an exception raised by fn
    is raised here. Ctrl-C or SIGTERM here stops the child. Where fork is not available
    (Windows), fn runs in this process.
    """
    if "fork" not in multiprocessing.get_all_start_methods():
        return fn(*args, **kwargs)
    pool = new_pool(1, "fork")
    try:
        result = pool.submit(fn, *args, **kwargs).result()
    except BaseException:
        kill_pool(pool)
        raise
    pool.shutdown()
    return result


def timed(fn: Callable[..., T], *args: Any) -> tuple[T, float]:
    """(fn(*args), the seconds it took): for a task that reports its own duration."""
    t0 = time.perf_counter()
    return fn(*args), time.perf_counter() - t0


def background(
    fn: Callable[..., T], *args: Any, nice: int = 0, env: dict[str, str] | None = None
) -> tuple[T, float]:
    """:func:`timed` in a worker that first lowers its own priority by ``nice`` (os.nice:
    it then runs on what the foreground work leaves of the CPUs) and sets the variables of
    ``env`` that its environment does not already have (a user's own value is kept)."""
    for k, v in (env or {}).items():
        os.environ.setdefault(k, v)
    if nice and hasattr(os, "nice"):
        try:
            os.nice(nice)
        except OSError:  # not permitted here: run at the normal priority
            pass
    return timed(fn, *args)
