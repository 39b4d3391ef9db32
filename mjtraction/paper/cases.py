"""The paper's case study as data: Figures 5-9 as :class:`PaperCase` objects.

Each is a :class:`Case` with the parameters the paper states, what the paper says happens,
and what we had to choose where it is silent. The constants are those choices.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from mjtraction.case import Case

__all__ = [
    "ENGINE_DT",
    "OBSERVER_OVER",
    "OBSERVER_UNDER",
    "STEP_ABOVE",
    "U_MAX",
    "PaperCase",
    "minimum_time",
    "paper_cases",
    "slip_case",
]

U_MAX = 10.0  # torque limit of Figures 7-9 [m/s²]; the paper gives none (our choice)
STEP_ABOVE = 3.5  # Fig. 6 step just above our measured critical step (~3.28)
OBSERVER_UNDER, OBSERVER_OVER = 0.8, 2.0  # Fig. 8 observer levels (× true g·μmax)
ENGINE_DT = {"analytic": 0.01, "mujoco": 0.001}  # output interval / physics step [s]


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


def minimum_time(x_r: float, a_max: float) -> float:
    """Rest-to-rest time [s] over x_r [m] with |acceleration| <= a_max [m/s²] (bang-bang)."""
    return 2.0 * math.sqrt(abs(x_r) / a_max)


def slip_case(friction: str, observer: str | None, x_r: float, duration: float) -> Case:
    """Law (22) at the paper's gains with torque limit :data:`U_MAX`.

    friction, observer: specs as for :meth:`Case.from_specs`; x_r: step [m];
    duration: [s].
    """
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
    pd: dict[str, Any] = dict(
        c=1.0, g_mu_max=1.0, friction="coulomb", controller="pd:G1=1,G2=1.414"
    )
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
            slip_case("coulomb", None, 50.0, 40),
            "converged",
            "step 50 with law (22) G1=1, G2=4, G3=25: 'performance is excellent, close to "
            "time optimal', although the torque saturates",
            f"torque limit u_max = {U_MAX:g} m/s² (the paper gives none)",
        ),
        PaperCase(
            "fig8a",
            "Figure 8 (underestimated)",
            f"law (22) with observer at {OBSERVER_UNDER:g}× the true friction, step 50",
            slip_case("soft-coulomb", obs.format(s=OBSERVER_UNDER), 50.0, 60),
            "converged",
            "friction underestimated in the observer: 'performance is quite good'",
            f"soft Coulomb (sharpness 100 s/m) in plant and observer; observer level "
            f"{OBSERVER_UNDER:g}; K1 = 0, K2 = 1 (not given in the paper); u_max = {U_MAX:g}",
        ),
        PaperCase(
            "fig8b",
            "Figure 8 counterpart (overestimated)",
            f"law (22) with observer at {OBSERVER_OVER:g}× the true friction, step 50",
            slip_case("soft-coulomb", obs.format(s=OBSERVER_OVER), 50.0, 60),
            "diverged",
            "friction overestimated in the observer: 'unstable for sufficiently large "
            "reference inputs'",
            f"observer level {OBSERVER_OVER:g}; otherwise as Figure 8",
        ),
        PaperCase(
            "fig9",
            "Figure 9",
            f"plant on hysteresis (8)-(9), observer soft Coulomb at {OBSERVER_UNDER:g}, step 50",
            slip_case("friedland", obs.format(s=OBSERVER_UNDER), 50.0, 60),
            "converged",
            "observer friction not matched to the 'true' model: 'the effect on performance "
            "is scarcely noticeable'",
            "eq. (8) in its odd form (erratum E5), F = g·μmax/2, decay 0.1 s/m, K = 100 1/s; "
            f"observer as Figure 8 ({OBSERVER_UNDER:g}×)",
        ),
    )
