"""Reduced-order slip-velocity observer of section 3.3, eqs. (24)-(25).

    v̂_s = K1 x + K2 v + w                                  (24)
    ẇ   = −(c + K2)·â(v̂_s) − K1 v + u                      (25)

â is the observer's own friction model (per unit mass, g·μ̂: the paper's μ here stands for
g·μ, erratum E6), which may differ from the plant's. The paper calls the state z; it is w
here to keep it apart from a friction model's state. Derivation (docs/errata.md): with
v̇ = a(v_s), d v̂_s/dt = −c â + u + K2 (a − â), so the error e = v_s − v̂_s obeys
ė = −(c + K2)(a(v_s) − â(v̂_s)). With â = a and a increasing, e decays when c + K2 > 0;
K1 does not enter the error dynamics. Where a saturates (|v_s| large) the error is not
observable, and an overestimated â makes v̂_s lag the true slip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .friction import FrictionModel, SoftCoulomb
from .params import check_finite

__all__ = ["SlipObserver"]


@dataclass(frozen=True)
class SlipObserver:
    """Observer (24)-(25).

    friction: the observer's static friction model (its level is the assumed g·μmax)
    K1: position gain [1/s]; K2: velocity gain [-], c + K2 > 0 for a decaying error
    c: the plant's inertia ratio as the observer knows it [-]
    """

    friction: FrictionModel = field(default_factory=SoftCoulomb)
    K1: float = 0.0
    K2: float = 1.0
    c: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.friction, FrictionModel):
            raise ValueError(f"observer friction must be a FrictionModel, got {self.friction!r}")
        if self.friction.n_states:
            raise ValueError(
                f"observer friction must be static (no state); {self.friction.name} is dynamic"
            )
        for k in ("K1", "K2", "c"):
            object.__setattr__(self, k, check_finite(f"observer.{k}", getattr(self, k)))
        if self.c + self.K2 <= 0:
            raise ValueError(
                f"observer needs c + K2 > 0 for a decaying error, got c={self.c}, K2={self.K2}"
            )

    def estimate(self, x: ArrayLike, v: ArrayLike, w: ArrayLike) -> Any:
        """v̂_s [m/s] from position x [m], velocity v [m/s] and the observer state w [m/s].

        Plain arithmetic: floats in, a float out; arrays in, an array out.
        """
        return self.K1 * x + self.K2 * v + w

    def w0(self, x: ArrayLike, v: ArrayLike, v_s_hat: ArrayLike = 0.0) -> NDArray:
        """The state w that makes the initial estimate ``v_s_hat`` (default: no slip)."""
        return np.asarray(v_s_hat, dtype=float) - self.K1 * np.asarray(x) - self.K2 * np.asarray(v)

    def rate(self, v: Any, u: Any, a_hat: Any) -> Any:
        """dw/dt [m/s²], eq. (25), given the observer friction's traction â [m/s²].

        The one definition of eq. (25): :meth:`dw` (continuous time) and the closed loop's
        sampled update (:mod:`mjtraction.closedloop`) both call it.
        """
        return -(self.c + self.K2) * a_hat - self.K1 * v + u

    def dw(self, x: ArrayLike, v: ArrayLike, w: ArrayLike, u: ArrayLike) -> NDArray:
        """dw/dt [m/s²], eq. (25), in continuous time (â from the observer's own model)."""
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        vs_hat = self.estimate(np.asarray(x, dtype=float), v, np.asarray(w, dtype=float))
        a_hat = self.friction.force(vs_hat, v=v, hold=u / self.c)
        return self.rate(v, u, a_hat)
