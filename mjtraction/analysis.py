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

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import brentq

from .control import Controller, PDController, SlipController
from .friction import Coulomb, FrictionModel, Hysteresis, SoftCoulomb
from .params import PlantParams

__all__ = [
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

Outcome = Literal["converged", "diverged", "undecided"]


# --------------------------------------------------------------------------- describing functions
def _df_static(f: Callable[[float], float], amplitude: float) -> complex:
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


def describing_function(model: FrictionModel, amplitude: ArrayLike) -> NDArray[np.complex128]:
    """N(A) [1/s] of the friction's sliding characteristic for slip amplitude A [m/s].

    N(A) = (1/πA) ∫_0^{2π} a(A sin θ)·(sin θ + j cos θ) dθ, the first harmonic of the
    traction over the input sinusoid. Static, odd models give real N (Coulomb: 4K/(πA));
    the hysteresis model's branch follows |v_s| along the sinusoid and gives a complex N.
    Dynamic models use their steady-state (sliding) curve. Computed by adaptive quadrature.
    """
    amps = np.asarray(amplitude, dtype=float)
    if np.any(~np.isfinite(amps)) or np.any(amps <= 0):
        raise ValueError("describing_function: amplitude must be finite and > 0")
    if isinstance(model, Hysteresis):
        out = [_df_hysteresis(model, a) for a in amps.ravel()]
    else:
        model.sliding(np.zeros(1))  # raises a clear TypeError for models without one
        out = [_df_static(model.sliding, a) for a in amps.ravel()]
    return np.asarray(out, dtype=complex).reshape(amps.shape)


# --------------------------------------------------------------------------- stability criteria
def characteristic_polynomial(
    N: float, plant: PlantParams, controller: Controller
) -> NDArray[np.float64]:
    """Coefficients [1, a2, a1, a0] of the closed loop with a ≈ N·v_s (derived, see module doc)."""
    g3 = controller.G3 if isinstance(controller, SlipController) else 0.0
    return np.array([1.0, plant.c * N + g3, N * controller.G2, N * controller.G1])


def is_stable(N: ArrayLike, plant: PlantParams, controller: Controller) -> NDArray[np.bool_]:
    """Routh-Hurwitz on the derived polynomial: eq. (20) for law (18), corrected (23) for (22)."""
    N = np.asarray(N, dtype=float)
    g3 = controller.G3 if isinstance(controller, SlipController) else 0.0
    a2, a1, a0 = plant.c * N + g3, N * controller.G2, N * controller.G1
    return (a2 > 0) & (a1 > 0) & (a0 > 0) & (a2 * a1 > a0)


def printed_slip_criterion(N: ArrayLike, plant: PlantParams, controller: SlipController):
    """The paper's printed eq. (23), N G2 + G3 > G1/c, kept to compare with the derived one."""
    return np.asarray(N) * controller.G2 + controller.G3 > controller.G1 / plant.c


def critical_gain(plant: PlantParams, controller: Controller) -> float:
    """The describing-function gain N* [1/s] on the stability boundary (nan if none).

    Law (18): N* = G1/(c G2), eq. (20). Law (22): N* = (G1/G2 − G3)/c, which is <= 0, so no
    boundary, whenever G2 G3 >= G1 (the paper's Figure 7 gains: 100 >= 1).
    """
    g3 = controller.G3 if isinstance(controller, SlipController) else 0.0
    if controller.G2 <= 0:
        return math.nan
    n_star = (controller.G1 / controller.G2 - g3) / plant.c
    return n_star if n_star > 0 else math.nan


def limit_cycle_frequency(plant: PlantParams, controller: Controller) -> float:
    """Ω [rad/s] of the roots ±jΩ on the boundary: √(G1/c) for law (18), eq. (21)."""
    n_star = critical_gain(plant, controller)
    return math.sqrt(n_star * controller.G2) if n_star > 0 else math.nan


def critical_amplitude(
    model: FrictionModel, plant: PlantParams, controller: Controller, a_max: float = 1e6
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
#
# The decisive criterion (static Coulomb and soft Coulomb friction, no observer, analytic
# engine). Write e = x − x_r and w = v + v_s/c. From (15)-(17), v̇ = a and v̇_s = u − c a, so
#
#     ė = w − v_s/c,   ẇ = u/c,   u = ū + κ v_s,   ū = −G1 e − G2 w,   κ = G2/c − G3     (*)
#
# exactly, whatever the friction a: (e, w) is the rolling loop c ë + G2 ė + G1 e = 0 driven
# by v_s. Hence u(t) = ū_free(t) + (h ∗ v_s)(t) + κ v_s(t), with ū_free the unforced rolling
# solution from (e, w) now and h the impulse response from v_s to ū, so
#
#     |u(t)| <= sup_{s>=0} |ū_free(s)| + γ sup |v_s|,   γ = ∫_0^∞ |h| dt + |κ|.           (**)


def _rolling_sup(u0: NDArray, du0: NDArray, c: float, G1: float, G2: float) -> NDArray:
    """sup over t >= 0 of |u(t)| for c ü + G2 u̇ + G1 u = 0, u(0) = u0, u̇(0) = du0.

    Proof that the sup is max(|u(0)|, |u(t1)|), t1 the first zero of u̇ after 0: u̇ solves
    the same equation. Underdamped (roots −α ± jβ): u(t + π/β) = −e^{−απ/β} u(t), so the
    extrema, at the zeros of u̇ π/β apart, shrink geometrically. Otherwise u̇ is
    p e^{λ1 t} + q e^{λ2 t} (or (p + q t) e^{λt}), which has at most one zero, and u → 0.
    """
    alpha = G2 / (2 * c)
    disc = alpha * alpha - G1 / c
    dd0 = -(G2 * du0 + G1 * u0) / c  # ü(0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if disc < 0:
            beta = math.sqrt(-disc)
            # u̇ = e^{−αt}(P cos βt + Q sin βt): zero where βt ≡ atan2(−P, Q) (mod π)
            P, Q = du0, (dd0 + alpha * du0) / beta
            theta = np.mod(np.arctan2(-P, Q), math.pi)
            theta = np.where(theta <= 0, math.pi, theta)
            t1 = theta / beta
            u1 = np.exp(-alpha * t1) * (
                u0 * np.cos(beta * t1) + (du0 + alpha * u0) / beta * np.sin(beta * t1)
            )
        else:
            r = math.sqrt(disc)
            l1, l2 = -alpha + r, -alpha - r
            if r < 1e-12 * alpha:  # critically damped: u̇ = (du0 + (dd0 − λ du0) t) e^{λt}
                t1 = -du0 / (dd0 - l1 * du0)
                u1 = (u0 + (du0 - l1 * u0) * t1) * np.exp(l1 * t1)
            else:
                p = (dd0 - l2 * du0) / (l1 - l2)  # u̇ = p e^{λ1 t} + q e^{λ2 t}
                q = du0 - p
                t1 = np.log(-q / p) / (l1 - l2)
                a = (du0 - l2 * u0) / (l1 - l2)
                u1 = a * np.exp(l1 * t1) + (u0 - a) * np.exp(l2 * t1)
            u1 = np.where(np.isfinite(t1) & (t1 > 0), u1, 0.0)
    return np.maximum(np.abs(u0), np.abs(u1))


def _drive_gain(c: float, G1: float, G2: float, G3: float) -> float:
    """γ of (**) [1/s]: L1 norm of the response of u to v_s through the rolling loop."""
    A = np.array([[0.0, 1.0], [-G1 / c, -G2 / c]])
    kappa = G2 / c - G3
    b = np.array([-1.0 / c, kappa / c])
    lam, vec = np.linalg.eig(A)
    coef = np.array([-G1, -G2]) @ vec * np.linalg.solve(vec, b.astype(complex))

    def h(t: float) -> float:
        return abs(float(np.real(coef @ np.exp(lam * t))))

    decay = -float(np.max(lam.real))
    period = math.pi / max(float(np.max(np.abs(lam.imag))), decay)
    edges = np.arange(0.0, 60.0 / decay + period, period / 4)
    pieces = itertools.pairwise(edges)
    total = sum(quad(h, a, b_, epsabs=1e-14, epsrel=1e-12)[0] for a, b_ in pieces)
    # The tail beyond 60 time constants is below e^{-60} of the peak; 1e-6 covers it and the
    # quadrature error with room to spare.
    return (1.0 + 1e-6) * total + abs(kappa)


@dataclass(frozen=True)
class _Certificate:
    """What the decisive criterion needs of a case (see :func:`certified_convergence`)."""

    c: float
    G1: float
    G2: float
    G3: float
    u_max: float
    gamma: float
    kind: str  # "coulomb" or "soft"
    bound: float = 0.0  # coulomb: stiction bound K_s inside the band [m/s²]
    level: float = 0.0  # coulomb: K outside the band; soft: K [m/s²]
    band: float = 0.0  # coulomb: eps [m/s]; soft: ε of the bootstrap [m/s]
    rate: float = 0.0  # coulomb: stick_rate k [1/s]; soft: sharpness s [s/m]
    dead: float = 0.0  # |v_s| below which no slip episode is counted [m/s]


def _common_lyapunov(c, G1, G2, G3, n_lo, n_hi) -> bool:
    """Is there P ≻ 0 with A(N)'P + PA(N) ≺ 0 at N = n_lo and n_hi (hence between: affine)?

    A(N) is the loop (e, v, v_s) with a = N v_s. Candidates: Lyapunov solutions at the ends
    and the geometric mean, with weights on v_s from 1e-3 to 1e3; the first that passes is a
    proof (the vertex test is exact), a miss only means no certificate.
    """
    from scipy.linalg import solve_continuous_lyapunov

    def A(N):
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, N], [-G1, -G2, -c * N - G3]])

    for n in (n_lo, math.sqrt(n_lo * n_hi), n_hi):
        for wt in (1e3, 1.0, 1e-3, 1e2, 1e1):
            try:
                P = solve_continuous_lyapunov(A(n).T, -np.diag([1.0, 1.0, wt]))
            except (np.linalg.LinAlgError, ValueError):
                continue
            if np.min(np.linalg.eigvalsh(0.5 * (P + P.T))) <= 0:
                continue
            if all(np.max(np.linalg.eigvalsh(A(N).T @ P + P @ A(N))) < 0 for N in (n_lo, n_hi)):
                return True
    return False


@functools.lru_cache(maxsize=64)
def _certificate_for(plant, friction, controller, observer, engine) -> _Certificate | None:
    if observer is not None or engine != "analytic":
        return None
    if not isinstance(controller, PDController | SlipController):
        return None
    G1, G2 = controller.G1, controller.G2
    G3 = controller.G3 if isinstance(controller, SlipController) else 0.0
    if not (G1 > 0 and G2 > 0):  # the rolling loop c s² + G2 s + G1 must be Hurwitz
        return None
    c = plant.c
    u_max = math.inf if controller.u_max is None else controller.u_max
    gamma = _drive_gain(c, G1, G2, G3)
    common = dict(c=c, G1=G1, G2=G2, G3=G3, u_max=u_max, gamma=gamma)
    if type(friction) is Coulomb:
        return _Certificate(
            **common,
            kind="coulomb",
            bound=friction.stiction * friction.level,
            level=friction.level,
            band=friction.eps,
            rate=friction.stick_rate,
            dead=friction.eps,
        )
    if type(friction) is SoftCoulomb:
        K, s = friction.level, friction.sharpness
        for z in (3.0, 2.0, 1.5, 1.0, 0.5):  # s ε: the widest band with a common P
            if _common_lyapunov(c, G1, G2, G3, K * math.tanh(z) / (z / s), K * s):
                return _Certificate(**common, kind="soft", level=K, band=z / s, rate=s, dead=z / s)
    return None


def certified_convergence(
    case, x: ArrayLike, v: ArrayLike, v_s: ArrayLike, engine: str = "analytic"
) -> NDArray[np.bool_]:
    """True where the state (x [m], v [m/s], v_s [m/s]) provably converges to x_r.

    A certificate, exact for the analytic engine with Coulomb or soft Coulomb friction,
    law (18) or (22) with G1, G2 > 0 and no observer (otherwise all False). With (*) and
    (**) of the module source and S = sup|ū_free| + γ|v_s| (closed form, :func:`_rolling_sup`):

    Coulomb, a = clip(hold + k v_s, ±B), B = K_s for |v_s| < eps, else K. Claim: if
    S/c + k|v_s| < B (B taken at the present v_s) and S <= u_max, the contact sticks
    forever. Proof: while it sticks, v̇_s = c (hold − a) = −c k v_s, so |v_s| only
    decreases; then |u| <= S by (**) (u unsaturated, as S <= u_max) and
    |hold + k v_s| <= S/c + k|v_s| < B with a fixed margin, so sticking cannot end (by
    continuity it would have to end at a first time with |hold + k v_s| = B). With v_s → 0
    exponentially, (*) is the stable rolling loop with a decaying input: e, w, v → 0.

    Soft Coulomb, a = K tanh(s v_s), with ε = z/s chosen so that a common quadratic
    Lyapunov function exists for a = N v_s, N ∈ [K tanh(sε)/ε, K s] (checked at the two
    vertices, which suffices as A(N) is affine in N). Claim: if |v_s| < ε and
    S_ε = sup|ū_free| + γ ε < c K tanh(s ε) and S_ε <= u_max, then |v_s| < ε forever and the
    state converges. Proof: before a first time T with |v_s| = ε, (**) gives
    |u| <= S_ε < cK tanh(sε), so at T, v̇_s = u − cK tanh(s v_s) points back inside, and T
    cannot exist. Inside the band a = N(t) v_s with N(t) in the sector, and the common
    Lyapunov function decreases along the (time-varying linear) loop: the state → 0.
    """
    cert = _certificate_for(case.plant, case.friction, case.controller, case.observer, engine)
    shape = np.broadcast(*(np.asarray(a, dtype=float) for a in (x, v, v_s))).shape
    if cert is None:
        return np.zeros(shape, dtype=bool)
    return _certified(cert, case.x_r, x, v, v_s)


def _certified(cert: _Certificate, x_r, x, v, v_s) -> NDArray[np.bool_]:
    x, v, vs = (np.asarray(a, dtype=float) for a in (x, v, v_s))
    c = cert.c
    e = x - x_r
    w = v + vs / c
    u0 = -cert.G1 * e - cert.G2 * w
    du0 = -cert.G1 * w - cert.G2 * u0 / c  # d/dt ū_free = C A (e, w)
    with np.errstate(invalid="ignore", over="ignore"):
        sup = _rolling_sup(u0, du0, c, cert.G1, cert.G2)
        avs = np.abs(vs)
        if cert.kind == "coulomb":
            B = np.where(avs < cert.band, cert.bound, cert.level)
            S = sup + cert.gamma * avs
            ok = (S / c + cert.rate * avs < B * (1 - 1e-9)) & (S <= cert.u_max)
        else:
            S = sup + cert.gamma * cert.band
            limit = c * cert.level * math.tanh(cert.rate * cert.band)
            ok = (avs < cert.band) & (S < limit * (1 - 1e-9)) & (S <= cert.u_max)
    return ok & np.isfinite(sup)


def slip_growing(v_s: ArrayLike, dead: float, *, growth: float = 0.02, count: int = 3):
    """True where the last ``count`` slip-episode peaks of traces v_s[..., n] grow.

    An episode is a maximal run of samples with |v_s| > dead [m/s] of one sign; its peak is
    its max |v_s|. The episode still running at the end counts with its peak so far (a lower
    bound of its final peak). Growing: each of the last ``count`` peaks is at least
    (1 + growth) times the one before.
    """
    vs = np.atleast_2d(np.asarray(v_s, dtype=float))
    out = np.zeros(vs.shape[:-1], dtype=bool)
    for idx in np.ndindex(out.shape):
        tr = vs[idx]
        sgn = np.where(tr > dead, 1, np.where(tr < -dead, -1, 0))
        nz = np.flatnonzero(sgn)
        if len(nz) == 0:
            continue
        cut = np.flatnonzero((np.diff(nz) > 1) | (np.diff(sgn[nz]) != 0)) + 1
        peaks = [np.max(np.abs(tr[g])) for g in np.split(nz, cut)]
        if len(peaks) >= count:
            p = np.asarray(peaks[-count:])
            out[idx] = bool(np.all(p[1:] >= (1.0 + growth) * p[:-1]))
    return out.reshape(np.shape(v_s)[:-1])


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
) -> NDArray[np.str_]:
    """Lane-wise outcome of position traces x[..., n] sampled at t[n].

    Decisive criterion (``certified`` given, a bool per lane; ``growing`` likewise, default
    all False): converged where certified (the run ends in a state that provably converges:
    :func:`certified_convergence`), diverged where the trace is not finite or the slip
    peaks grow (:func:`slip_growing`), otherwise undecided: the run ended while still
    oscillating near the unstable limit cycle, and a longer run decides.

    Window criterion (no ``certified``): e = max |x − x_r| over the last ``window``
    fraction of the run, relative to the initial error |x_r − x0|: converged if e <= tol,
    diverged if e >= 1 (the error never got below where it started: a growing or sustained
    oscillation, or a runaway) or not finite, otherwise undecided. A zero step is judged on
    the absolute error in metres. Near a stability boundary it misjudges runs that have not
    yet left the unstable limit cycle (they are judged diverged whichever way they go).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    x_r = np.asarray(x_r, dtype=float)
    if not 0 < window <= 1:
        raise ValueError(f"window must be in (0, 1], got {window}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    finite = np.all(np.isfinite(x), axis=-1)
    if certified is not None:
        cert = np.broadcast_to(np.asarray(certified, dtype=bool), finite.shape)
        grow = np.zeros_like(cert) if growing is None else np.asarray(growing, dtype=bool)
        res = np.where(cert, "converged", np.where(grow, "diverged", "undecided"))
        return np.where(finite, res, "diverged")
    in_window = t >= t[0] + (1.0 - window) * (t[-1] - t[0])
    e0 = np.abs(x_r - np.asarray(x0, dtype=float))
    e0 = np.where(e0 > 0, e0, 1.0)  # a zero step is judged on the absolute error [m]
    err = np.max(np.abs(x[..., in_window] - np.asarray(x_r)[..., None]), axis=-1) / e0
    res = np.where(err <= tol, "converged", np.where(err >= 1.0, "diverged", "undecided"))
    return np.where(finite, res, "diverged")


def outcome(traj, *, window: float = 0.2, tol: float = 0.01) -> Outcome:
    """Outcome of one trajectory.

    Cases with a certificate (:func:`certified_convergence`: analytic engine, Coulomb or
    soft Coulomb friction, law (18) or (22), no observer) get the decisive criterion of
    :func:`outcome_arrays` at the last sample, which decides what an infinitely long run
    would wherever it says converged or diverged; other cases get the window criterion.
    """
    case = traj.case
    cert = _certificate_for(case.plant, case.friction, case.controller, case.observer, traj.engine)
    if cert is None:
        res = outcome_arrays(traj.t, traj.x, case.x_r, window=window, tol=tol, x0=traj.x[0])
        return str(res)  # type: ignore[return-value]
    certified = bool(_certified(cert, case.x_r, traj.x[-1], traj.v[-1], traj.v_s[-1]))
    growing = bool(slip_growing(traj.v_s, cert.dead))
    res = outcome_arrays(traj.t, traj.x, case.x_r, certified=certified, growing=growing)
    return str(res)  # type: ignore[return-value]


def critical_step(
    case,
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
    """
    from tqdm.auto import tqdm

    from .sim import simulate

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
