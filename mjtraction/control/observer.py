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

**Writing an observer.** Subclass :class:`Observer` (a frozen dataclass) and implement
``estimate`` (v̂_s from x, v and the observer state w), ``w0``, ``dw`` (continuous time) and,
if the default Euler step of ``dw`` is not what you want, ``update`` (one sample). Inputs
are floats (one cart stepped from Python) or (N,) arrays (lanes); tests/test_extension.py
runs such an observer on all four engines.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.friction import FrictionModel, SoftCoulomb, stick_correction
from mjtraction.params import check_finite
from mjtraction.scalar.jit import register_jitable

__all__ = ["Observer", "SlipObserver", "slip_estimate", "slip_rate"]


@register_jitable
def slip_estimate(K1, K2, x, v, w):
    """Eq. (24): v̂_s = K1 x + K2 v + w [m/s]."""
    return K1 * x + K2 * v + w


@register_jitable
def slip_rate(c, K1, K2, v, u, a_hat):
    """Eq. (25): dw/dt = −(c + K2)·â − K1 v + u [m/s²]."""
    return -(c + K2) * a_hat - K1 * v + u


@dataclass(frozen=True)
class Observer:
    """Base class of slip observers: one state w per lane (see the module doc)."""

    def estimate(self, x: Any, v: Any, w: Any) -> Any:
        """v̂_s [m/s] from position x [m], velocity v [m/s] and the state w."""
        raise NotImplementedError(f"{type(self).__name__} must implement estimate()")

    def w0(self, x: ArrayLike, v: ArrayLike) -> NDArray:
        """The state that makes the initial estimate zero slip."""
        raise NotImplementedError(f"{type(self).__name__} must implement w0()")

    def dw(self, x: Any, v: Any, w: Any, u: Any) -> Any:
        """dw/dt in continuous time, drive u [m/s²]."""
        raise NotImplementedError(f"{type(self).__name__} must implement dw()")

    def update(self, x: Any, v: Any, w: Any, u: Any, dt: float) -> Any:
        """The state one sample period dt [s] later, u held (default: one Euler step)."""
        return w + dt * self.dw(x, v, w, u)

    def scalar_update(self, dt: float) -> Callable[[float, float, float, float, float], float]:
        """update(x, v, w, u, v_s_hat) on floats at the period dt [s], for one cart stepped
        from Python; v_s_hat is this sample's estimate (the caller has it). Default:
        :meth:`update`; override to precompute what does not change."""
        return lambda x, v, w, u, v_s_hat: self.update(x, v, w, u, dt)

    def kernel(self) -> Any:
        """The scalar kernels that alone define this observer, for the compiled MuJoCo loop
        (:mod:`mjtraction.engines.compiled`); None (the default) where there are none."""
        return None


@dataclass(frozen=True)
class SlipObserver(Observer):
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

    def estimate(self, x: Any, v: Any, w: Any) -> Any:
        """v̂_s [m/s] from position x [m], velocity v [m/s] and the observer state w [m/s].

        Plain arithmetic: floats in, a float out; arrays in, an array out.
        """
        return slip_estimate(self.K1, self.K2, x, v, w)

    def w0(self, x: ArrayLike, v: ArrayLike, v_s_hat: ArrayLike = 0.0) -> NDArray:
        """The state w that makes the initial estimate ``v_s_hat`` (default: no slip)."""
        return np.asarray(v_s_hat, dtype=float) - self.K1 * np.asarray(x) - self.K2 * np.asarray(v)

    def rate(self, v: Any, u: Any, a_hat: Any) -> Any:
        """dw/dt [m/s²], eq. (25), given the observer friction's traction â [m/s²].

        The one definition of eq. (25): :meth:`dw` (continuous time) and :meth:`update`
        (sampled) both call it.
        """
        return slip_rate(self.c, self.K1, self.K2, v, u, a_hat)

    def dw(self, x: ArrayLike, v: ArrayLike, w: ArrayLike, u: ArrayLike) -> NDArray:
        """dw/dt [m/s²], eq. (25), in continuous time (â from the observer's own model)."""
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        vs_hat = self.estimate(np.asarray(x, dtype=float), v, np.asarray(w, dtype=float))
        a_hat = self.friction.force(vs_hat, v=v, hold=u / self.c)
        return self.rate(v, u, a_hat)

    def update(self, x: Any, v: Any, w: Any, u: Any, dt: float) -> Any:
        """One Euler step of eq. (25) over the sample period dt [s].

        A stick term of the observer's friction is limited to the stable discrete decay of
        the estimate, k_eff = min(k, 1/((c + K2) dt)) (:func:`.friction.stick_correction`).
        (:meth:`scalar_update` is the same step for floats, with the scalar kernel.)
        """
        vh = self.estimate(x, v, w)
        dk = self._dk(dt)
        a_hat = self.friction.force(vh, v=v, hold=u / self.c + dk * vh)
        return w + dt * self.rate(v, u, a_hat)

    def _dk(self, dt: float) -> Any:
        return stick_correction(self.friction, self.c + self.K2, dt)

    def scalar_update(self, dt: float) -> Callable[[float, float, float, float, float], float]:
        """:meth:`update` on floats with the friction's scalar kernel, constants bound."""
        force, dk, c, K1, K2 = self.friction.scalar_force(), self._dk(dt), self.c, self.K1, self.K2

        def update(x: float, v: float, w: float, u: float, vh: float) -> float:
            return w + dt * slip_rate(c, K1, K2, v, u, force(vh, 0.0, v, u / c + dk * vh))

        return update

    def kernel(self) -> Any:
        """(K1, K2, c, the friction's force kernel and parameters) when eqs. (24)-(25) and
        the friction's kernel alone define this observer (no method overridden)."""
        cls = type(self)
        if any(
            getattr(cls, m) is not getattr(SlipObserver, m)
            for m in ("estimate", "rate", "update", "scalar_update")
        ):
            return None
        fk = self.friction.force_kernel
        if fk is None or not self.friction._kernel_path():
            return None
        return self.K1, self.K2, self.c, fk.py, self.friction.params()
