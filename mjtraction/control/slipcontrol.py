"""Traction and braking controllers beyond the paper: slip-ratio TCS, ABS (continuous and
rule-based), sliding-mode slip control and extremum seeking of the peak slip.

All are sampled laws with a state (``update``; the case's ``control_dt`` is their period T)
on the signals every engine gives a law: x [m], v [m/s] and the slip velocity v_s [m/s]
(measured through :mod:`mjtraction.control.devices`, or an observer's estimate). Slip ratio:

    ρ = v_s / max(|v|, v_min)            (ρ > 0: driving, the wheel spins faster;
                                           ρ < 0: braking, the wheel turns slower)

the same definition as the adhesion model's (:class:`~mjtraction.friction.Adhesion`). The
default target is a *nominal* design value, :data:`NOMINAL_TARGET` = 0.15, not any road's
truth: a controller does not know the surface's peak slip (``DRY_PEAK``, the default dry
curve's, is what the metrics measure against, never what a controller is told). Each
controller reads only v and v_s (``signals``), as the case's sensors form them
(:mod:`mjtraction.control.devices`), and its other nominal values (a level, c) are stated
in its fields; its gains are the tuned ones of ``scripts/tune_controllers.py``. Braking
controllers (``actuator = "brake"``) command the capacity B >= 0 of
the wheel's dry-friction brake (:mod:`mjtraction.road`). Units of u and B: m/s², u = rτ/J.

Why the designs work on the reduced plant (eqs. 15-17 with the road's terms): the slip obeys
v̇_s = u − b + e − c·a(v_s), so a drive (or brake) acts on the slip directly and a PI on
the slip-velocity error e_s = v_s* − v_s with v_s* = ρ*·max(|v|, v_min) regulates it; near the
peak a(v_s) is flat, so the loop gain is the PI's alone. Integrators are clamped (anti-windup
by conditional clamping: the integral stays within the command's range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from mjtraction.control.laws import Controller
from mjtraction.friction import Adhesion

__all__ = [
    "ABS",
    "DRY_PEAK",
    "NOMINAL_TARGET",
    "SLIP_CONTROLLERS",
    "ExtremumSeeking",
    "RuleBasedABS",
    "SlidingMode",
    "TractionControl",
    "slip_ratio",
]

DRY_PEAK = Adhesion().peak_ratio
"""ρ* of the default adhesion curve (a dry road), ≈ 0.1802: a road's truth, for metrics."""

NOMINAL_TARGET = 0.15
"""The controllers' nominal target slip ratio [-]: a design value inside the published
peaks of asphalt (Burckhardt's coefficients give ρ* = ln(c1 c2/c3)/c2 ≈ 0.17 dry, 0.13
wet), short of the dry peak because past a peak the curve falls and the wheel runs away."""

_VS = frozenset({"v", "v_s"})


def slip_ratio(v: Any, v_s: Any, v_min: float) -> Any:
    """ρ = v_s / max(|v|, v_min) [-] (floats stay floats)."""
    out = v_s / np.maximum(np.abs(v), v_min)
    return float(out) if np.ndim(out) == 0 else out


def _out(u: Any) -> Any:
    return float(u) if np.ndim(u) == 0 else u


def _q(q: Any, *values: Any) -> Any:
    """The next state from values, shaped like q (..., n)."""
    return np.stack([np.broadcast_to(v, np.shape(q)[:-1]) for v in values], axis=-1)


@dataclass(frozen=True)
class TractionControl(Controller):
    """Slip-ratio traction control (TCS): the driver's request, cut back when the wheel
    slips more than the target.

        e = ρ*·max(|v|, v_min) − v_s,   u = clip(request + Kp·e + I, 0, request),
        I ← clip(I + Ki·e·T, −request, 0)

    request: the driver's drive request u_req [m/s²] (the feed-forward)
    target: slip ratio ρ* [-] (default: the nominal :data:`NOMINAL_TARGET`)
    Kp: [1/s]; Ki: [1/s²]; v_min: the slip ratio's speed floor [m/s] (below it the TCS
        regulates the slip velocity ρ*·v_min: the low-speed variant)
    """

    request: float = 5.0
    target: float = NOMINAL_TARGET
    Kp: float = 30.0  # tuned: scripts/tune_controllers.py
    Ki: float = 100.0  # tuned
    v_min: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "tcs"
    uses_slip: ClassVar[bool] = True
    signals: ClassVar[frozenset[str] | None] = _VS
    n_states: ClassVar[int] = 1
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("request", "target", "Kp", "Ki", "v_min")
        self._positive("request", "target", "v_min")

    def update(
        self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: float | None
    ) -> tuple[Any, Any]:
        e = self.target * np.maximum(np.abs(v), self.v_min) - v_s
        i = q[..., 0]
        u = np.clip(self.request + self.Kp * e + i, 0.0, self.request)
        i = np.clip(i + self.Ki * e * dt, -self.request, 0.0)
        return _out(u), _q(q, i)


@dataclass(frozen=True)
class ABS(Controller):
    """Continuous ABS: a PI slip regulator on the brake's capacity.

        e = v_s − v_s*,  v_s* = −λ*·max(|v|, v_min),
        B = clip(Kp·e + I, 0, capacity),  I ← clip(I + Ki·e·T, 0, capacity)

    (e > 0: the wheel slips less than the target: brake harder). Below ``v_stop`` [m/s] the
    brake is applied fully to stop and hold (slip ratio means nothing at a standstill).

    target: braking slip ratio λ* [-] (default: the nominal :data:`NOMINAL_TARGET`)
    capacity: the brake's largest capacity B_max [m/s²]
    Kp: [1/s]; Ki: [1/s²]; v_min, v_stop: [m/s]
    """

    target: float = NOMINAL_TARGET
    capacity: float = 30.0
    Kp: float = 10.0  # tuned: scripts/tune_controllers.py
    Ki: float = 2000.0  # tuned
    v_min: float = 0.5
    v_stop: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "abs"
    uses_slip: ClassVar[bool] = True
    signals: ClassVar[frozenset[str] | None] = _VS
    n_states: ClassVar[int] = 1
    actuator: ClassVar[str] = "brake"
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("target", "capacity", "Kp", "Ki", "v_min", "v_stop")
        self._positive("target", "capacity", "v_min")

    def update(
        self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: float | None
    ) -> tuple[Any, Any]:
        e = v_s + self.target * np.maximum(np.abs(v), self.v_min)
        i = np.clip(q[..., 0] + self.Ki * e * dt, 0.0, self.capacity)
        b = np.clip(self.Kp * e + i, 0.0, self.capacity)
        b = np.where(np.abs(v) < self.v_stop, self.capacity, b)
        return _out(b), _q(q, i)


# the phases of RuleBasedABS, in its state
BUILD, HOLD, DUMP, HOLD_UP, REBUILD, STEP = 0.0, 1.0, 2.0, 3.0, 4.0, 5.0


@dataclass(frozen=True)
class RuleBasedABS(Controller):
    """Phase-cycle ABS: the pressure build / hold / dump cycle of production ABS, driven by
    the wheel's (rim) acceleration ẇ [m/s²] and the braking slip λ = −ρ. The cycle is the
    Bosch one as ABS control units document it (Subaru's "ABS Control Cycle Curves",
    alloemmanuals.com, Outback 2014: hold at −b0, dump at the slip threshold, hold at
    +b10, build at +b20, then alternate hold and build; after Bosch, *Automotive Handbook*,
    "Antilock braking system"):

    ========  =====================  ==========================================
    phase     brake capacity B       leaves when
    ========  =====================  ==========================================
    build     rises at build_rate    ẇ < −decel: hold; λ > slip_high: dump
    hold      held                   λ > slip_high: dump; ẇ > 0: step
    dump      falls at dump_rate     ẇ > +accel_low: hold-up
    hold-up   held                   ẇ > +accel_high: rebuild; ẇ < +accel_low or
                                     after hold_max: step
    rebuild   rises at build_rate    ẇ < +accel_high: step
    step      rises at step_rate     ẇ < −decel or λ > slip_high: dump
    ========  =====================  ==========================================

    (step: the manual's alternating hold and build, at its mean rate; hold_max: a timer, as
    control units bound a hold on a road too slippery for the wheel to reach +A). ẇ is the
    rim speed's difference over one sample, low-passed with time constant ``tau`` [s].
    Full capacity below ``v_stop``. State: [B, phase, the last rim speed, ẇ, the time in
    the phase].

    capacity: B_max [m/s²]; build_rate, dump_rate, step_rate: [m/s³]; slip_high: λ1 [-];
    decel: −a, accel_low: +a, accel_high: +A, rim-acceleration thresholds [m/s²] (nominal:
    −a beyond the hardest vehicle deceleration, 1.2 g, so that a rolling wheel never
    trips it); hold_max, tau [s]; v_min, v_stop: [m/s]
    """

    capacity: float = 30.0
    build_rate: float = 1200.0
    dump_rate: float = 600.0  # tuned: scripts/tune_controllers.py
    step_rate: float = 150.0  # tuned
    slip_high: float = 0.2
    decel: float = 16.0  # tuned: scripts/tune_controllers.py
    accel_low: float = 0.5
    accel_high: float = 1.5  # tuned
    hold_max: float = 0.02
    tau: float = 0.01
    v_min: float = 0.5
    v_stop: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "abs-rules"
    uses_slip: ClassVar[bool] = True
    signals: ClassVar[frozenset[str] | None] = frozenset({"v", "v_s"})
    n_states: ClassVar[int] = 5
    actuator: ClassVar[str] = "brake"
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        names = ("capacity", "build_rate", "dump_rate", "step_rate", "slip_high", "decel")
        self._finite(*names, "accel_low", "accel_high", "hold_max", "tau", "v_min", "v_stop")
        self._positive(*names, "accel_low", "accel_high", "hold_max", "tau")
        if self.accel_low >= self.accel_high:
            raise ValueError("abs-rules needs accel_low < accel_high (+a < +A)")

    def initial_state(self, shape=()):
        q = np.zeros((*shape, 5))
        q[..., 2] = math.nan  # no previous sample yet
        return q

    def update(
        self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: float | None
    ) -> tuple[Any, Any]:
        dt = self._period(dt)
        b, p0, w_prev, acc, age = q[..., 0], q[..., 1], q[..., 2], q[..., 3], q[..., 4]
        w = v + v_s  # rim speed rω [m/s]
        raw = np.where(np.isnan(w_prev), 0.0, (w - w_prev) / dt)
        acc = acc + (1.0 - math.exp(-dt / self.tau)) * (raw - acc)
        lam = -v_s / np.maximum(np.abs(v), self.v_min)
        slips, falls = lam > self.slip_high, acc < -self.decel
        up, up_hi = acc > self.accel_low, acc > self.accel_high
        late = age + dt > self.hold_max
        p = p0
        p = np.select(
            [p == BUILD, p == HOLD, p == DUMP, p == HOLD_UP, p == REBUILD],
            [
                np.where(slips, DUMP, np.where(falls, HOLD, BUILD)),
                np.where(slips, DUMP, np.where(acc > 0.0, STEP, HOLD)),
                np.where(up, HOLD_UP, DUMP),
                np.where(up_hi, REBUILD, np.where(up & ~late, HOLD_UP, STEP)),
                np.where(up_hi, REBUILD, STEP),
            ],
            np.where(falls | slips, DUMP, STEP),
        )
        rate = np.select(
            [p == BUILD, p == DUMP, p == REBUILD, p == STEP],
            [self.build_rate, -self.dump_rate, self.build_rate, self.step_rate],
            0.0,
        )
        b = np.clip(b + rate * dt, 0.0, self.capacity)
        b = np.where(np.abs(v) < self.v_stop, self.capacity, b)
        age = np.where(p == p0, age + dt, 0.0)
        return _out(b), _q(q, b, p, w, acc, age)


@dataclass(frozen=True)
class SlidingMode(Controller):
    """Sliding-mode slip control (after Kachroo & Tomizuka, "Chattering reduction and error
    convergence in the sliding-mode control of a class of nonlinear systems", IEEE TAC 41,
    1996, applied to wheel slip), with a boundary layer.

    Surface s = v_s − v_s*, v_s* = ρ*·max(|v|, v_min). On the reduced plant
    v̇_s = u − c·a(v_s) + e, so u = c·â − K·sat(s/φ) makes ṡ = −K·sat(s/φ) + c (â − a) + e:
    s reaches the layer |s| <= φ when K exceeds the model error |c(â − a) + e|. â is the
    nominal traction at the target: ``level`` (the friction level the controller assumes).
    The drive is limited to [0, request] (a traction controller never brakes).

    request: the driver's request [m/s²]; target ρ* [-]; level: assumed traction level â
    [m/s²] (nominal: a dry road, 9.81; with a friction estimator on the case, its estimate
    each sample instead); c: the plant's inertia ratio as the controller knows it [-]
    (nominal: the default vehicle's, 2); K: [m/s²];
    phi: the boundary layer [m/s]; v_min [m/s]
    """

    request: float = 5.0
    target: float = NOMINAL_TARGET
    level: float = 9.81
    c: float = 2.0
    K: float = 3.0  # untuned: its grid is flat (scripts/tune_controllers.py)
    phi: float = 0.05
    v_min: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "smc"
    uses_slip: ClassVar[bool] = True
    signals: ClassVar[frozenset[str] | None] = _VS
    uses_estimate: ClassVar[bool] = True
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("request", "target", "level", "c", "K", "phi", "v_min")
        self._positive("request", "target", "level", "K", "phi", "v_min")
        if self.c < 1:
            raise ValueError(f"smc.c must be >= 1, got {self.c:g}")

    def law(self, x_r: Any, x: Any, v: Any, v_s: Any) -> Any:
        return self._drive(v, v_s, self.level)

    def update(
        self,
        t: Any,
        x_r: Any,
        x: Any,
        v: Any,
        v_s: Any,
        q: Any,
        dt: float | None,
        level: float | None = None,
    ) -> tuple[Any, Any]:
        """The law; ``level`` [m/s²]: the case's friction estimate in place of ``level``."""
        return self._drive(v, v_s, self.level if level is None else level), q

    def _drive(self, v, v_s, level):
        s = v_s - self.target * np.maximum(np.abs(v), self.v_min)
        u = self.c * level - self.K * np.clip(s / self.phi, -1.0, 1.0)
        return _out(np.clip(u, 0.0, self.request))


@dataclass(frozen=True)
class ExtremumSeeking(Controller):
    """Perturbation-based extremum seeking of the peak slip, with a TCS-like inner PI; it
    needs no friction model.

    The target slip ratio is ρ̂ + A sin(ω t). The cart's acceleration (the traction, up to
    resistance), measured as the speed difference over one sample, is high-pass filtered
    (corner ``omega_h`` [rad/s]) and demodulated by sin(ω t): its average is ≈ (A/2)·dF/dρ,
    so ρ̂ ← ρ̂ + k·(that)·T climbs the adhesion curve to its peak (Ariyur & Krstić,
    *Real-Time Optimization by Extremum-Seeking Control*, Wiley 2003, ch. 1). The inner
    loop is :class:`TractionControl`'s PI with no driver cut-off (u in [0, request]).

    State: [ρ̂, the PI's integral, the filter's state, the last speed].
    request [m/s²]; rho0: the first guess of ρ̂ [-]; amplitude A [-]; omega: the dither
    [rad/s]; omega_h [rad/s]; gain k [1/(m/s²)/s]; Kp [1/s]; Ki [1/s²]; v_min [m/s]
    """

    request: float = 5.0
    rho0: float = 0.06
    amplitude: float = 0.04  # tuned: scripts/tune_controllers.py
    omega: float = 20.0
    omega_h: float = 5.0
    gain: float = 1.5  # tuned
    Kp: float = 30.0
    Ki: float = 300.0
    v_min: float = 0.5
    rho_bounds: tuple[float, float] = field(default=(0.01, 0.6))
    u_max: float | None = None

    name: ClassVar[str] = "es"
    uses_slip: ClassVar[bool] = True
    signals: ClassVar[frozenset[str] | None] = _VS
    n_states: ClassVar[int] = 4
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("request", "rho0", "amplitude", "omega", "omega_h", "gain", "Kp", "Ki")
        self._finite("v_min")
        self._positive("request", "rho0", "amplitude", "omega", "omega_h", "v_min")
        lo, hi = (float(b) for b in self.rho_bounds)
        if not 0 < lo < hi:
            raise ValueError(f"es.rho_bounds must be 0 < lo < hi, got {self.rho_bounds!r}")
        object.__setattr__(self, "rho_bounds", (lo, hi))

    def initial_state(self, shape=()):
        q = np.zeros((*shape, 4))
        q[..., 0] = self.rho0
        q[..., 3] = math.nan
        return q

    def update(
        self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: float | None
    ) -> tuple[Any, Any]:
        dt = self._period(dt)
        rho_hat, i, h, v_prev = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        acc = np.where(np.isnan(v_prev), 0.0, (v - v_prev) / dt)
        # high-pass: h tracks the acceleration's slow part; acc − h is the dithered part
        alpha = 1.0 - math.exp(-self.omega_h * dt)
        h = np.where(np.isnan(v_prev), acc, h + alpha * (acc - h))
        dither = math.sin(self.omega * t) if np.ndim(t) == 0 else np.sin(self.omega * t)
        grad = (acc - h) * dither
        rho_hat = np.clip(rho_hat + self.gain * grad * dt, *self.rho_bounds)
        target = rho_hat + self.amplitude * dither
        e = target * np.maximum(np.abs(v), self.v_min) - v_s
        u = np.clip(self.Kp * e + i, 0.0, self.request)
        i = np.clip(i + self.Ki * e * dt, 0.0, self.request)
        return _out(u), _q(q, rho_hat, i, h, v)


SLIP_CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (TractionControl, ABS, RuleBasedABS, SlidingMode, ExtremumSeeking)
}
