"""A Dask cluster as an executor, with waits that end (for the sweep and the benchmark).

:func:`open_cluster` reaches a scheduler (an address or a ``distributed.Client``):

- an address that does not answer within ``connect_timeout`` [s] is a ValueError naming
  it (bad input: nothing listens there);
- a scheduler with no worker is waited on for ``worker_timeout`` [s] for one to join, then
  a :class:`~mjtraction.errors.SchedulerError` (the cluster cannot run the work);
- while the work runs, :meth:`Cluster.watch` is called whenever nothing finished for
  ``poll`` seconds: a cluster that has had no worker for ``worker_timeout`` (all of them
  lost) or that lost its scheduler (its tasks cancelled) is a SchedulerError too. Tasks
  waiting for a worker would otherwise wait forever: Dask holds them until one comes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import CancelledError, Executor, Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any, TypeVar

from mjtraction.errors import SchedulerError

__all__ = ["CONNECT_TIMEOUT", "WORKER_TIMEOUT", "Cluster", "check_timeouts", "open_cluster"]

CONNECT_TIMEOUT = 5.0  # [s] to reach a scheduler's address
WORKER_TIMEOUT = 60.0  # [s] to wait for a first worker, or for one after all were lost

T = TypeVar("T")


def check_timeouts(connect_timeout: float, worker_timeout: float) -> None:
    """ValueError naming the parameter unless both are finite and > 0 [s]."""
    for name, value in (("connect_timeout", connect_timeout), ("worker_timeout", worker_timeout)):
        if not (isinstance(value, int | float) and 0 < value < float("inf")):
            raise ValueError(f"{name} must be a finite number > 0 [s], got {value!r}")


class Cluster:
    """An open Dask cluster: ``executor`` to submit to, :meth:`close` when done (closes a
    Client made here, not one that was given), :meth:`watch` / :meth:`result` while waiting."""

    def __init__(self, client: Any, own: bool, where: str, worker_timeout: float) -> None:
        self.executor: Executor = client.get_executor(pure=False)
        self.where, self.worker_timeout = where, worker_timeout
        self.poll = min(1.0, worker_timeout / 4)  # [s] between checks while nothing finishes
        self._client, self._own = client, own
        self._idle_since: float | None = None  # when no worker was first seen, this spell

    def close(self) -> None:
        if self._own:
            self._client.close()

    def workers(self) -> int:
        """Workers the scheduler has now (0 if it cannot be asked: it is gone)."""
        try:
            return len(self._client.nthreads())
        except Exception:  # CommClosedError, OSError, a closed client: no scheduler
            return 0

    def watch(self) -> None:
        """Raise SchedulerError once the cluster has had no worker for worker_timeout."""
        now = time.monotonic()
        if self.workers():
            self._idle_since = None
            return
        if self._idle_since is None:
            self._idle_since = now
        elif now - self._idle_since >= self.worker_timeout:
            raise SchedulerError(
                f"the Dask scheduler at {self.where} has had no worker for "
                f"{self.worker_timeout:g} s (worker_timeout): the work left cannot run"
            )

    def lost(self) -> SchedulerError:
        """The error for a task that the cluster cancelled (its scheduler went away)."""
        return SchedulerError(f"the Dask scheduler at {self.where} went away: its tasks ended")

    def result(self, fut: Future[T]) -> T:
        """``fut.result()``, watching the cluster while it waits (see the module doc)."""
        while True:
            try:
                return fut.result(timeout=self.poll)
            except FutureTimeout:
                self.watch()
            except CancelledError:
                raise self.lost() from None


def open_cluster(
    scheduler: Any,
    connect_timeout: float = CONNECT_TIMEOUT,
    worker_timeout: float = WORKER_TIMEOUT,
) -> Cluster:
    """Reach ``scheduler`` (an address 'tcp://host:8786' or a distributed.Client) and wait
    for a worker (see the module doc for each timeout [s] and what it raises)."""
    check_timeouts(connect_timeout, worker_timeout)
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("a Dask scheduler needs dask[distributed] installed") from None
    own = not isinstance(scheduler, Client)
    if own:
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError) as e:
            raise ValueError(
                f"cannot reach the Dask scheduler at {scheduler!r} within {connect_timeout:g} s: "
                f"{e}"
            ) from None
    else:
        client = scheduler
    where = repr(scheduler) if own else repr(getattr(client.scheduler, "address", "?"))
    close: Callable[[], None] = client.close if own else (lambda: None)
    try:
        client.wait_for_workers(1, timeout=worker_timeout)
    except (OSError, TimeoutError):  # WorkerStartTimeoutError is one
        close()
        raise SchedulerError(
            f"the Dask scheduler at {where} has no worker: none joined within "
            f"{worker_timeout:g} s (worker_timeout)"
        ) from None
    except BaseException:
        close()
        raise
    return Cluster(client, own, where, worker_timeout)
