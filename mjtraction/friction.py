"""Friction models of section 2 of the paper, one small class each.

Every model returns the traction *per unit mass*, ``a = g·μ(v_s)`` [m/s²] when its ``level``
is ``g·μmax`` (the normalized plant of eqs. 15-17); multiply by the mass for a force [N].
A positive slip velocity ``v_s = r ω − v`` (wheel rim faster than the ground) pushes the
cart forward, as in eq. (11). The paper's eq. (3) writes the force on the rim, hence its
minus sign.

Models whose force depends on more than the slip velocity say so with flags, and every
engine passes what they need:

- ``needs_velocity``: the cart velocity ``v`` [m/s] (slip-ratio adhesion).
- ``needs_hold``: ``hold`` [m/s²], the traction that would keep ``v_s`` constant under the
  present drive (u/c in the normalized plant). Stick-slip models resolve sticking with it
  (Karnopp 1985), and the hysteresis model picks its branch with it, because the slip
  acceleration is ``c·(hold − a)``.
- ``n_states``: dynamic models (eqs. 6-7) carry a state ``z`` that the *engine* integrates:
  ``force(v_s, z)`` and ``dz(v_s, z)`` give the force and the state's derivative, and
  ``advance(v_s, z, dt)`` is one stable discrete step for fixed-step engines (MuJoCo).
  The state never lives on ``self``.

**Writing a model.** Subclass :class:`FrictionModel` (a frozen dataclass; validate fields in
``__post_init__``), set ``name`` and the flags, and implement ``force`` (and, with
``n_states > 0``, ``dz``, ``advance`` and ``z0``) as NumPy functions that broadcast; that is
all any engine needs (tests/test_extension.py runs such a model on all four engines). The
built-in models instead write each equation once as a scalar *kernel*
(:mod:`mjtraction.kernels`) and list its parameters in ``kernel_fields``: the base class then
derives the NumPy methods (a compiled ufunc over lanes) and the per-step scalar function
(:meth:`FrictionModel.scalar_force`) from that one definition.

All methods broadcast over NumPy arrays.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba.extending import register_jitable
from numpy.typing import ArrayLike, NDArray

from .kernels import Kernel, kernel
from .params import check_finite, check_positive

__all__ = [
    "FRICTION_MODELS",
    "Adhesion",
    "Coulomb",
    "FrictionModel",
    "FriedlandHysteresis",
    "Hysteresis",
    "LuGre",
    "ResetIntegrator",
    "SoftCoulomb",
    "stick_correction",
]

Array = NDArray[np.float64]
ScalarForce = Callable[[float, Any, float, float], float]  # (v_s, z, v, hold) -> a [m/s²]
ScalarAdvance = Callable[[float, Any, float], Any]  # (v_s, z, dt) -> z


@register_jitable
def exp_step(z: float, a: float, b: float, dt: float) -> float:
    """Exact step of ż = a − b z over ``dt`` with a, b frozen (b >= 0).

    z + (a − b z)·(1 − e^{−b dt})/b, with the factor's limit dt (1 − b dt/2) for b dt → 0.
    Stable for any b·dt, which is what a stiff bristle state needs in a fixed-step engine.
    """
    bdt = b * dt
    phi = dt * (1.0 - 0.5 * bdt) if bdt < 1e-9 else -math.expm1(-bdt) / b
    return z + (a - b * z) * phi


@register_jitable
def _sgn(x: float, eps: float) -> float:
    """sgn(x), smoothed as tanh(x/eps) when eps > 0."""
    if eps > 0:
        return math.tanh(x / eps)
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@register_jitable
def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@dataclass(frozen=True)
class FrictionModel:
    """Base class. ``level``: traction level [m/s²] (g·μmax for the plant)."""

    level: float = 1.0

    name: ClassVar[str] = ""
    n_states: ClassVar[int] = 0
    needs_hold: ClassVar[bool] = False
    needs_velocity: ClassVar[bool] = False
    # Built-in models: scalar kernels and the fields they take, in order (see module doc).
    kernel_fields: ClassVar[tuple[str, ...]] = ()
    force_kernel: ClassVar[Kernel | None] = None  # (*params, v_s, z, v, hold) -> a
    dz_kernel: ClassVar[Kernel | None] = None  # (*params, v_s, z) -> dz/dt
    advance_kernel: ClassVar[Kernel | None] = None  # (*params, v_s, z, dt) -> z
    steady_kernel: ClassVar[Kernel | None] = None  # (*params, v_s) -> steady-state z

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", check_positive("level", self.level))

    def _positive(self, *names: str, allow_zero: bool = False) -> None:
        for n in names:
            object.__setattr__(
                self, n, check_positive(f"{self.name}.{n}", getattr(self, n), allow_zero=allow_zero)
            )

    def with_level(self, level: float) -> FrictionModel:
        """The same model at another level (e.g. an observer's under- or over-estimate)."""
        return dataclasses.replace(self, level=level)

    def params(self) -> tuple:
        """The kernel parameters (floats, or (N,) arrays in a lane model)."""
        return tuple(getattr(self, f) for f in self.kernel_fields)

    @property
    def peak(self) -> float:
        """The largest traction the model can give [m/s²] (stiction included)."""
        return self.level

    def _inputs(self, v_s, z, v, hold) -> tuple:
        if self.needs_velocity and v is None:
            raise ValueError(f"{self.name} friction needs v= (the cart velocity)")
        if self.needs_hold and hold is None:
            raise ValueError(
                f"{self.name} friction needs hold= (the traction that keeps v_s constant)"
            )
        if self.n_states:
            if z is None:
                raise ValueError(f"{self.name} friction needs z= (the model's state)")
            z = np.asarray(z, dtype=float)[..., 0]
        else:
            z = 0.0
        return (
            np.asarray(v_s, dtype=float),
            z,
            0.0 if v is None else np.asarray(v, dtype=float),
            0.0 if hold is None else np.asarray(hold, dtype=float),
        )

    def force(
        self,
        v_s: ArrayLike,
        z: ArrayLike | None = None,
        *,
        v: ArrayLike | None = None,
        hold: ArrayLike | None = None,
    ) -> Array:
        """Traction [m/s²] at slip velocity ``v_s`` [m/s] (state z: shape (..., n_states))."""
        if self.force_kernel is None:
            raise NotImplementedError(f"{type(self).__name__} must implement force()")
        return np.asarray(self.force_kernel.lanes(*self.params(), *self._inputs(v_s, z, v, hold)))

    def sliding(self, v_s: ArrayLike) -> Array:
        """The static sliding characteristic a(v_s) [m/s²]: what a describing function sees.

        For stick-slip models this is the curve outside the stick band; dynamic models
        give their steady state.
        """
        if self.n_states and self.steady_kernel is not None:
            v_s = np.asarray(v_s, dtype=float)
            z = self.steady_kernel.lanes(*self.params(), v_s)
            return self.force(v_s, np.asarray(z)[..., None])
        return self.force(v_s)

    def z0(self, shape: tuple[int, ...] = ()) -> Array:
        """Initial state (at rest, unloaded)."""
        return np.zeros((*shape, self.n_states))

    def dz(self, v_s: ArrayLike, z: ArrayLike) -> Array:
        """dz/dt of the internal state [state unit/s], shape (..., n_states)."""
        if self.dz_kernel is None:
            raise TypeError(f"{self.name} friction is static: it has no state")
        v_s, zz, _, _ = self._inputs(v_s, z, None, None)
        return np.asarray(self.dz_kernel.lanes(*self.params(), v_s, zz))[..., None]

    def advance(self, v_s: ArrayLike, z: ArrayLike, dt: float) -> Array:
        """The state one fixed step ``dt`` [s] later, slip velocity held."""
        if self.advance_kernel is None:
            raise TypeError(f"{self.name} friction is static: it has no state")
        v_s, zz, _, _ = self._inputs(v_s, z, None, None)
        return np.asarray(self.advance_kernel.lanes(*self.params(), v_s, zz, dt))[..., None]

    # -- the per-step scalar path (one cart stepped from Python) -------------------------
    def _kernel_path(self) -> bool:
        """True when the kernels define this model (its NumPy methods are the base's)."""
        cls = type(self)
        return cls.force_kernel is not None and all(
            getattr(cls, m) is getattr(FrictionModel, m) for m in ("force", "dz", "advance")
        )

    def scalar_z0(self) -> Any:
        """The initial state in the form :meth:`scalar_force` takes: a float for one state."""
        if not self.n_states:
            return 0.0
        if self._kernel_path() and self.n_states == 1:
            return float(self.z0()[0])
        return self.z0()

    def scalar_force(self) -> ScalarForce:
        """force(v_s, z, v, hold) -> a on floats: the kernel itself, or a wrapper of force()."""
        if self._kernel_path():
            return functools.partial(self.force_kernel.py, *self.params())
        model = self

        def force(v_s: float, z: Any, v: float, hold: float) -> float:
            zz = np.reshape(z, (model.n_states,)) if model.n_states else None
            return float(model.force(v_s, zz, v=v, hold=hold))

        return force

    def scalar_advance(self) -> ScalarAdvance | None:
        """advance(v_s, z, dt) -> z on floats (None for a static model)."""
        if not self.n_states:
            return None
        if self._kernel_path():
            return functools.partial(self.advance_kernel.py, *self.params())
        model = self

        def advance(v_s: float, z: Any, dt: float) -> Any:
            return np.asarray(model.advance(v_s, z, dt), dtype=float)

        return advance


# --------------------------------------------------------------------------- kernels
@kernel(9)
def _adhesion_force(level, B, C, E, v_min, vs, z, v, hold):
    rho = vs / max(abs(v), v_min)
    br = B * rho
    return level * math.sin(C * math.atan(br - E * (br - math.atan(br))))


@kernel(8)
def _coulomb_force(level, stiction, eps, stick_rate, vs, z, v, hold):
    b = stiction * level if abs(vs) < eps else level
    return _clip(hold + stick_rate * vs, -b, b)


@kernel(6)
def _soft_coulomb_force(level, sharpness, vs, z, v, hold):
    return level * math.tanh(sharpness * vs)


@register_jitable
def _hysteresis_branches(level, breakaway, v_peak, vs):
    s = abs(vs) / v_peak
    psi = s * math.exp(1.0 - s)
    return level * psi, level * (breakaway + (1.0 - breakaway) * psi)


@kernel(9)
def _hysteresis_force(level, breakaway, v_peak, eps, stick_rate, vs, z, v, hold):
    lo, hi = _hysteresis_branches(level, breakaway, v_peak, vs)
    if abs(vs) < eps:
        return _clip(hold + stick_rate * vs, -hi, hi)  # hi ≈ a·level near zero slip
    sgn = 1.0 if vs > 0 else -1.0  # for v_s < 0 the loop is mirrored: [-hi, -lo]
    return sgn * _clip(sgn * hold, lo, hi)


@kernel(5)
def _hysteresis_lower(level, breakaway, v_peak, eps, vs):
    return _hysteresis_branches(level, breakaway, v_peak, vs)[0]


@kernel(5)
def _hysteresis_upper(level, breakaway, v_peak, eps, vs):
    return _hysteresis_branches(level, breakaway, v_peak, vs)[1]


@kernel(8)
def _friedland_force(level, decay, K, eps, vs, z, v, hold):
    return 0.5 * level * (_sgn(vs, eps) + _sgn(K * z, eps)) * math.exp(-decay * abs(vs))


@kernel(6)
def _friedland_dz(level, decay, K, eps, vs, z):
    return -K * z + vs


@kernel(7)
def _friedland_advance(level, decay, K, eps, vs, z, dt):
    return exp_step(z, vs, K, dt)


@kernel(5)
def _friedland_steady(level, decay, K, eps, vs):
    return vs / K


@register_jitable
def _lugre_rate(sigma0, stiction, v_stribeck, vs):
    """σ0 |v_s| / g(v_s), g(v) = 1 + (Fs/Fc − 1) e^{−(v/vs)²} [1/s]."""
    q = vs / v_stribeck
    return sigma0 * abs(vs) / (1.0 + (stiction - 1.0) * math.exp(-q * q))


@kernel(10)
def _lugre_force(level, sigma0, sigma1, sigma2, stiction, v_stribeck, vs, z, v, hold):
    zdot = vs - _lugre_rate(sigma0, stiction, v_stribeck, vs) * z
    return level * (sigma0 * z + sigma1 * zdot + sigma2 * vs)


@kernel(8)
def _lugre_dz(level, sigma0, sigma1, sigma2, stiction, v_stribeck, vs, z):
    return vs - _lugre_rate(sigma0, stiction, v_stribeck, vs) * z


@kernel(9)
def _lugre_advance(level, sigma0, sigma1, sigma2, stiction, v_stribeck, vs, z, dt):
    return exp_step(z, vs, _lugre_rate(sigma0, stiction, v_stribeck, vs), dt)


@kernel(7)
def _lugre_steady(level, sigma0, sigma1, sigma2, stiction, v_stribeck, vs):
    b = _lugre_rate(sigma0, stiction, v_stribeck, vs)
    return vs / b if b > 0 else 0.0


@register_jitable
def _reset_held(z_max, vs, z):
    return abs(z) >= z_max and z * vs > 0


@kernel(8)
def _reset_force(level, z_max, damping, stiction, vs, z, v, hold):
    boost = stiction if abs(z) < z_max else 1.0
    zdot = 0.0 if _reset_held(z_max, vs, z) else vs
    return level * (boost * _clip(z / z_max, -1.0, 1.0) + damping * zdot)


@kernel(6)
def _reset_dz(level, z_max, damping, stiction, vs, z):
    return 0.0 if _reset_held(z_max, vs, z) else vs


@kernel(7)
def _reset_advance(level, z_max, damping, stiction, vs, z, dt):
    return _clip(z + vs * dt, -z_max, z_max)


@kernel(5)
def _reset_steady(level, z_max, damping, stiction, vs):
    return z_max if vs > 0 else (-z_max if vs < 0 else 0.0)


# --------------------------------------------------------------------------- models
@dataclass(frozen=True)
class Adhesion(FrictionModel):
    """Slip-ratio adhesion model f = φ(ρ), ρ = v_s / v (eq. 2, Figure 2).

    φ is Pacejka's magic formula, level·sin(C·atan(Bρ − E(Bρ − atan Bρ))) (Bakker, Nyborg &
    Pacejka 1987), with B = 10, C = 1.9, E = 0.97 (a dry road): the peak, ``level``, is at
    ρ ≈ 0.18. The paper's objection to this model is real: ρ is undefined at v = 0. We use
    ρ = v_s / max(|v|, v_min): the |v| fix the paper mentions, with the denominator floored
    at ``v_min`` [m/s] so that a cart at rest gets a large but finite slip ratio, not a
    division by zero. Below v_min the model is no longer the empirical curve; say so in
    results that start from rest.
    """

    B: float = 10.0
    C: float = 1.9
    E: float = 0.97
    v_min: float = 0.1

    name: ClassVar[str] = "adhesion"
    needs_velocity: ClassVar[bool] = True
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "B", "C", "E", "v_min")
    force_kernel: ClassVar[Kernel] = _adhesion_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("B", "C", "v_min")
        object.__setattr__(self, "E", check_finite("adhesion.E", self.E))
        if not 0 < self.C < 2:
            raise ValueError(f"adhesion.C must be in (0, 2) for a single peak, got {self.C!r}")
        if self.E > 1:
            raise ValueError(f"adhesion.E must be <= 1 for a monotone argument, got {self.E!r}")

    def of_ratio(self, rho: ArrayLike) -> Array:
        """φ(ρ) [m/s²] at slip ratio ``rho`` [-]: the force at v = v_min, v_s = ρ·v_min."""
        rho = np.asarray(rho, dtype=float)
        return self.force(rho * self.v_min, v=np.full_like(rho, self.v_min))

    def sliding(self, v_s):
        raise TypeError(
            "adhesion friction depends on the cart velocity as well as the slip velocity; "
            "it has no describing function of v_s alone"
        )


@dataclass(frozen=True)
class Coulomb(FrictionModel):
    """Coulomb friction with stiction (eqs. 3-4), resolved Karnopp-style with the load.

    Sliding: a = K sgn(v_s), K = ``level``. Near zero slip the traction is whatever holds
    the slip velocity, ``hold``, as long as it is within the stiction limit K_s =
    ``stiction``·K (in the band |v_s| < eps of eq. 4) or K (outside it); past that it
    breaks away (Karnopp 1985, "Computer simulation of stick-slip friction in mechanical
    dynamic systems", ASME JDSMC 107). Written as one expression,

        a = clip(hold + k·v_s, −B, B),   B = K_s if |v_s| < eps else K,   k = stick_rate,

    which is K sgn(v_s) once |v_s| > (|hold| + K)/k. The k·v_s term makes a stuck slip decay
    (v̇_s = c·(hold − a) = −c·k·v_s) instead of freezing wherever it entered the band. Plain
    Karnopp freezes it at the band's edge, where adaptive integrators chatter across the
    discontinuity; with stiction = 1 this form has no discontinuity at all. Starting from
    v_s = 0 under a load below K_s the slip acceleration is exactly zero: rolling without
    slipping.

    stiction: K_s/K [-], >= 1 (1 is plain Coulomb, the paper's case study)
    eps: half-width of the stiction band [m/s]
    stick_rate: k, the stuck slip's decay rate per unit c [1/s]; the regularized zone
        is (|hold| + K)/k wide (1e-4 m/s at the defaults and a load of K)
    """

    stiction: float = 1.0
    eps: float = 1e-4
    stick_rate: float = 1e4

    name: ClassVar[str] = "coulomb"
    needs_hold: ClassVar[bool] = True
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "stiction", "eps", "stick_rate")
    force_kernel: ClassVar[Kernel] = _coulomb_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("stiction", "eps", "stick_rate")
        if self.stiction < 1:
            raise ValueError(f"coulomb.stiction (K_s/K) must be >= 1, got {self.stiction!r}")

    @property
    def peak(self) -> float:
        return self.stiction * self.level

    def sliding(self, v_s):
        return self.level * np.sign(np.asarray(v_s, dtype=float))


@dataclass(frozen=True)
class SoftCoulomb(FrictionModel):
    """Soft Coulomb friction a = K tanh(c v_s) (eq. 5); c is ``sharpness`` [s/m]."""

    sharpness: float = 100.0

    name: ClassVar[str] = "soft-coulomb"
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "sharpness")
    force_kernel: ClassVar[Kernel] = _soft_coulomb_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sharpness")


@dataclass(frozen=True)
class Hysteresis(FrictionModel):
    """Static hysteresis (section 2.3, Figure 3): the branch follows the slip acceleration.

    With ψ(s) = (s/v_peak)·exp(1 − s/v_peak) (an adhesion-like curve, peak 1 at v_peak):
    the lower branch, taken while |v_s| decreases, is level·ψ(|v_s|), zero at zero slip with
    its peak away from zero; the upper branch, taken while |v_s| grows, is
    level·(a + (1 − a)·ψ(|v_s|)), a = ``breakaway``, nonzero at zero slip so that it
    supports rolling without slipping. Choosing the branch needs the slip acceleration,
    c·(hold − a): with hold above the upper branch slip grows (upper), below the lower it
    shrinks (lower); between the two the slip velocity holds and the traction equals hold
    (the loop's vertical edge). In the band |v_s| < eps the wheel sticks while
    |hold| <= a·level, with the stuck slip relaxing at ``stick_rate`` as in ``Coulomb``.

    breakaway: upper branch at zero slip, as a fraction of level [-], in (0, 1]
    v_peak: slip velocity of the peak [m/s]
    eps: half-width of the stick band [m/s]
    stick_rate: relaxation of the stuck slip velocity [1/s]
    """

    breakaway: float = 0.5
    v_peak: float = 0.1
    eps: float = 1e-4
    stick_rate: float = 100.0

    name: ClassVar[str] = "hysteresis"
    needs_hold: ClassVar[bool] = True
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "breakaway", "v_peak", "eps", "stick_rate")
    force_kernel: ClassVar[Kernel] = _hysteresis_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("breakaway", "v_peak", "eps")
        self._positive("stick_rate", allow_zero=True)
        if self.breakaway > 1:
            raise ValueError(f"hysteresis.breakaway must be in (0, 1], got {self.breakaway!r}")

    def branches(self, v_s: ArrayLike) -> tuple[Array, Array]:
        """(lower, upper) traction magnitudes [m/s²] at slip speed |v_s|."""
        p = self.params()[:4]
        v_s = np.asarray(v_s, dtype=float)
        return np.asarray(_hysteresis_lower.lanes(*p, v_s)), np.asarray(
            _hysteresis_upper.lanes(*p, v_s)
        )

    def sliding(self, v_s):
        raise TypeError(
            "hysteresis friction has two branches; use mjtraction.analysis.describing_function, "
            "which follows the branch along the sinusoid"
        )


@dataclass(frozen=True)
class FriedlandHysteresis(FrictionModel):
    """The paper's state-variable hysteresis model, eqs. (8)-(9).

    a = F (sgn(v_s) + sgn(z)) e^{−decay·|v_s|},   ż = −K z + v_s,   F = level/2.

    The printed eq. (8) reads F(1 + sgn z) e^{−c|v|} sgn(v). That is not odd in (v, z): it
    gives no traction at all for steady negative slip, so a cart could not brake. The form
    above is odd, and equals the printed one whenever v_s > 0 (erratum E5 in docs/errata.md).
    Both signs are smoothed, sgn(x) ≈ tanh(x/eps), with K z in place of z so that the two
    have the same velocity scale (K z → v_s in steady state); eps → 0 is the printed model.

    decay: the c of eq. (8) [s/m]
    K: state decay rate of eq. (9) [1/s]
    eps: sign smoothing velocity [m/s] (0: exact sign)
    """

    decay: float = 0.1
    K: float = 100.0
    eps: float = 1e-3

    name: ClassVar[str] = "friedland"
    n_states: ClassVar[int] = 1
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "decay", "K", "eps")
    force_kernel: ClassVar[Kernel] = _friedland_force
    dz_kernel: ClassVar[Kernel] = _friedland_dz
    advance_kernel: ClassVar[Kernel] = _friedland_advance
    steady_kernel: ClassVar[Kernel] = _friedland_steady

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("decay", allow_zero=True)
        self._positive("K")
        self._positive("eps", allow_zero=True)


@dataclass(frozen=True)
class LuGre(FrictionModel):
    """LuGre friction (Canudas de Wit, Olsson, Åström & Lischinsky 1995, IEEE TAC 40(3)).

    a = level·(σ0 z + σ1 ż + σ2 v_s),  ż = v_s − σ0 |v_s| z / g(v_s),
    g(v) = 1 + (Fs/Fc − 1) e^{−(v/v_stribeck)²}.

    Parameters are those of the paper per newton of Coulomb force (their Fc = 1 N, Fs =
    1.5 N, σ0 = 1e5 N/m, σ1 = √1e5 N s/m, σ2 = 0.4 N s/m, vs = 1e-3 m/s), so ``level`` is
    the Coulomb level Fc and the stiction level is ``stiction``·level. z is the mean bristle
    deflection [m]. In steady state a = level·(g(v) sgn v + σ2 v): the Stribeck curve.

    sigma0: bristle stiffness [1/m]; sigma1: bristle damping [s/m]; sigma2: viscous [s/m]
    stiction: Fs/Fc [-], >= 1; v_stribeck: Stribeck velocity [m/s]
    """

    sigma0: float = 1e5
    sigma1: float = math.sqrt(1e5)
    sigma2: float = 0.4
    stiction: float = 1.5
    v_stribeck: float = 1e-3

    name: ClassVar[str] = "lugre"
    n_states: ClassVar[int] = 1
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "level",
        "sigma0",
        "sigma1",
        "sigma2",
        "stiction",
        "v_stribeck",
    )
    force_kernel: ClassVar[Kernel] = _lugre_force
    dz_kernel: ClassVar[Kernel] = _lugre_dz
    advance_kernel: ClassVar[Kernel] = _lugre_advance
    steady_kernel: ClassVar[Kernel] = _lugre_steady

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sigma0", "v_stribeck", "stiction")
        self._positive("sigma1", "sigma2", allow_zero=True)
        if self.stiction < 1:
            raise ValueError(f"lugre.stiction (Fs/Fc) must be >= 1, got {self.stiction!r}")

    @property
    def peak(self) -> float:
        return self.stiction * self.level


@dataclass(frozen=True)
class ResetIntegrator(FrictionModel):
    """Reset-integrator friction (Haessig & Friedland 1991, ASME JDSMC 113(3)).

    The state z [m] integrates the slip velocity (ż = v_s) until it reaches ±z_max moving
    outward, where it is held (the integrator "resets": ż = 0). Traction is a stiff spring on
    z, boosted by the stiction factor while the contact sticks, plus damping on ż:

        a = level·((1 + b·[|z| < z_max])·z/z_max + damping·ż),   b = stiction − 1.

    Held at the limit it is Coulomb, a = level·sgn(z); just before breakaway it reaches
    stiction·level. The defaults match the LuGre defaults' presliding stiffness (1/z_max =
    σ0) and damping (σ1), so the two models can be compared on one footing.

    z_max: presliding deflection at breakaway [m]; damping: [s/m]; stiction: K_s/K [-] >= 1
    """

    z_max: float = 1e-5
    damping: float = math.sqrt(1e5)
    stiction: float = 1.5

    name: ClassVar[str] = "reset-integrator"
    n_states: ClassVar[int] = 1
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "z_max", "damping", "stiction")
    force_kernel: ClassVar[Kernel] = _reset_force
    dz_kernel: ClassVar[Kernel] = _reset_dz
    advance_kernel: ClassVar[Kernel] = _reset_advance
    steady_kernel: ClassVar[Kernel] = _reset_steady

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("z_max", "stiction")
        self._positive("damping", allow_zero=True)
        if self.stiction < 1:
            raise ValueError(
                f"reset-integrator.stiction (K_s/K) must be >= 1, got {self.stiction!r}"
            )

    @property
    def peak(self) -> float:
        return self.stiction * self.level


def stick_correction(model: FrictionModel, c: Any, dt: float | None) -> Any:
    """Δk [1/s] that turns a stick term k·v_s into k_eff·v_s, k_eff = min(k, 1/(c·dt)).

    The discrete slip update v_s ← v_s (1 − c dt k) of a fixed-step engine is stable and
    monotone only for c dt k <= 1; k_eff = 1/(c dt) zeroes the slip in one step (deadbeat
    sticking). The engine adds Δk·v_s to ``hold``. 0 for continuous time
    (dt None) and for models without a stick term; broadcasts over lanes of c and k.
    """
    k = getattr(model, "stick_rate", None) if model.needs_hold else None
    if dt is None or k is None:
        return 0.0
    if np.ndim(k) == 0 and np.ndim(c) == 0:
        k = float(k)
        return min(k, 1.0 / (c * dt)) - k if k > 0 else 0.0
    k, c = np.broadcast_arrays(np.asarray(k, dtype=float), np.asarray(c, dtype=float))
    return np.where(k > 0, np.minimum(k, 1.0 / (c * dt)) - k, 0.0)


FRICTION_MODELS: dict[str, type[FrictionModel]] = {
    cls.name: cls
    for cls in (
        Adhesion,
        Coulomb,
        SoftCoulomb,
        Hysteresis,
        FriedlandHysteresis,
        LuGre,
        ResetIntegrator,
    )
}
