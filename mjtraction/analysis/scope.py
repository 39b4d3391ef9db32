"""What each analysis models, checked before it starts.

A case can hold more than an analysis's theory covers: a grade, a road profile, an initial
speed, sensors, an actuator, a four-wheel cart... An analysis that dropped such a feature
would answer for another case (a step "proved" to converge on a 30 % grade it slides down).
So each analysis declares here, once, what it models (a :class:`Scope`), and refuses every
other feature with a ValueError naming the option (the CLI: exit status 2, that one line)
before any work. The API functions and the CLI commands call the same :meth:`Scope.check`:

- :data:`PROVE`: :func:`mjtraction.analysis.regions.prove_case`, ``mjtraction prove``, and the
proved
  steps of :func:`mjtraction.studies.provedmap.proved_steps` (``proved-map``);
- :data:`DESCRIBING_FUNCTION`: :func:`mjtraction.studies.provedmap.predicted_step` (the predicted
  steps of ``proved-map`` and the atlas);
- :data:`CRITICAL_STEP`: :func:`mjtraction.analysis.describing.critical_step`, ``mjtraction
  critical-step`` (runs: it covers what the engines simulate).

A feature is named by its CLI option (``--grade``) and the Case field it sets
(``road.grade``). Features a Case cannot show (the engine, the vehicle, which options were
given on the command line) are passed by the CLI as ``given``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from mjtraction.control.laws import PDController, SlipController
from mjtraction.friction import Coulomb, Hysteresis, SoftCoulomb

if TYPE_CHECKING:
    from mjtraction.case import Case

__all__ = ["CRITICAL_STEP", "DESCRIBING_FUNCTION", "FEATURES", "PROVE", "Scope", "case_features"]

FEATURES: dict[str, str] = {
    "engine": "--engine",
    "contact": "--contact",
    "physics-dt": "--physics-dt",
    "dt": "--dt",
    "vehicle": "--vehicle",
    "drive": "--drive",
    "u-max": "--u-max (controller.u_max)",
    "observer": "--observer (Case.observer)",
    "control-dt": "--control-dt (Case.control_dt)",
    "road": "--road (Case.road's friction profile)",
    "grade": "--grade (Case.road.grade)",
    "rolling": "--rolling (Case.road.rolling)",
    "drag": "--drag (Case.road.drag)",
    "v0": "--v0 (Case.v0)",
    "sensors": "--sensors (Case.sensors)",
    "actuator": "--actuator (Case.actuator)",
    "estimator": "--estimator (Case.estimator)",
    "step": "--step",
    "duration": "--duration",
    "output-dt": "--output-dt",
}
"""Every case feature beyond the paper's loop (c, g·μmax, the friction and the law are
checked by type), in the order they are checked: key (the CLI option's name) -> label."""


def case_features(case: Case) -> list[str]:
    """The :data:`FEATURES` keys this Case sets away from the paper's loop (a uniform, level
    road without resistance, from rest, ideal devices, no observer or estimator, continuous
    time, no drive limit)."""
    road = case.road
    flags = {
        "u-max": getattr(case.controller, "u_max", None) is not None,
        "observer": case.observer is not None,
        "control-dt": case.control_dt is not None,
        "road": not road.uniform,
        "grade": road.grade != 0,
        "rolling": road.rolling != 0,
        "drag": road.drag != 0,
        "v0": case.v0 != 0,
        "sensors": not case.sensors.ideal,
        "actuator": not case.actuator.ideal,
        "estimator": case.estimator is not None,
    }
    return [k for k, on in flags.items() if on]


@dataclass(frozen=True)
class Scope:
    """What one analysis models.

    analysis: its name in messages ('prove'); theory: what answers ('the Popov/circle
    certificate'); covers: the :data:`FEATURES` keys it models (every other one is refused);
    why: per refused key, what the theory assumes instead ('it assumes a level road');
    frictions, controllers: the model and law types it covers (None: any); friction_note,
    controller_note: what to say when one is refused (friction_note's {name}: the model's);
    tracking: the law must drive x to x_r (``Controller.tracks``); instead: what to use
    for a refused case.
    """

    analysis: str
    theory: str
    covers: frozenset[str] = frozenset()
    why: Mapping[str, str] = field(default_factory=dict)
    frictions: tuple[type, ...] | None = None
    friction_note: str = ""
    controllers: tuple[type, ...] | None = None
    controller_note: str = ""
    tracking: bool = False
    instead: str = "drop it or use simulate"

    def __post_init__(self) -> None:
        unknown = (set(self.covers) | set(self.why)) - set(FEATURES)
        if unknown:
            raise ValueError(f"scope {self.analysis}: unknown features {sorted(unknown)}")

    def refusal(self, case: Case | None = None, given: Iterable[str] = ()) -> str | None:
        """The one-line reason this analysis cannot answer for ``case`` with the options
        ``given`` (keys of :data:`FEATURES`), or None where it models them all."""
        given = set(given)
        unknown = given - set(FEATURES)
        if unknown:
            raise ValueError(f"unknown case features {sorted(unknown)}")
        if case is not None:
            name = type(case.friction).__name__
            if self.frictions is not None and type(case.friction) not in self.frictions:
                spec = getattr(case.friction, "name", name)
                note = self.friction_note.format(name=spec)
                return self._line(f"--friction {spec} (Case.friction)", note)
            ctrl = case.controller
            label = f"--controller {getattr(ctrl, 'name', '') or type(ctrl).__name__}"
            if self.controllers is not None and not isinstance(ctrl, self.controllers):
                return self._line(f"{label} (Case.controller)", self.controller_note)
            if self.tracking and not getattr(ctrl, "tracks", True):
                return self._line(
                    f"{label} (Case.controller)",
                    "it does not drive x to x_r: no step to converge to",
                )
            given |= set(case_features(case))
        for key in FEATURES:
            if key in given and key not in self.covers:
                return self._line(FEATURES[key], self.why.get(key, "not part of its model"))
        return None

    def check(self, case: Case | None = None, given: Iterable[str] = ()) -> None:
        """A ValueError with :meth:`refusal`'s line where this analysis does not model the
        case; call it before any work."""
        line = self.refusal(case, given)
        if line is not None:
            raise ValueError(line)

    def _line(self, label: str, why: str) -> str:
        return f"{self.analysis}: {label} is not modelled by {self.theory} ({why}); {self.instead}"


_REDUCED = "it is about the reduced model (15)-(17); the MuJoCo cart is simulate's"
_ROAD: dict[str, str] = {
    "road": "it assumes a uniform road",
    "grade": "it assumes a level road: a grade is a constant force it does not include",
    "rolling": "it assumes no rolling resistance",
    "drag": "it assumes no aerodynamic drag",
    "vehicle": "it models the one-wheel cart",
    "drive": "it models the one-wheel cart",
    "sensors": "it assumes exact measurements",
    "actuator": "it assumes the drive acts at once, unlimited in rate",
    "estimator": "it has no friction estimator in the loop",
}

PROVE = Scope(
    "prove",
    "the Popov/circle certificate",
    covers=frozenset({"u-max", "v0", "step"}),
    why=_ROAD
    | {
        "engine": _REDUCED,
        "contact": _REDUCED,
        "physics-dt": _REDUCED,
        "observer": "it assumes the measured slip",
        "control-dt": "it is in continuous time",
        "duration": "a proof holds for all time; it has no run length",
        "output-dt": "a proof holds for all time; it has no output samples",
        "dt": "a proof holds for all time; it has no time step",
    },
    frictions=(Coulomb, SoftCoulomb, Hysteresis),
    friction_note="no sector bound for {name} friction: it covers the static models coulomb, "
    "soft-coulomb and hysteresis (circle criterion)",
    controllers=(PDController, SlipController),
    controller_note="it covers laws (18) pd and (22) slip",
)
"""The Lyapunov certificate of :mod:`mjtraction.analysis.regions`: laws (18) and (22) with their
drive
limit, a static sector friction, continuous time, measured slip, a uniform level road without
resistance. A start at speed v0 is covered: ξ0 = (−x_r, v0, 0) is proved where W(ξ0) <= ρ
(:meth:`mjtraction.analysis.regions.LyapunovCertificate.proves_start`)."""

DESCRIBING_FUNCTION = Scope(
    "describing function",
    "the describing function's predicted step (eqs. 19-21)",
    why=_ROAD
    | {
        "engine": _REDUCED,
        "u-max": "it linearises the loop without a drive limit",
        "observer": "it assumes the measured slip; use mjtraction.analysis.observerdf",
        "control-dt": "it is in continuous time",
        "v0": "it predicts a step from rest",
    },
    frictions=(Coulomb, SoftCoulomb),
    friction_note="it needs a static, single-valued friction (a real N(A)): coulomb or "
    "soft-coulomb; mjtraction.analysis.limitcycle.predict_limit_cycle balances the others",
    controllers=(PDController, SlipController),
    controller_note="it covers laws (18) pd and (22) slip",
    instead="drop it, or simulate (critical-step)",
)
"""The quasi-linear prediction of :func:`mjtraction.studies.provedmap.predicted_step`."""

CRITICAL_STEP = Scope(
    "critical-step",
    "the critical-step search",
    covers=frozenset(set(FEATURES) - {"step", "vehicle", "drive"}),
    why={
        "step": "the step is what it searches for, from --start",
        "vehicle": "it runs the one-wheel cart",
        "drive": "it runs the one-wheel cart",
    },
    tracking=True,
    instead="drop it, or run the cases with simulate",
)
"""The bisection on runs of :func:`mjtraction.analysis.describing.critical_step`: everything the
engines simulate, with a law that tracks the step."""
