"""Describing-function analysis (section 3.2), convergence outcomes and the critical step.

Units: the friction models give traction per unit mass, a = g·μ(v_s), so the describing
function N here is the paper's g·N [1/s]: wherever the paper writes g·N, read N.

Characteristic polynomials (derivations in docs/errata.md). With a ≈ N v_s,
    law (18):  s³ + c N s² + N G2 s + N G1                      = eq. (19)
    law (22):  s³ + (c N + G3) s² + N G2 s + N G1               (the paper prints G3 in
               the s coefficient: erratum E3)
Routh-Hurwitz for s³ + a2 s² + a1 s + a0 (all positive) asks a2 a1 > a0:
    law (18):  N > G1 / (c G2)                                  = eq. (20)
    law (22):  (c N + G3) G2 > G1                               (printed (23): N G2 + G3 > G1/c)
On the boundary the roots ±jΩ have Ω² = a1:
    law (18):  Ω = √(G1/c)                                      = eq. (21)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import brentq

from mjtraction.analysis.convergence import (
    case_certificate,
    certified_convergence,
    is_certified,
    slip_growing,
)
from mjtraction.analysis.harmonic import harmonic_balance
from mjtraction.analysis.sliploop import slip_loop
from mjtraction.control.laws import LinearLaw, SlipController
from mjtraction.friction import FrictionModel, Hysteresis
from mjtraction.params import PlantParams

if TYPE_CHECKING:
    from mjtraction.case import Case, Trajectory

__all__ = [
    "FAR",
    "Outcome",
    "certified_convergence",
    "characteristic_polynomial",
    "critical_amplitude",
    "critical_gain",
    "critical_step",
    "describing_function",
    "is_stable",
    "limit_cycle_frequency",
    "outcome",
    "outcome_arrays",
    "printed_slip_criterion",
    "slip_growing",
]

Outcome = Literal["converged", "diverged", "undecided", "failed"]


# --------------------------------------------------------------------------- describing functions
def _df_static(f: Callable[[float], float | NDArray], amplitude: float) -> complex:
    # Odd, single-valued f: N = (4/πA) ∫_0^{π/2} f(A sin θ) sin θ dθ.
    val, _ = quad(
        lambda th: float(f(amplitude * math.sin(th))) * math.sin(th),
        0.0,
        math.pi / 2,
        limit=200,
        epsabs=1e-13,
        epsrel=1e-11,
    )
    return complex(4.0 * val / (math.pi * amplitude), 0.0)


def _df_hysteresis(model: Hysteresis, amplitude: float) -> complex:
    # Along v = A sin θ, |v| grows on (0, π/2) (upper branch) and shrinks on (π/2, π)
    # (lower branch); the second half period mirrors the first (odd symmetry), so
    # N = (2/πA) ∫_0^π a(θ) (sin θ + j cos θ) dθ.
    def branch(th: float, k: int) -> float:
        return float(model.branches(amplitude * math.sin(th))[k])

    opts = dict(limit=200, epsabs=1e-13, epsrel=1e-11)
    re = quad(lambda th: branch(th, 1) * math.sin(th), 0, math.pi / 2, **opts)[0]
    re += quad(lambda th: branch(th, 0) * math.sin(th), math.pi / 2, math.pi, **opts)[0]
    im = quad(lambda th: branch(th, 1) * math.cos(th), 0, math.pi / 2, **opts)[0]
    im += quad(lambda th: branch(th, 0) * math.cos(th), math.pi / 2, math.pi, **opts)[0]
    return complex(2 * re / (math.pi * amplitude), 2 * im / (math.pi * amplitude))


def describing_function(
    model: FrictionModel, amplitude: ArrayLike, omega: ArrayLike | None = None
) -> NDArray[np.complex128]:
    """N(A) or N(A, ω) [1/s] of the friction for slip amplitude A [m/s] (and frequency ω).

    N = (1/πA) ∫_0^{2π} a(θ)·(sin θ + j cos θ) dθ along v_s = A sin θ, θ = ωt: the first
    harmonic of the traction, b1 sin θ + a1 cos θ, as (b1 + j a1)/A.

    omega omitted: the static N(A) of the sliding characteristic, by adaptive quadrature.
    Static, odd models give real N (Coulomb: 4K/(πA)); the hysteresis model's branch follows
    |v_s| along the sinusoid and gives a complex N. Dynamic models use their steady-state
    (sliding) curve, the ω → 0 limit.

    omega given [rad/s]: N(A, ω) on the broadcast shape of (amplitude, omega). Dynamic models
    (n_states > 0) by harmonic balance on their own state equation
    (:func:`mjtraction.analysis.harmonic.harmonic_balance`). Static models give their static N(A) at
    every ω: the hysteresis model too, since its branch depends on the sign of d|v_s|/dt
    only, not on the rate (rate-independent hysteresis).
    """
    amps = np.asarray(amplitude, dtype=float)
    if np.any(~np.isfinite(amps)) or np.any(amps <= 0):
        raise ValueError("describing_function: amplitude must be finite and > 0")
    if omega is not None:
        oms = np.asarray(omega, dtype=float)
        if np.any(~np.isfinite(oms)) or np.any(oms <= 0):
            raise ValueError("describing_function: omega must be finite and > 0 [rad/s]")
        try:
            shape = np.broadcast_shapes(amps.shape, oms.shape)
        except ValueError:
            raise ValueError(
                f"describing_function: amplitude {amps.shape} and omega {oms.shape} "
                "do not broadcast"
            ) from None
        if model.n_states > 0:
            return harmonic_balance(model, amps, oms).N
        return np.broadcast_to(describing_function(model, amps), shape).copy()
    if isinstance(model, Hysteresis):
        out = [_df_hysteresis(model, a) for a in amps.ravel()]
    else:
        model.sliding(np.zeros(1))  # raises a clear TypeError for models without one
        out = [_df_static(model.sliding, a) for a in amps.ravel()]
    return np.asarray(out, dtype=complex).reshape(amps.shape)


# --------------------------------------------------------------------------- stability criteria
def characteristic_polynomial(
    N: float, plant: PlantParams, controller: LinearLaw
) -> NDArray[np.float64]:
    """Coefficients [1, a2, a1, a0] of the closed loop with a ≈ N·v_s (derived, see module doc)."""
    return slip_loop(plant, controller).characteristic(N)


def is_stable(N: ArrayLike, plant: PlantParams, controller: LinearLaw) -> NDArray[np.bool_]:
    """Routh-Hurwitz on the derived polynomial: eq. (20) for law (18), corrected (23) for (22)."""
    return slip_loop(plant, controller).stable(N)


def printed_slip_criterion(N: ArrayLike, plant: PlantParams, controller: SlipController):
    """The paper's printed eq. (23), N G2 + G3 > G1/c, kept to compare with the derived one."""
    return np.asarray(N) * controller.G2 + controller.G3 > controller.G1 / plant.c


def critical_gain(plant: PlantParams, controller: LinearLaw) -> float:
    """The describing-function gain N* [1/s] on the stability boundary (nan if none).

    Law (18): N* = G1/(c G2), eq. (20). Law (22): N* = (G1/G2 − G3)/c, which is <= 0, so no
    boundary, whenever G2 G3 >= G1 (the paper's Figure 7 gains: 100 >= 1).
    """
    return slip_loop(plant, controller).critical_gain()


def limit_cycle_frequency(plant: PlantParams, controller: LinearLaw) -> float:
    """Ω [rad/s] of the roots ±jΩ on the boundary: √(G1/c) for law (18), eq. (21)."""
    n_star = critical_gain(plant, controller)
    return math.sqrt(n_star * controller.G2) if n_star > 0 else math.nan


def critical_amplitude(
    model: FrictionModel, plant: PlantParams, controller: LinearLaw, a_max: float = 1e6
) -> float:
    """Slip amplitude A* [m/s] with N(A*) = N*: the predicted (unstable) limit cycle.

    Assumes N(A) decreases through N* (true of saturating friction); nan if no crossing.
    """
    n_star = critical_gain(plant, controller)
    if not n_star > 0:
        return math.nan

    def gap(log_a: float) -> float:
        return describing_function(model, math.exp(log_a)).real.item() - n_star

    lo, hi = math.log(1e-9), math.log(a_max)
    if gap(lo) <= 0 or gap(hi) >= 0:
        return math.nan
    return math.exp(brentq(gap, lo, hi, xtol=1e-12, rtol=1e-10))


# --------------------------------------------------------------------------- outcomes
FAR = 100.0
"""Error [-] (relative to the initial error |x_r − x0|; metres for a zero step) from which a
run whose error stays this large over the whole final window, and is larger at the end than
where the window starts, is diverged under every criterion: it is far away and not coming
back (the window criterion already says diverged from 1; the decisive one needs this)."""


def outcome_arrays(
    t: ArrayLike,
    x: ArrayLike,
    x_r: ArrayLike,
    *,
    window: float = 0.2,
    tol: float = 0.01,
    x0: ArrayLike = 0.0,
    certified: ArrayLike | None = None,
    growing: ArrayLike | None = None,
    ran_away: ArrayLike | None = None,
) -> NDArray[np.str_]:
    """Lane-wise outcome of position traces x[..., n] sampled at t[n] (the rule: docs/analysis.md).

    Failed: the trace is not finite and the lane did not run away (``ran_away``, a bool per
    lane, default all False): a model, law or solver produced NaN or inf. That is a
    numerical failure, not an outcome of the loop (the batched results carry its reason).
    Diverged where ``ran_away`` (the state left the runaway bound; its samples after are
    NaN). Otherwise e(t) = |x − x_r| / e0, e0 = |x_r − x0| (1 m for a zero step), and:

    Decisive criterion (``certified`` given, a bool per lane; ``growing`` likewise, default
    all False): converged where certified (the run ends in a state that provably converges:
    :func:`certified_convergence`); diverged where the slip peaks grow
    (:func:`slip_growing`) or the run is far away (e >= :data:`FAR` over the whole final
    ``window`` fraction of the run, and larger at the end than where the window starts);
    otherwise undecided: the run ended while still oscillating near the unstable limit
    cycle, and a longer run decides.

    Window criterion (no ``certified``): E = max e over the final ``window`` fraction of
    the run: converged if E <= tol, diverged if E >= 1 (the error never got below where it
    started: a growing or sustained oscillation, or a runaway), otherwise undecided. Near a
    stability boundary it misjudges runs that have not yet left the unstable limit cycle
    (they are judged diverged whichever way they go).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    x_r = np.asarray(x_r, dtype=float)
    if not 0 < window <= 1:
        raise ValueError(f"window must be in (0, 1], got {window}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    finite = np.all(np.isfinite(x), axis=-1)
    away = np.zeros(finite.shape, dtype=bool) if ran_away is None else ran_away
    away = np.broadcast_to(np.asarray(away, dtype=bool), finite.shape)
    in_window = t >= t[0] + (1.0 - window) * (t[-1] - t[0])
    e0 = np.abs(x_r - np.asarray(x0, dtype=float))
    e0 = np.where(e0 > 0, e0, 1.0)  # a zero step is judged on the absolute error [m]
    with np.errstate(invalid="ignore"):
        e = np.abs(x[..., in_window] - np.asarray(x_r)[..., None]) / np.asarray(e0)[..., None]
        if certified is not None:
            cert = np.broadcast_to(np.asarray(certified, dtype=bool), finite.shape)
            grow = np.zeros_like(cert) if growing is None else np.asarray(growing, dtype=bool)
            far = (np.min(e, axis=-1) >= FAR) & (e[..., -1] >= e[..., 0])
            res = np.where(cert, "converged", np.where(grow | far, "diverged", "undecided"))
        else:
            err = np.max(e, axis=-1)
            res = np.where(err <= tol, "converged", np.where(err >= 1.0, "diverged", "undecided"))
    return np.where(away, "diverged", np.where(finite, res, "failed"))


def outcome(traj: Trajectory, *, window: float = 0.2, tol: float = 0.01) -> Outcome:
    """Outcome of one trajectory (the rule: :func:`outcome_arrays`, docs/analysis.md).

    Cases with a certificate (:func:`~mjtraction.analysis.convergence.case_certificate`: analytic
    engine, Coulomb or soft Coulomb friction, law (18) or (22), no observer, continuous law,
    the paper's road, ideal devices, and a certificate that holds at the target) get the
    decisive criterion at the last sample, which decides what an infinitely long run
    would wherever it says converged (and, slip growing, diverged); other cases get the
    window criterion.
    """
    case = traj.case
    cert = case_certificate(case, traj.engine)
    if cert is None:
        res = outcome_arrays(traj.t, traj.x, case.x_r, window=window, tol=tol, x0=traj.x[0])
        return str(res)  # type: ignore[return-value]
    certified = bool(is_certified(cert, case.x_r, traj.x[-1], traj.v[-1], traj.v_s[-1]))
    growing = bool(slip_growing(traj.v_s, cert.dead))
    res = outcome_arrays(
        traj.t, traj.x, case.x_r, window=window, x0=traj.x[0], certified=certified,
        growing=growing,
    )  # fmt: skip
    return str(res)  # type: ignore[return-value]


def critical_step(
    case: Case,
    engine: str = "analytic",
    *,
    rtol: float = 1e-4,
    start: float = 1.0,
    x_max: float = 1e4,
    max_duration: float | None = None,
    progress: bool = True,
    **options,
) -> float:
    """The largest step command x_r [m] for which ``case`` still converges.

    Doubles x_r from ``start`` until a run fails to converge, then bisects to relative width
    ``rtol``: the result is at most ``rtol`` below the boundary the criterion sees. Assumes
    one boundary: steps below it converge, above it do not (what the describing-function
    argument predicts for saturating friction). Returns inf if every step up to ``x_max``
    converges, 0 if even ``start``/2**10 fails.

    Each run is judged by :func:`outcome`. With the decisive criterion (certified cases), an
    undecided run, one still shadowing the unstable limit cycle, is run again twice as long,
    up to ``max_duration`` [s] (default 8 × case.duration), and counts as not converging if
    still undecided there; so the result is what infinitely long runs give, as long as no
    step within the bracket needs more than ``max_duration`` to decide.

    The case must be one the search models (:data:`mjtraction.analysis.scope.CRITICAL_STEP`: a law
    that tracks the step; case.x_r is replaced by the search): a ValueError before any run.
    """
    from tqdm.auto import tqdm

    from mjtraction.analysis.scope import CRITICAL_STEP
    from mjtraction.engines import simulate

    CRITICAL_STEP.check(case)
    if not rtol > 0:
        raise ValueError(f"rtol must be > 0, got {rtol}")
    cap = 8.0 * case.duration if max_duration is None else float(max_duration)
    if not cap >= case.duration:
        raise ValueError(f"max_duration must be >= case.duration ({case.duration:g} s), got {cap}")

    def converges(x_r: float) -> bool:
        duration = case.duration
        while True:
            res = outcome(simulate(case.replace(x_r=x_r, duration=duration), engine, **options))
            if res != "undecided" or 2 * duration > cap * (1 + 1e-12):
                return res == "converged"
            duration *= 2

    n_bisect = max(1, math.ceil(math.log2(1.0 / rtol)))
    with tqdm(desc="critical step", unit="run", disable=not progress, leave=False) as bar:
        lo, hi = 0.0, abs(float(start)) or 1.0
        while converges(hi):
            bar.update()
            lo, hi = hi, 2 * hi
            if hi > x_max:
                return math.inf
        bar.update()
        if lo == 0.0:
            for _ in range(10):
                hi /= 2
                bar.update()
                if converges(hi):
                    lo, hi = hi, 2 * hi
                    break
            else:
                return 0.0
        for _ in range(n_bisect + 4):
            if hi - lo <= rtol * lo:
                break
            mid = 0.5 * (lo + hi)
            bar.update()
            if converges(mid):
                lo = mid
            else:
                hi = mid
    return lo
