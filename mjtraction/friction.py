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

All methods broadcast over NumPy arrays.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
]

Array = NDArray[np.float64]


def _exp_step(z: Array, a: Array, b: Array, dt: float) -> Array:
    """Exact step of ż = a − b z over ``dt`` with a, b frozen (b >= 0).

    Stable for any b·dt, which is what a stiff bristle state needs in a fixed-step engine.
    """
    bdt = b * dt
    small = bdt < 1e-9
    phi = np.where(small, dt * (1.0 - 0.5 * bdt), -np.expm1(-bdt) / np.where(small, 1.0, b))
    return z + (a - b * z) * phi


def _sgn(x: Array, eps: float) -> Array:
    """sgn(x), smoothed as tanh(x/eps) when eps > 0."""
    return np.tanh(x / eps) if eps > 0 else np.sign(x)


@dataclass(frozen=True)
class FrictionModel:
    """Base class. ``level``: traction level [m/s²] (g·μmax for the plant)."""

    level: float = 1.0

    name: ClassVar[str] = ""
    n_states: ClassVar[int] = 0
    needs_hold: ClassVar[bool] = False
    needs_velocity: ClassVar[bool] = False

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

    @property
    def peak(self) -> float:
        """The largest traction the model can give [m/s²] (stiction included)."""
        return self.level

    def force(
        self,
        v_s: ArrayLike,
        z: ArrayLike | None = None,
        *,
        v: ArrayLike | None = None,
        hold: ArrayLike | None = None,
    ) -> Array:
        """Traction [m/s²] at slip velocity ``v_s`` [m/s]."""
        raise NotImplementedError

    def sliding(self, v_s: ArrayLike) -> Array:
        """The static sliding characteristic a(v_s) [m/s²]: what a describing function sees.

        For stick-slip models this is the curve outside the stick band; dynamic models
        give their steady state.
        """
        return self.force(v_s)

    # Dynamic models override these three.
    def z0(self, shape: tuple[int, ...] = ()) -> Array:
        """Initial state (at rest, unloaded)."""
        return np.zeros((*shape, self.n_states))

    def dz(self, v_s: ArrayLike, z: ArrayLike) -> Array:
        """dz/dt of the internal state [state unit/s]."""
        raise TypeError(f"{self.name} friction is static: it has no state")

    def advance(self, v_s: ArrayLike, z: ArrayLike, dt: float) -> Array:
        """The state one fixed step ``dt`` [s] later, slip velocity held."""
        raise TypeError(f"{self.name} friction is static: it has no state")

    def _need(self, what: str, value: ArrayLike | None) -> Array:
        if value is None:
            raise ValueError(f"{self.name} friction needs {what}= (see FrictionModel docs)")
        return np.asarray(value, dtype=float)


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

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("B", "C", "v_min")
        object.__setattr__(self, "E", check_finite("adhesion.E", self.E))
        if not 0 < self.C < 2:
            raise ValueError(f"adhesion.C must be in (0, 2) for a single peak, got {self.C!r}")
        if self.E > 1:
            raise ValueError(f"adhesion.E must be <= 1 for a monotone argument, got {self.E!r}")

    def of_ratio(self, rho: ArrayLike) -> Array:
        """φ(ρ) [m/s²] at slip ratio ``rho`` [-]."""
        br = self.B * np.asarray(rho, dtype=float)
        return self.level * np.sin(self.C * np.arctan(br - self.E * (br - np.arctan(br))))

    def force(self, v_s, z=None, *, v=None, hold=None):
        v = self._need("v (the cart velocity)", v)
        v_s = np.asarray(v_s, dtype=float)
        return self.of_ratio(v_s / np.maximum(np.abs(v), self.v_min))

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

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("stiction", "eps", "stick_rate")
        if self.stiction < 1:
            raise ValueError(f"coulomb.stiction (K_s/K) must be >= 1, got {self.stiction!r}")

    @property
    def peak(self) -> float:
        return self.stiction * self.level

    def force(self, v_s, z=None, *, v=None, hold=None):
        hold = self._need("hold (the traction that keeps v_s constant)", hold)
        v_s = np.asarray(v_s, dtype=float)
        bound = np.where(np.abs(v_s) < self.eps, self.stiction * self.level, self.level)
        return np.clip(hold + self.stick_rate * v_s, -bound, bound)

    def sliding(self, v_s):
        return self.level * np.sign(np.asarray(v_s, dtype=float))


@dataclass(frozen=True)
class SoftCoulomb(FrictionModel):
    """Soft Coulomb friction a = K tanh(c v_s) (eq. 5); c is ``sharpness`` [s/m]."""

    sharpness: float = 100.0

    name: ClassVar[str] = "soft-coulomb"

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sharpness")

    def force(self, v_s, z=None, *, v=None, hold=None):
        return self.level * np.tanh(self.sharpness * np.asarray(v_s, dtype=float))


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

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("breakaway", "v_peak", "eps")
        self._positive("stick_rate", allow_zero=True)
        if self.breakaway > 1:
            raise ValueError(f"hysteresis.breakaway must be in (0, 1], got {self.breakaway!r}")

    def branches(self, v_s: ArrayLike) -> tuple[Array, Array]:
        """(lower, upper) traction magnitudes [m/s²] at slip speed |v_s|."""
        s = np.abs(np.asarray(v_s, dtype=float)) / self.v_peak
        psi = s * np.exp(1.0 - s)
        a = self.breakaway
        return self.level * psi, self.level * (a + (1.0 - a) * psi)

    def force(self, v_s, z=None, *, v=None, hold=None):
        hold = self._need("hold (the traction that keeps v_s constant)", hold)
        v_s = np.asarray(v_s, dtype=float)
        lo, hi = self.branches(v_s)
        sgn = np.sign(v_s)
        # For v_s < 0 the loop is mirrored: [-hi, -lo]; np.clip needs ordered bounds.
        slide = sgn * np.clip(sgn * hold, lo, hi)
        stick = np.clip(hold + self.stick_rate * v_s, -hi, hi)  # hi ≈ a·level near zero slip
        return np.where(np.abs(v_s) < self.eps, stick, slide)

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

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("decay", allow_zero=True)
        self._positive("K")
        self._positive("eps", allow_zero=True)

    def force(self, v_s, z=None, *, v=None, hold=None):
        v_s = np.asarray(v_s, dtype=float)
        z = self._need("z (the model's state)", z)[..., 0]
        f = 0.5 * self.level * (_sgn(v_s, self.eps) + _sgn(self.K * z, self.eps))
        return f * np.exp(-self.decay * np.abs(v_s))

    def sliding(self, v_s):
        v_s = np.asarray(v_s, dtype=float)
        return self.force(v_s, (v_s / self.K)[..., None])

    def dz(self, v_s, z):
        z = np.asarray(z, dtype=float)
        return (-self.K * z[..., 0] + np.asarray(v_s, dtype=float))[..., None]

    def advance(self, v_s, z, dt):
        z = np.asarray(z, dtype=float)
        a = np.asarray(v_s, dtype=float)
        return _exp_step(z[..., 0], a, np.full_like(a, self.K), dt)[..., None]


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

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sigma0", "v_stribeck", "stiction")
        self._positive("sigma1", "sigma2", allow_zero=True)
        if self.stiction < 1:
            raise ValueError(f"lugre.stiction (Fs/Fc) must be >= 1, got {self.stiction!r}")

    @property
    def peak(self) -> float:
        return self.stiction * self.level

    def _g(self, v_s: Array) -> Array:
        return 1.0 + (self.stiction - 1.0) * np.exp(-((v_s / self.v_stribeck) ** 2))

    def _rate(self, v_s: Array) -> Array:
        return self.sigma0 * np.abs(v_s) / self._g(v_s)

    def force(self, v_s, z=None, *, v=None, hold=None):
        v_s = np.asarray(v_s, dtype=float)
        z = self._need("z (the model's state)", z)
        zdot = self.dz(v_s, z)[..., 0]
        return self.level * (self.sigma0 * z[..., 0] + self.sigma1 * zdot + self.sigma2 * v_s)

    def sliding(self, v_s):
        v_s = np.asarray(v_s, dtype=float)
        return self.level * (self._g(v_s) * np.sign(v_s) + self.sigma2 * v_s)

    def dz(self, v_s, z):
        v_s = np.asarray(v_s, dtype=float)
        z = np.asarray(z, dtype=float)
        return (v_s - self._rate(v_s) * z[..., 0])[..., None]

    def advance(self, v_s, z, dt):
        v_s = np.asarray(v_s, dtype=float)
        z = np.asarray(z, dtype=float)
        return _exp_step(z[..., 0], v_s, self._rate(v_s), dt)[..., None]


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

    def _held(self, v_s: Array, z: Array) -> Array:
        return (np.abs(z) >= self.z_max) & (z * v_s > 0)

    def force(self, v_s, z=None, *, v=None, hold=None):
        v_s = np.asarray(v_s, dtype=float)
        z = self._need("z (the model's state)", z)[..., 0]
        boost = np.where(np.abs(z) < self.z_max, self.stiction, 1.0)
        zdot = np.where(self._held(v_s, z), 0.0, v_s)
        return self.level * (boost * np.clip(z / self.z_max, -1, 1) + self.damping * zdot)

    def sliding(self, v_s):
        v_s = np.asarray(v_s, dtype=float)
        return self.level * np.sign(v_s)

    def dz(self, v_s, z):
        v_s = np.asarray(v_s, dtype=float)
        z = np.asarray(z, dtype=float)[..., 0]
        return np.where(self._held(v_s, z), 0.0, v_s)[..., None]

    def advance(self, v_s, z, dt):
        v_s = np.asarray(v_s, dtype=float)
        z = np.asarray(z, dtype=float)[..., 0]
        return np.clip(z + v_s * dt, -self.z_max, self.z_max)[..., None]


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
