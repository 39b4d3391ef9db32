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
(:mod:`mjtraction.scalar.kernel`) and list its parameters in ``kernel_fields``: the base class then
derives the NumPy methods (a compiled ufunc over lanes) and the per-step scalar function
(:meth:`FrictionModel.scalar_force`) from that one definition.

All methods broadcast over NumPy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from mjtraction.friction import kernels as k
from mjtraction.friction.base import Array, FrictionModel
from mjtraction.friction.tyres import Adhesion, Burckhardt, LuGreTyre
from mjtraction.registry import Registry, subclass_of
from mjtraction.scalar.kernel import Kernel

__all__ = [
    "FRICTION_MODELS",
    "Adhesion",
    "Burckhardt",
    "Coulomb",
    "FriedlandHysteresis",
    "Hysteresis",
    "LuGre",
    "LuGreServo",
    "LuGreTyre",
    "ResetIntegrator",
    "SoftCoulomb",
]


# --------------------------------------------------------------------------- models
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
    force_kernel: ClassVar[Kernel] = k._coulomb_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("stiction", "eps", "stick_rate")
        if self.stiction < 1:
            raise ValueError(f"coulomb.stiction (K_s/K) must be >= 1, got {self.stiction!r}")

    def time_constants(self, c: float) -> dict[str, tuple[float, float]]:
        return {"stick_rate": (1.0 / (c * self.stick_rate), 1.0)}  # v̇_s = −c·k·v_s stuck

    @property
    def peak(self) -> float:
        return self.stiction * self.level

    def sliding(self, v_s: ArrayLike) -> Array:
        return self.level * np.sign(np.asarray(v_s, dtype=float))


@dataclass(frozen=True)
class SoftCoulomb(FrictionModel):
    """Soft Coulomb friction a = K tanh(c v_s) (eq. 5); c is ``sharpness`` [s/m]."""

    sharpness: float = 100.0

    name: ClassVar[str] = "soft-coulomb"
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "sharpness")
    force_kernel: ClassVar[Kernel] = k._soft_coulomb_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sharpness")

    def time_constants(self, c: float) -> dict[str, tuple[float, float]]:
        # near zero slip v̇_s = −c·K·sharpness·v_s
        return {"sharpness": (1.0 / (c * self.level * self.sharpness), 1.0)}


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
    force_kernel: ClassVar[Kernel] = k._hysteresis_force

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
        return np.asarray(k._hysteresis_lower.lanes(*p, v_s)), np.asarray(
            k._hysteresis_upper.lanes(*p, v_s)
        )

    def sliding(self, v_s: ArrayLike) -> Array:
        raise TypeError(
            "hysteresis friction has two branches; use "
            "mjtraction.analysis.describing.describing_function, "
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
    force_kernel: ClassVar[Kernel] = k._friedland_force
    dz_kernel: ClassVar[Kernel] = k._friedland_dz
    advance_kernel: ClassVar[Kernel] = k._friedland_advance
    steady_kernel: ClassVar[Kernel] = k._friedland_steady

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("decay", allow_zero=True)
        self._positive("K")
        self._positive("eps", allow_zero=True)


def _presliding_dt(stiffness: float, damping: float, k: float) -> float:
    """The largest stable explicit-Euler step [s] of the presliding oscillator.

    Near zero slip a bristle/spring model is a spring and a damper on the slip: z' = v_s,
    v_s' = −k·(stiffness·z + damping·v_s), k = c·level [m/s²]. A step of MuJoCo's engine is
    z_{k+1} = z_k + dt·v_k, v_{k+1} = v_k − dt·k·(stiffness·z_k + damping·v_k), with
    characteristic polynomial λ² − (2 − b)λ + (1 − b + a), a = dt²·k·stiffness,
    b = dt·k·damping. Jury's conditions for |λ| < 1 are a < b, i.e. dt < damping/stiffness
    (whatever c and the level), and 4 − 2b + a > 0, which binds at large k.
    """
    limit = damping / stiffness
    # 4 − 2 dt k d + dt² k s > 0: its smallest positive root, when it has real roots.
    disc = (2 * k * damping) ** 2 - 16 * k * stiffness
    if disc >= 0:
        root = (2 * k * damping - math.sqrt(disc)) / (2 * k * stiffness)
        if root > 0:
            limit = min(limit, root)
    return limit


def _fading_peak(damping: float, v_damping: float) -> float:
    """sup over v of damping·e^{−(v/v_damping)²}·|v| [-]: v_damping·damping/√(2e), at
    v = v_damping/√2 (inf for constant damping)."""
    if damping == 0:
        return 0.0
    return damping * v_damping / math.sqrt(2 * math.e)


@dataclass(frozen=True)
class LuGre(FrictionModel):
    """LuGre friction (Canudas de Wit, Olsson, Åström & Lischinsky 1995, IEEE TAC 40(3)),
    with the velocity-dependent bristle damping of Olsson et al. 1998 (Eur. J. Control 4(3)).

    a = level·(σ0 z + σ1(v_s) ż + σ2 v_s),  ż = v_s − σ0 |v_s| z / g(v_s),
    g(v) = 1 + (Fs/Fc − 1) e^{−(v/v_stribeck)²},  σ1(v) = σ1 e^{−(v/v_damping)²}.

    Parameters are per newton of Coulomb force, so ``level`` is the Coulomb level Fc and the
    stiction level is ``stiction``·level. z is the mean bristle deflection [m]. In steady
    state a = level·(g(v) sgn v + σ2 v): the Stribeck curve.

    The defaults are the 1995 paper's bristles (σ0 = 1e5 1/m, σ1 = √1e5 s/m, Fs/Fc = 1.5,
    v_stribeck = 1 mm/s) set for a wheel: its σ2 = 0.4 s/m is a servo's viscous term, which
    for a wheel lets traction grow without bound (1.74·level at v_s = 1.85 m/s), so here σ2 =
    0 (a tyre's is ~0.002 s/m, Canudas de Wit et al. 2003, negligible); and the bristle
    damping fades with slip speed (Olsson et al.'s form), without which σ1 ż reaches
    several times the level when the slip sweeps fast through zero. With these the traction
    is bounded by ``peak`` = stiction·level (proof in ``peak``). v_damping = v_stribeck puts
    the fade on the speed scale the Stribeck curve already has: no new time scale for the
    integrators (measured: the 10 ms batched engine's error is that of constant damping,
    where v_damping = 5 mm/s made it 5× larger and 8.8 mm/s unstable). The bound holds for
    any v_damping with σ1·v_damping·(1 + s)/√(2e) <= 2s (8.8 mm/s). The 1995 servo set
    is :class:`LuGreServo` (``lugre-servo``).

    sigma0: bristle stiffness [1/m]; sigma1: bristle damping at zero slip [s/m];
    sigma2: viscous [s/m]; stiction: Fs/Fc [-], >= 1; v_stribeck: Stribeck velocity [m/s];
    v_damping: slip speed over which the bristle damping fades [m/s] (inf: constant)
    """

    sigma0: float = 1e5
    sigma1: float = math.sqrt(1e5)
    sigma2: float = 0.0
    stiction: float = 1.5
    v_stribeck: float = 1e-3
    v_damping: float = 1e-3

    name: ClassVar[str] = "lugre"
    n_states: ClassVar[int] = 1
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "level",
        "sigma0",
        "sigma1",
        "sigma2",
        "stiction",
        "v_stribeck",
        "v_damping",
    )
    force_kernel: ClassVar[Kernel] = k._lugre_force
    dz_kernel: ClassVar[Kernel] = k._lugre_dz
    advance_kernel: ClassVar[Kernel] = k._lugre_advance
    steady_kernel: ClassVar[Kernel] = k._lugre_steady

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sigma0", "v_stribeck", "stiction")
        self._positive("sigma1", "sigma2", allow_zero=True)
        _check_fade(self.name, self.v_damping)
        if self.stiction < 1:
            raise ValueError(f"{self.name}.stiction (Fs/Fc) must be >= 1, got {self.stiction!r}")

    def max_stable_dt(self, c: float) -> float:
        """The largest fixed step [s] at which explicit (semi-implicit) Euler is stable.

        Near zero slip the bristles are in presliding (z' ≈ v_s, since σ0|v_s|z/g ≈ 0, and
        σ1(v_s) ≈ σ1) and the slip obeys v_s' = −c·level·(σ0 z + (σ1 + σ2) v_s): a damped
        oscillator, stable under MuJoCo's Euler step for dt < (σ1 + σ2)/σ0 (whatever c and
        the level) and 4 − 2b + a > 0 (see ``_presliding_dt``). The defaults give 3.16 ms;
        beyond it the traction chatters (bounded by the nonlinearity, so the run does not
        blow up: it is just wrong).
        """
        return _presliding_dt(self.sigma0, self.sigma1 + self.sigma2, c * self.level)

    def time_constants(self, c: float) -> dict[str, tuple[float, float]]:
        # the presliding oscillator's period / 2π (see max_stable_dt): 1/√(c·level·σ0)
        return {"sigma0": (1.0 / math.sqrt(c * self.level * self.sigma0), 0.5)}

    @property
    def peak(self) -> float:
        """A bound on |traction| over any run that starts with |z| <= stiction/σ0 [m/s²].

        |z| <= s/σ0 (s = stiction) is invariant: there ż = v_s(1 − s/g) <= 0 for v_s > 0
        and ż = v_s(1 + s/g) < 0 for v_s < 0 (g <= s), mirrored at −s/σ0. For v_s > 0,
        a/level = σ0 z (1 − σ1(v) v/g) + σ1(v) v + σ2 v is affine in z; at z = s/σ0 it is
        s + σ1(v) v (1 − s/g) + σ2 v <= s + σ2 v, and at z = −s/σ0 it is −s + σ1(v) v (1 +
        s/g) + σ2 v <= −s + (1 + s)·D + σ2 v with D = sup σ1(v)·v = σ1 v_damping/√(2e). So
        with σ2 = 0, |a| <= level·max(s, (1 + s)·D − s): s·level at the defaults (D =
        0.136). With σ2 > 0 (or constant damping) no bound holds: inf.
        """
        s = self.stiction
        if self.sigma2 > 0:
            return math.inf
        return self.level * max(s, (1 + s) * _fading_peak(self.sigma1, self.v_damping) - s)


@dataclass(frozen=True)
class LuGreServo(LuGre):
    """LuGre with the 1995 paper's parameter set as published, for a servo: a viscous σ2 =
    0.4 s/m and constant bristle damping. Traction is unbounded in the slip speed
    (``peak`` = inf); use :class:`LuGre` for a wheel."""

    sigma2: float = 0.4
    v_damping: float = math.inf

    name: ClassVar[str] = "lugre-servo"


def _check_fade(name: str, v_damping: float) -> None:
    if not (v_damping > 0):  # inf allowed: constant damping
        raise ValueError(f"{name}.v_damping must be > 0 (inf: constant damping), got {v_damping!r}")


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

    The damping may fade with slip speed as LuGre's does, damping·e^{−(v_s/v_damping)²},
    which bounds the traction (``peak``). The default is constant damping (v_damping = inf),
    whose damping term grows with the slip while the spring is unheld, so ``peak`` is inf:
    a fading damping leaves the stiff spring (stiction/z_max = 1.5e5 1/m) undamped, and a
    fixed 1 ms step then chatters on it (measured: MuJoCo's mean traction error 0.75·level
    at 1 and 0.5 ms, 8e-4 at 0.25 ms), where LuGre's exact bristle step does not.

    z_max: presliding deflection at breakaway [m]; damping: at zero slip [s/m];
    stiction: K_s/K [-] >= 1; v_damping: slip speed over which the damping fades [m/s]
    """

    z_max: float = 1e-5
    damping: float = math.sqrt(1e5)
    stiction: float = 1.5
    v_damping: float = math.inf

    name: ClassVar[str] = "reset-integrator"
    n_states: ClassVar[int] = 1
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "level",
        "z_max",
        "damping",
        "stiction",
        "v_damping",
    )
    force_kernel: ClassVar[Kernel] = k._reset_force
    dz_kernel: ClassVar[Kernel] = k._reset_dz
    advance_kernel: ClassVar[Kernel] = k._reset_advance
    steady_kernel: ClassVar[Kernel] = k._reset_steady

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("z_max", "stiction")
        self._positive("damping", allow_zero=True)
        _check_fade(self.name, self.v_damping)
        if not 1e-9 <= self.z_max <= 1.0:
            raise ValueError(
                f"reset-integrator.z_max must be in [1e-9, 1] m (presliding), got {self.z_max:g}"
            )
        if self.stiction < 1:
            raise ValueError(
                f"reset-integrator.stiction (K_s/K) must be >= 1, got {self.stiction!r}"
            )

    def max_stable_dt(self, c: float) -> float:
        """The largest stable fixed step [s]: inside ±z_max the model is the presliding
        oscillator of LuGre's ``max_stable_dt`` with stiffness stiction/z_max and the
        damping ``damping`` (2.1 ms at the defaults)."""
        return _presliding_dt(self.stiction / self.z_max, self.damping, c * self.level)

    @property
    def peak(self) -> float:
        """A bound on |traction| [m/s²]: |boost·clip(z/z_max)| <= stiction and the damping
        term is at most sup damping·e^{−(v/v_damping)²}·|v| = damping·v_damping/√(2e), so
        |a| <= level·(stiction + damping·v_damping/√(2e)): 1.64·level at v_damping = 1 mm/s,
        inf with constant damping (the default). Approached as z → z_max from inside at
        v_s = v_damping/√2.
        """
        return self.level * (self.stiction + _fading_peak(self.damping, self.v_damping))


FRICTION_MODELS: Registry[type[FrictionModel]] = Registry(
    "friction",
    "friction",
    {
        cls.name: cls
        for cls in (
            Adhesion,
            Burckhardt,
            Coulomb,
            SoftCoulomb,
            Hysteresis,
            FriedlandHysteresis,
            LuGre,
            LuGreServo,
            LuGreTyre,
            ResetIntegrator,
        )
    },
    subclass_of(FrictionModel, "a friction model"),
)
"""The friction models a SPEC names: the built-ins and plug-ins (:mod:`mjtraction.registry`)."""
