"""One benchmark cell's runs: a controller on a scenario and engine, over its Monte-Carlo
replicates, as one batch (:func:`mjtraction.engines.simulate_batch`) where the engine's
batched path takes the cases, else one by one; and the metrics of each run.

A replicate is (seed, mass, mu_scale): the sensor noise's seed, the quarter car's mass [kg]
and the surface level's factor [-] (:func:`draws`). Every controller sees the same
replicates (common random numbers), so differences between controllers are not noise
between draws.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import mjtraction.studies.benchmark.metrics as mt
from mjtraction.errors import SimulationError
from mjtraction.friction.surfaces import surface
from mjtraction.studies import scenarios

__all__ = ["Entry", "Replicate", "draws", "engine_options", "row_metrics", "run_entry"]

MASS_SPREAD = 0.1  # ± [-]: laden to unladen, uniform
MU_SPREAD = 0.1  # ± [-]: the same surface on another day, uniform
DRAW_SEED = 20260  # the Monte-Carlo draws' own seed (the runs are reproducible from it)
FULL_INFO = "{slip_opt}"
"""A controller SPEC handed the true surface's optimal slip is a "full information" column:
it also gets ideal sensors (the true speed and slip), the upper bound. Every other column
senses what the scenario declares (:data:`mjtraction.studies.scenarios.PRODUCTION_SENSORS`)."""


@dataclass(frozen=True)
class Replicate:
    """seed: sensor noise [int]; mass [kg] (None: the vehicle's); mu_scale [-]."""

    seed: int
    mass: float | None = None
    mu_scale: float = 1.0


def draws(n: int, scenario: scenarios.Scenario, seed: int = DRAW_SEED) -> tuple[Replicate, ...]:
    """n replicates: seeds 1..n, mass and the surface's level uniform within ±10 % of the
    nominal (the first replicate: exactly nominal, so one run per cell is the nominal run)."""
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"samples must be an integer >= 1, got {n!r}")
    m0 = scenarios.vehicle(scenario.vehicle).mass
    rng = np.random.default_rng(seed)
    out = [Replicate(1, m0, 1.0)]
    for i in range(1, n):
        a, b = rng.uniform(-1.0, 1.0, 2)
        out.append(Replicate(i + 1, float(m0 * (1 + MASS_SPREAD * a)), float(1.0 + MU_SPREAD * b)))
    return tuple(out)


@dataclass(frozen=True)
class Entry:
    """One cell of the benchmark: a controller (label, SPEC) on a scenario and engine, over
    ``replicates``; ``duration`` [s] instead of the scenario's (tests), None: its own."""

    label: str
    spec: str
    scenario: str
    engine: str
    replicates: tuple[Replicate, ...] = (Replicate(1),)
    duration: float | None = None


ANALYTIC_MAX_STEP = 1e-3
"""[s] the analytic engine's step here. Measured on brake-dry (c = 21.25 braking): at the
batch's default 2.5 ms the stop went unstable (v jumped to −13 m/s, the locked wheel stuck at
0.32 m/s); at 1 ms and 0.25 ms the stop time is the same sample (2.45 s ABS, 3.635 s locked)."""


def engine_options(cases: Any, engine: str) -> dict[str, Any]:
    """MuJoCo: a physics step below the friction's explicit-Euler bound (0.8 of it, for
    the stiffest of ``cases``: a Case or a list) that divides the control period; the
    analytic engine: :data:`ANALYTIC_MAX_STEP`; another (registered) engine: its defaults."""
    if engine == "analytic":
        return {"max_step": ANALYTIC_MAX_STEP}
    if engine != "mujoco":
        return {}
    cases = [cases] if not isinstance(cases, list | tuple) else cases
    return {"physics_dt": min(_physics_dt(c) for c in cases)}


def _physics_dt(case: Any) -> float:
    """0.8 of the stable explicit-Euler step for the case's friction and c, as a whole
    fraction of the control period [s]."""
    limit = case.friction.max_stable_dt(case.plant.c)
    period = case.control_dt or case.output_dt
    if not math.isfinite(limit):
        return period
    return period / math.ceil(period / (0.8 * limit))


def row_metrics(sc: scenarios.Scenario, traj: Any, mu_scale: float = 1.0) -> dict[str, float]:
    """The scenario's metrics of one run: :func:`metrics.basic`'s and, accelerate:
    ``time_to`` [s] (the distance), ``time_to_speed`` [s] (10 m/s); brake: stop distance
    [m], stop time [s], ``ideal`` [m] for the true peak under the wheel all the way
    (:func:`metrics.ideal_stop_on_road` where the road's level changes), ``stop_ratio`` [-],
    ``mfdd`` [m/s²], lock time and longest lock [s]; both: the slip error against the
    surface's true optimal slip, the adhesion utilisation and the effort in N m."""
    case = traj.case
    t, x, v, vs = traj.t, traj.x, traj.v, traj.v_s
    out = mt.basic(traj)
    sign = 1.0 if sc.kind == "accelerate" else -1.0
    # the raw form has no named surface: its friction model's own peak slip, where it has one
    opt = getattr(case.friction, "peak_ratio", math.nan) if sc.raw else sc.optimal_slip()
    out["slip_error"] = mt.slip_error_rms(v, vs, opt, sign)
    available = case.friction.peak * np.asarray(case.road.level_scale(x))
    out["utilisation"] = mt.utilisation(traj.f, available, v)
    if sc.four_wheel:
        return out
    if not sc.raw:
        veh = scenarios.vehicle(sc.vehicle)
        out["effort_torque"] = out["effort"] * veh.inertia(sc.kind) / veh.radius
    if sc.kind == "accelerate":
        out["time_to"] = mt.time_to_distance(t, x, sc.distance)
        out["time_to_speed"] = mt.time_to_speed(t, v, 10.0)
        return out
    out["stop_distance"] = mt.stop_distance(x, v)
    out["stop_time"] = mt.stop_time(t, v)
    if sc.raw:  # the friction model's peak [m/s²] as μ_peak at g
        mu = case.friction.peak / scenarios.G
    else:  # the surface's, before the road's profile
        mu = surface(sc.surface).mu_peak * mu_scale
    if case.road.uniform:
        out["ideal"] = mt.ideal_stop(case.v0, mu, scenarios.G)
    else:
        out["ideal"] = mt.ideal_stop_on_road(case.v0, mu, case.road.level_scale, scenarios.G)
    out["stop_ratio"] = out["stop_distance"] / out["ideal"]
    out["mfdd"] = mt.mean_deceleration(x, v, case.v0)
    out["lock_time"] = mt.lock_time(t, v, vs)
    out["longest_lock"] = mt.longest_lock(t, v, vs)
    return out


def run_entry(entry: Entry) -> list[dict[str, Any]]:
    """The cell's rows, one per replicate: the entry, the replicate, its metrics, the
    wall time per run [s], the path ('batch' or 'one by one: why') and 'ok' or why the
    run failed."""
    from mjtraction.engines import simulate, simulate_batch

    sc = scenarios.load(entry.scenario)
    reps = entry.replicates
    cases = [
        sc.make_case(
            entry.spec,
            seed=r.seed,
            mass=r.mass,
            mu_scale=r.mu_scale,
            duration=entry.duration,
            full_info=FULL_INFO in entry.spec,
        )
        for r in reps
    ]
    opts = engine_options(cases, entry.engine)
    t0 = time.perf_counter()
    trajs: list[Any] = []
    errors: list[str] = []
    try:
        res = simulate_batch(cases, entry.engine, **opts)
        path = f"batch ({res.path})"
        for i in range(len(cases)):
            try:
                trajs.append(res.trajectory(i))
                errors.append("")
            except ValueError as e:
                trajs.append(None)
                errors.append(f"failed: {e}")
    except ValueError as e:  # the batched path does not take these cases
        path = f"one by one: {e}"
        trajs, errors = [], []
        for case in cases:
            try:
                trajs.append(simulate(case, entry.engine, **opts))
                errors.append("")
            except SimulationError as err:
                trajs.append(None)
                errors.append(f"failed: {err}")
    wall = (time.perf_counter() - t0) / len(cases)
    rows = []
    for rep, traj, why in zip(reps, trajs, errors, strict=True):
        row: dict[str, Any] = {
            "controller": entry.label,
            "spec": sc.controller_spec(entry.spec, mass=rep.mass, mu_scale=rep.mu_scale),
            "scenario": entry.scenario,
            "kind": sc.kind,
            "engine": entry.engine,
            "seed": rep.seed,
            "mass": rep.mass if rep.mass is not None else math.nan,
            "mu_scale": rep.mu_scale,
            "status": why or "ok",
            "path": path,
            "wall_s": wall,
        }
        if traj is not None:
            row.update(row_metrics(sc, traj, rep.mu_scale))
        rows.append(row)
    return rows
