"""Running the paper's cases and studies on the engines, and what they measure.

:func:`run_studies` runs the paper's cases on every engine, the describing-function study
(critical step of law (18), the unstable periodic orbit's amplitude and frequency), a few
extra runs the claims need, the (step × observer level) map and the law (18) sweep maps,
and returns them as a :class:`Reproduction` (claims still empty: :mod:`.claims` judges).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mjtraction.analysis.describing import (
    critical_amplitude,
    critical_gain,
    critical_step,
    limit_cycle_frequency,
)
from mjtraction.case import Case, Trajectory
from mjtraction.closedloop import metrics
from mjtraction.control.laws import linear_law
from mjtraction.engines import simulate
from mjtraction.paper.cases import ENGINE_DT, minimum_time, paper_cases, slip_case
from mjtraction.paper.observermap import observer_outcome, run_observer_map
from mjtraction.paper.records import DFStudy, Reproduction, Settings

__all__ = [
    "df_engine_study",
    "measure_periodic_orbit",
    "minimum_time",
    "observer_outcome",
    "run_df_study",
    "run_observer_map",
    "run_pd_maps",
    "run_studies",
    "settling_time",
]


REPORT_SCENARIOS = ("brake-wet", "launch-snow")
"""The benchmark scenarios the report carries (the library's: ``mjtraction bench-control``)."""


def settling_time(traj: Trajectory, band: float = 0.02) -> float:
    """First time [s] after which |x − x_r| stays within ``band``·|x_r|; inf if never.

    :func:`mjtraction.closedloop.metrics.settling_time` (the one definition), with inf
    instead of NaN for a run that ends outside the band, as the report prints it.
    """
    ts = metrics.settling_time(traj.t, traj.x, traj.case.x_r, band)
    return math.inf if math.isnan(ts) else float(ts)


def measure_periodic_orbit(traj: Trajectory, skip: int = 1, count: int = 4) -> tuple[float, float]:
    """(period [s], slip amplitude [m/s]) of the oscillation a near-critical run shadows.

    A step just inside the critical step of law (18) follows the unstable periodic orbit
    for several cycles before it decays. The orbit shows as a plateau of equal |v_s| peaks,
    one per half period: we skip the first ``skip`` (the start-up transient) and take the
    next ``count``: amplitude = their median, period = twice their mean spacing.
    """
    from scipy.signal import find_peaks

    dt = float(traj.t[1] - traj.t[0])
    peaks, _ = find_peaks(np.abs(traj.v_s), distance=max(1, round(0.5 / dt)), prominence=0.1)
    use = peaks[skip : skip + count]
    if len(use) < count:
        return math.nan, math.nan
    period = 2.0 * float(np.mean(np.diff(traj.t[use])))
    return period, float(np.median(np.abs(traj.v_s[use])))


def _engine_case(case: Case, engine: str) -> Case:
    return case.replace(output_dt=ENGINE_DT[engine])


def _options(engine: str) -> dict:
    return {"contact": "injected"} if engine == "mujoco" else {}


def _run(case: Case, engine: str) -> Trajectory:
    return simulate(_engine_case(case, engine), engine, **_options(engine))


def _df_base(friction: str, quick: bool) -> Case:
    return Case.from_specs(friction=friction, x_r=1.0, duration=30.0 if quick else 40.0)


def df_engine_study(friction: str, engine: str, quick: bool) -> tuple:
    """One engine's half of the describing-function study of law (18) on ``friction``:
    (critical step [m], shadow run, orbit period [s], slip amplitude [m/s], (below, above)
    runs at 0.97 and 1.03 × the critical step). A plain function of plain data, so the
    reproduction runs the (friction, engine) pairs side by side on worker processes.

    The critical step is bisected to 1e-5 relative (1e-4 in quick mode): the report prints
    it to five digits, and the shadow run starts within 1e-5 of the boundary.
    """
    base = _df_base(friction, quick)
    rtol = 1e-4 if quick else 1e-5
    case = _engine_case(base, engine)
    xc = critical_step(case, engine, rtol=rtol, start=1.0, progress=False, **_options(engine))
    shadow = _run(base.replace(x_r=xc), engine)
    period, amp = measure_periodic_orbit(shadow)
    near = (
        _run(base.replace(x_r=0.97 * xc, duration=60.0), engine),
        _run(base.replace(x_r=1.03 * xc, duration=60.0), engine),
    )
    return xc, shadow, period, amp, near


def run_df_study(
    friction: str,
    engines: Sequence[str],
    quick: bool,
    errors: dict[str, str],
    tick: Callable,
    results: dict[str, Any] | None = None,
) -> DFStudy:
    """The describing-function study of law (18) on ``friction`` ('coulomb', 'soft-coulomb').

    An engine that fails is recorded in ``errors`` (key ``df-<friction>-<engine>``), not
    raised; ``tick(label)`` is called once per engine. results: engine -> what
    :func:`df_engine_study` returned (or the exception it raised), where already computed
    (the reproduction computes them in parallel); missing engines are computed here.
    """
    base = _df_base(friction, quick)
    model, ctrl = base.friction, linear_law(base.controller)  # law (18)
    n_star = critical_gain(base.plant, ctrl)
    a_star = critical_amplitude(model, base.plant, ctrl)
    omega = limit_cycle_frequency(base.plant, ctrl)
    crit, period, amp, near, shadow = {}, {}, {}, {}, {}
    for engine in engines:
        try:
            got = (results or {}).get(engine)
            if got is None:
                got = df_engine_study(friction, engine, quick)
            if isinstance(got, BaseException):
                raise got
            crit[engine], shadow[engine], period[engine], amp[engine], near[engine] = got
        except Exception as e:  # an engine that cannot run is reported, not fatal
            errors[f"df-{friction}-{engine}"] = f"{type(e).__name__}: {e}"
        tick(f"critical step {friction} {engine}")
    return DFStudy(friction, n_star, a_star, omega, crit, period, amp, near, shadow)


def _df_all(settings: Settings) -> dict[tuple[str, str], Any]:
    """df_engine_study for every (friction, engine) pair, on the sweep's worker pool (one
    worker per free core, at most one per pair); a pair that raises gives its exception."""
    import os

    from mjtraction.studies.pools import kill_pool, new_pool

    pairs = [(f, e) for f in settings.df_frictions for e in settings.engines]
    workers = min(len(pairs), len(os.sched_getaffinity(0)))
    if workers <= 1:
        return {}  # run_df_study computes them in order
    pool = new_pool(workers)
    try:
        futures = {p: pool.submit(df_engine_study, *p, settings.quick) for p in pairs}
        out: dict[tuple[str, str], Any] = {}
        for p, fut in futures.items():
            try:
                out[p] = fut.result()
            except Exception as e:  # reported by run_df_study against its engine
                out[p] = e
        pool.shutdown()
        return out
    except BaseException:
        kill_pool(pool)
        raise


def run_pd_maps(settings: Settings, errors: dict[str, str], progress: bool) -> dict:
    """Law (18) over step × G2 with the sweep machinery (batched engines), every engine."""
    from mjtraction.studies.sweep import pd_step_map

    maps = {}
    n = len(settings.pd_map_steps) * len(settings.pd_map_G2)
    for engine in settings.engines:
        try:
            maps[engine] = pd_step_map(
                engine,
                steps=settings.pd_map_steps,
                G2=settings.pd_map_G2,
                chunk_size=max(1, math.ceil(n / 2)),  # one chunk per core
                progress=progress,
            )
        except Exception as e:
            errors[f"pd_map-{engine}"] = f"{type(e).__name__}: {e}"
    return maps


def run_studies(
    settings: Settings | None = None,
    progress: bool = True,
    tick: Callable | None = None,
    after_cases: Callable[[dict[str, dict[str, Trajectory]]], None] | None = None,
    first: Sequence[str] = (),
) -> Reproduction:
    """Run the paper's cases, the describing-function study, the maps (claims left empty).

    progress: show a tqdm bar; tick: called once per finished task (no arguments);
    after_cases: called with the runs (key -> engine -> trajectory) of the paper cases
    whose keys are in ``first`` as soon as they exist (those run first; all of them where
    ``first`` is empty): the reproduction starts its videos there, in the background.
    """
    from tqdm.auto import tqdm

    settings = settings or Settings()
    cases = paper_cases()
    engines = settings.engines
    n_map = len(settings.map_steps) * len(settings.map_scales)
    total = len(cases) * len(engines) + len(settings.df_frictions) * len(engines) + n_map + 5
    bar = tqdm(total=total, desc="reproduce", unit="task", disable=not progress)

    def step(label: str = "") -> None:
        if label:
            bar.set_postfix_str(label, refresh=False)
        bar.update()
        if tick:
            tick()

    timings: dict[str, float] = {}
    errors: dict[str, str] = {}
    runs: dict[str, dict[str, Trajectory]] = {}
    t0 = time.perf_counter()
    early = [pc for pc in cases if pc.key in first]
    for pc in early + [pc for pc in cases if pc.key not in first]:
        runs[pc.key] = {}
        for engine in engines:
            try:
                runs[pc.key][engine] = _run(pc.case, engine)
            except Exception as e:
                errors[f"{pc.key}-{engine}"] = f"{type(e).__name__}: {e}"
            step(f"{pc.key} {engine}")
        if after_cases is not None and early and pc is early[-1]:
            after_cases({k.key: runs[k.key] for k in early})
    runs = {pc.key: runs[pc.key] for pc in cases}  # in the paper's order
    timings["paper cases"] = time.perf_counter() - t0
    if after_cases is not None and not early:
        after_cases(runs)

    t0 = time.perf_counter()
    pairs = _df_all(settings)
    df = {
        f: run_df_study(
            f, engines, settings.quick, errors, step, {e: pairs.get((f, e)) for e in engines}
        )
        for f in settings.df_frictions
    }
    timings["describing-function study"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    extra: dict[str, Trajectory] = {}
    # Matched observer against the measured slip velocity (section 3.3, first paragraph).
    extra["measured_slip"] = simulate(slip_case("soft-coulomb", None, 50.0, 60.0))
    extra["matched_observer"] = simulate(
        slip_case("soft-coulomb", "soft-coulomb:scale=1,K1=0,K2=1", 50.0, 60.0)
    )
    step("observer matched")
    # Law (22) for steps far beyond the critical step of (18): criterion (23).
    big = (10.0, 200.0) if settings.quick else (10.0, 200.0, 1000.0)
    for x_r in big:
        # Rest to rest, then the approach at the speed G1 e/G2 allows (x_r/4 s at G2 = 4).
        # Rounded up to the 0.05 s output grid (a duration is a whole number of outputs).
        dur = math.ceil((60.0 + 2.0 * minimum_time(x_r, 1.0) + x_r / 4.0) / 0.05) * 0.05
        case = slip_case("coulomb", None, x_r, dur).replace(output_dt=0.05)
        extra[f"slip_{x_r:g}"] = simulate(case)
    step("law (22) big steps")
    # Law (18) well above the critical step: every one should fail.
    xc = df["coulomb"].critical.get("analytic", 3.28)
    for k in (1.5, 3.0, 10.0):
        extra[f"pd_{k:g}xc"] = simulate(Case.from_specs(x_r=k * xc, duration=40.0))
    step("law (18) big steps")
    timings["extra runs"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    obs_map = run_observer_map(settings, step)
    timings["observer map"] = time.perf_counter() - t0
    step("claims")
    bar.close()

    t0 = time.perf_counter()
    pd_maps = run_pd_maps(settings, errors, progress)
    timings["law (18) maps (sweep)"] = time.perf_counter() - t0

    from mjtraction.paper.proved import run_proved

    t0 = time.perf_counter()
    proved = run_proved(pd_maps, errors)
    timings["proved regions (LMI)"] = time.perf_counter() - t0

    bench_rows: list = []
    if settings.bench and "mujoco" in engines:
        from mjtraction.studies import benchmark

        t0 = time.perf_counter()
        try:
            # MPC left out here: 1.5 ms per QP at 1 kHz would add ~40 s (bench-control has it)
            fast = {k: v for k, v in benchmark.CONTROLLERS.items() if k != "mpc"}
            # one (nominal) replicate per cell of two scenarios, a braking and a launch: the
            # realistic quarter car needs a 25 µs physics step and sensors whose speed
            # estimate runs in Python, ~3.5 s a run on 2 cores, so the whole library (13
            # scenarios, Monte-Carlo CIs) is bench-control's (measured: these 11 runs 40 s)
            bench_rows = benchmark.bench(
                fast, REPORT_SCENARIOS, engines=("mujoco",), samples=1, progress=progress
            )
        except Exception as e:  # beyond the paper: noted, never fatal to the reproduction
            errors["controller benchmark"] = f"{type(e).__name__}: {e}"
        timings["controller benchmark (mujoco)"] = time.perf_counter() - t0

    return Reproduction(
        settings,
        cases,
        runs,
        errors,
        df,
        obs_map,
        extra,
        pd_maps=pd_maps,
        bench=bench_rows,
        proved=proved,
        timings=timings,
    )
