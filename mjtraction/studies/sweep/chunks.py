"""One task of a sweep: a chunk of cases, simulated on an engine, reduced to metrics.

A :class:`Chunk` carries only the base case and its cases' parameter values; the worker
builds the cases (so a sweep never holds all its cases at once). :func:`run_chunk` is what
a worker runs; :func:`check_cases` runs a few short cases up front so that a value the
engine refuses is a ValueError before any work, not a chunk failure after it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.analysis.describing import outcome_arrays
from mjtraction.case import Case
from mjtraction.closedloop.metrics import step_metrics
from mjtraction.errors import Diverged, SimulationError
from mjtraction.studies.sweep.grid import Grid, apply_params
from mjtraction.studies.sweep.results import METRICS

if TYPE_CHECKING:
    from mjtraction.engines.batching import BatchResult

__all__ = [
    "SWEEP_ENGINES",
    "Chunk",
    "SerialExecutor",
    "check_cases",
    "check_engine",
    "check_options",
    "metrics_arrays",
    "run_chunk",
]

SWEEP_ENGINES = ("analytic", "analytic-per-case", "mujoco", "mujoco-per-case")
"""The built-in sweep engines; any registered engine ``name`` (:mod:`mjtraction.registry`)
sweeps too, as ``name`` (its batched entry point) or ``name-per-case``."""


def check_engine(engine: str) -> None:
    """Refuse a sweep engine that is neither built in nor registered (ValueError)."""
    from mjtraction.engines import ENGINES

    if engine in SWEEP_ENGINES or engine.removesuffix("-per-case") in ENGINES:
        return
    mine = [n for n in ENGINES if n not in ("analytic", "mujoco")]
    also = f" or a registered engine ({', '.join(mine)}) with or without -per-case" if mine else ""
    raise ValueError(f"unknown sweep engine {engine!r}; allowed: {', '.join(SWEEP_ENGINES)}{also}")


@dataclass(frozen=True)
class Chunk:
    """One task: cases ``start .. start + len(values) - 1`` of the flattened grid.

    base: the base case; names: the grid's parameter names; values: one row of parameter
    values per case; attempt: how many times this chunk ran before (part of the task's
    arguments, so a Dask resubmission gets a new key and really runs again).
    """

    index: int
    start: int
    base: Case
    names: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    attempt: int = 0

    @classmethod
    def of(cls, grid: Grid, base: Case, index: int, chunk_size: int, attempt: int = 0) -> Chunk:
        start = index * chunk_size
        vals = grid.values(start, min(start + chunk_size, grid.size))
        rows = tuple(tuple(float(v) for v in row) for row in vals)
        return cls(index, start, base, grid.names, rows, attempt)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def cases(self) -> tuple[Case, ...]:
        return tuple(
            apply_params(self.base, dict(zip(self.names, row, strict=True))) for row in self.values
        )


def metrics_arrays(
    t: NDArray,
    x: NDArray,
    v_s: NDArray,
    u: NDArray,
    x_r: NDArray,
    *,
    window: float = 0.2,
    tol: float = 0.01,
    reason: NDArray | None = None,
) -> dict[str, NDArray]:
    """Outcome and step-response metrics of lanes x[i, :] sampled at t (all from x = 0).

    outcome: :func:`mjtraction.analysis.describing.outcome_arrays` (the project's one criterion);
    settling_time [s], overshoot [-], peak_slip [m/s], peak_u [m/s²], final_error [m]:
    :func:`mjtraction.closedloop.metrics.step_metrics` (2 % band). Lanes with NaN get NaN metrics
    and
    outcome "failed" where ``reason`` (per lane: why it failed, '' if it did not; default
    none) says so, else "diverged" (a runaway: NaN after it left the bound).
    """
    x = np.atleast_2d(x)
    x_r = np.asarray(x_r, dtype=float).reshape(-1)
    m = step_metrics(t, x, np.atleast_2d(v_s), np.atleast_2d(u), x_r)  # (lanes,) arrays
    arrays = {k: np.asarray(v) for k, v in m.items()}
    why = np.full(len(x), "") if reason is None else np.asarray(reason, dtype=str)
    away = ~np.all(np.isfinite(x), axis=-1) & (why == "")
    res = outcome_arrays(t, x, x_r, window=window, tol=tol, ran_away=away)
    return {"outcome": res, "reason": why, **arrays}


def _per_case(cases: Sequence[Case], engine: str, options: dict) -> dict[str, NDArray]:
    from mjtraction.engines import simulate

    t = cases[0].t
    cols = {k: np.full((len(cases), len(t)), np.nan) for k in ("x", "v_s", "u")}
    reason = np.full(len(cases), "", dtype=object)
    for i, case in enumerate(cases):
        try:
            traj = simulate(case, engine, **options)
        except Diverged:
            # the per-case engines' runaway (a state past the bound, a bad MuJoCo warning)
            # is an outcome, the batched engines' NaN lane
            continue
        except SimulationError as e:  # NaN or inf from a model, law or solver: failed
            reason[i] = str(e)
            continue
        for k in cols:
            cols[k][i] = getattr(traj, k)
    return {"t": t, **cols, "reason": reason.astype(str)}


def run_engine(cases: Sequence[Case], engine: str, options: dict) -> dict[str, NDArray]:
    """t, the (N, n) x, v_s, u of ``cases`` on ``engine`` (NaN lanes: runaways or failures)
    and reason (N,): why each failed lane failed ('' for the others)."""
    if engine == "analytic":
        from mjtraction.engines.analytic_batch import simulate_batch

        return _kept(simulate_batch(cases, **options))
    if engine == "mujoco":
        from mjtraction.engines.cart_batch import simulate_batch_mujoco

        return _kept(simulate_batch_mujoco(cases, **options))
    check_engine(engine)
    if engine.endswith("-per-case"):
        return _per_case(cases, engine.removesuffix("-per-case"), options)
    from mjtraction.engines import simulate_batch as engine_batch  # a registered engine's

    return _kept(engine_batch(cases, engine, **options))


def _kept(r: BatchResult) -> dict[str, NDArray]:
    """t, x, v_s, u of a batched run that kept its trajectories (run_engine's do)."""
    assert r.x is not None and r.v_s is not None and r.u is not None  # trajectories=True
    reason = np.full(len(r), "") if r.failure is None else r.failure
    return {"t": r.t, "x": r.x, "v_s": r.v_s, "u": r.u, "reason": reason}


def check_options(engine: str, options: Mapping[str, Any]) -> None:
    """Refuse engine options the engine does not take, before any chunk is sent."""
    from mjtraction.engines import check_options as engine_check

    check_engine(engine)
    per_case = engine.endswith("-per-case")
    engine_check(engine.removesuffix("-per-case"), options, batch=not per_case)


def check_cases(base: Case, grid: Grid, engine: str, options: Mapping[str, Any]) -> None:
    """Build the grid's probe cases (:meth:`Grid.probe_params`) and run each a few steps.

    Raises ValueError naming the parameter values if a case cannot be built or the engine
    refuses it (e.g. MuJoCo's c <= 1e4); a runaway in these few steps is an outcome.
    """
    probes = [(p, apply_params(base, p)) for p in grid.probe_params()]
    control_dt = options.get("control_dt") or base.control_dt or 0.0
    dt = base.output_dt
    short = min(base.duration, dt * math.ceil(2 * max(dt, float(control_dt)) / dt - 1e-9))
    short_cases = [k.replace(duration=short) for _, k in probes]
    try:
        run_engine(short_cases, engine, dict(options))
        return
    except SimulationError:
        pass  # judge each alone below: a runaway is an outcome, a refusal is not
    except ValueError:
        pass
    for (params, _), k in zip(probes, short_cases, strict=True):
        try:
            run_engine([k], engine, dict(options))
        except SimulationError:
            continue
        except ValueError as e:
            raise ValueError(f"the base case with {_fmt(params)}: {e}") from None


def _fmt(params: Mapping[str, float]) -> str:
    return "{" + ", ".join(f"{k}={v:g}" for k, v in params.items()) + "}"


def run_chunk(
    chunk: Chunk, engine: str, options: Mapping[str, Any], window: float, tol: float
) -> dict[str, NDArray]:
    """Simulate one chunk and return its outcome and metric arrays (what a worker runs).

    The batched engines compute them as they run (:class:`~mjtraction.engines.recording.
    StreamSpec`, no trajectory kept: O(chunk) memory whatever the duration), with the
    definitions :func:`metrics_arrays` applies to full trajectories (bit-identical:
    tests/test_streaming.py); the per-case engines' trajectories go through
    :func:`metrics_arrays`.
    """
    cases = chunk.cases
    if engine in ("analytic", "mujoco"):
        from mjtraction.engines import simulate_batch
        from mjtraction.engines.recording import StreamSpec

        spec = StreamSpec(window=window, tol=tol)
        m = simulate_batch(cases, engine, **options, metrics=spec, trajectories=False).metrics
        assert m is not None  # metrics=spec asked for them
        return {k: m[k] for k in ("outcome", "reason", *METRICS)}
    sig = run_engine(cases, engine, dict(options))
    x_r = np.array([k.x_r for k in cases])
    return metrics_arrays(
        sig["t"], sig["x"], sig["v_s"], sig["u"], x_r, window=window, tol=tol,
        reason=sig["reason"],
    )  # fmt: skip


class SerialExecutor(Executor):
    """Runs each task at submit time in this process: for small sweeps and debugging.

    An exception of the task goes into its future; KeyboardInterrupt and SystemExit are
    not task failures and propagate.
    """

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as e:
            fut.set_exception(e)
        return fut


def n_chunks(size: int, chunk_size: int) -> int:
    return math.ceil(size / chunk_size)
