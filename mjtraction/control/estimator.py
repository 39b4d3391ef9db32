"""Online estimation of the road's friction level from what a vehicle senses.

:class:`FrictionEstimator` estimates the level A = g·μ_peak of the road under the wheel from
the measured cart speed and slip (the signals the law reads, after the sensors of
:mod:`mjtraction.control.devices`), with a nominal *shape* of the adhesion curve,
φ1(ρ) = sin(C atan(Bρ − E(Bρ − atan Bρ))) (Pacejka's, peak 1; the default dry-road shape):

    a_m = (v_k − v_{k−W}) / (W T)              the body's acceleration over a window W T
    ρ   = v_s / max(|v|, v_min)                 the slip ratio (the adhesion model's)
    Â  ← Â + α (a_m / φ1(ρ) − Â),  α = 1 − e^{−T/τ},   only while |φ1(ρ)| >= informative
                                                         and |v| >= v_gate

On a flat road with no resistance the traction is the body's acceleration, a = v̇ =
A·φ1(ρ), so a_m/φ1 is a measurement of A; it is informative only where the slip is large
enough that φ1 is not near zero (a rolling wheel tells nothing about the peak), hence the
gate. The window W T trades noise for lag: speed noise σ_v gives an acceleration noise
√2 σ_v/(W T), then averaged by the estimate's own τ. The estimate is logged as ``mu_hat``
= Â/g [-] (the friction coefficient μ̂ the road is believed to have).

Assumptions (say so where it matters): the road is flat and nothing but the tyre pushes the
cart (a grade or drag biases Â by e/φ1); the curve's *shape* is known, its level is not.
The state (the window of speeds and Â) is appended to the law's state like the sensors'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mjtraction.friction.kernels import adhesion_shape
from mjtraction.params import check_positive

__all__ = ["FrictionEstimator"]


@dataclass(frozen=True)
class FrictionEstimator:
    """The friction-level estimator (see the module doc).

    window: the speed-difference window W·T [s], a whole multiple of the sample period
    tau: the estimate's time constant [s]
    informative: the least |φ1(ρ)| at which a sample updates the estimate [-], in (0, 1)
        (0.7: ρ >= 0.045 on the default shape, where wheel-speed noise moves φ1 little)
    v_gate: the least |v| [m/s] at which a sample updates it (at low speed the slip ratio
        is the wheel-speed noise over v_min)
    B, C, E: the nominal adhesion shape (Pacejka's; default a dry road's)
    v_min: the slip ratio's speed floor [m/s]
    level0: the first estimate of A = g μ [m/s²] (default: a dry road, 9.81)
    g: gravity [m/s²], for mu_hat = Â/g
    """

    window: float = 0.1
    tau: float = 0.1
    informative: float = 0.7
    v_gate: float = 1.0
    B: float = 10.0
    C: float = 1.9
    E: float = 0.97
    v_min: float = 0.5
    level0: float = 9.81
    g: float = 9.81

    name: ClassVar[str] = "friction"

    def __post_init__(self) -> None:
        for n in ("window", "tau", "B", "C", "v_min", "level0", "g", "v_gate"):
            object.__setattr__(self, n, check_positive(f"estimator.{n}", getattr(self, n)))
        if not 0 < self.informative < 1:
            raise ValueError(f"estimator.informative must be in (0, 1), got {self.informative!r}")

    def samples(self, dt: float) -> int:
        """W, the window in samples of period dt [s]."""
        n = self.window / dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            raise ValueError(
                f"estimator.window = {self.window:g} s must be a whole multiple of the sample "
                f"period {dt:g} s"
            )
        return round(n)

    def n_states(self, dt: float) -> int:
        return self.samples(dt) + 1

    def initial_state(self, dt: float, v0: Any, shape: tuple) -> Any:
        """[Â, the last W speeds (NaN: none yet, so the first W samples only fill the
        window; a window that assumed a steady past would bias the first estimates)]."""
        del v0  # the window starts empty whatever the initial speed
        q = np.full((*shape, self.n_states(dt)), np.nan)
        q[..., 0] = self.level0
        return q

    def shape(self, rho: Any) -> Any:
        """φ1(ρ), the nominal curve with peak 1 (the adhesion model's own kernel)."""
        return adhesion_shape.lanes(self.B, self.C, self.E, rho)

    def update(self, v: Any, v_s: Any, q: Any, dt: float) -> None:
        """One sample: the estimate and the window in q (..., n_states) updated in place."""
        w = self.samples(dt)
        a_m = (v - q[..., 1]) / (w * dt)
        q[..., 1:-1] = q[..., 2:].copy()
        q[..., -1] = v
        phi = self.shape(v_s / np.maximum(np.abs(v), self.v_min))
        alpha = 1.0 - math.exp(-dt / self.tau)
        ok = (np.abs(phi) >= self.informative) & np.isfinite(a_m) & (np.abs(v) >= self.v_gate)
        safe, a_ok = np.where(ok, phi, 1.0), np.where(ok, a_m, 0.0)
        q[..., 0] = np.where(ok, q[..., 0] + alpha * (a_ok / safe - q[..., 0]), q[..., 0])

    def mu_hat(self, q: Any) -> Any:
        """μ̂ = Â/g [-] from the state."""
        out = q[..., 0] / self.g
        return float(out) if np.ndim(out) == 0 else out
