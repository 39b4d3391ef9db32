"""The controller benchmark: every controller on every scenario it applies to, on each engine.

:func:`bench` runs the grid (in parallel through the sweep's process pool or a Dask scheduler,
with a progress bar) and returns
one plain row per (controller, scenario, engine): the scenario's metrics
(:func:`mjtraction.studies.scenarios.metrics`) and the run's wall time. :func:`markdown_table`
and :func:`plot_benchmark` turn those rows into the table and the figure; nothing in them
is typed in by hand. Drive controllers run the ``accelerate`` scenarios, brake controllers
the ``brake`` ones (the paper's laws (18) and (22) are baselines on the former, tracking a
step far ahead, 1 km, so that they drive all the way).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjtraction.errors import SimulationError
from mjtraction.studies import scenarios
from mjtraction.studies.cluster import CONNECT_TIMEOUT, WORKER_TIMEOUT, check_timeouts, open_cluster

__all__ = [
    "CONTROLLERS",
    "HEADLINE",
    "Entry",
    "bench",
    "markdown_table",
    "plot_benchmark",
    "rows_to_columns",
]

CONTROLLERS: dict[str, str] = {
    "pd (18)": "pd:G1=1,G2=1.414",
    "slip (22)": "slip",
    "torque (no TCS)": "torque:u=8",
    "tcs": "tcs:request=8",
    "smc": "smc:request=8,level=1.962,c=2",
    "es": "es:request=8",
    "mpc": "mpc:request=8",
    "brake (locked)": "brake:u=30",
    "abs": "abs:capacity=30",
    "abs-rules": "abs-rules:capacity=30",
}
"""Label -> controller SPEC of the default benchmark (u_max 8 m/s² on the laws)."""

HEADLINE = {"accelerate": "time_to", "brake": "stop_ratio"}


@dataclass(frozen=True)
class Entry:
    """One run of the benchmark: a controller (label, SPEC) on a scenario and engine."""

    label: str
    spec: str
    scenario: str
    engine: str


def _applies(spec: str, kind: str) -> bool:
    from mjtraction.specstrings import make_controller

    brakes = make_controller(spec).actuator == "brake"
    return brakes == (kind == "brake")


def entries(
    controllers: dict[str, str], names: Sequence[str], engines: Sequence[str]
) -> list[Entry]:
    """The grid: each controller on each scenario of its kind, on each engine."""
    out: list[Entry] = []
    for name in names:
        sc = scenarios.load(name)
        if sc.vehicle is not None:  # the four-wheel scenarios have their own brake
            continue
        for label, spec in controllers.items():
            if _applies(spec, sc.kind):
                out.extend(Entry(label, spec, name, e) for e in engines)
    return out


def run_entry(entry: Entry) -> dict[str, Any]:
    """One run's row: the entry, its metrics, wall time [s], and 'ok' or why it failed."""
    sc = scenarios.load(entry.scenario)
    spec = entry.spec
    tracking = spec.split(":")[0] in ("pd", "slip")
    case = sc.make_case(spec)
    if tracking:  # the paper's laws: a step 1 km ahead, saturated at the driver's 8 m/s²
        case = case.replace(x_r=1000.0, controller=_with_u_max(case.controller, 8.0))
    from mjtraction.engines import simulate

    t0 = time.perf_counter()
    try:
        traj = simulate(case, entry.engine)
        status, m = "ok", scenarios.metrics(sc, traj)
    except SimulationError as e:
        status, m = f"failed: {e}", {}
    return {
        "controller": entry.label,
        "spec": spec,
        "scenario": entry.scenario,
        "kind": sc.kind,
        "engine": entry.engine,
        "status": status,
        "wall_s": time.perf_counter() - t0,
        **m,
    }


def _with_u_max(controller, u_max: float):
    import dataclasses

    return dataclasses.replace(controller, u_max=u_max)


def bench(
    controllers: dict[str, str] | None = None,
    names: Sequence[str] | None = None,
    engines: Sequence[str] = ("analytic", "mujoco"),
    *,
    executor: Executor | None = None,
    jobs: int | None = None,
    scheduler: Any = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    worker_timeout: float = WORKER_TIMEOUT,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run the benchmark; rows in the grid's order (see :func:`run_entry`).

    Through the sweep's machinery (:mod:`mjtraction.studies.sweep.run`): by default its process
    pool of ``jobs`` workers (os.cpu_count()), whose workers die with this process and leave
    Ctrl-C to it; ``scheduler``: a Dask scheduler address or ``distributed.Client`` instead;
    ``executor``: any Executor of one's own. With a scheduler, ``connect_timeout`` and
    ``worker_timeout`` [s] bound the waits (:func:`mjtraction.studies.cluster.open_cluster`:
    ValueError for an address that does not answer, SchedulerError for no worker). A run
    whose worker dies (a broken pool) is run once more alone, in a fresh pool, before it is
    blamed (``status`` then says so); a run that diverges is a row with ``status``
    'failed: ...'.
    """
    from mjtraction.studies.pools import kill_pool, new_pool

    for what, given in (("controllers", controllers), ("names", names)):
        if given is not None and len(given) == 0:
            raise ValueError(f"{what} is empty: give at least one, or None for all")
    if len(engines) == 0:
        raise ValueError("engines is empty: give 'analytic' and/or 'mujoco'")
    check_timeouts(connect_timeout, worker_timeout)
    grid = entries(
        CONTROLLERS if controllers is None else controllers,
        scenarios.names() if names is None else names,
        engines,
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
    rows: list[dict[str, Any] | None] = [None] * len(grid)
    broken: list[int] = []
    try:
        from tqdm.auto import tqdm

        futures = [executor.submit(run_entry, e) for e in grid]
        for i, f in enumerate(
            tqdm(futures, desc="bench-control", unit="run", disable=not progress)
        ):
            try:
                rows[i] = f.result() if cluster is None else cluster.result(f)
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
            rows[i] = pool.submit(run_entry, grid[i]).result()
        except BrokenProcessPool:
            e = grid[i]
            rows[i] = {
                "controller": e.label, "spec": e.spec, "scenario": e.scenario,
                "kind": scenarios.load(e.scenario).kind, "engine": e.engine,
                "status": "failed: its worker died, twice (once alone)", "wall_s": math.nan,
            }  # fmt: skip
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
    done = [r for r in rows if r is not None]
    assert len(done) == len(rows)  # every entry ran, or failed twice (once alone) above
    return done


def rows_to_columns(rows: Iterable[dict[str, Any]]) -> dict[str, list[Any]]:
    """Rows as columns (every key of any row; missing values NaN), for a DataFrame/CSV."""
    rows = list(rows)
    keys: list[str] = []
    for r in rows:
        keys.extend(k for k in r if k not in keys)
    return {k: [r.get(k, math.nan) for r in rows] for k in keys}


def markdown_table(rows: Sequence[dict[str, Any]], engine: str) -> str:
    """Controllers × scenarios of one engine: the headline metric (time to the scenario's
    distance [s], or stopping distance / ideal) with the adhesion utilisation."""
    names = sorted({r["scenario"] for r in rows})
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    cell = {(r["controller"], r["scenario"]): r for r in rows if r["engine"] == engine}
    head = "| controller | " + " | ".join(names) + " |"
    lines = [head, "|" + "---|" * (len(names) + 1)]
    for label in labels:
        out = []
        for n in names:
            r = cell.get((label, n))
            if r is None:
                out.append("—")
            elif r["status"] != "ok":
                out.append("failed")
            else:
                key = HEADLINE[r["kind"]]
                val = r.get(key, math.nan)
                unit = " s" if key == "time_to" else "×"
                txt = "never" if not np.isfinite(val) else f"{val:.3g}{unit}"
                out.append(f"{txt} (util {r['utilisation']:.2f})")
        lines.append(f"| {label} | " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"


def plot_benchmark(rows: Sequence[dict[str, Any]], engine: str, ax=None):
    """Heat map of the headline metric per controller × scenario of one engine, normalised
    per scenario by its best run (1 = the best; grey: not applicable or failed)."""
    import matplotlib.pyplot as plt

    names = sorted({r["scenario"] for r in rows})
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    grid = np.full((len(labels), len(names)), np.nan)
    for r in rows:
        if r["engine"] != engine or r["status"] != "ok":
            continue
        grid[labels.index(r["controller"]), names.index(r["scenario"])] = r.get(
            HEADLINE[r["kind"]], math.nan
        )
    best = np.nanmin(np.where(np.isfinite(grid), grid, np.nan), axis=0)
    rel = grid / best
    if ax is None:
        fig, ax = plt.subplots(figsize=(1.3 * len(names) + 3, 0.45 * len(labels) + 1.5))
    else:
        fig = ax.figure
    im = ax.imshow(np.ma.masked_invalid(rel), cmap="YlOrRd", vmin=1.0, aspect="auto")
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right")
    ax.set_yticks(range(len(labels)), labels)
    for i in range(len(labels)):
        for j in range(len(names)):
            if np.isfinite(rel[i, j]):
                ax.text(j, i, f"{rel[i, j]:.3g}", ha="center", va="center", fontsize=8)
    fig.colorbar(im, ax=ax, label="× the best in its scenario")
    ax.set_title(
        f"{engine}: time to distance / stopping distance, × the scenario's best", fontsize=9
    )
    fig.tight_layout()
    return fig
