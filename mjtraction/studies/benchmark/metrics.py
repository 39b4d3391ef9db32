"""The benchmark's metrics, as test engineers use them: one function each, on sampled
signals (NumPy arrays of one run), no knowledge of the engine or the controller.

Conventions: t [s] the sample times; x [m] the position, v [m/s] the speed (braking from
v0 > 0 toward 0; driving from rest in +x); v_s [m/s] the slip velocity rω − v (< 0 when
braking); u [m/s²] the command (u = rτ/J). A metric that is undefined for a run (the
cart never stops, never reaches the distance) is NaN, never a made-up number.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "UNITS",
    "V_STOP",
    "effort",
    "final_yaw",
    "ideal_stop",
    "ideal_stop_on_road",
    "lock_time",
    "longest_lock",
    "mean_deceleration",
    "peak_jerk",
    "peak_yaw_rate",
    "slip_error_rms",
    "stop_distance",
    "stop_time",
    "time_to_distance",
    "time_to_speed",
    "utilisation",
]

V_STOP = 0.05  # [m/s] "stopped": below it a wheel speed sensor reads zero
LOCK_SLIP = 0.95  # [-] a braking slip ratio above it is a locked wheel
LOCK_V_MIN = 2.0  # [m/s] below it a locked wheel is the stop, not a lock-up

UNITS: dict[str, str] = {
    "distance": "m",
    "duration": "s",
    "time_to": "s",
    "time_to_speed": "s",
    "stop_distance": "m",
    "stop_time": "s",
    "ideal": "m",
    "stop_ratio": "-",
    "mfdd": "m/s²",
    "slip_error": "-",
    "lock_time": "s",
    "longest_lock": "s",
    "peak_slip": "m/s",
    "utilisation": "-",
    "peak_jerk": "m/s³",
    "effort": "m/s²",
    "effort_torque": "N m",
    "yaw": "rad",
    "peak_yaw_rate": "rad/s",
    "wall_s": "s",
    "mass": "kg",
    "mu_scale": "-",
}
"""Each metric's unit (the CSV/Parquet and the tables carry them)."""


def _first(mask: Any) -> int | None:
    mask = np.asarray(mask, dtype=bool)
    return int(np.argmax(mask)) if mask.any() else None


def ideal_stop(v0: float, mu_peak: float, g: float = 9.81) -> float:
    """The shortest stop from v0 [m/s] at the surface's peak μ [-]: v0²/(2 g μ_peak) [m]."""
    return v0**2 / (2.0 * g * mu_peak)


def ideal_stop_on_road(
    v0: float, mu_peak: float, scale: Any, g: float = 9.81, dx: float = 1e-3
) -> float:
    """The shortest stop from v0 [m/s] on a road whose peak is μ_peak·s(x) [-] (``scale``:
    s of x [m], vectorised: a Road's level_scale): the S with ∫₀^S g μ_peak s(x) dx = v0²/2,
    decelerating at the peak under the wheel all the way. Midpoint sums on a grid of
    ``dx`` [m], the last cell solved exactly: exact for a piecewise-constant s to dx at a
    jump; on a uniform road, :func:`ideal_stop`."""
    target = v0**2 / (2.0 * g * mu_peak)  # ∫ s dx still to go [m]
    x0, length = 0.0, 2.0 * target
    while x0 < 1e5:
        n = max(1, round(length / dx))
        mids = x0 + (np.arange(n) + 0.5) * dx
        s = np.broadcast_to(np.asarray(scale(mids), dtype=float), mids.shape)
        cum = np.cumsum(s) * dx
        if cum[-1] >= target:
            i = int(np.argmax(cum >= target))
            before = cum[i - 1] if i else 0.0
            return float(x0 + i * dx + (target - before) / s[i])
        target -= cum[-1]
        x0 += n * dx
        length *= 2.0
    return math.inf


def stop_distance(x: ArrayLike, v: ArrayLike, v_stop: float = V_STOP) -> float:
    """The distance [m] from the first sample to the first with v <= v_stop (NaN: never)."""
    x, i = np.asarray(x), _first(np.asarray(v) <= v_stop)
    return math.nan if i is None else float(x[i] - x[0])


def stop_time(t: ArrayLike, v: ArrayLike, v_stop: float = V_STOP) -> float:
    """The first time [s] with v <= v_stop (NaN: never)."""
    i = _first(np.asarray(v) <= v_stop)
    return math.nan if i is None else float(np.asarray(t)[i])


def mean_deceleration(x: ArrayLike, v: ArrayLike, v0: float) -> float:
    """The mean fully developed deceleration (MFDD) [m/s²] of UN ECE Regulation 13-H,
    Annex 3: (v_b² − v_e²) / (2 (s_e − s_b)) between v_b = 0.8 v0 and v_e = 0.1 v0, s the
    distances at the first samples at or below those speeds (NaN if v_e is never reached)."""
    x, v = np.asarray(x), np.asarray(v)
    b, e = _first(v <= 0.8 * v0), _first(v <= 0.1 * v0)
    if b is None or e is None or e <= b:
        return math.nan
    return float((v[b] ** 2 - v[e] ** 2) / (2.0 * (x[e] - x[b])))


def time_to_distance(t: ArrayLike, x: ArrayLike, distance: float) -> float:
    """The first time [s] with x − x[0] >= distance [m] (NaN: never)."""
    x = np.asarray(x)
    i = _first(x - x[0] >= distance)
    return math.nan if i is None else float(np.asarray(t)[i])


def time_to_speed(t: ArrayLike, v: ArrayLike, speed: float) -> float:
    """The first time [s] with v >= speed [m/s] (NaN: never)."""
    i = _first(np.asarray(v) >= speed)
    return math.nan if i is None else float(np.asarray(t)[i])


def _ratio(v: Any, v_s: Any, v_min: float) -> Any:
    return np.asarray(v_s) / np.maximum(np.abs(np.asarray(v)), v_min)


def slip_error_rms(
    v: ArrayLike, v_s: ArrayLike, optimum: ArrayLike, sign: float, v_min: float = 0.5
) -> float:
    """RMS of ρ − sign·ρ* [-] while |v| > v_min, ρ = v_s/max(|v|, v_min) and ρ* the true
    current surface's optimal slip (a float or one per sample); sign +1 driving, −1
    braking (NaN if the cart never moves faster than v_min)."""
    v = np.asarray(v)
    moving = np.abs(v) > v_min
    opt = np.broadcast_to(np.asarray(optimum, dtype=float), v.shape)
    err = _ratio(v, v_s, v_min)[moving] - sign * opt[moving]
    return float(np.sqrt(np.mean(err**2))) if err.size else math.nan


def _locked(v: Any, v_s: Any) -> Any:
    v = np.asarray(v)
    return (-_ratio(v, v_s, 0.1) > LOCK_SLIP) & (v > LOCK_V_MIN)


def lock_time(t: ArrayLike, v: ArrayLike, v_s: ArrayLike) -> float:
    """The time [s] the wheel is locked (braking slip ratio > 0.95 while v > 2 m/s), the
    number of such samples × the sample interval."""
    t = np.asarray(t)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    return float(np.count_nonzero(_locked(v, v_s)) * dt)


def longest_lock(t: ArrayLike, v: ArrayLike, v_s: ArrayLike) -> float:
    """The longest unbroken lock-up [s] (as :func:`lock_time`)."""
    t = np.asarray(t)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    locked = np.concatenate(([False], _locked(v, v_s), [False])).astype(np.int8)
    edges = np.diff(locked)
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    return float(runs.max() * dt) if runs.size else 0.0


def utilisation(f: ArrayLike, available: ArrayLike, v: ArrayLike, v_min: float = 0.5) -> float:
    """The mean of |traction| / available [-] while |v| > v_min (available: the road's
    peak traction under the wheel [m/s²], a float or one per sample)."""
    v = np.asarray(v)
    moving = np.abs(v) > v_min
    avail = np.broadcast_to(np.asarray(available, dtype=float), v.shape)
    if not moving.any():
        return math.nan
    return float(np.mean(np.abs(np.asarray(f)[moving]) / avail[moving]))


def peak_jerk(t: ArrayLike, v: ArrayLike, window: float = 0.01) -> float:
    """The largest |jerk| [m/s³]: the acceleration as speed differences over ``window``
    [s] (a whole number of samples, at least one), differenced again (NaN: too short)."""
    t, v = np.asarray(t), np.asarray(v)
    dt = float(t[1] - t[0])
    w = max(1, round(window / dt))
    acc = np.diff(v[::w]) / (w * dt)
    return float(np.max(np.abs(np.diff(acc))) / (w * dt)) if acc.size > 1 else math.nan


def effort(u: ArrayLike) -> float:
    """The mean |u| [m/s²] (× J/r for the torque [N m])."""
    return float(np.mean(np.abs(np.asarray(u))))


def final_yaw(yaw: ArrayLike) -> float:
    """The heading at the end [rad] (split-μ: the nose turns toward the high-μ side)."""
    return float(np.asarray(yaw)[-1])


def peak_yaw_rate(t: ArrayLike, yaw: ArrayLike) -> float:
    """The largest |yaw rate| [rad/s], from sample-to-sample differences."""
    t, yaw = np.asarray(t), np.asarray(yaw)
    return float(np.max(np.abs(np.diff(yaw) / np.diff(t)))) if yaw.size > 1 else math.nan


def basic(traj: Any) -> dict[str, float]:
    """What every run reports whatever the scenario: distance [m], duration [s], peak
    |v_s| [m/s], peak jerk [m/s³] and effort [m/s²] of a Trajectory."""
    return {
        "distance": float(traj.x[-1] - traj.x[0]),
        "duration": float(traj.t[-1]),
        "peak_slip": float(np.max(np.abs(traj.v_s))),
        "peak_jerk": peak_jerk(traj.t, traj.v),
        "effort": effort(traj.u),
    }
