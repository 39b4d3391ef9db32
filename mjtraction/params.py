"""Plant parameters in the paper's two forms: normalized (eqs. 15-17) and physical (eqs. 10-12).

The reduced model only sees two numbers, the inertia ratio ``c = 1 + m r²/J`` and the
friction-limited acceleration ``g·μmax``. MuJoCo needs bodies, so the physical form
(m, J, r, g, μmax) is kept beside it, and the two convert explicitly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PhysicalParams", "PlantParams", "check_finite", "check_positive"]

MAX_C = 1e6  # inertia ratio: beyond it the wheel is a flywheel-free point (J → 0)
MAX_G_MU = 1e4  # [m/s²] a traction limit beyond any tyre (about 1000 g)


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise a ValueError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``float(value)`` if it is finite and > 0 (>= 0 with ``allow_zero``)."""
    x = check_finite(name, value)
    if x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {bound}, got {value!r}")
    return x


@dataclass(frozen=True)
class PlantParams:
    """Normalized plant of eqs. (15)-(17).

    c: inertia ratio 1 + m r²/J [-], must be >= 1 (c = 1 is the limit J → ∞)
    g_mu_max: friction-limited acceleration g·μmax [m/s²], > 0
    """

    c: float = 1.0
    g_mu_max: float = 1.0

    def __post_init__(self) -> None:
        c = check_finite("c", self.c)
        if not 1.0 <= c <= MAX_C:
            raise ValueError(f"c = 1 + m r²/J must be in [1, {MAX_C:g}], got {self.c!r}")
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "g_mu_max", check_positive("g_mu_max", self.g_mu_max))
        if self.g_mu_max > MAX_G_MU:
            raise ValueError(f"g_mu_max must be <= {MAX_G_MU:g} m/s², got {self.g_mu_max!r}")

    def to_physical(self, m: float = 1.0, r: float = 0.1, g: float = 9.81) -> PhysicalParams:
        """The physical cart with mass ``m`` [kg] and wheel radius ``r`` [m] that has this c.

        J = m r²/(c − 1); c = 1 has no finite J and is refused: pick c slightly above 1.
        """
        m = check_positive("m", m)
        r = check_positive("r", r)
        g = check_positive("g", g)
        if self.c <= 1.0:
            raise ValueError(
                "c = 1 needs an infinite wheel inertia J; use c slightly above 1 "
                "(e.g. 1.001) for a physical model"
            )
        return PhysicalParams(m=m, J=m * r * r / (self.c - 1.0), r=r, g=g, mu_max=self.g_mu_max / g)


@dataclass(frozen=True)
class PhysicalParams:
    """Physical plant of eqs. (10)-(12).

    m: vehicle mass, wheels included [kg]
    J: moment of inertia of the drive axle and what turns with it [kg m²]
    r: drive-wheel radius [m]
    g: gravitational acceleration [m/s²]
    mu_max: friction coefficient level [-] (the normal force is the weight m g)
    """

    m: float = 1.0
    J: float = 1.0
    r: float = 0.1
    g: float = 9.81
    mu_max: float = 1.0 / 9.81

    def __post_init__(self) -> None:
        for name in ("m", "J", "r", "g", "mu_max"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))

    @property
    def c(self) -> float:
        """Inertia ratio c = 1 + m r²/J [-]."""
        return 1.0 + self.m * self.r**2 / self.J

    @property
    def g_mu_max(self) -> float:
        """Friction-limited acceleration g·μmax [m/s²]."""
        return self.g * self.mu_max

    def to_normalized(self) -> PlantParams:
        """The reduced model (15)-(17) of this cart."""
        return PlantParams(c=self.c, g_mu_max=self.g_mu_max)

    def u_from_torque(self, tau: float) -> float:
        """Normalized input u = r τ / J [m/s²] (the paper prints τ/J: erratum E2)."""
        return self.r * tau / self.J

    def torque_from_u(self, u: float) -> float:
        """Axle torque τ = J u / r [N m] that gives the normalized input ``u``."""
        return self.J * u / self.r
