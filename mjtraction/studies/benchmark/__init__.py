"""The controller benchmark: every controller on every scenario it applies to, on each
engine, over Monte-Carlo replicates, with 95 % confidence intervals.

:func:`bench` runs the grid (in parallel through the sweep's process pool or a Dask
scheduler, with a progress bar; each cell's replicates as one batch,
:mod:`.runs`) and returns one plain row per run. :mod:`.report` turns the rows into the
summary (mean ± CI per cell), the Markdown table, the heat map and the "what wins where"
section; nothing in them is typed in by hand. Drive controllers run the ``accelerate``
scenarios, brake controllers the ``brake`` ones (the paper's laws (18) and (22) are
baselines on the former, tracking a step 1 km ahead, saturated at the driver's request).

The controllers (:data:`CONTROLLERS`) are SPECs whose placeholders the scenario fills
(:meth:`mjtraction.studies.scenarios.Scenario.values`): ``{request}`` the driver's torque,
``{capacity}`` the brake's, ``{level}``/``{c}`` the nominal road (dry asphalt) and plant a
model-based law is tuned for, ``{slip_opt}`` the true surface's optimal slip (the
"full info" columns only: an upper bound no production system has).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from mjtraction.studies import scenarios
from mjtraction.studies.benchmark.report import (
    HEADLINE,
    markdown_table,
    plot_benchmark,
    rows_to_columns,
    summarise,
    what_wins_where,
)
from mjtraction.studies.benchmark.runs import Entry, Replicate, draws, run_entry
from mjtraction.studies.cluster import CONNECT_TIMEOUT, WORKER_TIMEOUT, check_timeouts, open_cluster

__all__ = [
    "CONTROLLERS",
    "HEADLINE",
    "SAMPLES",
    "Entry",
    "Replicate",
    "bench",
    "draws",
    "entries",
    "markdown_table",
    "plot_benchmark",
    "rows_to_columns",
    "run_entry",
    "summarise",
    "what_wins_where",
]

SAMPLES = 5  # Monte-Carlo replicates per cell by default

CONTROLLERS: dict[str, str] = {
    "pd (18)": "pd:G1=1,G2=1.414",
    "slip (22)": "slip",
    "torque (no TCS)": "torque:u={request}",
    "tcs": "tcs:request={request}",
    "tcs (full info)": "tcs:request={request},target={slip_opt}",
    "smc": "smc:request={request},level={level},c={c}",
    "es": "es:request={request}",
    "mpc": "mpc:request={request},level={level},c={c}",
    "brake (locked)": "brake:u={capacity}",
    "abs": "abs:capacity={capacity}",
    "abs (full info)": "abs:capacity={capacity},target={slip_opt}",
    "abs-rules": "abs-rules:capacity={capacity},build_rate={build},dump_rate={dump}",
}
"""Label -> controller SPEC of the default benchmark (placeholders: see the module doc).
tcs, abs: the nominal (dry) road's optimal slip, 0.18; smc, mpc: tuned for the nominal road
and plant; es: model-free; the "full info" ones are given the true surface's optimal slip."""


def _applies(spec: str, sc: scenarios.Scenario) -> bool:
    from mjtraction.specstrings import make_controller

    brakes = make_controller(sc.controller_spec(spec)).actuator == "brake"
    return brakes == (sc.kind == "brake")


def entries(
    controllers: dict[str, str],
    names: Sequence[str],
    engines: Sequence[str],
    samples: int = SAMPLES,
    duration: float | None = None,
) -> list[Entry]:
    """The grid: each controller on each scenario of its kind, on each engine, with the
    scenario's ``samples`` replicates (:func:`draws`); the four-wheel scenarios are left
    out (they have their own fixed brake: ``mjtraction scenario run``)."""
    out: list[Entry] = []
    for name in names:
        sc = scenarios.load(name)
        if sc.four_wheel:
            continue
        reps = draws(samples, sc)
        for label, spec in controllers.items():
            if _applies(spec, sc):
                out.extend(Entry(label, spec, name, e, reps, duration) for e in engines)
    return out


def bench(
    controllers: dict[str, str] | None = None,
    names: Sequence[str] | None = None,
    engines: Sequence[str] = ("analytic", "mujoco"),
    *,
    samples: int = SAMPLES,
    duration: float | None = None,
    executor: Executor | None = None,
    jobs: int | None = None,
    scheduler: Any = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    worker_timeout: float = WORKER_TIMEOUT,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the benchmark; rows in the grid's order, one per run (see :func:`run_entry`).

    samples: Monte-Carlo replicates per cell (sensor seed, mass, surface level);
    duration: [s] every run's instead of its scenario's (a quick look; tests).
    Through the sweep's machinery (:mod:`mjtraction.studies.sweep.run`): by default its
    process pool of ``jobs`` workers (os.cpu_count()), whose workers die with this process
    and leave Ctrl-C to it; ``scheduler``: a Dask scheduler address or
    ``distributed.Client`` instead; ``executor``: any Executor of one's own. With a
    scheduler, ``connect_timeout`` and ``worker_timeout`` [s] bound the waits
    (:func:`mjtraction.studies.cluster.open_cluster`). A cell whose worker dies (a broken
    pool) is run once more alone, in a fresh pool, before it is blamed (``status`` then
    says so); a run that diverges is a row with ``status`` 'failed: ...'.
    """
    from mjtraction.studies.pools import kill_pool, new_pool

    for what, given in (("controllers", controllers), ("names", names)):
        if given is not None and len(given) == 0:
            raise ValueError(f"{what} is empty: give at least one, or None for all")
    from mjtraction.engines import ENGINES

    if len(engines) == 0:
        raise ValueError("engines is empty: give 'analytic' and/or 'mujoco'")
    for e in engines:
        ENGINES.lookup(e)  # a ValueError naming the engines there are
    for label, spec in (controllers or {}).items():
        if not isinstance(spec, str):
            raise TypeError(
                f"controllers[{label!r}] must be a controller spec string, got {spec!r}"
            )
    if duration is not None and not duration > 0:
        raise ValueError(f"duration must be > 0 [s] (None: each scenario's), got {duration!r}")
    check_timeouts(connect_timeout, worker_timeout)
    grid = entries(
        CONTROLLERS if controllers is None else controllers,
        scenarios.names() if names is None else names,
        engines,
        samples,
        duration,
    )
    if not grid:
        raise ValueError("the benchmark grid is empty: no controller applies to the scenarios")
    close = cluster = None
    own = executor is None and scheduler is None
    if scheduler is not None:
        cluster = open_cluster(scheduler, connect_timeout, worker_timeout)
        executor, close = cluster.executor, cluster.close
    elif own:
        executor = new_pool(jobs or os.cpu_count() or 1)
    assert executor is not None  # the caller's, the scheduler's or our own
    cells: list[list[dict[str, Any]] | None] = [None] * len(grid)
    broken: list[int] = []
    try:
        from tqdm.auto import tqdm

        futures = [executor.submit(run_entry, e) for e in grid]
        bar = tqdm(futures, desc="bench-control", unit="cell", disable=not progress)
        for i, f in enumerate(bar):
            try:
                cells[i] = f.result() if cluster is None else cluster.result(f)
            except BrokenProcessPool:
                broken.append(i)
    except KeyboardInterrupt:
        if own and isinstance(executor, ProcessPoolExecutor):  # own: our new_pool
            kill_pool(executor)
        raise
    finally:
        if own:
            executor.shutdown(wait=False, cancel_futures=True)
        if close is not None:
            close()
    for i in broken:  # each alone, in a pool of its own: a dying worker blames only itself
        pool = new_pool(1)
        try:
            cells[i] = pool.submit(run_entry, grid[i]).result()
        except BrokenProcessPool:
            cells[i] = _died(grid[i])
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
    assert all(c is not None for c in cells)  # every cell ran, or failed twice above
    return [row for c in cells if c is not None for row in c]


def _died(e: Entry) -> list[dict[str, Any]]:
    kind = scenarios.load(e.scenario).kind
    return [
        {
            "controller": e.label, "spec": e.spec, "scenario": e.scenario, "kind": kind,
            "engine": e.engine, "seed": r.seed, "mass": r.mass, "mu_scale": r.mu_scale,
            "status": "failed: its worker died, twice (once alone)", "path": "",
            "wall_s": math.nan,
        }
        for r in e.replicates
    ]  # fmt: skip
