"""The vehicle's speed as a production ABS/TCS estimates it: from the wheel speed and, where
one is fitted, the longitudinal accelerometer (no sensor measures the ground speed itself).

:class:`SpeedEstimator` is the *slope-limited reference speed* of production systems (the
wheel speed followed while it moves as a vehicle can, extrapolated at a limited slope while
the wheel slips: the "reference" or "dummy" vehicle speed of ABS control units, e.g. Kiencke
& Nielsen, *Automotive Control Systems*, Springer 2005, the chapter on ABS; Subaru's ABS
control-cycle description, alloemmanuals.com, Outback 2014, "ABS Control Cycle Curves"):
with the measured rim speed w = rω [m/s] at sample k,

    v̂_k = clip(w_k, v̂_{k−1} + (a_m − fall)·T, v̂_{k−1} + (a_m + rise)·T)

- no accelerometer (a_m = 0): the estimate falls at most at ``fall`` [m/s²] (a nominal
  hardest braking, 1.2 g) and rises at most at ``rise`` (a nominal hardest launch, 0.5 g);
  while braking (a brake controller) it rises without limit, the *max-wheel-speed* rule (a
  braked wheel never turns faster than the vehicle moves, so a wheel above the estimate
  means the estimate is low);
- with an accelerometer (a_m its reading [m/s²]): the band is ``margin`` [m/s²] about the
  measured acceleration (the accelerometer carries the estimate through a slip, the wheel
  corrects its drift whenever it rolls).

The first sample takes the wheel's speed (the wheel rolls at the start). Its assumptions,
stated: one wheel (on a vehicle the max/min over the wheels is w); an estimate of this kind
is biased low through a long braking slip on a road weaker than ``fall`` (the wheel never
re-anchors it unless the controller lets it spin back up: a phase-cycle ABS does, a slip
regulator holding a steady slip does not) and high through a long spin.

State: [v̂] per lane (NaN before the first sample), kept in the law's state q by
:mod:`mjtraction.control.devices` like every device's. :meth:`scalar_update` is the same
update on floats (for compiled loops).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mjtraction.params import check_positive

__all__ = ["SpeedEstimator"]


@dataclass(frozen=True)
class SpeedEstimator:
    """The slope-limited reference speed (see the module doc); nominal values stated.

    fall: the fastest fall of the estimate without an accelerometer [m/s²] (nominal 1.2 g:
        the hardest a car brakes on dry asphalt)
    rise: its fastest rise while driving [m/s²] (nominal 0.5 g: a hard launch)
    margin: with an accelerometer, the band about its reading [m/s²] (its error budget)
    """

    fall: float = 11.77
    rise: float = 4.905
    margin: float = 0.2

    name: ClassVar[str] = "slope"
    n_states: ClassVar[int] = 1

    def __post_init__(self) -> None:
        for n in ("fall", "rise", "margin"):
            object.__setattr__(self, n, check_positive(f"speed.{n}", getattr(self, n)))

    def initial_state(self, shape: tuple = ()) -> Any:
        """[v̂ = NaN]: no sample yet (the first takes the wheel's speed)."""
        return np.full((*shape, 1), np.nan)

    def bounds(self, a_m: Any, braking: bool) -> tuple[Any, Any]:
        """(lowest, highest) slope [m/s²] of the estimate given the accelerometer's a_m
        (None: none) and whether the wheel is braked."""
        if a_m is None:
            return -self.fall, (math.inf if braking else self.rise)
        return a_m - self.margin, a_m + self.margin

    def update(self, w: Any, a_m: Any, q: Any, dt: float, braking: bool) -> Any:
        """v̂ at this sample from the rim speed w [m/s] (float or (N,)), q (..., 1) updated
        in place; returns v̂."""
        lo, hi = self.bounds(a_m, braking)
        prev = q[..., 0]
        est = np.where(np.isnan(prev), w, np.clip(w, prev + lo * dt, prev + hi * dt))
        q[..., 0] = est
        return est

    def scalar_update(self, w: float, a_m: float | None, prev: float, dt: float, braking: bool):
        """The same on floats: v̂ from w [m/s], the accelerometer's a_m (None: none) and the
        previous v̂ (NaN: none)."""
        if prev != prev:  # NaN
            return w
        lo, hi = self.bounds(a_m, braking)
        return min(max(w, prev + lo * dt), prev + hi * dt)
