"""The suite's tasks: the goal, the scales, the reward and the end of an episode of each.

Pure functions of the state after an environment step (no MuJoCo here): the environment
(:mod:`mjtraction.env.suite`) steps the cart and asks its :class:`Task` what it earned.

Returns are comparable across episodes: each reward is normalised by the episode's own
duration T and its own ideal (the distance at peak friction), so a return is a fraction,
whatever target, speed or surface the episode drew. docs/env.md tables each task.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mjtraction.env.randomise import PAPER, Draw, Randomisation
from mjtraction.friction.surfaces import SURFACES

__all__ = ["COST_CAP", "TASKS", "G", "Scales", "Task", "level_of", "slip_peak_of", "slip_ratio"]

G = 9.81  # [m/s²] gravity of the library's surfaces
COST_CAP = 4.0  # a tracking cost term is capped at this [-] (an error of 2|x_r|)
V_MIN = 0.1  # [m/s] the slip ratio's speed floor (the surfaces' v_min)


def level_of(surface: str) -> float:
    """The surface's peak traction g·μ_peak [m/s²] (the paper's: 1)."""
    return 1.0 if surface == PAPER else G * SURFACES[surface].mu_peak


def slip_peak_of(surface: str) -> float:
    """The slip ratio of the surface's peak [-] (Coulomb's peak is at any slip: 0)."""
    return 0.0 if surface == PAPER else SURFACES[surface].slip_peak


@dataclass(frozen=True)
class Scales:
    """One episode's normalisation: duration T [s], length L [m], speed V [m/s],
    acceleration A [m/s²] (the peak traction), and the ideal X [m] a return is a fraction of
    (tracking: unused)."""

    T: float
    L: float
    V: float
    A: float
    X: float


@dataclass(frozen=True)
class Task:
    """A task of the suite (see docs/env.md's tables).

    name: 'tracking', 'launch' or 'braking'
    duration: the episode's length T [s]; None: braking's 3·v0/(g·μ_peak), three ideal stops
    u_max_ratio: the motor's limit over the surface's peak traction [-] (u_max = ratio·g·μ_peak
        in the paper's wheel-acceleration units)
    randomisation: the task distribution (:class:`~mjtraction.env.randomise.Randomisation`)
    w_slip, w_effort: tracking's cost weights [-] on (v_s/V)² and a²
    w_spin: launch's and braking's weight [-] on the slip ratio beyond the surface's peak
    physics_dt: MuJoCo's step [s] (below the stable Euler step of every surface drawn);
    frame_skip: physics steps per env step
    """

    name: str
    duration: float | None
    u_max_ratio: float
    randomisation: Randomisation
    w_slip: float = 0.1
    w_effort: float = 0.01
    w_spin: float = 1.0
    physics_dt: float = 1e-3
    frame_skip: int = 20

    def __post_init__(self) -> None:
        if self.name not in ("tracking", "launch", "braking"):
            raise ValueError(f"task name must be tracking, launch or braking, got {self.name!r}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be > 0 [s] or None, got {self.duration!r}")
        if not (math.isfinite(self.u_max_ratio) and self.u_max_ratio > 0):
            raise ValueError(f"u_max_ratio must be > 0, got {self.u_max_ratio!r}")
        for w in ("w_slip", "w_effort", "w_spin"):
            value = getattr(self, w)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{w} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.physics_dt) and self.physics_dt > 0):
            raise ValueError(f"physics_dt must be > 0 [s], got {self.physics_dt!r}")
        if int(self.frame_skip) != self.frame_skip or self.frame_skip < 1:
            raise ValueError(f"frame_skip must be an integer >= 1, got {self.frame_skip!r}")
        if self.name == "braking" and self.randomisation.v0[0] <= 0:
            raise ValueError("braking needs an initial speed: randomisation v0 low > 0 [m/s]")

    def scales(self, d: Draw) -> Scales:
        """The episode's normalisation (see :class:`Scales`)."""
        A = level_of(d.surface)
        if self.name == "tracking":
            L = max(abs(d.target), 1.0)
            T = float(self.duration or 30.0)
            return Scales(T=T, L=L, V=2.0 * math.sqrt(A * L), A=A, X=L)
        if self.name == "launch":
            T = float(self.duration or 5.0)
            return Scales(T=T, L=0.5 * A * T * T, V=A * T, A=A, X=0.5 * A * T * T)
        v0 = max(d.v0, V_MIN)
        T = float(self.duration or 3.0 * v0 / A)
        x_stop = v0 * v0 / (2.0 * A)
        return Scales(T=T, L=x_stop, V=v0, A=A, X=x_stop)

    def goal(self, d: Draw) -> float:
        """The goal term of the full observation [-]: tracking's x_r over the largest |x_r|
        the randomisation draws; launch's and braking's μ_peak."""
        if self.name == "tracking":
            lo, hi = self.randomisation.target
            return d.target / max(abs(lo), abs(hi), 1.0)
        return level_of(d.surface) / G

    def error(self, d: Draw, s: Scales, x: float, lam: float) -> float:
        """The error term [-]: tracking's (x − x_r)/L, launch's λ − λ_peak, braking's
        λ + λ_peak (a braking wheel's best slip is −λ_peak)."""
        if self.name == "tracking":
            return (x - d.target) / s.L
        peak = slip_peak_of(d.surface)
        return lam - peak if self.name == "launch" else lam + peak

    def spin(self, d: Draw, lam: float) -> float:
        """The slip ratio's excess over the peak [-] in the task's direction, >= 0."""
        peak = slip_peak_of(d.surface)
        return max(0.0, lam - peak) if self.name == "launch" else max(0.0, -lam - peak)

    def worst_rate(self) -> float:
        """The largest cost per unit of the episode's time [-]: what a termination charges
        for the time left, so that ending early never pays."""
        if self.name == "tracking":
            return COST_CAP * (1.0 + self.w_slip) + self.w_effort
        return 2.0 * self.w_spin  # |λ| <= 2 (see slip_ratio)

    def reward(
        self, d: Draw, s: Scales, dt: float, x0: float, x: float, v_s: float, lam: float, a: float
    ) -> float:
        """The reward of one environment step of dt [s] from position x0 to x [m]."""
        f = dt / s.T
        if self.name == "tracking":
            e = (x - d.target) / s.L
            slip = v_s / s.V
            cost = min(e * e, COST_CAP) + self.w_slip * min(slip * slip, COST_CAP)
            return -f * (cost + self.w_effort * a * a)
        spin = self.w_spin * f * self.spin(d, lam)
        if self.name == "launch":
            return (x - x0) / s.X - spin
        return -(x - x0) / s.X - spin


def slip_ratio(v: float, rw: float) -> float:
    """λ = (rω − v)/max(|rω|, |v|, v_min) [-], in [−2, 2]: driving λ > 0, braking λ < 0,
    a locked wheel −1."""
    return (rw - v) / max(abs(rw), abs(v), V_MIN)


_SLIPPERY = ("snow", "ice", "wet-cobblestones", "mf-snow", "mf-ice")

TASKS: dict[str, Task] = {
    "tracking": Task(
        "tracking",
        duration=30.0,
        u_max_ratio=10.0,
        randomisation=Randomisation(target=(1.0, 5.0)),
    ),
    "launch": Task(
        "launch",
        duration=5.0,
        u_max_ratio=3.0,
        randomisation=Randomisation(surfaces=_SLIPPERY),
    ),
    "braking": Task(
        "braking",
        duration=None,
        u_max_ratio=3.0,
        randomisation=Randomisation(
            v0=(5.0, 20.0), surfaces=("dry-asphalt", "wet-asphalt", "snow")
        ),
        physics_dt=5e-4,  # dry asphalt's stable Euler step is 6.7e-4 s (wet 7.1e-4)
        frame_skip=40,  # 20 ms env steps, as the other tasks'
    ),
}
