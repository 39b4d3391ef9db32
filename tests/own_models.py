"""A friction model, a sampled law with a state and an observer written OUTSIDE the package,
against its documented base classes only (tests/test_extension.py runs them on all four
engines; tests/test_cart.py saves and restores a cart running the law)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mjtraction import Controller, FrictionModel
from mjtraction.control.observer import Observer


@dataclass(frozen=True)
class LaggedTraction(FrictionModel):
    """Traction that follows level·tanh(v_s/eps) with a first-order lag: z' = (target − z)/tau.

    The state z is the traction itself [m/s²].
    """

    eps: float = 0.05
    tau: float = 0.05

    name: ClassVar[str] = "lagged"
    n_states: ClassVar[int] = 1

    def _target(self, v_s):
        return self.level * np.tanh(np.asarray(v_s, dtype=float) / self.eps)

    def force(self, v_s, z=None, *, v=None, hold=None):
        return np.asarray(z, dtype=float)[..., 0] + 0.0 * np.asarray(v_s, dtype=float)

    def dz(self, v_s, z):
        z = np.asarray(z, dtype=float)
        return ((self._target(v_s) - z[..., 0]) / self.tau)[..., None]

    def advance(self, v_s, z, dt):
        z = np.asarray(z, dtype=float)
        target = self._target(v_s)
        return (target + (z[..., 0] - target) * math.exp(-dt / self.tau))[..., None]


@dataclass(frozen=True)
class PIDPosition(Controller):
    """u = Kp e − Kd v + Ki ∫e, e = x_r − x; the integral is the law's state (sampled)."""

    Kp: float = 1.0
    Kd: float = 2.0
    Ki: float = 0.1
    u_max: float | None = None

    name: ClassVar[str] = "pid-position"
    n_states: ClassVar[int] = 1

    def update(self, t, x_r, x, v, v_s, q, dt):
        e = x_r - x
        integral = q[..., 0]
        u = self.Kp * e - self.Kd * v + self.Ki * integral
        return u, (integral + e * dt)[..., None]


@dataclass(frozen=True)
class LinearSlipObserver(Observer):
    """Eqs. (24)-(25) with a linear friction guess â = k v̂_s: v̂_s = K2 v + w,
    ẇ = −(c + K2) k v̂_s + u."""

    k: float = 20.0
    K2: float = 1.0
    c: float = 2.0

    def estimate(self, x, v, w):
        return self.K2 * v + w

    def w0(self, x, v):
        return -self.K2 * np.asarray(v, dtype=float)

    def dw(self, x, v, w, u):
        return -(self.c + self.K2) * self.k * self.estimate(x, v, w) + u
