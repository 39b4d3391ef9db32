"""Running a sweep: chunks on an executor, retries, a broken pool, the store, Ctrl-C.

The flattened grid is cut into chunks of ``chunk_size`` cases, built as they are sent;
each is one task for a ``concurrent.futures.Executor`` (a local process pool by default, a
Dask cluster through ``scheduler=``). Failure handling:

- a chunk that raises is logged with its cases and resubmitted up to ``retries`` times
  (each time as a new task: Dask gives every attempt its own key); one that raises a
  ValueError (bad input) is not retried; a chunk that still fails makes :func:`sweep` raise
  :class:`SweepError` listing its cases, after the other chunks have finished;
- a worker process that dies breaks a process pool under every chunk it held: those
  chunks are then run again one at a time, each alone in a fresh one-process pool, and
  only a chunk that kills its process alone is blamed (and retried alone);
- with ``store=DIR`` every finished chunk is saved at once (:mod:`.store`); a save that
  fails is reported and the sweep goes on, then fails at the end naming what was saved;
- on a Dask cluster (:mod:`mjtraction.studies.cluster`) an unreachable address, a scheduler with
  no worker, all workers lost or the scheduler gone each end the sweep within a timeout;
- Ctrl-C (SIGINT) stops the workers, saves the chunks that had finished and raises
  :class:`SweepInterrupted` (a KeyboardInterrupt). Pool workers ignore SIGINT and exit
  when the sweep's process dies (PR_SET_PDEATHSIG on Linux, and a watch on its pid).
"""

from __future__ import annotations

import logging
import os
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import (
    FIRST_COMPLETED,
    BrokenExecutor,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.analysis.describing import outcome_arrays
from mjtraction.case import Case
from mjtraction.errors import SchedulerError
from mjtraction.studies.cluster import (
    CONNECT_TIMEOUT,
    WORKER_TIMEOUT,
    Cluster,
    check_timeouts,
    open_cluster,
)
from mjtraction.studies.pools import kill_pool, new_pool
from mjtraction.studies.sweep import chunks as _chunks
from mjtraction.studies.sweep.chunks import (
    Chunk,
    SerialExecutor,
    check_cases,
    check_engine,
    check_options,
    n_chunks,
)
from mjtraction.studies.sweep.grid import Grid, check_parameter
from mjtraction.studies.sweep.results import make_dataset
from mjtraction.studies.sweep.store import ChunkStore, chunk_key, sweep_fingerprint

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["SweepError", "SweepInterrupted", "sweep"]

log = logging.getLogger("mjtraction.studies.sweep")

run_chunk = _chunks.run_chunk  # the task; looked up at submit time (tests replace it)


def _ranges(idx: list[int]) -> str:
    """'0-3, 5, 7-8' for [0, 1, 2, 3, 5, 7, 8]."""
    out, idx = [], sorted(idx)
    i = 0
    while i < len(idx):
        j = i
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        out.append(f"{idx[i]}" if i == j else f"{idx[i]}-{idx[j]}")
        i = j + 1
    return ", ".join(out) or "none"


class SweepError(RuntimeError):
    """A sweep that did not finish whole.

    failed: the chunks that kept failing after their retries, with their cases;
    unsaved: {chunk: error} of chunks computed but not saved in the store;
    saved: the chunks the store holds; dataset: the results when every chunk was computed
    (only the store failed), else None.
    """

    def __init__(
        self,
        failed: list[dict[str, Any]],
        *,
        unsaved: Mapping[int, str] | None = None,
        saved: list[int] | None = None,
        store: Any = None,
        n_chunks: int | None = None,
        dataset: xr.Dataset | None = None,
    ):
        self.failed, self.unsaved, self.saved = failed, dict(unsaved or {}), list(saved or [])
        self.dataset = dataset
        parts = []
        if failed:
            lines = [
                f"chunk {f['chunk']} (cases {f['cases'][0]}..{f['cases'][-1]}, first "
                f"{f['params'][0]}, last {f['params'][-1]}) failed {f['attempts']} times: "
                f"{f['error']}"
                for f in failed
            ]
            parts.append(f"{len(failed)} chunk(s) failed:\n  " + "\n  ".join(lines))
        if self.unsaved:
            first = next(iter(self.unsaved.values()))
            parts.append(
                f"{len(self.unsaved)} chunk(s) could not be saved in store {store} "
                f"(chunks {_ranges(list(self.unsaved))}; {first}); the store holds chunks "
                f"{_ranges(self.saved)} of {n_chunks}"
            )
        super().__init__("\n".join(parts))


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep, after its workers were stopped and finished chunks saved."""


# --------------------------------------------------------------------------- the loop
class _Run:
    """The state of one sweep's execution (see the module doc for what happens when)."""

    def __init__(self, grid, base, engine, options, window, tol, chunk_size, retries, store):
        self.grid, self.base, self.engine, self.options = grid, base, engine, options
        self.window, self.tol, self.chunk_size, self.retries = window, tol, chunk_size, retries
        self.store: ChunkStore | None = store
        self.n = n_chunks(grid.size, chunk_size)
        self.results: dict[int, dict[str, NDArray]] = {}
        self.attempts: dict[int, int] = {}
        self.failed: list[dict[str, Any]] = []
        self.unsaved: dict[int, str] = {}
        self.saved: set[int] = set()
        self.sent: dict[int, int] = {}  # submissions per chunk
        self.pending: dict[Future, Chunk] = {}
        self.bar: Any = None  # the tqdm bar (untyped), set before the chunks run

    @property
    def retried(self) -> int:
        """Resubmissions (after a failure, or alone after a broken pool)."""
        return sum(c - 1 for c in self.sent.values())

    def chunk(self, i: int) -> Chunk:
        """Chunk i, to be sent to the executor."""
        self.sent[i] = self.sent.get(i, 0) + 1
        return Chunk.of(self.grid, self.base, i, self.chunk_size, self.attempts.get(i, 0))

    def key(self, ch: Chunk) -> str:
        args = (self.engine, self.options, self.window, self.tol)
        return chunk_key(ch.base, ch.names, ch.start, np.array(ch.values), *args)

    def resume(self) -> list[int]:
        """Load what the store holds; the chunks still to run."""
        todo = []
        for i in range(self.n):
            got = None
            if self.store is not None:
                ch = Chunk.of(self.grid, self.base, i, self.chunk_size)
                got = self.store.load(i, self.key(ch), len(ch))
            if got is None:
                todo.append(i)
            else:
                self.results[i] = got
                self.saved.add(i)
        return todo

    def done(self, ch: Chunk, res: dict[str, NDArray]) -> None:
        self.results[ch.index] = res
        self.bar.update(len(ch))
        if self.store is None:
            return
        try:
            self.store.save(ch.index, self.key(ch), res)
            self.saved.add(ch.index)
        except OSError as e:
            self.unsaved[ch.index] = f"{type(e).__name__}: {e}"
            log.warning(
                "store: could not save chunk %d (%s); going on, the sweep will fail at the end",
                ch.index,
                self.unsaved[ch.index],
            )

    def fail(self, ch: Chunk, err: BaseException | str, again: deque) -> None:
        """Count a failed attempt of ``ch``; queue it on ``again`` or give up on it."""
        i = ch.index
        self.attempts[i] = self.attempts.get(i, 0) + 1
        info = _chunk_info(ch, self.grid, self.attempts[i], err)
        if isinstance(err, ValueError | TypeError):
            log.error("sweep chunk %d: bad input, not retried: %s", i, info["error"])
            self.failed.append(info)
        elif self.attempts[i] <= self.retries:
            log.warning(
                "sweep chunk %d failed (attempt %d of %d), cases %d..%d, "
                "first %s, last %s: %s; retrying",
                i,
                self.attempts[i],
                self.retries + 1,
                info["cases"][0],
                info["cases"][-1],
                info["params"][0],
                info["params"][-1],
                info["error"],
            )
            again.append(i)
        else:
            log.error("sweep chunk %d failed for good: %s", i, info["error"])
            self.failed.append(info)

    def harvest(self) -> None:
        """Keep the results of tasks that finished but were not collected yet; cancel the rest."""
        for fut, ch in list(self.pending.items()):
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                self.done(ch, fut.result())
            else:
                fut.cancel()  # one that has not started does not start (any executor)
        self.pending.clear()


def _chunk_info(ch: Chunk, grid: Grid, attempts: int, err: BaseException | str) -> dict:
    idx = list(range(ch.start, ch.start + len(ch)))
    return {
        "chunk": ch.index,
        "cases": idx,
        "params": [grid.params(i) for i in idx],
        "attempts": attempts,
        "error": err if isinstance(err, str) else f"{type(err).__name__}: {err}",
    }


def _execute(
    run: _Run, todo: list[int], ex: Executor, own_workers: int | None, cluster: Cluster | None
) -> None:
    """Run chunks ``todo`` on ``ex`` (or on our own pools of ``own_workers`` processes);
    ``cluster``: ex is its executor, watched while nothing finishes (SchedulerError)."""
    args = (run.engine, run.options, run.window, run.tol)
    queue: deque[int] = deque(todo)
    suspects: deque[int] = deque()  # chunks of a pool that broke, to run alone
    window = 2 * own_workers if own_workers else max(64, 2 * (os.cpu_count() or 1))
    pools = {"main": ex}

    def submit(i: int) -> None:
        ch = run.chunk(i)
        try:
            fut = pools["main"].submit(run_chunk, ch, *args)
        except BrokenExecutor as e:
            if not own_workers:
                run.fail(ch, e, queue)
                return
            suspects.append(i)
            return
        run.pending[fut] = ch

    def alone(i: int) -> None:
        """Run chunk i by itself in a fresh one-process pool, blame it if that pool breaks."""
        pool = pools["solo"] = new_pool(1)
        ch = run.chunk(i)
        try:
            fut = pool.submit(run_chunk, ch, *args)
            run.pending[fut] = ch
            wait([fut])
            del run.pending[fut]
            err = fut.exception()
        except BaseException:  # Ctrl-C: do not wait for the chunk to finish
            kill_pool(pool)
            raise
        finally:
            pool.shutdown(wait=True)
            del pools["solo"]
        if err is None:
            run.done(ch, fut.result())
        elif isinstance(err, BrokenExecutor):
            run.fail(ch, "its worker process died (running alone)", suspects)
        else:
            run.fail(ch, err, queue)

    try:
        while queue or run.pending or suspects:
            if suspects and not run.pending:
                log.warning(
                    "sweep: a worker process died; running chunks %s again one at a time",
                    _ranges(list(suspects)),
                )
                pools["main"].shutdown(wait=True)
                while suspects:
                    alone(suspects.popleft())
                assert own_workers  # suspects come only from our own pools
                pools["main"] = new_pool(own_workers)
                continue
            while queue and len(run.pending) < window and not suspects:
                submit(queue.popleft())
            if not run.pending:
                continue
            poll = cluster.poll if cluster is not None else None
            finished, _ = wait(list(run.pending), timeout=poll, return_when=FIRST_COMPLETED)
            if not finished and cluster is not None:
                cluster.watch()  # raises once the cluster has had no worker for too long
            for fut in finished:
                ch = run.pending.pop(fut)
                if fut.cancelled():  # not by us: the executor dropped it
                    if cluster is not None:
                        raise cluster.lost()
                    run.fail(ch, "its task was cancelled by the executor", queue)
                    continue
                err = fut.exception()
                if err is None:
                    run.done(ch, fut.result())
                elif own_workers and isinstance(err, BrokenExecutor):
                    suspects.append(ch.index)  # maybe innocent: judged alone
                else:
                    run.fail(ch, err, queue)
    except KeyboardInterrupt:
        run.harvest()
        for pool in pools.values():
            if isinstance(pool, ProcessPoolExecutor) and own_workers:
                kill_pool(pool)
        raise
    finally:
        if own_workers:
            for pool in pools.values():
                pool.shutdown(wait=True, cancel_futures=True)


def sweep(
    base: Case,
    grid: Grid | Mapping[str, ArrayLike],
    *,
    engine: str = "analytic",
    executor: Executor | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    chunk_size: int = 256,
    store: str | os.PathLike | None = None,
    retries: int = 2,
    window: float = 0.2,
    tol: float = 0.01,
    progress: bool = True,
    connect_timeout: float = CONNECT_TIMEOUT,
    worker_timeout: float = WORKER_TIMEOUT,
    **options: Any,
) -> xr.Dataset:
    """Run every case of ``grid`` around ``base``; return outcome and metrics as a Dataset.

    engine: 'analytic' (batched, :mod:`mjtraction.engines.analytic_batch`), 'mujoco' (batched
        MuJoCo), or 'analytic-per-case' / 'mujoco-per-case' (one :func:`simulate` per case).
    executor: any concurrent.futures.Executor (not shut down here); default a local
        process pool of ``workers`` processes (one per CPU), or in-process for one chunk.
    scheduler: a Dask scheduler address ('tcp://host:8786') or a distributed.Client;
        connect_timeout [s]: how long to try to reach an address (then ValueError);
        worker_timeout [s]: how long to wait for a worker, at the start or after all were
        lost (then :class:`~mjtraction.errors.SchedulerError`; :mod:`mjtraction.studies.cluster`).
    chunk_size: cases per task; store: folder for finished chunks (resume);
    retries: resubmissions of a failing chunk; window, tol: the outcome criterion of
        :func:`mjtraction.analysis.describing.outcome_arrays`; options: passed to the engine.

    Everything is checked before any work (ValueError): the arguments, the engine options,
    a few short runs of the grid's values on the engine (:func:`.chunks.check_cases`) and
    the store. Raises :class:`SweepError` if chunks failed or could not be stored, and
    :class:`SweepInterrupted` on Ctrl-C.
    """
    from tqdm.auto import tqdm

    check_engine(engine)
    if not isinstance(base, Case):
        raise TypeError(f"base must be a Case, got {type(base).__name__}")
    grid = grid if isinstance(grid, Grid) else Grid.of(grid)
    if int(chunk_size) != chunk_size or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if int(retries) != retries or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    if executor is not None and scheduler is not None:
        raise ValueError("give either executor or scheduler, not both")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    check_timeouts(connect_timeout, worker_timeout)
    outcome_arrays(np.array([0.0, 1.0]), np.zeros((1, 2)), np.zeros(1), window=window, tol=tol)
    check_options(engine, options)
    for name in grid.names:
        check_parameter(name, base)
    check_cases(base, grid, engine, options)
    n = n_chunks(grid.size, chunk_size)
    close: Callable[[], None] = lambda: None  # noqa: E731
    own_workers = None
    cluster = None
    if executor is None and scheduler is not None:  # before the store: no store if refused
        cluster = open_cluster(scheduler, connect_timeout, worker_timeout)
        executor, close = cluster.executor, cluster.close
    saver = None
    if store is not None:
        fp = sweep_fingerprint(base, grid.axes, engine, options, window, tol, chunk_size)
        meta = {"engine": engine, "grid": [list(a) for a in grid.axes], "chunk_size": chunk_size}
        try:
            saver = ChunkStore(store, fp, {**meta, "n_chunks": n})
        except BaseException:
            close()
            raise
    run = _Run(grid, base, engine, options, window, tol, chunk_size, retries, saver)
    try:
        todo = run.resume()
        if executor is None:
            n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
            if n_workers == 1 or len(todo) <= 1:
                executor = SerialExecutor()
            else:
                own_workers = min(n_workers, len(todo))
                executor = new_pool(own_workers)
        if engine == "mujoco" and own_workers and "nthread" not in options:
            run.options = {**options, "nthread": 1}  # one process per core, one thread each
        resumed = n - len(todo)
        run.bar = tqdm(
            total=grid.size,
            initial=sum(len(run.results[i]["outcome"]) for i in run.results),
            unit="case",
            desc=f"sweep ({engine})",
            disable=not progress,
        )
        try:
            _execute(run, todo, executor, own_workers, cluster)
        except KeyboardInterrupt:
            held = _ranges(sorted(run.saved))
            where = f"; the store {store} holds chunks {held} (rerun to resume)" if store else ""
            raise SweepInterrupted(
                f"interrupted after {len(run.results)} of {n} chunks{where}"
            ) from None
        except SchedulerError as e:  # the cluster cannot go on: say what is kept
            held = _ranges(sorted(run.saved))
            where = f"; the store {store} holds chunks {held} (rerun to resume)" if store else ""
            raise SchedulerError(f"{e}; {len(run.results)} of {n} chunks done{where}") from None
        finally:
            run.bar.close()
    finally:
        close()
    ds = None
    if not run.failed:
        ds = make_dataset(
            base,
            grid,
            engine,
            [run.results[i] for i in range(n)],
            window=window,
            tol=tol,
            options=options,
            resumed=resumed,
            retried=run.retried,
        )
        ds.attrs["chunks_rejected"] = len(saver.rejected) if saver is not None else 0
    if run.failed or run.unsaved:
        raise SweepError(
            sorted(run.failed, key=lambda f: f["chunk"]),
            unsaved=run.unsaved,
            saved=sorted(run.saved),
            store=store,
            n_chunks=n,
            dataset=ds,
        )
    assert ds is not None  # made above: no chunk failed
    return ds
