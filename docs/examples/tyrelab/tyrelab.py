"""A user's plug-ins for mjtraction, outside the package (docs/extending.md walks through it).

- :class:`Burckhardt3`: Burckhardt's tyre curve μ(λ) = c1 (1 − e^(−c2 λ)) − c3 λ, as a scalar
  kernel (so the compiled paths can take it);
- :class:`PISlip`: a PI slip-ratio law whose integrator is its state;
- :class:`Ramp`: a road whose friction changes linearly over a stretch (a drying road);
- :func:`wet_to_dry`: a scenario launching onto that road.

Each is registered two ways: by the decorators below (active when this module is imported)
and by the entry points of the installed package (pyproject.toml beside this file, in groups
``mjtraction.friction``, ``mjtraction.controllers``, ``mjtraction.roads``,
``mjtraction.scenarios``), which mjtraction reads without this module being imported first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mjtraction import Controller, FrictionModel
from mjtraction.registry import (
    register_controller,
    register_friction,
    register_road,
    register_scenario,
)
from mjtraction.road import Profile
from mjtraction.scalar.kernel import kernel
from mjtraction.studies.scenarios import Scenario


def mu(c1: float, c2: float, c3: float, lam: float) -> float:
    """Burckhardt's μ(λ) [-]."""
    return c1 * (1.0 - math.exp(-c2 * lam)) - c3 * lam


@kernel(9)  # plain Python over floats, which numba compiles: so no call to mu() inside
def _force(level, c1, c2, c3, v_min, v_s, z, v, hold):
    rho = v_s / max(abs(v), v_min)
    lam = min(abs(rho), 1.0)  # Burckhardt fitted λ on [0, 1]
    top = min(math.log(c1 * c2 / c3) / c2, 1.0) if c3 > 0.0 else 1.0  # λ* where μ peaks
    mu_lam = c1 * (1.0 - math.exp(-c2 * lam)) - c3 * lam
    mu_top = c1 * (1.0 - math.exp(-c2 * top)) - c3 * top
    a = level * mu_lam / mu_top  # normalised: level is the peak traction [m/s²]
    return a if rho >= 0.0 else -a


@register_friction("burckhardt3")
@dataclass(frozen=True)
class Burckhardt3(FrictionModel):
    """μ(λ) = c1 (1 − e^(−c2 λ)) − c3 λ scaled to peak ``level`` [m/s²]; λ = |v_s| / max(|v|,
    v_min). c1, c2 [-] > 0, c3 [-] >= 0 with c1·c2 > c3; v_min [m/s] > 0."""

    c1: float = 1.2801
    c2: float = 23.99
    c3: float = 0.52
    v_min: float = 0.1

    name: ClassVar[str] = "burckhardt3"
    needs_velocity: ClassVar[bool] = True
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "c1", "c2", "c3", "v_min")
    force_kernel = _force

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.c1 > 0 and self.c2 > 0 and self.c3 >= 0 and self.v_min > 0):
            raise ValueError("burckhardt3: c1, c2, v_min must be > 0 and c3 >= 0")
        if self.c1 * self.c2 <= self.c3:
            raise ValueError("burckhardt3: c3 must be < c1·c2 (the curve rises from zero slip)")

    @property
    def peak(self) -> float:
        return self.level


@register_controller("pi-slip")
@dataclass(frozen=True)
class PISlip(Controller):
    """A PI slip-ratio law for launches, its integrator I the state [m/s²]:

        e = λ*·max(|v|, v_min) − v_s,   u = clip(Kp·e + I, 0, request),
        I ← clip(I + Ki·e·T, 0, request)   (clamped: no wind-up)

    request [m/s²] > 0; target λ* [-] > 0; Kp [1/s], Ki [1/s²]; v_min [m/s] > 0
    """

    request: float = 8.0
    target: float = 0.17
    Kp: float = 20.0
    Ki: float = 400.0
    v_min: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "pi-slip"
    uses_slip: ClassVar[bool] = True
    n_states: ClassVar[int] = 1
    tracks: ClassVar[bool] = False  # open loop in x: it launches, it does not seek x_r

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.request > 0 and self.target > 0 and self.v_min > 0):
            raise ValueError("pi-slip: request, target and v_min must be > 0")

    def update(self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: Any):
        dt = self._period(dt)
        e = self.target * np.maximum(np.abs(v), self.v_min) - v_s
        i = q[..., 0]
        u = np.clip(self.Kp * e + i, 0.0, self.request)
        i = np.clip(i + self.Ki * e * dt, 0.0, self.request)
        return u, np.asarray(i)[..., None]


def _ramp(x: float, p: Any) -> float:
    """p = (start, length, s0, s1): s0 before start, s1 after start + length, linear between."""
    if x <= p[0]:
        return p[2]
    if x >= p[0] + p[1]:
        return p[3]
    return p[2] + (p[3] - p[2]) * (x - p[0]) / p[1]


@register_road("ramp")
@dataclass(frozen=True)
class Ramp(Profile):
    """s goes linearly from s0 to s1 over [start, start + length) [m]; s0, s1 [-] in (0, 100]."""

    start: float = 0.0
    length: float = 10.0
    s0: float = 0.5
    s1: float = 1.0

    name: ClassVar[str] = "ramp"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start) and self.length > 0):
            raise ValueError("ramp: start must be finite and length > 0 [m]")
        if not (0 < self.s0 <= 100 and 0 < self.s1 <= 100):
            raise ValueError("ramp: s0 and s1 must be in (0, 100]")

    def mu_scale_kernel(self):
        return _ramp, np.array([self.start, self.length, self.s0, self.s1])


@register_scenario("wet-to-dry")
def wet_to_dry() -> Scenario:
    """Launch on a wet road drying over 20 m: the PI slip law at full request."""
    return Scenario(
        name="wet-to-dry",
        description="Launch from rest as a wet road (μ × 0.5) dries to μ × 1 over 5..25 m",
        kind="accelerate",
        controller="pi-slip:request=8",
        distance=30.0,
        case={
            "friction": "burckhardt3",
            "c": 2.0,
            "g_mu_max": 9.81,
            "road": "ramp:start=5,length=20,s0=0.5,s1=1",
            "duration": 6.0,
            "output_dt": 0.001,
            "control_dt": 0.001,
        },
    )
