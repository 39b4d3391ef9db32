"""Slip-ratio tyre curves: the traction as a function of ρ = v_s / max(|v|, v_min).

- :class:`Adhesion`: Pacejka's magic formula (eq. 2 of the paper, Figure 2);
- :class:`Burckhardt`: Burckhardt's exponential curve, the one ABS literature tabulates per
  road surface (:mod:`mjtraction.friction.surfaces` holds the published sets);
- :class:`LuGreTyre`: the steady state of the distributed LuGre tyre model (Canudas de Wit,
  Tsiotras et al.), a function of the slip velocity and the rim speed.

Both are written, like every built-in model, as one scalar kernel
(:mod:`mjtraction.friction.kernels`), so they run on every engine and compiled path, and both
use the same slip ratio: ρ > 0 drives (rim faster than the ground), ρ < 0 brakes, ρ = −1 is a
locked wheel. Their ``level`` is the peak traction g·μ_peak [m/s²], as for every model: the
curve is normalised to peak 1, so a road or an observer scales it like any other model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from mjtraction.friction import kernels as k
from mjtraction.friction.base import Array, FrictionModel
from mjtraction.params import check_finite
from mjtraction.scalar.kernel import Kernel

__all__ = ["Adhesion", "Burckhardt", "LuGreTyre"]

_ATAN_HALF_PI = math.atan(math.pi / 2)  # sup of atan(atan x): the E = 1 argument's bound


class _SlipRatioModel(FrictionModel):
    """The part the two tyre curves share: the slip ratio and the curve as a function of it.

    Not a dataclass itself: each model declares its ``v_min`` field last, after its shape
    parameters, so that their field order (and positional construction) is the model's own.
    """

    v_min: float  # the slip ratio's floor on the speed [m/s]

    needs_velocity: ClassVar[bool] = True

    def of_ratio(self, rho: ArrayLike) -> Array:
        """The traction [m/s²] at slip ratio ``rho`` [-]: the force at v = v_min, v_s = ρ·v_min."""
        rho = np.asarray(rho, dtype=float)
        return self.force(rho * self.v_min, v=np.full_like(rho, self.v_min))

    def sliding(self, v_s: ArrayLike) -> Array:
        raise TypeError(
            f"{self.name} friction depends on the cart velocity as well as the slip velocity; "
            "it has no describing function of v_s alone"
        )


@dataclass(frozen=True)
class Adhesion(_SlipRatioModel):
    """Slip-ratio adhesion model f = φ(ρ), ρ = v_s / v (eq. 2, Figure 2).

    φ is Pacejka's magic formula, level·sin(C·atan(Bρ − E(Bρ − atan Bρ))) (Bakker, Nyborg &
    Pacejka 1987), with B = 10, C = 1.9, E = 0.97 (a dry road): the peak, ``level``, is at
    ρ ≈ 0.18. The paper's objection to this model is real: ρ is undefined at v = 0. We use
    ρ = v_s / max(|v|, v_min): the |v| fix the paper mentions, with the denominator floored
    at ``v_min`` [m/s] so that a cart at rest gets a large but finite slip ratio, not a
    division by zero. Below v_min the model is no longer the empirical curve; say so in
    results that start from rest.

    C is refused unless the curve has one peak of height ``level`` and stays positive at
    every slip: the sine's argument C·atan(·) sweeps [0, C·s) with s = π/2 for E < 1 (the
    atan's argument grows without bound) and s = atan(π/2) for E = 1 (it is atan Bρ < π/2),
    so π/2 < C·s < π: C in (1, 2) for E < 1, (1.565, 3.129) for E = 1 (the published wet,
    snow and ice sets have E = 1 and C = 2 to 2.3).
    """

    B: float = 10.0
    C: float = 1.9
    E: float = 0.97
    v_min: float = 0.1

    name: ClassVar[str] = "adhesion"
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "B", "C", "E", "v_min")
    force_kernel: ClassVar[Kernel] = k._adhesion_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("B", "C", "v_min")
        object.__setattr__(self, "E", check_finite("adhesion.E", self.E))
        if self.E > 1:
            raise ValueError(f"adhesion.E must be <= 1 for a monotone argument, got {self.E!r}")
        s = math.pi / 2 if self.E < 1 else _ATAN_HALF_PI
        if not math.pi / 2 < self.C * s < math.pi:
            lo, hi = math.pi / (2 * s), math.pi / s
            raise ValueError(
                f"adhesion.C must be in ({lo:.4g}, {hi:.4g}) at E = {self.E:g} for a single "
                f"peak and positive traction at every slip, got {self.C!r}"
            )

    @property
    def peak_ratio(self) -> float:
        """ρ* [-], the slip ratio of the peak: C·atan(y − E(y − atan y)) = π/2 at y = Bρ*,
        i.e. (1 − E) y + E atan y = tan(π/(2C)), solved by bisection (monotone in y; the
        bound on C puts the target below the left side's supremum)."""
        target = math.tan(math.pi / (2.0 * self.C))
        lo, hi = 0.0, 1.0
        while (1 - self.E) * hi + self.E * math.atan(hi) < target:
            hi *= 2.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if (1 - self.E) * mid + self.E * math.atan(mid) < target:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi) / self.B


@dataclass(frozen=True)
class Burckhardt(_SlipRatioModel):
    """Burckhardt's tyre-road curve μ(λ) = c1 (1 − e^{−c2 λ}) − c3 λ, with peak ``level``.

    M. Burckhardt, *Fahrwerktechnik: Radschlupf-Regelsysteme*, Vogel, Würzburg 1993; the
    form and the coefficient table of :mod:`mjtraction.friction.surfaces` are reproduced in
    U. Kiencke & L. Nielsen, *Automotive Control Systems*, Springer, 2nd ed. 2005 (the
    tyre-road friction section of the vehicle-modelling chapter). c1 [-] sets the level the
    curve saturates to, c2 [-] how fast it rises, c3 [-] the linear fall after the peak. The
    defaults are Burckhardt's dry asphalt (peak μ = 1.17 at λ = 0.17).

    λ is the slip ratio of :class:`Adhesion`, |ρ| with ρ = v_s / max(|v|, v_min), and the
    traction is odd: a(−v_s) = −a(v_s). Burckhardt fitted λ on [0, 1] (free rolling to a
    locked wheel); beyond λ = 1, which only a driven wheel reaches (rim faster than twice
    the ground speed, or starting from rest below v_min), the traction is held at its
    λ = 1 value, a fully spinning wheel, because the formula's −c3 λ would otherwise reverse
    the traction at λ ≈ c1/c3 (2.5 on dry asphalt).

    The traction is level·μ(λ)/μ(λ*), the curve normalised to peak 1 like every model's, so
    ``level`` is g·μ_peak [m/s²]; ``mu_peak`` is the coefficients' own μ(λ*) [-], which
    :meth:`mjtraction.friction.surfaces.Surface.friction` uses to set level = g·μ_peak. The
    peak, λ* = ln(c1 c2 / c3)/c2 (``peak_ratio``), is in closed form (see the kernel).

    c1, c2: > 0; c3: >= 0, c1·c2 > c3 (the curve rises from zero slip), μ(1) >= 0 (a locked
    wheel still brakes); v_min: the slip ratio's floor on the speed [m/s]
    """

    c1: float = 1.2801
    c2: float = 23.99
    c3: float = 0.52
    v_min: float = 0.1

    name: ClassVar[str] = "burckhardt"
    kernel_fields: ClassVar[tuple[str, ...]] = ("level", "c1", "c2", "c3", "v_min")
    force_kernel: ClassVar[Kernel] = k._burckhardt_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("c1", "c2", "v_min")
        self._positive("c3", allow_zero=True)
        if self.c1 * self.c2 <= self.c3:
            raise ValueError(
                f"burckhardt.c3 must be < c1·c2 (the curve rises from zero slip), got "
                f"c3 = {self.c3:g}, c1·c2 = {self.c1 * self.c2:g}"
            )
        locked = k.burckhardt(self.c1, self.c2, self.c3, 1.0)
        if locked < 0:
            raise ValueError(
                "burckhardt.c3 must be <= c1(1 − e^(−c2)) (μ(1) >= 0: a locked wheel brakes), "
                f"got c3 = {self.c3:g}, μ(1) = {locked:g}"
            )

    @property
    def peak_ratio(self) -> float:
        """λ* [-], the slip ratio of the peak (1 where the curve rises over all of [0, 1])."""
        return float(k.burckhardt_peak_slip(self.c1, self.c2, self.c3))

    @property
    def mu_peak(self) -> float:
        """μ(λ*) [-], the published curve's peak friction coefficient."""
        return float(k.burckhardt(self.c1, self.c2, self.c3, self.peak_ratio))

    def max_stable_dt(self, c: float) -> float:
        """The largest fixed step [s] at which explicit Euler is stable on the slip.

        The slip obeys v̇_s = c·(hold − a(v_s, v)): linearised, a decay at rate
        k = c·∂a/∂v_s = c·level·φ'(ρ)/max(|v|, v_min), φ = μ/μ_peak, largest at zero slip
        and the lowest speeds: k_max = c·level·(c1 c2 − c3)/(μ_peak·v_min) (μ' falls with λ;
        the speed's coupling, ∂a/∂v = −ρ·∂a/∂v_s, is small near zero slip). Euler is
        stable for dt < 2/k_max. At a real tyre's level this is short: wet asphalt at
        g = 9.81 m/s² and c = 2 gives 0.36 ms, and MuJoCo's 1 ms step chatters on the slip
        at low speed (measured: mean traction error 0.35 m/s², 4.5 % of the level, on a
        1 s launch at u = 5 m/s²); a larger ``v_min`` lengthens it in proportion.
        """
        slope = (self.c1 * self.c2 - self.c3) / (self.mu_peak * self.v_min)  # φ'(0)/v_min
        return 2.0 / (c * self.level * slope)


@dataclass(frozen=True)
class LuGreTyre(_SlipRatioModel):
    """The distributed LuGre tyre model's steady state (uniform normal load over the patch).

    C. Canudas de Wit, P. Tsiotras, "Dynamic tire friction models for vehicle traction
    control", Proc. 38th IEEE CDC, 1999; C. Canudas de Wit, P. Tsiotras, E. Velenis, M. Basset,
    G. Gissinger, "Dynamic friction models for road/tire longitudinal interaction", Vehicle
    System Dynamics 39(3), 2003. The bristle deflection z(ζ, t) along the patch ζ ∈ [0, L]
    obeys ∂z/∂t = v_r − (σ0 |v_r| / g(v_r)) z − |ω r| ∂z/∂ζ, z(0) = 0 (a bristle enters the
    patch undeflected), g(v) = μc + (μs − μc) e^{−|v/vs|^α}, and the force is
    F = (F_n / L) ∫ (σ0 z + σ1 ∂z/∂t + σ2 v_r) dζ. In steady state (∂z/∂t = 0) the ODE in ζ
    gives z = (v_r/C0)(1 − e^{−C0 ζ/|ωr|}), C0 = σ0|v_r|/g, and

        F/F_n = sgn(v_r) g(v_r) (1 − (1 − e^{−x})/x) + σ2 v_r,  x = σ0 |v_r| L / (g(v_r) |ω r|),

    (σ1 drops out). Slip formulation: v_r = v_s (rim minus ground, > 0 drives) and
    |ω r| = |v + v_s|, floored at ``v_min``; a locked wheel (ω = 0) slides at g(v_r) + σ2 v_r,
    and near zero slip μ = (σ0 L/2 + σ2 |ω r|) v_r/|ω r|, the brush model's longitudinal
    stiffness σ0 L/2 per unit slip ratio.

    The traction is level·μ/μs, so ``level`` is g·μs [m/s²] (μ <= g(v) <= μs, plus the
    viscous σ2 v_r, whose |v_r| is held at 100 m/s: ``peak``). Defaults: the parameter set
    quoted for the 1999 paper's steady-state figure (σ0 = 40 1/m, σ1 = 4.9487 s/m, σ2 =
    0.0018 s/m, μc = 0.5, μs = 0.9, vs = 12.5 m/s, α = 1/2, L = 0.25 m; docs/friction.md says
    where the set was read). σ1 is kept for the dynamic (lumped) model and does not enter here.

    sigma0: bristle stiffness [1/m]; sigma1: bristle damping [s/m]; sigma2: viscous [s/m];
    mu_c, mu_s: Coulomb and static coefficients [-], 0 < mu_c <= mu_s; v_stribeck [m/s];
    alpha: Stribeck exponent [-], > 0; patch: contact-patch length L [m]; v_min: the rim
    speed's floor [m/s]
    """

    sigma0: float = 40.0
    sigma1: float = 4.9487
    sigma2: float = 0.0018
    mu_c: float = 0.5
    mu_s: float = 0.9
    v_stribeck: float = 12.5
    alpha: float = 0.5
    patch: float = 0.25
    v_min: float = 0.1

    name: ClassVar[str] = "lugre-tyre"
    kernel_fields: ClassVar[tuple[str, ...]] = (
        "level",
        "sigma0",
        "sigma2",
        "mu_c",
        "mu_s",
        "v_stribeck",
        "alpha",
        "patch",
        "v_min",
    )
    force_kernel: ClassVar[Kernel] = k._lugre_tyre_force

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("sigma0", "mu_c", "mu_s", "v_stribeck", "alpha", "patch", "v_min")
        self._positive("sigma1", "sigma2", allow_zero=True)
        if self.mu_c > self.mu_s:
            raise ValueError(
                f"lugre-tyre.mu_c must be <= mu_s, got mu_c = {self.mu_c:g}, mu_s = {self.mu_s:g}"
            )

    def mu(self, v_r: float, rim: float) -> float:
        """F/F_n [-] at slip velocity v_r [m/s] and rim speed |ω r| = rim [m/s]."""
        return float(
            k.lugre_tyre_mu(
                self.sigma0,
                self.sigma2,
                self.mu_c,
                self.mu_s,
                self.v_stribeck,
                self.alpha,
                self.patch,
                self.v_min,
                float(v_r),
                abs(float(rim)),
            )
        )

    @property
    def peak(self) -> float:
        """level·(1 + 100 σ2/μs): μ <= g <= μs plus the held viscous term [m/s²]."""
        return self.level * (1.0 + 100.0 * self.sigma2 / self.mu_s)

    def max_stable_dt(self, c: float) -> float:
        """Explicit Euler on the slip: the largest slope ∂a/∂v_s is at zero slip and the
        lowest rim speed, level (σ0 L/(2 v_min) + σ2)/μs [1/s per m/s]; stable for
        dt < 2/(c·slope)."""
        slope = self.level * (self.sigma0 * self.patch / (2.0 * self.v_min) + self.sigma2)
        return 2.0 / (c * slope / self.mu_s)
