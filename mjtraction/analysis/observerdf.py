"""Describing-function prediction of the observer boundary: law (22) on the slip observer.

The loop (deviations from the step, x̃ = x − x_r; docs/analysis.md, "The observer loop"):

    x̃' = v,   v' = a(v_s),   v_s' = u − c a(v_s)                       (15)-(17)
    v̂_s' = u − c_o â(v̂_s) + K2 (a(v_s) − â(v̂_s))                        (24)-(25), erratum E6
    u = −G1 x̃ − G2 v − G3 v̂_s                                          (22), |u| <= u_max

(c_o: the observer's c; K1 cancels from v̂_s'.) It has **two** static nonlinearities of two
different signals: the plant's a(v_s) and the observer's â(v̂_s) (â = s·a for an
overestimate s). The quasi-static reduction v̂_s = φ(v_s), â(φ) = a, does not hold on the
orbit (docs/analysis.md: with both saturated the error e = v_s − v̂_s drifts at the constant
rate (c_o + K2)(s − 1)L instead of relaxing, and the closed loop moves v_s at that very
rate), so both are kept, with their own describing functions: v_s ≈ A sin ωt,
v̂_s ≈ B sin(ωt + ψ), a ≈ N1 v_s, â ≈ N2 v̂_s, N1 = N_a(A), N2 = N_â(B) (real: odd static
models). In Laplace, with P = G1 + G2 λ, d = (c_o + K2) N2: x̃ = N1 v_s/λ², v = N1 v_s/λ,
(λ + c N1) v_s = u, (λ + d) v̂_s = u + K2 N1 v_s. Eliminating u and v̂_s:

    λ²(λ + c N1)(λ + d + G3) + N1 (P (λ + d) + G3 K2 λ²) = 0,
    λ⁴ + b3 λ³ + b2 λ² + b1 λ + b0 = 0 with
    b3 = c N1 + d + G3,  b2 = c N1 (d + G3) + N1 (G2 + G3 K2),  b1 = N1 (G1 + G2 d),  b0 = N1 G1 d

(G3 = 0: the law-(18) cubic times λ + d; N2 = N1, c_o = c: the law-(22) cubic times
λ + (c + K2) N1, the decoupled error). And the estimate's phasor from the v_s equation
(u = (λ + c N1) v_s):

    v̂_s / v_s = (λ + (c + K2) N1) / (λ + d)

A first-harmonic limit cycle needs roots ±jω, i.e. ω² = b1/b3 and ω⁴ − b2 ω² + b0 = 0, and
the amplitudes consistent with the quasi-linear mode, B/A = |v̂_s/v_s|(jω): three real
equations for (A, B, ω). :func:`observer_limit_cycle` solves them.

The step (:func:`observer_boundary_prediction`), as :func:`mjtraction.studies.provedmap.
predicted_step` does for law (18): on the limit cycle the quasi-linear loop ξ' = M ξ,
ξ = (x̃, v, v_s, v̂_s), has roots ±jω; a step from rest, ξ0 = (−x_r, 0, 0, 0) (the observer
starts at v̂_s = 0), excites the ±jω mode with a slip amplitude a_ω x_r, and the predicted
boundary is x_r = A/a_ω. It ignores |u| <= u_max (the orbit itself stays below it at the
atlas's gains, |u| < 6 against 10; the first seconds of a large step do not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import fsolve

from mjtraction.analysis.describing import describing_function
from mjtraction.control.laws import SlipController
from mjtraction.control.observer import SlipObserver
from mjtraction.friction import FrictionModel
from mjtraction.params import PlantParams

__all__ = [
    "ObserverLimitCycle",
    "observer_boundary_prediction",
    "observer_characteristic",
    "observer_limit_cycle",
    "observer_loop_matrix",
]


def _check(plant, controller, observer, friction) -> None:
    if not isinstance(plant, PlantParams):
        raise ValueError(f"plant must be a PlantParams, got {plant!r}")
    if not isinstance(controller, SlipController):
        raise ValueError(f"controller must be law (22), a SlipController, got {controller!r}")
    if type(observer) is not SlipObserver:
        raise ValueError(f"observer must be the SlipObserver of eqs. (24)-(25), got {observer!r}")
    if not isinstance(friction, FrictionModel) or friction.n_states:
        raise ValueError(f"friction must be a static FrictionModel, got {friction!r}")
    if controller.G1 <= 0 or controller.G2 <= 0 or controller.G3 < 0:
        raise ValueError(
            f"controller needs G1 > 0, G2 > 0, G3 >= 0, got {controller.G1}, {controller.G2}, "
            f"{controller.G3}"
        )


def observer_characteristic(
    N1: ArrayLike,
    N2: ArrayLike,
    plant: PlantParams,
    controller: SlipController,
    observer: SlipObserver,
) -> NDArray[np.float64]:
    """Coefficients [1, b3, b2, b1, b0] (last axis) of the quasi-linear observer loop.

    N1 = N_a(A) [1/s], the plant friction's describing function; N2 = N_â(B) [1/s], the
    observer friction's (module doc), broadcast together.
    """
    n1, n2 = np.broadcast_arrays(np.asarray(N1, dtype=float), np.asarray(N2, dtype=float))
    c, G1, G2, G3 = plant.c, controller.G1, controller.G2, controller.G3
    K2 = observer.K2
    d = (observer.c + K2) * n2
    b3 = c * n1 + d + G3
    b2 = c * n1 * (d + G3) + n1 * (G2 + G3 * K2)
    b1 = n1 * (G1 + G2 * d)
    b0 = n1 * G1 * d
    return np.stack([np.ones_like(n1), b3, b2, b1, b0], axis=-1)


def observer_loop_matrix(
    N1: float, N2: float, plant: PlantParams, controller: SlipController, observer: SlipObserver
) -> NDArray[np.float64]:
    """The quasi-linear loop ξ' = M ξ, ξ = (x̃ [m], v [m/s], v_s [m/s], v̂_s [m/s])."""
    c, G1, G2, G3 = plant.c, controller.G1, controller.G2, controller.G3
    K2, co = observer.K2, observer.c
    return np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, N1, 0.0],
            [-G1, -G2, -c * N1, -G3],
            [-G1, -G2, K2 * N1, -G3 - (co + K2) * N2],
        ]
    )


@dataclass(frozen=True)
class ObserverLimitCycle:
    """A first-harmonic limit cycle of the observer loop (module doc).

    A: slip amplitude [m/s]; B: estimate amplitude [m/s]; omega [rad/s]; phase: of v̂_s
    against v_s [rad]; N1, N2: the two describing functions there [1/s]; per_step: slip
    amplitude excited per metre of step [1/s]; step: the predicted boundary A/per_step [m].
    """

    A: float
    B: float
    omega: float
    phase: float
    N1: float
    N2: float
    per_step: float
    step: float


def _residuals(n1, n2, A, B, plant, controller, observer):
    # r1: the real-part condition at ω² = b1/b3, scaled; r2: log(B/A) − log|v̂_s/v_s|(jω).
    _, b3, b2, b1, b0 = np.moveaxis(
        observer_characteristic(n1, n2, plant, controller, observer), -1, 0
    )
    w2 = b1 / b3
    r1 = (w2 * w2 - b2 * w2 + b0) / (b2 * w2)
    k1 = (plant.c + observer.K2) * n1
    d = (observer.c + observer.K2) * n2
    r2 = np.log(B / A) - 0.5 * (np.log(w2 + k1 * k1) - np.log(w2 + d * d))
    return r1, r2, np.sqrt(w2)


def _n(model: FrictionModel, amp) -> NDArray:
    return describing_function(model, amp).real


def observer_limit_cycle(
    plant: PlantParams,
    controller: SlipController,
    observer: SlipObserver,
    friction: FrictionModel,
    *,
    amplitudes: ArrayLike | None = None,
) -> list[ObserverLimitCycle]:
    """Every first-harmonic limit cycle (A, B, ω) of the observer loop, by increasing A.

    The three equations (module doc) are scanned on a grid of (A, B) (``amplitudes`` [m/s],
    default 121 values over 1e-4..1e4, used for both) with the exact describing functions
    of ``friction`` and ``observer.friction`` (quadrature, :func:`mjtraction.analysis.describing.
    describing_function`); each grid cell where both residuals change sign is refined by
    Newton's method (MINPACK hybrd) in (log A, log B). An empty list: no limit cycle.
    """
    _check(plant, controller, observer, friction)
    grid = np.geomspace(1e-4, 1e4, 121) if amplitudes is None else np.asarray(amplitudes, float)
    if grid.ndim != 1 or grid.size < 2 or np.any(~np.isfinite(grid)) or np.any(grid <= 0):
        raise ValueError("amplitudes must be a 1-D array of at least 2 finite values > 0 [m/s]")
    grid = np.sort(grid)
    n1g, n2g = _n(friction, grid), _n(observer.friction, grid)
    r1, r2, _ = _residuals(
        n1g[:, None], n2g[None, :], grid[:, None], grid[None, :], plant, controller, observer
    )

    def changes(r):
        q = np.sign(r)
        return (
            (q[:-1, :-1] * q[1:, :-1] < 0)
            | (q[:-1, :-1] * q[:-1, 1:] < 0)
            | (q[:-1, :-1] * q[1:, 1:] < 0)
        )

    cand = np.argwhere(changes(r1) & changes(r2))
    lg = np.log(grid)
    lo, hi = lg[0] - 2.0, lg[-1] + 2.0

    def f(z):
        a, b = np.exp(np.clip(z, lo, hi))
        res = _residuals(
            _n(friction, a), _n(observer.friction, b), a, b, plant, controller, observer
        )
        return [float(res[0]), float(res[1])]

    found: list[ObserverLimitCycle] = []
    for i, j in cand:
        z0 = [0.5 * (lg[i] + lg[i + 1]), 0.5 * (lg[j] + lg[j + 1])]
        z, _, ier, _ = fsolve(f, z0, full_output=True, xtol=1e-12)
        if ier != 1 or max(abs(v) for v in f(z)) > 1e-9 or not (lo < z[0] < hi and lo < z[1] < hi):
            continue
        A, B = (float(v) for v in np.exp(z))
        if any(abs(A / o.A - 1) < 1e-6 and abs(B / o.B - 1) < 1e-6 for o in found):
            continue
        found.append(_cycle(A, B, plant, controller, observer, friction))
    return sorted(found, key=lambda o: o.A)


def _cycle(A, B, plant, controller, observer, friction) -> ObserverLimitCycle:
    n1 = float(_n(friction, A).item())
    n2 = float(_n(observer.friction, B).item())
    w = float(_residuals(n1, n2, A, B, plant, controller, observer)[2])
    k1 = (plant.c + observer.K2) * n1
    d = (observer.c + observer.K2) * n2
    phase = float(np.angle((1j * w + k1) / (1j * w + d)))
    lam, vec = np.linalg.eig(observer_loop_matrix(n1, n2, plant, controller, observer))
    i = int(np.argmin(np.abs(lam - 1j * w)))
    coef = np.linalg.solve(vec, np.array([-1.0, 0.0, 0.0, 0.0], dtype=complex))
    per_step = 2.0 * abs(coef[i]) * abs(vec[2, i])  # slip amplitude per metre of step
    return ObserverLimitCycle(A, B, w, phase, n1, n2, float(per_step), float(A / per_step))


def observer_boundary_prediction(
    plant: PlantParams,
    controller: SlipController,
    observer: SlipObserver,
    friction: FrictionModel,
) -> float:
    """The describing function's observer boundary [m]: the smallest step whose excited
    quasi-linear oscillation reaches a limit cycle's slip amplitude (module doc); inf where
    there is no first-harmonic limit cycle."""
    cycles = observer_limit_cycle(plant, controller, observer, friction)
    return min((o.step for o in cycles), default=math.inf)
