"""The reproduction's data types: what to run (:class:`Settings`), what one run produced
(:class:`Reproduction`, with its :class:`DFStudy` and :class:`ObserverMap`), and the report's
rows (:class:`Claim`, numbers by :func:`fmt`). Plain data, importing no runner, so every
room of the paper package reads them and none imports another in a circle."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Trajectory
from mjtraction.paper.cases import ENGINE_DT, PaperCase

__all__ = ["AGREEMENTS", "Claim", "DFStudy", "ObserverMap", "Reproduction", "Settings", "fmt"]


AGREEMENTS = ("yes", "approximately", "no", "not run")  # the verdicts a Claim may carry


@dataclass(frozen=True)
class Claim:
    """One row of the report: the paper's claim, what we got, whether they agree."""

    section: str
    claim: str
    reproduced: str
    agree: str  # 'yes', 'no', 'approximately', or 'not run'
    note: str = ""

    def __post_init__(self) -> None:
        if self.agree not in AGREEMENTS:
            raise ValueError(f"agree must be one of {AGREEMENTS}, got {self.agree!r}")


def fmt(x: float, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits; NaN as 'n/a', infinity as '∞'."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}"


@dataclass(frozen=True)
class ObserverMap:
    """Outcomes over step command [m] × observer friction level [× true] (batched analytic).

    boundary: per level, the smallest failing step [m], bisected between the grid's last
    converging and first failing step to ``rtol``: the boundary lies in [lower, boundary]
    (NaN where the row does not fail inside the grid, or fails at its first step).
    """

    steps: NDArray
    scales: NDArray
    outcomes: NDArray  # shape (len(scales), len(steps)), 'converged'|'diverged'|'undecided'
    lower: NDArray = field(default_factory=lambda: np.empty(0))  # last converging step [m]
    boundary: NDArray = field(default_factory=lambda: np.empty(0))  # first failing [m]
    rtol: float = math.nan


@dataclass(frozen=True)
class Settings:
    """How much to run.

    engines: which engines ('analytic', 'mujoco'); quick: short runs and a small map
    (tests); videos: render the Fig. 6/7 videos; gl: MUJOCO_GL backend for the videos;
    map_steps, map_scales: the observer map's grid (step [m] × observer level [-]);
    map_rtol: relative width [-] to which each failing level's boundary is bisected;
    pd_map_steps, pd_map_G2: the sweep of law (18) over step [m] × G2 [1/s], both engines;
    video_size: (width, height) [px]; fps: video frame rate [1/s].
    """

    engines: tuple[str, ...] = ("analytic", "mujoco")
    quick: bool = False
    videos: bool = True
    gl: str | None = None
    map_steps: tuple[float, ...] = (2, 5, 10, 20, 35, 50, 75, 100)
    map_scales: tuple[float, ...] = (0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5, 1.75, 2, 2.5, 3)
    map_rtol: float = 0.01  # relative width of each level's bisected boundary [-]
    video_size: tuple[int, int] = (960, 432)  # one case: 3-D view 576 px, charts 384 px
    fps: int = 30
    df_frictions: tuple[str, ...] = ("coulomb", "soft-coulomb")
    pd_map_steps: tuple[float, ...] = tuple(np.linspace(0.5, 8.0, 16).round(4))
    pd_map_G2: tuple[float, ...] = tuple(np.linspace(0.5, 4.0, 16).round(4))
    bench: bool = True  # the controller benchmark beyond the paper (MuJoCo engine)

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
        if not 1e-6 <= self.map_rtol <= 1:
            raise ValueError(f"map_rtol must be in [1e-6, 1], got {self.map_rtol!r}")
        if "coulomb" not in self.df_frictions or not set(self.df_frictions) <= {
            "coulomb",
            "soft-coulomb",
        }:
            raise ValueError("df_frictions must include 'coulomb' and may add 'soft-coulomb'")

    @classmethod
    def quick_settings(cls, **changes) -> Settings:
        """Small and fast: a 3 × 3 map, coarser bisection, Coulomb only, analytic, no videos."""
        base: dict[str, Any] = dict(
            engines=("analytic",),
            quick=True,
            videos=False,
            map_steps=(5.0, 50.0, 100.0),
            map_scales=(0.5, 1.0, 3.0),
            map_rtol=0.05,
            video_size=(160, 96),
            fps=10,
            df_frictions=("coulomb",),
            pd_map_steps=(1.0, 3.0, 6.0),
            pd_map_G2=(1.0, 2.0),
            bench=False,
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
    bench: list = field(default_factory=list)  # rows of mjtraction.studies.benchmark (MuJoCo)
    proved: dict = field(default_factory=dict)  # mjtraction.paper.proved.run_proved
    claims: list[Claim] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    wall_time: float = math.nan  # [s] the whole run, start to the report (reproduce sets it)
