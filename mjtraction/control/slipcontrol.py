"""Traction and braking controllers beyond the paper: slip-ratio TCS, ABS (continuous and
rule-based), sliding-mode slip control and extremum seeking of the peak slip.

All are sampled laws with a state (``update``; the case's ``control_dt`` is their period T)
on the signals every engine gives a law: x [m], v [m/s] and the slip velocity v_s [m/s]
(measured through :mod:`mjtraction.control.devices`, or an observer's estimate). Slip ratio:

    ρ = v_s / max(|v|, v_min)            (ρ > 0: driving, the wheel spins faster;
                                           ρ < 0: braking, the wheel turns slower)

the same definition as the adhesion model's (:class:`~mjtraction.friction.Adhesion`), so the
peak of that curve, ρ* = ``Adhesion().peak_ratio`` ≈ 0.180 on the default dry road, is the
default target. Braking controllers (``actuator = "brake"``) command the capacity B >= 0 of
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
    "SLIP_CONTROLLERS",
    "ExtremumSeeking",
    "RuleBasedABS",
    "SlidingMode",
    "TractionControl",
    "slip_ratio",
]

DRY_PEAK = Adhesion().peak_ratio
"""ρ* of the default adhesion curve (a dry road), ≈ 0.1802."""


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
    target: slip ratio ρ* [-] (default: the dry adhesion curve's peak)
    Kp: [1/s]; Ki: [1/s²]; v_min: the slip ratio's speed floor [m/s] (below it the TCS
        regulates the slip velocity ρ*·v_min: the low-speed variant)
    """

    request: float = 5.0
    target: float = DRY_PEAK
    Kp: float = 30.0
    Ki: float = 300.0
    v_min: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "tcs"
    uses_slip: ClassVar[bool] = True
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

    target: braking slip ratio λ* [-] (default: the dry adhesion peak)
    capacity: the brake's largest capacity B_max [m/s²]
    Kp: [1/s]; Ki: [1/s²]; v_min, v_stop: [m/s]
    """

    target: float = DRY_PEAK
    capacity: float = 30.0
    Kp: float = 40.0
    Ki: float = 2000.0
    v_min: float = 0.5
    v_stop: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "abs"
    uses_slip: ClassVar[bool] = True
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


@dataclass(frozen=True)
class RuleBasedABS(Controller):
    """Rule-based ABS: the phase logic of production systems, on wheel deceleration and slip
    thresholds (after the Bosch logic in Bosch, *Automotive Handbook*, and its analysis in
    Savaresi & Tanelli, *Active Braking Control Systems Design for Vehicles*, Springer 2010,
    ch. 5): with the wheel's deceleration d = −(ω̇ r) estimated from two samples and the
    braking slip λ = −ρ,

    - **dump** (B falls at ``dump_rate``) when λ > ``slip_high`` or d > ``decel_high``;
    - **build** (B rises at ``build_rate``) when λ < ``slip_low`` and d < ``decel_low``;
    - **hold** otherwise;

    full capacity below ``v_stop``. State: [B, the rim speed at the last sample].

    capacity: B_max [m/s²]; build_rate, dump_rate: [m/s³]; slip_low, slip_high: [-];
    decel_low, decel_high: wheel deceleration thresholds [m/s²]; v_min, v_stop: [m/s]
    """

    capacity: float = 30.0
    build_rate: float = 1200.0
    dump_rate: float = 600.0
    slip_low: float = 0.12
    slip_high: float = 0.22
    decel_low: float = 15.0
    decel_high: float = 40.0
    v_min: float = 0.5
    v_stop: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "abs-rules"
    uses_slip: ClassVar[bool] = True
    n_states: ClassVar[int] = 2
    actuator: ClassVar[str] = "brake"
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        names = ("capacity", "build_rate", "dump_rate", "slip_low", "slip_high")
        self._finite(*names, "decel_low", "decel_high", "v_min", "v_stop")
        self._positive(*names)
        if self.slip_low >= self.slip_high or self.decel_low >= self.decel_high:
            raise ValueError("abs-rules needs slip_low < slip_high and decel_low < decel_high")

    def initial_state(self, shape=()):
        q = np.zeros((*shape, 2))
        q[..., 1] = math.nan  # no previous sample yet
        return q

    def update(
        self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: float | None
    ) -> tuple[Any, Any]:
        b, w_prev = q[..., 0], q[..., 1]
        w = v + v_s  # rim speed rω [m/s]
        decel = np.where(np.isnan(w_prev), 0.0, (w_prev - w) / dt)
        lam = -v_s / np.maximum(np.abs(v), self.v_min)
        dump = (lam > self.slip_high) | (decel > self.decel_high)
        build = (lam < self.slip_low) & (decel < self.decel_low) & ~dump
        rate = np.where(dump, -self.dump_rate, np.where(build, self.build_rate, 0.0))
        b = np.clip(b + rate * dt, 0.0, self.capacity)
        b = np.where(np.abs(v) < self.v_stop, self.capacity, b)
        return _out(b), _q(q, b, w)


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
    [m/s²] (with a friction estimator on the case, its estimate each sample instead);
    c: the plant's inertia ratio as the controller knows it [-]; K: [m/s²];
    phi: the boundary layer [m/s]; v_min [m/s]
    """

    request: float = 5.0
    target: float = DRY_PEAK
    level: float = 1.0
    c: float = 1.0
    K: float = 3.0
    phi: float = 0.05
    v_min: float = 0.5
    u_max: float | None = None

    name: ClassVar[str] = "smc"
    uses_slip: ClassVar[bool] = True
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
    amplitude: float = 0.02
    omega: float = 20.0
    omega_h: float = 5.0
    gain: float = 1.5
    Kp: float = 30.0
    Ki: float = 300.0
    v_min: float = 0.5
    rho_bounds: tuple[float, float] = field(default=(0.01, 0.6))
    u_max: float | None = None

    name: ClassVar[str] = "es"
    uses_slip: ClassVar[bool] = True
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
