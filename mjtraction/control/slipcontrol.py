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

from mjtraction.control.laws import Controller, KernelLaw
from mjtraction.friction import Adhesion
from mjtraction.scalar.jit import clip, exp, select, sin

__all__ = [
    "ABS",
    "DRY_PEAK",
    "NOMINAL_TARGET",
    "SLIP_CONTROLLERS",
    "ExtremumSeeking",
    "RuleBasedABS",
    "SlidingMode",
    "TractionControl",
    "abs_rules_step",
    "abs_step",
    "es_step",
    "slip_ratio",
    "smc_step",
    "tcs_step",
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


# The step kernels: fn(p, t, x_r, x, v, v_s, q, dt) -> u (mjtraction.laws.KernelLaw), p the
# class's kernel_fields in order, q its state (read whole before it is written).


def tcs_step(p, t, x_r, x, v, v_s, q, dt):
    """TractionControl: p = (request, target, Kp, Ki, v_min), q = [I]."""
    request, target, Kp, Ki, v_min = p[0], p[1], p[2], p[3], p[4]
    e = target * np.maximum(np.abs(v), v_min) - v_s
    i = q[0]
    u = clip(request + Kp * e + i, 0.0, request)
    q[0] = clip(i + Ki * e * dt, -request, 0.0)
    return u


def abs_step(p, t, x_r, x, v, v_s, q, dt):
    """ABS: p = (target, capacity, Kp, Ki, v_min, v_stop), q = [I]."""
    target, capacity, Kp, Ki, v_min, v_stop = p[0], p[1], p[2], p[3], p[4], p[5]
    e = v_s + target * np.maximum(np.abs(v), v_min)
    i = clip(q[0] + Ki * e * dt, 0.0, capacity)
    b = clip(Kp * e + i, 0.0, capacity)
    q[0] = i
    return select(np.abs(v) < v_stop, capacity, b)


def abs_rules_step(p, t, x_r, x, v, v_s, q, dt):
    """RuleBasedABS's phase cycle (see its table): p = (capacity, build_rate, dump_rate,
    step_rate, slip_high, decel, accel_low, accel_high, hold_max, tau, v_min, v_stop),
    q = [B, phase, the last rim speed, ẇ, the time in the phase]."""
    capacity, build_rate, dump_rate, step_rate = p[0], p[1], p[2], p[3]
    slip_high, decel, accel_low, accel_high = p[4], p[5], p[6], p[7]
    hold_max, tau, v_min, v_stop = p[8], p[9], p[10], p[11]
    b, p0, w_prev, acc, age = q[0], q[1], q[2], q[3], q[4]
    w = v + v_s  # rim speed rω [m/s]
    raw = select(np.isnan(w_prev), 0.0, (w - w_prev) / dt)
    acc = acc + (1.0 - exp(-dt / tau)) * (raw - acc)
    lam = -v_s / np.maximum(np.abs(v), v_min)
    slips = lam > slip_high
    falls = acc < -decel
    up = acc > accel_low
    up_hi = acc > accel_high
    late = age + dt > hold_max
    # the table, one row per phase (the phases exclude each other; step is the default)
    ph = select(np.logical_or(falls, slips), DUMP, STEP)
    ph = select(p0 == REBUILD, select(up_hi, REBUILD, STEP), ph)
    hold_up = select(np.logical_and(up, np.logical_not(late)), HOLD_UP, STEP)
    ph = select(p0 == HOLD_UP, select(up_hi, REBUILD, hold_up), ph)
    ph = select(p0 == DUMP, select(up, HOLD_UP, DUMP), ph)
    ph = select(p0 == HOLD, select(slips, DUMP, select(acc > 0.0, STEP, HOLD)), ph)
    ph = select(p0 == BUILD, select(slips, DUMP, select(falls, HOLD, BUILD)), ph)
    rate = select(ph == STEP, step_rate, 0.0)  # hold, hold-up: 0
    rate = select(np.logical_or(ph == BUILD, ph == REBUILD), build_rate, rate)
    rate = select(ph == DUMP, -dump_rate, rate)
    b = clip(b + rate * dt, 0.0, capacity)
    b = select(np.abs(v) < v_stop, capacity, b)
    q[4] = select(ph == p0, age + dt, 0.0)
    q[0] = b
    q[1] = ph
    q[2] = w
    q[3] = acc
    return b


def smc_step(p, t, x_r, x, v, v_s, q, dt):
    """SlidingMode: p = (request, target, level, c, K, phi, v_min), no state."""
    request, target, level, c, K, phi, v_min = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    s = v_s - target * np.maximum(np.abs(v), v_min)
    u = c * level - K * clip(s / phi, -1.0, 1.0)
    return clip(u, 0.0, request)


def es_step(p, t, x_r, x, v, v_s, q, dt):
    """ExtremumSeeking: p = (request, rho0, amplitude, omega, omega_h, gain, Kp, Ki, v_min,
    rho_lo, rho_hi), q = [ρ̂, the PI's integral, the filter's state, the last speed]."""
    request, amplitude, omega, omega_h, gain = p[0], p[2], p[3], p[4], p[5]
    Kp, Ki, v_min, lo, hi = p[6], p[7], p[8], p[9], p[10]
    rho_hat, i, h, v_prev = q[0], q[1], q[2], q[3]
    first = np.isnan(v_prev)
    acc = select(first, 0.0, (v - v_prev) / dt)
    # high-pass: h tracks the acceleration's slow part; acc − h is the dithered part
    alpha = 1.0 - exp(-omega_h * dt)
    h = select(first, acc, h + alpha * (acc - h))
    dither = sin(omega * t)
    grad = (acc - h) * dither
    rho_hat = clip(rho_hat + gain * grad * dt, lo, hi)
    target = rho_hat + amplitude * dither
    e = target * np.maximum(np.abs(v), v_min) - v_s
    u = clip(Kp * e + i, 0.0, request)
    i = clip(i + Ki * e * dt, 0.0, request)
    q[0] = rho_hat
    q[1] = i
    q[2] = h
    q[3] = v
    return u


@dataclass(frozen=True)
class TractionControl(KernelLaw):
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
    update_kernel: ClassVar = staticmethod(tcs_step)
    kernel_fields: ClassVar[tuple[str, ...]] = ("request", "target", "Kp", "Ki", "v_min")

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("request", "target", "Kp", "Ki", "v_min")
        self._positive("request", "target", "v_min")


@dataclass(frozen=True)
class ABS(KernelLaw):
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
    update_kernel: ClassVar = staticmethod(abs_step)
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "target", "capacity", "Kp", "Ki", "v_min", "v_stop"
    )  # fmt: skip

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("target", "capacity", "Kp", "Ki", "v_min", "v_stop")
        self._positive("target", "capacity", "v_min")


# the phases of RuleBasedABS, in its state
BUILD, HOLD, DUMP, HOLD_UP, REBUILD, STEP = 0.0, 1.0, 2.0, 3.0, 4.0, 5.0


@dataclass(frozen=True)
class RuleBasedABS(KernelLaw):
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
    update_kernel: ClassVar = staticmethod(abs_rules_step)
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "capacity", "build_rate", "dump_rate", "step_rate", "slip_high", "decel", "accel_low",
        "accel_high", "hold_max", "tau", "v_min", "v_stop",
    )  # fmt: skip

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


@dataclass(frozen=True)
class SlidingMode(KernelLaw):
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
    update_kernel: ClassVar = staticmethod(smc_step)
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "request", "target", "level", "c", "K", "phi", "v_min"
    )  # fmt: skip

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("request", "target", "level", "c", "K", "phi", "v_min")
        self._positive("request", "target", "level", "K", "phi", "v_min")
        if self.c < 1:
            raise ValueError(f"smc.c must be >= 1, got {self.c:g}")


@dataclass(frozen=True)
class ExtremumSeeking(KernelLaw):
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
    update_kernel: ClassVar = staticmethod(es_step)
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "request", "rho0", "amplitude", "omega", "omega_h", "gain", "Kp", "Ki", "v_min"
    )  # fmt: skip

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

    def params(self) -> tuple:
        return (*super().params(), *self.rho_bounds)


SLIP_CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (TractionControl, ABS, RuleBasedABS, SlidingMode, ExtremumSeeking)
}
