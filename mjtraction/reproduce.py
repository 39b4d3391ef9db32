"""The paper's case study (Figures 5-9 and its describing-function claims), run and judged.

What a reader of Friedland's paper wants first: its cases run on both engines, every claim
beside the number this run measured, and an honest verdict. Nothing in the report is typed
in by hand: each "reproduced" entry is computed from the simulations of the same run.

Three pieces, each plain data in and out:

- :func:`paper_cases` — the paper's runs as :class:`PaperCase` objects (a :class:`Case`
  plus what the paper says happens and what we had to choose where it is silent);
- :func:`run_reproduction` — runs them on the engines, the describing-function study
  (critical step of law (18), the unstable periodic orbit's amplitude and frequency), the
  (step × observer level) map, and the paper's claims as :class:`Claim` rows;
- :func:`reproduce` — all of that plus figures, videos and ``report.md``/``report.html``.
"""

from __future__ import annotations

import base64
import html
import math
import os
import platform
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .analysis import (
    critical_amplitude,
    critical_gain,
    critical_step,
    describing_function,
    is_stable,
    limit_cycle_frequency,
    outcome,
    printed_slip_criterion,
)
from .atomic import save_figure, write_text
from .case import Case, Trajectory
from .engines import simulate
from .laws import SlipController

__all__ = [
    "Claim",
    "DFStudy",
    "ObserverMap",
    "PaperCase",
    "Reproduction",
    "Settings",
    "measure_periodic_orbit",
    "paper_cases",
    "reproduce",
    "run_reproduction",
    "settling_time",
]

U_MAX = 10.0  # torque limit of Figures 7-9 [m/s²]; the paper gives none (our choice)
STEP_ABOVE = 3.5  # Fig. 6 step just above our measured critical step (~3.28)
OBSERVER_UNDER, OBSERVER_OVER = 0.8, 2.0  # Fig. 8 observer levels (× true g·μmax)
ENGINE_DT = {"analytic": 0.01, "mujoco": 0.001}  # output interval / physics step [s]


# --------------------------------------------------------------------------- the cases
@dataclass(frozen=True)
class PaperCase:
    """One run of the paper's case study.

    key: file-name stem (``fig6b``); figure: the paper's figure it reproduces;
    paper_outcome: what the paper reports for it ('converged' or 'diverged');
    claim: the paper's words; choice: what we had to choose ('' if nothing).
    """

    key: str
    figure: str
    title: str
    case: Case
    paper_outcome: str
    claim: str
    choice: str = ""

    def __post_init__(self) -> None:
        if self.paper_outcome not in ("converged", "diverged"):
            raise ValueError(
                f"paper_outcome must be 'converged' or 'diverged', got {self.paper_outcome!r}"
            )
        if not re.fullmatch(r"[a-z0-9_]+", self.key):
            raise ValueError(f"key must be a lower-case file stem, got {self.key!r}")


def _slip_case(friction: str, observer: str | None, x_r: float, duration: float) -> Case:
    return Case.from_specs(
        friction=friction,
        controller="slip",
        observer=observer,
        u_max=U_MAX,
        x_r=x_r,
        duration=duration,
    )


def paper_cases() -> tuple[PaperCase, ...]:
    """The paper's Figures 5-9 as cases, with the parameters it states.

    Durations are what the outcomes need (a quick run keeps them: analytic runs are cheap).
    """
    pd = dict(c=1.0, g_mu_max=1.0, friction="coulomb", controller="pd:G1=1,G2=1.414")
    obs = "soft-coulomb:scale={s:g},K1=0,K2=1"
    return (
        PaperCase(
            "fig5",
            "Figure 5",
            "law (18), Coulomb, step 1.0",
            Case.from_specs(**pd, x_r=1.0, duration=30),
            "converged",
            "step 1.0 is 'well within the region of convergence'",
        ),
        PaperCase(
            "fig6a",
            "Figure 6 (as stated)",
            "law (18), Coulomb, step 3.1",
            Case.from_specs(**pd, x_r=3.1, duration=60),
            "diverged",
            "step 3.1 is 'slightly too large to be accommodated by the coefficient of friction'",
        ),
        PaperCase(
            "fig6b",
            "Figure 6 (above our boundary)",
            f"law (18), Coulomb, step {STEP_ABOVE:g}",
            Case.from_specs(**pd, x_r=STEP_ABOVE, duration=40),
            "diverged",
            "a step slightly too large diverges (the paper's Figure 6 behaviour)",
            f"step {STEP_ABOVE:g}, just above the critical step this run measures, because "
            "the paper's 3.1 converges here",
        ),
        PaperCase(
            "fig7",
            "Figure 7",
            "law (22), Coulomb, step 50, torque saturation",
            _slip_case("coulomb", None, 50.0, 40),
            "converged",
            "step 50 with law (22) G1=1, G2=4, G3=25: 'performance is excellent, close to "
            "time optimal', although the torque saturates",
            f"torque limit u_max = {U_MAX:g} m/s² (the paper gives none)",
        ),
        PaperCase(
            "fig8a",
            "Figure 8 (underestimated)",
            f"law (22) with observer at {OBSERVER_UNDER:g}× the true friction, step 50",
            _slip_case("soft-coulomb", obs.format(s=OBSERVER_UNDER), 50.0, 60),
            "converged",
            "friction underestimated in the observer: 'performance is quite good'",
            f"soft Coulomb (sharpness 100 s/m) in plant and observer; observer level "
            f"{OBSERVER_UNDER:g}; K1 = 0, K2 = 1 (not given in the paper); u_max = {U_MAX:g}",
        ),
        PaperCase(
            "fig8b",
            "Figure 8 counterpart (overestimated)",
            f"law (22) with observer at {OBSERVER_OVER:g}× the true friction, step 50",
            _slip_case("soft-coulomb", obs.format(s=OBSERVER_OVER), 50.0, 60),
            "diverged",
            "friction overestimated in the observer: 'unstable for sufficiently large "
            "reference inputs'",
            f"observer level {OBSERVER_OVER:g}; otherwise as Figure 8",
        ),
        PaperCase(
            "fig9",
            "Figure 9",
            f"plant on hysteresis (8)-(9), observer soft Coulomb at {OBSERVER_UNDER:g}, step 50",
            _slip_case("friedland", obs.format(s=OBSERVER_UNDER), 50.0, 60),
            "converged",
            "observer friction not matched to the 'true' model: 'the effect on performance "
            "is scarcely noticeable'",
            "eq. (8) in its odd form (erratum E5), F = g·μmax/2, decay 0.1 s/m, K = 100 1/s; "
            f"observer as Figure 8 ({OBSERVER_UNDER:g}×)",
        ),
    )


# --------------------------------------------------------------------------- measurements
def settling_time(traj: Trajectory, band: float = 0.02) -> float:
    """First time [s] after which |x − x_r| stays within ``band``·|x_r| (inf if never)."""
    err = np.abs(traj.x - traj.case.x_r)
    outside = np.nonzero(err > band * abs(traj.case.x_r))[0]
    if len(outside) == 0:
        return float(traj.t[0])
    if outside[-1] == len(err) - 1:
        return math.inf
    return float(traj.t[outside[-1] + 1])


def minimum_time(x_r: float, a_max: float) -> float:
    """Rest-to-rest time [s] over x_r [m] with |acceleration| <= a_max [m/s²] (bang-bang)."""
    return 2.0 * math.sqrt(abs(x_r) / a_max)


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


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Settings:
    """How much to run.

    engines: which engines ('analytic', 'mujoco'); quick: short runs and a small map
    (tests); videos: render the Fig. 6/7 videos; gl: MUJOCO_GL backend for the videos;
    map_steps, map_scales: the observer map's grid (step [m] × observer level [-]);
    pd_map_steps, pd_map_G2: the sweep of law (18) over step [m] × G2 [1/s], both engines;
    video_size: (width, height) [px]; fps: video frame rate [1/s].
    """

    engines: tuple[str, ...] = ("analytic", "mujoco")
    quick: bool = False
    videos: bool = True
    gl: str | None = None
    map_steps: tuple[float, ...] = (2, 5, 10, 20, 35, 50, 75, 100)
    map_scales: tuple[float, ...] = (0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5, 1.75, 2, 2.5, 3)
    video_size: tuple[int, int] = (640, 360)
    fps: int = 30
    df_frictions: tuple[str, ...] = ("coulomb", "soft-coulomb")
    pd_map_steps: tuple[float, ...] = tuple(np.linspace(0.5, 8.0, 16).round(4))
    pd_map_G2: tuple[float, ...] = tuple(np.linspace(0.5, 4.0, 16).round(4))

    def __post_init__(self) -> None:
        bad = [e for e in self.engines if e not in ENGINE_DT]
        if bad or not self.engines:
            raise ValueError(f"engines must be a non-empty subset of {tuple(ENGINE_DT)}")
        if "analytic" not in self.engines:
            raise ValueError("engines must include 'analytic' (the reference the report uses)")
        if not self.map_steps or not self.map_scales:
            raise ValueError("map_steps and map_scales must not be empty")
        if any(s <= 0 for s in (*self.map_steps, *self.map_scales)):
            raise ValueError("map_steps and map_scales must be > 0")
        if "coulomb" not in self.df_frictions or not set(self.df_frictions) <= {
            "coulomb",
            "soft-coulomb",
        }:
            raise ValueError("df_frictions must include 'coulomb' and may add 'soft-coulomb'")

    @classmethod
    def quick_settings(cls, **changes) -> Settings:
        """Small and fast: a 3 × 3 map, coarser bisection, Coulomb only, analytic, no videos."""
        base = dict(
            engines=("analytic",),
            quick=True,
            videos=False,
            map_steps=(5.0, 50.0, 100.0),
            map_scales=(0.5, 1.0, 3.0),
            video_size=(160, 96),
            fps=10,
            df_frictions=("coulomb",),
            pd_map_steps=(1.0, 3.0, 6.0),
            pd_map_G2=(1.0, 2.0),
        )
        base.update(changes)
        return cls(**base)


@dataclass(frozen=True)
class DFStudy:
    """Describing function (20)-(21) against simulation, law (18), one friction model.

    predicted: N* [1/s], A* [m/s], Ω [rad/s]; measured per engine: critical step [m],
    orbit period [s] and slip amplitude [m/s]; near: (below, above) trajectories around
    the critical step per engine (below converges, above does not).
    """

    friction: str
    n_star: float
    a_star: float
    omega: float
    critical: dict[str, float]
    period: dict[str, float]
    amplitude: dict[str, float]
    near: dict[str, tuple[Trajectory, Trajectory]]
    shadow: dict[str, Trajectory]


@dataclass(frozen=True)
class ObserverMap:
    """Outcomes over step command [m] × observer friction level [× true] (analytic)."""

    steps: NDArray
    scales: NDArray
    outcomes: NDArray  # shape (len(scales), len(steps)), 'converged'|'diverged'|'undecided'


@dataclass(frozen=True)
class Claim:
    """One row of the report: the paper's claim, what we got, whether they agree."""

    section: str
    claim: str
    reproduced: str
    agree: str  # 'yes', 'no', 'approximately', or 'not run'
    note: str = ""


@dataclass
class Reproduction:
    """Everything one run produced (trajectories, studies, claims, files, timings)."""

    settings: Settings
    cases: tuple[PaperCase, ...]
    runs: dict[str, dict[str, Trajectory]]
    errors: dict[str, str]
    df: dict[str, DFStudy]
    obs_map: ObserverMap
    extra: dict[str, Trajectory]
    pd_maps: dict = field(default_factory=dict)  # engine -> sweep Dataset of law (18)
    claims: list[Claim] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- running
def _engine_case(case: Case, engine: str) -> Case:
    return case.replace(dt=ENGINE_DT[engine])


def _options(engine: str) -> dict:
    return {"contact": "injected"} if engine == "mujoco" else {}


def _run(case: Case, engine: str) -> Trajectory:
    return simulate(_engine_case(case, engine), engine, **_options(engine))


def _df_study(
    friction: str, engines: Sequence[str], quick: bool, errors: dict[str, str], tick
) -> DFStudy:
    base = Case.from_specs(friction=friction, x_r=1.0, duration=30.0 if quick else 40.0)
    model = base.friction
    n_star = critical_gain(base.plant, base.controller)
    a_star = critical_amplitude(model, base.plant, base.controller)
    omega = limit_cycle_frequency(base.plant, base.controller)
    crit, period, amp, near, shadow = {}, {}, {}, {}, {}
    for engine in engines:
        rtol = {"analytic": 1e-6, "mujoco": 1e-6}[engine] * (100 if quick else 1)
        try:
            case = _engine_case(base, engine)
            xc = critical_step(
                case, engine, rtol=rtol, start=1.0, progress=False, **_options(engine)
            )
            crit[engine] = xc
            shadow[engine] = _run(base.replace(x_r=xc), engine)
            period[engine], amp[engine] = measure_periodic_orbit(shadow[engine])
            near[engine] = (
                _run(base.replace(x_r=0.97 * xc, duration=60.0), engine),
                _run(base.replace(x_r=1.03 * xc, duration=60.0), engine),
            )
        except Exception as e:  # an engine that cannot run is reported, not fatal
            errors[f"df-{friction}-{engine}"] = f"{type(e).__name__}: {e}"
        tick(f"critical step {friction} {engine}")
    return DFStudy(friction, n_star, a_star, omega, crit, period, amp, near, shadow)


def _observer_map(settings: Settings, tick) -> ObserverMap:
    steps = np.asarray(settings.map_steps, dtype=float)
    scales = np.asarray(settings.map_scales, dtype=float)
    out = np.empty((len(scales), len(steps)), dtype=object)
    for i, s in enumerate(scales):
        for j, x_r in enumerate(steps):
            # Long enough to settle: four minimum times 2√x_r plus room for a slow
            # (underestimating) observer; 0.25× at step 100 needs about 70 s. Rounded up
            # to the 0.02 s output grid (a duration is a whole number of outputs).
            duration = math.ceil((40.0 + 4.0 * minimum_time(x_r, 1.0)) / 0.02) * 0.02
            case = _slip_case(
                "soft-coulomb", f"soft-coulomb:scale={s:g},K1=0,K2=1", x_r, duration
            ).replace(dt=0.02)
            try:
                out[i, j] = outcome(simulate(case))
            except Exception:  # a runaway is divergence (SimulationError, state past bound)
                out[i, j] = "diverged"
            tick(f"map {s:g}x, step {x_r:g}")
    return ObserverMap(steps, scales, out.astype(str))


def _pd_maps(settings: Settings, errors: dict[str, str], progress: bool) -> dict:
    """Law (18) over step × G2 with the sweep machinery (batched engines), every engine."""
    from .sweep import pd_step_map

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


def run_reproduction(
    settings: Settings | None = None, progress: bool = True, tick: Callable | None = None
) -> Reproduction:
    """Run the paper's cases, the describing-function study, the map; judge the claims."""
    from tqdm.auto import tqdm

    settings = settings or Settings()
    cases = paper_cases()
    engines = settings.engines
    n_map = len(settings.map_steps) * len(settings.map_scales)
    total = len(cases) * len(engines) + len(settings.df_frictions) * len(engines) + n_map + 4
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
    for pc in cases:
        runs[pc.key] = {}
        for engine in engines:
            try:
                runs[pc.key][engine] = _run(pc.case, engine)
            except Exception as e:
                errors[f"{pc.key}-{engine}"] = f"{type(e).__name__}: {e}"
            step(f"{pc.key} {engine}")
    timings["paper cases"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    df = {f: _df_study(f, engines, settings.quick, errors, step) for f in settings.df_frictions}
    timings["describing-function study"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    extra: dict[str, Trajectory] = {}
    # Matched observer against the measured slip velocity (section 3.3, first paragraph).
    extra["measured_slip"] = simulate(_slip_case("soft-coulomb", None, 50.0, 60.0))
    extra["matched_observer"] = simulate(
        _slip_case("soft-coulomb", "soft-coulomb:scale=1,K1=0,K2=1", 50.0, 60.0)
    )
    step("observer matched")
    # Law (22) for steps far beyond the critical step of (18): criterion (23).
    big = (10.0, 200.0) if settings.quick else (10.0, 200.0, 1000.0)
    for x_r in big:
        # Rest to rest, then the approach at the speed G1 e/G2 allows (x_r/4 s at G2 = 4).
        # Rounded up to the 0.05 s output grid (a duration is a whole number of outputs).
        dur = math.ceil((60.0 + 2.0 * minimum_time(x_r, 1.0) + x_r / 4.0) / 0.05) * 0.05
        extra[f"slip_{x_r:g}"] = simulate(
            _slip_case("coulomb", None, x_r, dur).replace(output_dt=0.05)
        )
    step("law (22) big steps")
    # Law (18) well above the critical step: every one should fail.
    xc = df["coulomb"].critical.get("analytic", 3.28)
    for k in (1.5, 3.0, 10.0):
        extra[f"pd_{k:g}xc"] = simulate(Case.from_specs(x_r=k * xc, duration=40.0))
    step("law (18) big steps")
    timings["extra runs"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    obs_map = _observer_map(settings, step)
    timings["observer map"] = time.perf_counter() - t0
    step("claims")
    bar.close()

    t0 = time.perf_counter()
    pd_maps = _pd_maps(settings, errors, progress)
    timings["law (18) maps (sweep)"] = time.perf_counter() - t0

    rep = Reproduction(
        settings, cases, runs, errors, df, obs_map, extra, pd_maps=pd_maps, timings=timings
    )
    rep.claims = judge_claims(rep)
    return rep


# --------------------------------------------------------------------------- claims
def _fmt(x: float, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}"


def _final_error(traj: Trajectory) -> float:
    n = max(1, len(traj.t) // 5)
    return float(np.max(np.abs(traj.x[-n:] - traj.case.x_r)))


def _outcomes(rep: Reproduction, key: str) -> dict[str, str]:
    return {e: outcome(t) for e, t in rep.runs.get(key, {}).items()}


def _describe(rep: Reproduction, key: str) -> str:
    parts = []
    for engine in rep.settings.engines:
        traj = rep.runs.get(key, {}).get(engine)
        if traj is None:
            parts.append(f"{engine}: not run ({rep.errors.get(f'{key}-{engine}', '?')[:80]})")
        else:
            parts.append(
                f"{engine}: {outcome(traj)} (max |x − x_r| over the last 20 %: "
                f"{_fmt(_final_error(traj), 3)} m)"
            )
    return "; ".join(parts)


def _agree_outcome(rep: Reproduction, pc: PaperCase) -> str:
    got = _outcomes(rep, pc.key)
    if not got:
        return "not run"
    return "yes" if all(o == pc.paper_outcome for o in got.values()) else "no"


def judge_claims(rep: Reproduction) -> list[Claim]:
    """The paper's claims beside what this run measured."""
    claims: list[Claim] = []
    an = "analytic"

    # Figures 5-9: outcomes.
    notes = {
        "fig6a": "Our critical step of (18) is {xc} (Coulomb): the paper's 3.1 lies "
        "slightly inside the boundary, so it converges here. Figure 6b shows the divergence "
        "at a step just above our boundary.",
        "fig7": "",
    }
    xc = rep.df["coulomb"].critical.get(an, math.nan)
    for pc in rep.cases:
        note = notes.get(pc.key, "").format(xc=_fmt(xc))
        if pc.choice:
            note = (note + " " if note else "") + f"Our choice: {pc.choice}."
        claims.append(
            Claim(
                pc.figure,
                f"{pc.claim} → {pc.paper_outcome}",
                _describe(rep, pc.key),
                _agree_outcome(rep, pc),
                note,
            )
        )

    # Figure 7: close to time optimal, torque saturates.
    t7 = rep.runs["fig7"].get(an)
    if t7 is not None:
        ts = settling_time(t7)
        tmin = minimum_time(t7.case.x_r, t7.case.plant.g_mu_max)
        sat = float(np.sum(np.abs(t7.u) >= U_MAX * (1 - 1e-9)) * (t7.t[1] - t7.t[0]))
        ratio = ts / tmin
        claims.append(
            Claim(
                "Figure 7",
                "'close to time optimal'",
                f"2 % settling time {_fmt(ts)} s vs the friction-limited minimum time "
                f"2√(x_r/gμmax) = {_fmt(tmin)} s: ratio {ratio:.2f}",
                "yes" if ratio <= 1.5 else "no",
                "We call it close when the ratio is at most 1.5. The minimum time assumes "
                "the full traction g·μmax for acceleration and braking with no slip "
                "transients, which no feedback law reaches.",
            )
        )
        claims.append(
            Claim(
                "Figure 7",
                "'the control torque saturates'",
                f"|u| at u_max = {U_MAX:g} m/s² for {_fmt(sat, 3)} s (at the start, "
                "before the slip feedback takes over)",
                "yes" if sat > 0 else "no",
                "With G3 = 25 the slip term cuts the drive within a fraction of a second.",
            )
        )

    # Section 3.3: matched observer ≈ measured slip.
    a, b = rep.extra["measured_slip"], rep.extra["matched_observer"]
    dev = float(np.max(np.abs(a.x - b.x)) / a.case.x_r)
    claims.append(
        Claim(
            "Section 3.3",
            "with the observer's friction matched to the plant's, using v̂_s for v_s 'is "
            "scarcely noticeable'",
            f"max |x_observer − x_measured| = {100 * dev:.2g} % of the step (soft Coulomb, "
            f"step 50); outcomes {outcome(a)} / {outcome(b)}",
            "yes" if dev < 0.02 else "no",
            "Scarcely noticeable: below 2 % of the step, under a line width in the plots.",
        )
    )

    # Figure 9 vs Figure 8: mismatched model scarcely noticeable.
    t8, t9 = rep.runs["fig8a"].get(an), rep.runs["fig9"].get(an)
    if t8 is not None and t9 is not None:
        n = min(len(t8.t), len(t9.t))
        dev = float(np.max(np.abs(t8.x[:n] - t9.x[:n])) / t8.case.x_r)
        ts8, ts9 = settling_time(t8), settling_time(t9)
        claims.append(
            Claim(
                "Figure 9",
                "hysteresis plant vs soft-Coulomb plant (same observer): 'scarcely noticeable'",
                f"max |x_fig9 − x_fig8| = {100 * dev:.2g} % of the step; 2 % settling "
                f"{_fmt(ts9)} s vs {_fmt(ts8)} s",
                "yes" if dev < 0.02 else "approximately" if dev < 0.1 else "no",
                "Below 2 % of the step counts as scarcely noticeable, below 10 % as close.",
            )
        )

    # Observer map: underestimate safe, overestimate fails for large steps.
    m = rep.obs_map
    under = m.scales < 1.0
    over = m.scales > 1.0
    conv = m.outcomes == "converged"
    fail_over = []
    for i in np.nonzero(over)[0]:
        bad = np.nonzero(~conv[i])[0]
        if len(bad):
            fail_over.append((m.scales[i], m.steps[bad[0]], bool(conv[i, : bad[0]].all())))
    under_ok = bool(conv[under].all()) if under.any() else False
    under_txt = (
        "every underestimated level converged at every step"
        if under_ok
        else "underestimated levels not converging: "
        + ", ".join(
            f"{m.scales[i]:g}× at step {m.steps[j]:g} ({m.outcomes[i, j]})"
            for i, j in zip(*np.nonzero(under[:, None] & ~conv), strict=True)
        )
    )
    over_txt = (
        "; ".join(f"{s:g}× fails from step {x:g}" for s, x, _ in fail_over)
        or "no overestimated level failed"
    )
    small_ok = all(ok for *_, ok in fail_over)
    claims.append(
        Claim(
            "Section 3.3",
            "underestimated observer friction: good; overestimated: unstable for "
            "sufficiently large steps",
            f"map of {m.outcomes.size} runs (steps {', '.join(f'{s:g}' for s in m.steps)}; "
            f"levels {', '.join(f'{s:g}' for s in m.scales)}): {under_txt}; {over_txt}",
            "yes" if under_ok and fail_over and small_ok else "no",
            "'Failing' is diverged or undecided (still oscillating at the end). Every "
            "overestimated level that fails converges for the smaller steps: the failure "
            "needs a large step, as the paper says.",
        )
    )
    claims.extend(_df_claims(rep))
    return claims


def _df_claims(rep: Reproduction) -> list[Claim]:
    claims: list[Claim] = []
    engines = rep.settings.engines
    for fr, study in rep.df.items():
        name = {"coulomb": "Coulomb", "soft-coulomb": "soft Coulomb (sharpness 100 s/m)"}[fr]
        if not study.critical:
            continue
        crit = "; ".join(f"{e}: {_fmt(v)}" for e, v in study.critical.items())
        claims.append(
            Claim(
                "Eq. (20)",
                f"{name}: stable iff N(A) > G1/(c G2) = {_fmt(study.n_star)} 1/s, so the "
                f"unstable limit cycle has slip amplitude A* = {_fmt(study.a_star)} m/s",
                "periodic orbit shadowed at the critical step: slip amplitude "
                + "; ".join(f"{e}: {_fmt(v)} m/s" for e, v in study.amplitude.items())
                + f" (critical step {crit} m)",
                _approx(study.a_star, study.amplitude.values(), 0.3),
                "The describing function keeps only the first harmonic of a square-ish "
                "slip wave; agreement within 30 % is what it can give.",
            )
        )
        claims.append(
            Claim(
                "Eq. (21)",
                f"{name}: the limit cycle's frequency Ω = √(G1/c) = {_fmt(study.omega)} rad/s",
                "periodic orbit: "
                + "; ".join(
                    f"{e}: {_fmt(2 * math.pi / p)} rad/s (period {_fmt(p)} s)"
                    for e, p in study.period.items()
                ),
                _approx(study.omega, [2 * math.pi / p for p in study.period.values()], 0.15),
                "Within 15 % counts as agreement for a first-harmonic prediction.",
            )
        )
        ok = []
        for e in engines:
            if e in study.near:
                lo, hi = study.near[e]
                ok.append(f"{e}: 0.97·x_c {outcome(lo)}, 1.03·x_c {outcome(hi)}")
        good = all(
            outcome(lo) == "converged" and outcome(hi) != "converged"
            for lo, hi in study.near.values()
        )
        claims.append(
            Claim(
                "Section 3.2",
                f"{name}: the limit cycle is unstable (smaller errors decay, larger grow)",
                "; ".join(ok) or "not run",
                "yes" if good and ok else "no",
            )
        )
    xc = rep.df["coulomb"].critical.get("analytic", math.nan)
    big = [k for k in rep.extra if k.startswith("pd_")]
    outs = {k: outcome(rep.extra[k]) for k in big}
    claims.append(
        Claim(
            "Section 3.2",
            "law (18): for a sufficiently large step command no gains avoid slip and instability",
            "; ".join(f"step {rep.extra[k].case.x_r:.3g} ({k[3:]}): {o}" for k, o in outs.items()),
            "yes" if outs and all(o == "diverged" for o in outs.values()) else "no",
            f"Steps at multiples of the measured critical step x_c = {_fmt(xc)} m.",
        )
    )
    ctrl = SlipController()
    plant = rep.cases[3].case.plant
    n_grid = np.logspace(-6, 2, 200)
    derived = bool(np.all(is_stable(n_grid, plant, ctrl)))
    printed = bool(np.all(printed_slip_criterion(n_grid, plant, ctrl)))
    big = sorted((k for k in rep.extra if k.startswith("slip_")), key=lambda k: float(k[5:]))
    outs = {float(k[5:]): outcome(rep.extra[k]) for k in big}
    claims.append(
        Claim(
            "Eq. (23)",
            "law (22) with G3 > G1/c is stable for any describing-function gain N → 0: "
            "any step converges",
            f"criterion for N in [1e-6, 100] 1/s: printed (23) {'holds' if printed else 'fails'}"
            f", derived (c N + G3) G2 > G1 {'holds' if derived else 'fails'}; simulated "
            + ", ".join(f"step {x:g}: {o}" for x, o in outs.items())
            + f" (u_max = {U_MAX:g})",
            "yes"
            if derived and printed and outs and all(o == "converged" for o in outs.values())
            else "no",
            "Erratum E3: the printed polynomial puts G3 in the s coefficient; at the paper's "
            "gains both forms hold.",
        )
    )
    return claims


def _approx(predicted: float, measured, rel: float) -> str:
    vals = [v for v in measured if math.isfinite(v)]
    if not vals or not math.isfinite(predicted):
        return "not run"
    worst = max(abs(v - predicted) / abs(predicted) for v in vals)
    return "approximately" if worst <= rel else "no"


# --------------------------------------------------------------------------- figures
def _save_png(fig, path: Path) -> Path:
    return save_figure(fig, path, dpi=100)


def make_figures(rep: Reproduction, out: Path) -> dict[str, Path]:
    """Figures 5-9 (both engines overlaid), the describing-function study and the map."""
    import matplotlib.pyplot as plt

    from .plots import (
        ENGINE_STYLE,
        plot_describing_function,
        plot_near_critical,
        plot_outcome_map,
        plot_trajectory,
    )

    files: dict[str, Path] = {}
    for pc in rep.cases:
        axes = None
        fig = None
        for engine, traj in rep.runs.get(pc.key, {}).items():
            fig = plot_trajectory(
                traj,
                axes,
                label=f"{engine} ({outcome(traj)})",
                style=ENGINE_STYLE.get(engine, "-."),
                title=f"{pc.figure}: {pc.title}",
            )
            axes = fig.axes[:5]
        if fig is not None:
            files[pc.key] = _save_png(fig, out / f"{pc.key}.png")

    amps = np.logspace(-2, 2, 200)
    for fr, study in rep.df.items():
        model = Case.from_specs(friction=fr).friction
        fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout="constrained")
        plot_describing_function(
            amps,
            {fr: describing_function(model, amps).real},
            study.n_star,
            {fr: study.a_star},
            {e: a for e, a in study.amplitude.items() if math.isfinite(a)},
            ax=axes[0],
        )
        sub = axes[1].get_subplotspec().subgridspec(2, 1)
        axes[1].remove()
        pair = [fig.add_subplot(sub[0]), fig.add_subplot(sub[1])]
        if study.near:
            plot_near_critical(study.near, study.shadow, study.omega, study.a_star, axes=pair)
        fig.suptitle(f"Describing function vs simulation, law (18), {fr}", fontsize=10)
        files[f"df_{fr}"] = _save_png(fig, out / f"describing_function_{fr}.png")

    m = rep.obs_map
    files["observer_map"] = _save_png(
        plot_outcome_map(m.steps, m.scales, m.outcomes), out / "observer_map.png"
    )
    if rep.pd_maps:
        from .sweep import plot_stability_map

        fig, axes = plt.subplots(
            1,
            len(rep.pd_maps),
            figsize=(6.5 * len(rep.pd_maps), 4.5),
            layout="constrained",
            squeeze=False,
        )
        for ax, (engine, ds) in zip(axes[0], rep.pd_maps.items(), strict=True):
            plot_stability_map(
                ds,
                x="x_r",
                y="controller.G2",
                ax=ax,
                title=f"law (18), {engine}: outcome over G2 × step",
            )
        files["pd_map"] = _save_png(fig, out / "pd_map.png")
    return files


# --------------------------------------------------------------------------- videos
VIDEO_CASES = (("fig6b", "diverging"), ("fig7", "converging"))


def make_videos(rep: Reproduction, out: Path, progress: bool = True) -> dict[str, Path]:
    """MP4s of Fig. 6 (diverging) and Fig. 7 (converging), MuJoCo runs where available.

    Raises RenderError when no GL backend works (the caller notes it in the report).
    """
    from .render import VideoSettings, write_video

    size = rep.settings.video_size
    settings = VideoSettings(width=size[0], height=size[1], fps=rep.settings.fps)
    files = {}
    for key, _what in VIDEO_CASES:
        runs = rep.runs.get(key, {})
        traj = runs.get("mujoco") or runs.get("analytic")
        if traj is None:
            continue
        if rep.settings.quick:
            traj = _head(traj, 2.0)
        files[f"video_{key}"] = write_video(traj, out / f"{key}.mp4", settings)
    return files


def _head(traj: Trajectory, seconds: float) -> Trajectory:
    """The first ``seconds`` of a trajectory (for tiny test videos)."""
    n = int(np.searchsorted(traj.t, traj.t[0] + seconds, side="right"))
    cols = {k: (None if v is None else v[:n]) for k, v in traj.columns().items()}
    cols.setdefault("v_s_hat", None)
    return Trajectory(
        **cols, case=traj.case.replace(duration=float(traj.t[n - 1])), engine=traj.engine
    )


# --------------------------------------------------------------------------- report
def _inline_html(text: str) -> str:
    """The markdown subset the report uses inside a paragraph: `code`, **bold**, [a](b)."""
    s = html.escape(text, quote=False)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    s = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)
    return re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r'<a href="\2">\1</a>', s)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


class _Doc:
    """A report written once as Markdown and once as HTML, block by block."""

    def __init__(self) -> None:
        self.md: list[str] = []
        self.html: list[str] = []

    def heading(self, level: int, text: str) -> None:
        self.md.append(f"{'#' * level} {text}\n")
        self.html.append(f"<h{level}>{_inline_html(text)}</h{level}>")

    def para(self, text: str) -> None:
        self.md.append(text + "\n")
        self.html.append(f"<p>{_inline_html(text)}</p>")

    def bullets(self, items: Sequence[str]) -> None:
        self.md.append("\n".join(f"- {i}" for i in items) + "\n")
        self.html.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in items) + "</ul>")

    def table(self, header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
        self.md.append("\n".join(lines) + "\n")
        head = "".join(f"<th>{_inline_html(h)}</th>" for h in header)
        body = "".join(
            "<tr>"
            + "".join(f'<td class="{_agree_class(c)}">{_inline_html(c)}</td>' for c in r)
            + "</tr>"
            for r in rows
        )
        self.html.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")

    def image(self, path: Path, alt: str, root: Path) -> None:
        rel = path.relative_to(root).as_posix()
        self.md.append(f"![{alt}]({rel})\n")
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        self.html.append(
            f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_inline_html(alt)}</figcaption></figure>"
        )

    def video(self, path: Path, alt: str, root: Path) -> None:
        rel = path.relative_to(root).as_posix()
        self.md.append(f"[{alt}]({rel})\n")
        self.html.append(
            f'<figure><video controls width="640" src="{html.escape(rel)}"></video>'
            f"<figcaption>{_inline_html(alt)}</figcaption></figure>"
        )

    def markdown(self) -> str:
        return "\n".join(self.md)

    def to_html(self, title: str) -> str:
        style = (
            "body{font-family:sans-serif;max-width:72em;margin:2em auto;line-height:1.45}"
            "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #bbb;"
            "padding:4px 6px;vertical-align:top}th{background:#eee}img{max-width:100%}"
            "td.yes{background:#e3f6e3}td.no{background:#fbe3e3}td.approx{background:#fff4d6}"
            "code{background:#f3f3f3;padding:0 2px}"
        )
        return (
            f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>'
            f"{html.escape(title)}</title><style>{style}</style></head><body>\n"
            + "\n".join(self.html)
            + "\n</body></html>\n"
        )


def _agree_class(cell: str) -> str:
    return {"yes": "yes", "no": "no", "approximately": "approx"}.get(cell, "")


def _df_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    engines = rep.settings.engines
    header = ["quantity", "describing function", *[f"simulation: {e}" for e in engines]]
    rows = []
    for fr, st in rep.df.items():
        rows.append(
            [f"{fr}: critical step of (18) [m]", "— (gives amplitude, not step)"]
            + [_fmt(st.critical.get(e, math.nan)) for e in engines]
        )
        rows.append(
            [f"{fr}: slip amplitude of the unstable orbit [m/s]", _fmt(st.a_star)]
            + [_fmt(st.amplitude.get(e, math.nan)) for e in engines]
        )
        rows.append(
            [f"{fr}: orbit frequency [rad/s]", f"{_fmt(st.omega)} (eq. 21)"]
            + [_fmt(2 * math.pi / st.period[e]) if e in st.period else "n/a" for e in engines]
        )
    return header, rows


def _pd_map_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    from .sweep import critical_boundary

    bounds = {e: critical_boundary(ds) for e, ds in rep.pd_maps.items()}
    header = ["G2 [1/s]", *[f"critical step, {e} [m]" for e in bounds]]
    g2 = next(iter(bounds.values()))["controller.G2"].values
    rows = []
    for i, g in enumerate(g2):
        cells = []
        for b in bounds.values():
            lo, hi = float(b["lower"].values[i]), float(b["upper"].values[i])
            cells.append(f"{_fmt(lo)} to {_fmt(hi)}" if math.isfinite(hi) else f"> {_fmt(lo)}")
        rows.append([f"{g:g}", *cells])
    return header, rows


def _pd_map_agreement(rep: Reproduction) -> str:
    if not {"analytic", "mujoco"} <= set(rep.pd_maps):
        return ""
    from .sweep import compare_boundaries

    a, b = (rep.pd_maps[e].sortby("x_r") for e in ("analytic", "mujoco"))
    cmp = compare_boundaries(a, b)
    same = int(cmp["overlap"].values.sum())
    conv_a = (a["outcome"] == "converged").transpose("controller.G2", "x_r").values
    conv_b = (b["outcome"] == "converged").transpose("controller.G2", "x_r").values
    diff = conv_a != conv_b
    # A differing cell is "at the boundary" if the converged/failed switch of either engine
    # lies within one cell of it along the step axis.
    edge = np.zeros_like(diff)
    for conv in (conv_a, conv_b):
        switch = np.diff(conv.astype(int), axis=1) != 0
        edge[:, :-1] |= switch
        edge[:, 1:] |= switch
    at_edge = int((diff & edge).sum())
    return (
        f"The two engines' boundaries agree to the grid's resolution in {same} of "
        f"{cmp['overlap'].size} rows; {int(diff.sum())} of {diff.size} converged/failed "
        f"outcomes differ, {at_edge} of them next to a boundary. Larger maps: "
        "`mjtraction sweep` (docs/sweeps.md)."
    )


def _df_summary(rep: Reproduction) -> str:
    st = rep.df["coulomb"]
    a, p = st.amplitude.get("analytic", math.nan), st.period.get("analytic", math.nan)
    if not (math.isfinite(a) and math.isfinite(p)):
        return "no orbit was measured in this run"
    w = 2 * math.pi / p
    return (
        f"the simulated Coulomb orbit (analytic) is {abs(w / st.omega - 1):.0%} "
        f"{'slower' if w < st.omega else 'faster'} than Ω = √(G1/c) and its slip amplitude "
        f"{abs(a / st.a_star - 1):.0%} {'larger' if a > st.a_star else 'smaller'} than A*"
    )


def _errata_link(out: Path) -> str:
    errata = Path(__file__).resolve().parent.parent / "docs" / "errata.md"
    if errata.is_file():
        rel = os.path.relpath(errata, out.resolve())
        return f"[docs/errata.md]({Path(rel).as_posix()})"
    return "docs/errata.md of the mjtraction repository"


def _mujoco_c(rep: Reproduction) -> str:
    try:
        from .engines.cartmodel import C_ONE
    except Exception:  # MuJoCo not importable: the note is moot
        return "n/a (MuJoCo did not run)"
    return f"{C_ONE:g} (J = m r²/(c − 1))"


def write_report(rep: Reproduction, out: Path) -> tuple[Path, Path]:
    """report.md and report.html (figures embedded as data URIs) in ``out``."""
    doc = _Doc()
    doc.heading(1, "Reproduction of Friedland, *Aspects of Traction Control*")
    s = rep.settings
    total = sum(rep.timings.values())
    doc.para(
        f"Generated by `mjtraction reproduce` in {total:.0f} s "
        f"({'quick mode, ' if s.quick else ''}engines: {', '.join(s.engines)}; "
        f"Python {platform.python_version()}, {platform.machine()}). Every number below was "
        "computed in this run; the agree column compares it with what the paper states."
    )
    if rep.notes:
        doc.heading(2, "Notes on this run")
        doc.bullets(rep.notes)

    doc.heading(2, "Claims of the paper")
    n_yes = sum(c.agree == "yes" for c in rep.claims)
    n_app = sum(c.agree == "approximately" for c in rep.claims)
    n_no = sum(c.agree == "no" for c in rep.claims)
    doc.para(
        f"{len(rep.claims)} claims: {n_yes} agree, {n_app} agree approximately, {n_no} do not."
    )
    doc.table(
        ["where", "the paper says", "reproduced (this run)", "agree?", "notes"],
        [[c.section, c.claim, c.reproduced, c.agree, c.note] for c in rep.claims],
    )

    doc.heading(2, "Honest notes")
    xc = rep.df["coulomb"].critical.get("analytic", math.nan)
    t6 = rep.runs["fig6a"].get("analytic")
    fate = (
        f"{outcome(t6)} (2 % settling after {_fmt(settling_time(t6), 3)} s)"
        if t6 is not None
        else "not run"
    )
    doc.bullets(
        [
            f"**Figure 6.** With the stated parameters (c = 1, g·μmax = 1, G1 = 1, G2 = 1.414, "
            f"Coulomb) the largest converging step of law (18) is {_fmt(xc)} m here; the "
            f"paper's 3.1 is {fate}. We show 3.1 as stated (fig6a) and the divergence at "
            f"{STEP_ABOVE:g} m, just above our boundary (fig6b).",
            f"**Figure 7.** The paper says the torque saturates but gives no limit; we use "
            f"u_max = {U_MAX:g} m/s² (u = rτ/J, erratum E2) for Figures 7-9 and the map.",
            "**Figures 8-9.** The observer gains K1, K2 are not given; we use K1 = 0, K2 = 1 "
            "(the error dynamics do not depend on K1). The observer levels "
            f"({OBSERVER_UNDER:g}× and {OBSERVER_OVER:g}×) are our choice; the map below shows "
            "the whole range.",
            "**Describing function.** It predicts the boundary in kind (an unstable orbit at "
            "a finite slip amplitude, gone when the slip is fed back) and in number to within "
            f"its first-harmonic accuracy: {_df_summary(rep)}.",
            "**MuJoCo.** Friction is injected through the passive callback (`contact="
            f"injected`); c = 1 needs J → ∞, so MuJoCo runs c = {_mujoco_c(rep)}.",
        ]
    )
    doc.heading(2, "Errata")
    doc.para(
        "Six of the paper's printed equations have typographical errors; each is derived, "
        f"with the test that checks it, in {_errata_link(out)}:"
    )
    doc.bullets(
        [
            "E1: the derivation of eq. (13) writes ω for ω̇.",
            "E2: u = rτ/J, not τ/J.",
            "E3: the polynomial before (23) has G3 in the s coefficient; correct is s², so "
            "(23) should read (cN + G3)G2 > G1. At the paper's gains both hold.",
            "E4: 1/M = 1/m + r²/J, not J/r².",
            "E5: eq. (8) is not odd in (v, z); implemented as F(sgn v + sgn z)e^{-c|v|}.",
            "E6: μ in (25) stands for g·μ.",
        ]
    )

    doc.heading(2, "Figures 5-9")
    doc.para(
        "Each figure overlays the engines (analytic solid, MuJoCo dashed): position against "
        "the command (dotted), velocity, slip velocity (and the observer's estimate, dashed "
        "thin), the drive u = rτ/J, and the traction g·μ."
    )
    for pc in rep.cases:
        if pc.key in rep.files:
            doc.image(rep.files[pc.key], f"{pc.figure}: {pc.title}", out)

    doc.heading(2, "Describing function vs simulation")
    header, rows = _df_table(rep)
    doc.table(header, rows)
    doc.para(
        "The simulated orbit is the one a run started exactly at the critical step shadows "
        "for several cycles (bisection to a relative width of 1e-6): median |v_s| peak and "
        "twice the mean half-period."
    )
    for fr in rep.df:
        key = f"df_{fr}"
        if key in rep.files:
            doc.image(rep.files[key], f"Describing function vs simulation, {fr}", out)

    doc.heading(2, "Where the observer fails: step × observer friction level")
    m = rep.obs_map
    doc.para(
        f"Law (22), u_max = {U_MAX:g}, soft Coulomb plant and observer, analytic engine, "
        f"{m.outcomes.size} runs. Converged: within 1 % of the step over the last 20 % of the "
        "run; diverged: the error never got below the step; undecided: in between."
    )
    if "observer_map" in rep.files:
        doc.image(rep.files["observer_map"], "converge/diverge map", out)

    if rep.pd_maps:
        doc.heading(2, "Stability maps at scale: law (18) over step × G2")
        doc.para(
            "The critical-step boundary of law (18) (Coulomb, c = 1, G1 = 1) over the "
            "velocity gain G2, from `mjtraction.sweep.pd_step_map` on each engine's batched "
            f"form ({len(rep.settings.pd_map_steps)} steps × {len(rep.settings.pd_map_G2)} "
            "gains, 60 s runs). The black line is the boundary along the step axis."
        )
        if "pd_map" in rep.files:
            doc.image(rep.files["pd_map"], "law (18) stability maps", out)
        doc.table(*_pd_map_table(rep))
        summary = _pd_map_agreement(rep)
        if summary:
            doc.para(summary)

    doc.heading(2, "Videos")
    vids = [k for k in rep.files if k.startswith("video_")]
    if vids:
        for k in vids:
            key = k[len("video_") :]
            what = dict(VIDEO_CASES).get(key, "")
            doc.video(rep.files[k], f"{key}: {what} (red gate: the command; red wheel: slip)", out)
    else:
        doc.para("No videos in this run (see the notes above).")

    doc.heading(2, "Timings")
    doc.table(["phase", "wall time [s]"], [[k, f"{v:.1f}"] for k, v in rep.timings.items()])
    md = write_text(out / "report.md", doc.markdown())
    page = write_text(out / "report.html", doc.to_html("mjtraction: reproduction of Friedland"))
    return md, page


def reproduce(
    out: str | os.PathLike, settings: Settings | None = None, progress: bool = True
) -> Reproduction:
    """Everything: runs, figures, videos, report.md/report.html in ``out``.

    A missing engine or GL backend is noted in the report, not fatal: the analytic figures
    and the report always build.
    """
    settings = settings or Settings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    gl_error = None
    if settings.videos:
        from .render import RenderError, use_gl

        try:  # before anything imports mujoco: MuJoCo reads MUJOCO_GL only at import
            use_gl(settings.gl)
        except RenderError as e:
            gl_error = str(e)
    rep = run_reproduction(settings, progress=progress)
    for key, err in rep.errors.items():
        notes.append(f"{key} did not run: {err}")
    t0 = time.perf_counter()
    rep.files.update(make_figures(rep, out))
    rep.timings["figures"] = time.perf_counter() - t0
    if settings.videos:
        from .render import RenderError

        t0 = time.perf_counter()
        if gl_error is None:
            try:
                rep.files.update(make_videos(rep, out, progress))
            except RenderError as e:
                gl_error = str(e)
        if gl_error is not None:
            notes.append(f"Videos not rendered: {gl_error}")
        rep.timings["videos"] = time.perf_counter() - t0
    else:
        notes.append("Videos not requested in this run.")
    rep.notes = notes
    md, page = write_report(rep, out)
    rep.files["report_md"], rep.files["report_html"] = md, page
    return rep
