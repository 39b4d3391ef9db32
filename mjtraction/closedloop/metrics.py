"""Step-response metrics of position traces: one definition for sweeps, reports and tests.

Every function takes a trace ``x[..., n]`` sampled at ``t[n]`` (one trajectory's (n,) arrays
or a batch's (N, n) lanes) and the step command ``x_r`` (a scalar or one per lane), and
returns a float for one trajectory or an (N,) array for lanes. All runs start at x = 0.

>>> import numpy as np
>>> t = np.linspace(0.0, 10.0, 1001)
>>> settling_time(t, 1.0 - np.exp(-t), 1.0)  # e^{-t} = 0.02 at t = ln 50 = 3.912...
3.92

Definitions (the band is relative to the step, ``band``·|x_r|; a zero step is judged on
the absolute error ``band`` [m]):

settling_time [s]: the first sample time after which |x − x_r| stays within the band, i.e.
    the sample after the last one outside it (t[0] if none is outside); NaN if the run ends
    outside the band (it did not settle within the run) or the trace is not finite
overshoot [-]: the largest excursion past x_r in the direction of the step, / |x_r| (0 if
    the trace never passes x_r)
peak [units of the signal]: max |a| over the run (peak slip v_s [m/s], peak control u [m/s²])
final_error [m]: |x(T) − x_r|
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SETTLING_BAND", "final_error", "overshoot", "peak", "settling_time", "step_metrics"]

SETTLING_BAND = 0.02


def _prepare(t: ArrayLike, x: ArrayLike, x_r: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2) or t.ndim != 1 or x.shape[-1] != t.shape[0] or t.size == 0:
        raise ValueError(
            f"x must be (n,) or (N, n) samples at t (n,); got x {x.shape}, t {t.shape}"
        )
    x_r = np.broadcast_to(np.asarray(x_r, dtype=float), x.shape[:-1])
    return t, x, x_r


def _out(a: NDArray) -> float | NDArray:
    return float(a) if a.ndim == 0 else a


def _scale(x_r: NDArray) -> NDArray:
    step = np.abs(x_r)
    return np.where(step > 0, step, 1.0)


def settling_time(
    t: ArrayLike, x: ArrayLike, x_r: ArrayLike, band: float = SETTLING_BAND
) -> float | NDArray:
    """First time [s] after which |x − x_r| stays within ``band``·|x_r| (see module doc)."""
    if not 0 < band < 1:
        raise ValueError(f"band must be in (0, 1), got {band!r}")
    t, x, x_r = _prepare(t, x, x_r)
    err = x - x_r[..., None]
    outside = ~(np.abs(err) <= band * _scale(x_r)[..., None])  # NaN counts as outside
    n = x.shape[-1]
    last_out = n - 1 - np.argmax(outside[..., ::-1], axis=-1)
    settle = np.where(outside.any(axis=-1), t[np.minimum(last_out + 1, n - 1)], t[0])
    return _out(np.where(outside[..., -1], np.nan, settle))


def overshoot(x: ArrayLike, x_r: ArrayLike) -> float | NDArray:
    """Largest excursion past x_r in the step's direction, / |x_r| [-]; NaN if not finite."""
    x = np.asarray(x, dtype=float)
    _, x, x_r = _prepare(np.zeros(x.shape[-1]), x, x_r)
    with np.errstate(invalid="ignore"):
        over = np.max(np.sign(x_r)[..., None] * (x - x_r[..., None]), axis=-1).clip(min=0.0)
    finite = np.all(np.isfinite(x), axis=-1)
    return _out(np.where(finite, over / _scale(x_r), np.nan))


def peak(a: ArrayLike) -> float | NDArray:
    """max |a| over the run (last axis) [units of a]; NaN if a is not finite."""
    a = np.asarray(a, dtype=float)
    finite = np.all(np.isfinite(a), axis=-1)
    with np.errstate(invalid="ignore"):
        return _out(np.where(finite, np.max(np.abs(a), axis=-1), np.nan))


def final_error(x: ArrayLike, x_r: ArrayLike) -> float | NDArray:
    """|x(T) − x_r| [m] (NaN if x(T) is not finite)."""
    x = np.asarray(x, dtype=float)
    x_r = np.broadcast_to(np.asarray(x_r, dtype=float), x.shape[:-1])
    return _out(np.abs(x[..., -1] - x_r))


def step_metrics(
    t: ArrayLike,
    x: ArrayLike,
    v_s: ArrayLike,
    u: ArrayLike,
    x_r: ArrayLike,
    band: float = SETTLING_BAND,
) -> dict[str, float | NDArray]:
    """settling_time [s], overshoot [-], peak_slip [m/s], peak_u [m/s²], final_error [m].

    A trace with a non-finite x (a runaway) gets NaN in every metric.
    """
    t, x, x_r = _prepare(t, x, x_r)
    finite = np.all(np.isfinite(x), axis=-1)
    nan_unless = lambda a: _out(np.where(finite, a, np.nan))  # noqa: E731
    return {
        "settling_time": nan_unless(settling_time(t, x, x_r, band)),
        "overshoot": nan_unless(overshoot(x, x_r)),
        "peak_slip": nan_unless(peak(np.broadcast_to(v_s, x.shape))),
        "peak_u": nan_unless(peak(np.broadcast_to(u, x.shape))),
        "final_error": nan_unless(final_error(x, x_r)),
    }
