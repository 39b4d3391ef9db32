"""Limit cycles of the slip loop by harmonic balance, and the Nyquist-style picture of them.

The friction closes the loop a = N(A, ω)·v_s around the linear part G(s) of
:func:`mjtraction.analysis.harmonic.slip_loop_response` (v_s = −G a). A first-harmonic periodic
solution v_s = A sin ωt needs G(jω)·N(A, ω) = −1: two real equations in (A, ω). For a static,
odd friction N is real, so G(jω) must be real and negative: for law (18),
Im G(jω) = 0 at ω² = G1/c (eq. 21) and N = G1/(c G2) there (eq. 20). A dynamic friction
gives N a phase, which moves the crossing off ω = √(G1/c).

Compute then plot: :func:`predict_limit_cycle` and :func:`nyquist_loci` compute,
:func:`plot_nyquist_loci` draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.analysis.describing import (
    critical_amplitude,
    describing_function,
    limit_cycle_frequency,
)
from mjtraction.analysis.harmonic import slip_loop_response
from mjtraction.control.laws import LinearLaw, linear_law
from mjtraction.friction import FrictionModel
from mjtraction.params import PlantParams

__all__ = [
    "LimitCycle",
    "NyquistLoci",
    "nyquist_loci",
    "plot_nyquist_loci",
    "predict_limit_cycle",
]


@dataclass(frozen=True)
class LimitCycle:
    """A solution of G(jω) N(A, ω) = −1.

    amplitude: slip amplitude A [m/s]; omega: frequency ω [rad/s]; N: N(A, ω) [1/s];
    residual: |1 + G(jω) N| [-]; iterations: Newton steps taken [-]
    """

    amplitude: float
    omega: float
    N: complex
    residual: float
    iterations: int

    def __post_init__(self) -> None:
        if not (self.amplitude > 0 and self.omega > 0):
            raise ValueError("amplitude and omega of a limit cycle must be > 0")


def _check(model, plant, controller) -> None:
    if not isinstance(model, FrictionModel):
        raise ValueError(f"model must be a FrictionModel, got {model!r}")
    if not isinstance(plant, PlantParams):
        raise ValueError(f"plant must be a PlantParams, got {plant!r}")
    linear_law(controller)  # a clear error for laws without the gains G1, G2 (G3)


def predict_limit_cycle(
    model: FrictionModel,
    plant: PlantParams,
    controller: LinearLaw,
    *,
    guess: tuple[float, float] | None = None,
    tol: float = 1e-10,
    max_iter: int = 40,
) -> LimitCycle | None:
    """Solve G(jω) N(A, ω) = −1 by Newton's method on (log A, log ω).

    guess: starting (A [m/s], ω [rad/s]); default the static prediction of eqs. (20)-(21)
    on the model's sliding curve (:func:`mjtraction.analysis.describing.critical_amplitude`). The
    Jacobian is by forward differences (step 1e-6 in log), all three points in
    one vectorized N(A, ω) call. Returns None when there is no static guess (no boundary:
    e.g. law (22) with G2 G3 >= G1) or Newton does not reach ``tol``.
    """
    _check(model, plant, controller)
    if not (tol > 0 and isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError("tol must be > 0 and max_iter an int >= 1")
    if guess is None:
        a0 = critical_amplitude(model, plant, controller)
        w0 = limit_cycle_frequency(plant, controller)
    else:
        a0, w0 = (float(g) for g in guess)
        if not (a0 > 0 and w0 > 0 and math.isfinite(a0) and math.isfinite(w0)):
            raise ValueError(f"guess must be (A > 0 [m/s], ω > 0 [rad/s]), got {guess!r}")
    if not (a0 > 0 and w0 > 0):
        return None

    def residual(u: NDArray) -> NDArray[np.complex128]:
        amps, oms = np.exp(u[..., 0]), np.exp(u[..., 1])
        n = describing_function(model, amps, oms)
        return 1.0 + slip_loop_response(plant, controller, oms) * n

    u = np.log([a0, w0])
    h = 1e-6
    for it in range(max_iter + 1):
        pts = np.stack([u, u + np.array([h, 0.0]), u + np.array([0.0, h])])
        r = residual(pts)
        if abs(r[0]) <= tol:
            a, w = np.exp(u)
            n = complex(describing_function(model, a, w))
            return LimitCycle(float(a), float(w), n, float(abs(r[0])), it)
        if it == max_iter:
            break
        jac = (
            np.array(
                [[(r[1] - r[0]).real, (r[2] - r[0]).real], [(r[1] - r[0]).imag, (r[2] - r[0]).imag]]
            )
            / h
        )
        try:
            step = np.linalg.solve(jac, -np.array([r[0].real, r[0].imag]))
        except np.linalg.LinAlgError:
            return None
        big = np.max(np.abs(step))
        u = u + (step if big <= 0.5 else step * (0.5 / big))  # damped in log space
    return None


@dataclass(frozen=True)
class NyquistLoci:
    """Data of the Nyquist-style picture.

    loop_omega: frequencies of the slip loop's response [rad/s]; loop: G(jω) [s];
    amplitudes: A [m/s]; locus_omega: the ω [rad/s] of each −1/N locus;
    loci: −1/N(A, ω), shape (len(locus_omega), len(amplitudes)) [s];
    cycle: the predicted limit cycle, if any
    """

    loop_omega: NDArray[np.float64]
    loop: NDArray[np.complex128]
    amplitudes: NDArray[np.float64]
    locus_omega: NDArray[np.float64]
    loci: NDArray[np.complex128]
    cycle: LimitCycle | None = None
    label: str = ""


def nyquist_loci(
    model: FrictionModel,
    plant: PlantParams,
    controller: LinearLaw,
    amplitudes: ArrayLike,
    locus_omega: ArrayLike,
    loop_omega: ArrayLike,
    *,
    cycle: LimitCycle | None = None,
) -> NyquistLoci:
    """G(jω) over ``loop_omega`` and −1/N(A, ω) over ``amplitudes`` for each ``locus_omega``."""
    _check(model, plant, controller)
    amps = np.asarray(amplitudes, dtype=float)
    lw = np.asarray(locus_omega, dtype=float)
    gw = np.asarray(loop_omega, dtype=float)
    if amps.ndim != 1 or lw.ndim != 1 or gw.ndim != 1 or min(amps.size, lw.size, gw.size) < 1:
        raise ValueError("amplitudes, locus_omega and loop_omega must be non-empty 1-D arrays")
    n = describing_function(model, amps[None, :], lw[:, None])
    return NyquistLoci(
        loop_omega=gw,
        loop=slip_loop_response(plant, controller, gw),
        amplitudes=amps,
        locus_omega=lw,
        loci=-1.0 / n,
        cycle=cycle,
        label=model.name,
    )


def plot_nyquist_loci(data: NyquistLoci, ax=None):
    """G(jω) (solid) against the −1/N(A, ω) loci (one per ω, dashed); returns the figure.

    A limit cycle sits where the loop's point at frequency ω meets the locus of that same ω;
    the predicted one is marked.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
    else:
        fig = ax.figure
    g = data.loop
    ax.plot(g.real, g.imag, "k-", lw=1.5, label="slip loop G(jω)")
    cmap = plt.get_cmap("viridis")
    for i, (w, locus) in enumerate(zip(data.locus_omega, data.loci, strict=True)):
        color = cmap(i / max(1, len(data.locus_omega) - 1))
        ax.plot(locus.real, locus.imag, "--", color=color, lw=1, label=f"−1/N(A, {w:.3g} rad/s)")
        gw = _loop_at(data, w)
        if gw is not None:
            ax.plot(gw.real, gw.imag, "o", color=color, ms=4)
    if data.cycle is not None:
        c = data.cycle
        p = -1.0 / c.N
        ax.plot(
            p.real,
            p.imag,
            "r*",
            ms=11,
            label=f"limit cycle A = {c.amplitude:.3g} m/s, ω = {c.omega:.3g} rad/s",
        )
    ax.set_xlabel("Re [s]")
    ax.set_ylabel("Im [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"G(jω) N(A, ω) = −1 ({data.label})", fontsize=9)
    return fig


def _loop_at(data: NyquistLoci, omega: float) -> complex | None:
    """G(jω) interpolated from the stored loop response (None outside its ω range)."""
    w = data.loop_omega
    if not (w.min() <= omega <= w.max()):
        return None
    order = np.argsort(w)
    re = np.interp(omega, w[order], data.loop.real[order])
    im = np.interp(omega, w[order], data.loop.imag[order])
    return complex(re, im)
