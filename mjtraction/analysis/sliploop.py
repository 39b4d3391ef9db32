"""The linear slip loop of eqs. (15)-(17) closed by law (18) or (22): one object, every analysis.

Deviations from the step, ξ = (e, v, v_s), e = x − x_r, with the traction per unit mass a
and the drive u (law (18): G3 = 0):

    ė = v,   v̇ = a,   v̇_s = u − c a,   u = −G1 e − G2 v − G3 v_s,

in Lur'e form ξ' = A0 ξ + B_a a + B_u u, a = φ(C_a ξ), u = sat(C_u ξ), |u| <= u_max. Its
transfer function from a to −v_s is

    G(s) = (c s² + G2 s + G1) / (s² (s + G3)),

and closed through the describing-function gain a = N v_s it is ξ' = A(N) ξ with the
characteristic polynomial s³ + (c N + G3) s² + N G2 s + N G1 (derivation: docs/errata.md).

Every analysis reads the loop here: the describing-function criteria
(:mod:`mjtraction.analysis.describing`), harmonic balance's G(jω)
(:mod:`mjtraction.analysis.harmonic`), the Popov/circle certificates and proved regions
(:mod:`mjtraction.analysis.absolute`, :mod:`mjtraction.analysis.regions`), python-control's
models (:mod:`mjtraction.analysis.interop`) and the convergence certificate's common Lyapunov
test (:mod:`mjtraction.analysis.convergence`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.control.laws import SlipController, linear_law
from mjtraction.params import PlantParams

__all__ = ["SlipLoop", "slip_loop"]


@dataclass(frozen=True)
class SlipLoop:
    """The slip loop's parameters.

    c: the plant's slip coupling [-]; G1 [1/s²], G2 [1/s], G3 [1/s] (0: law (18)): the
    law's gains; u_max: the drive's saturation [m/s²] (inf: none).
    """

    c: float
    G1: float
    G2: float
    G3: float = 0.0
    u_max: float = math.inf

    def __post_init__(self) -> None:
        for name in ("c", "G1", "G2", "G3"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"SlipLoop.{name} must be finite, got {value!r}")
        if not self.c > 0:
            raise ValueError(f"SlipLoop.c must be > 0, got {self.c!r}")
        if not self.u_max > 0:
            raise ValueError(f"SlipLoop.u_max must be > 0 [m/s²] (inf: none), got {self.u_max!r}")

    # ------------------------------------------------------------------ state space
    @property
    def A0(self) -> NDArray:
        """The plant's integrators: ė = v."""
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])

    @property
    def B_a(self) -> NDArray:
        """Where the traction a enters: v̇ = a, v̇_s = −c a."""
        return np.array([0.0, 1.0, -self.c])

    @property
    def C_a(self) -> NDArray:
        """What the friction reads: v_s."""
        return np.array([0.0, 0.0, 1.0])

    @property
    def B_u(self) -> NDArray:
        """Where the drive u enters: v̇_s = u."""
        return np.array([0.0, 0.0, 1.0])

    @property
    def C_u(self) -> NDArray:
        """The law: u = C_u ξ = −G1 e − G2 v − G3 v_s."""
        return np.array([-self.G1, -self.G2, -self.G3])

    @property
    def A(self) -> NDArray:
        """A0 + B_u C_u: the loop with the law closed, the friction open, no saturation."""
        return self.A0 + np.outer(self.B_u, self.C_u)

    def closed(self, N: float) -> NDArray:
        """A(N) = A + N B_a C_a: the loop closed through a = N v_s [1/s] as well."""
        return self.A + float(N) * np.outer(self.B_a, self.C_a)

    def transformed(self, k1: float, u_lower: float = 1.0) -> NDArray:
        """A_T = A0 + k1 B_a C_a + u_lower B_u C_u: the loop closed with the sectors' lower
        bounds (friction k1 [1/s], saturation u_lower [-])."""
        return self.A0 + k1 * np.outer(self.B_a, self.C_a) + u_lower * np.outer(self.B_u, self.C_u)

    # ------------------------------------------------------------------ transfer function
    @property
    def num(self) -> tuple[float, float, float]:
        """G(s)'s numerator c s² + G2 s + G1, highest power first."""
        return (self.c, self.G2, self.G1)

    @property
    def den(self) -> tuple[float, float, float, float]:
        """G(s)'s denominator s² (s + G3), highest power first."""
        return (1.0, self.G3, 0.0, 0.0)

    def response(self, s: ArrayLike) -> NDArray[np.complex128]:
        """G(s) at complex frequencies ``s`` (s = jω: the frequency response) [s]."""
        z: NDArray[np.complex128] = np.asarray(s, dtype=np.complex128)
        return (self.c * z**2 + self.G2 * z + self.G1) / (z**2 * (z + self.G3))

    # ------------------------------------------------------------------ the N-closed loop
    def characteristic(self, N: ArrayLike) -> NDArray[np.float64]:
        """[1, a2, a1, a0] = [1, c N + G3, N G2, N G1] along a last axis (N broadcast)."""
        n = np.asarray(N, dtype=float)
        return np.stack(
            np.broadcast_arrays(1.0, self.c * n + self.G3, n * self.G2, n * self.G1), axis=-1
        )

    def stable(self, N: ArrayLike) -> NDArray[np.bool_]:
        """Routh-Hurwitz on the characteristic cubic: a2, a1, a0 > 0 and a2 a1 > a0."""
        n = np.asarray(N, dtype=float)
        a2, a1, a0 = self.c * n + self.G3, n * self.G2, n * self.G1
        return (a2 > 0) & (a1 > 0) & (a0 > 0) & (a2 * a1 > a0)

    def critical_gain(self) -> float:
        """N* [1/s] where the cubic's roots cross the imaginary axis: (G1/G2 − G3)/c (nan if
        none: G2 <= 0, or N* <= 0, e.g. law (22) with G2 G3 >= G1)."""
        if self.G2 <= 0:
            return math.nan
        n_star = (self.G1 / self.G2 - self.G3) / self.c
        return n_star if n_star > 0 else math.nan


def slip_loop(plant: PlantParams, controller: object) -> SlipLoop:
    """The slip loop of ``plant`` under law (18) (``PDController``) or (22)
    (``SlipController``); a ValueError naming anything else."""
    if not isinstance(plant, PlantParams):
        raise ValueError(f"plant must be a PlantParams, got {plant!r}")
    law = linear_law(controller)
    G3 = law.G3 if isinstance(law, SlipController) else 0.0
    u_max = math.inf if law.u_max is None else law.u_max
    return SlipLoop(plant.c, law.G1, law.G2, G3, u_max)
