"""Certificates that a closed-loop run converges, and the slip-growth test (what an infinitely
long run does, decided from a finite one). Used by :func:`mjtraction.analysis.describing.outcome`.

The decisive criterion (static Coulomb and soft Coulomb friction, no observer, analytic
engine). Write e = x − x_r and w = v + v_s/c. From (15)-(17), v̇ = a and v̇_s = u − c a, so

    ė = w − v_s/c,   ẇ = u/c,   u = ū + κ v_s,   ū = −G1 e − G2 w,   κ = G2/c − G3     (*)

exactly, whatever the friction a: (e, w) is the rolling loop c ë + G2 ė + G1 e = 0 driven
by v_s. Hence u(t) = ū_free(t) + (h ∗ v_s)(t) + κ v_s(t), with ū_free the unforced rolling
solution from (e, w) now and h the impulse response from v_s to ū, so

    |u(t)| <= sup_{s>=0} |ū_free(s)| + γ sup |v_s|,   γ = ∫_0^∞ |h| dt + |κ|.           (**)
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm
from scipy.optimize import brentq

from mjtraction.analysis.sliploop import SlipLoop, slip_loop
from mjtraction.control.laws import PDController, SlipController
from mjtraction.friction import Coulomb, SoftCoulomb

if TYPE_CHECKING:
    from mjtraction.case import Case

__all__ = [
    "Certificate",
    "case_certificate",
    "certificate_for",
    "certified_convergence",
    "error_bound",
    "is_certified",
    "slip_growing",
]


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


MAX_GRID = 20_000  # samples of the impulse response scanned for sign changes


def _drive_gain(c: float, G1: float, G2: float, G3: float, output: str = "u") -> float:
    """γ of (**) [1/s]: L1 norm of the response of u to v_s through the rolling loop.

    output="e": instead the L1 norm γ_e [-] of the response of e = x − x_r to v_s (the same
    state-space model with C = (1, 0) and no direct term), used by :func:`error_bound`.

    h(t) = C e^{At} b has the closed-form integral C A⁻¹ (e^{A t_b} − e^{A t_a}) b, so
    ∫|h| is a sum of such terms between the zeros of h (found on a grid of 1/64 of the
    oscillation's half period and polished by brentq), the last one running to infinity
    (A is Hurwitz: e^{At} → 0).
    """
    A = np.array([[0.0, 1.0], [-G1 / c, -G2 / c]])
    kappa = G2 / c - G3
    b = np.array([-1.0 / c, kappa / c])
    C = np.array([-G1, -G2]) if output == "u" else np.array([1.0, 0.0])
    direct = abs(kappa) if output == "u" else 0.0
    lam, vec = np.linalg.eig(A)
    coef = C @ vec * np.linalg.solve(vec, b.astype(complex))

    def h(t: float) -> float:
        return float(np.real(coef @ np.exp(lam * t)))

    CAinv = C @ np.linalg.inv(A)

    def integral(ta: float, tb: float) -> float:
        end = np.zeros(2) if math.isinf(tb) else expm(A * tb) @ b
        return float(CAinv @ (end - expm(A * ta) @ b))

    decay = -float(np.max(lam.real))
    if not decay > 0.0:  # not Hurwitz, or a decay rate lost to round-off (G1 ~ 1e-282)
        return math.inf  # no certificate (window criterion)
    half = math.pi / max(float(np.max(np.abs(lam.imag))), decay)
    if (60.0 / decay + half) / (half / 64) > MAX_GRID:
        return math.inf  # a loop this lightly damped gets no certificate (window criterion)
    grid = np.arange(0.0, 60.0 / decay + half, half / 64)
    vals = np.array([h(t) for t in grid])
    zeros = [
        brentq(h, grid[k], grid[k + 1], xtol=1e-15)
        for k in np.flatnonzero(vals[:-1] * vals[1:] < 0)
    ]
    edges = [0.0, *zeros, math.inf]
    # Beyond the grid (60 time constants) h keeps at most e^{-60} of its scale: a sign change
    # missed there changes γ by less than that.
    return sum(abs(integral(a, b_)) for a, b_ in itertools.pairwise(edges)) + direct


@dataclass(frozen=True)
class Certificate:
    """What the certificate needs of a case (see :func:`certified_convergence`).

    c [-], G1 [1/s²], G2 [1/s], G3 [1/s], u_max [m/s²], gamma: γ of (**) [1/s].
    """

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
    gamma_e: float = math.inf  # γ_e of :func:`error_bound` [-]


def _common_lyapunov(loop: SlipLoop, n_lo: float, n_hi: float) -> bool:
    """Is there P ≻ 0 with A(N)'P + PA(N) ≺ 0 at N = n_lo and n_hi (hence between: affine)?

    A(N) is the loop (e, v, v_s) with a = N v_s (:meth:`SlipLoop.closed`). Candidates:
    Lyapunov solutions at the ends and the geometric mean, with weights on v_s from 1e-3 to
    1e3; the first that passes is a proof (the vertex test is exact), a miss only means no
    certificate.
    """
    from scipy.linalg import solve_continuous_lyapunov

    A = loop.closed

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
def certificate_for(plant, friction, controller, observer, engine) -> Certificate | None:
    """The certificate data of a case (cached), or None where no certificate applies."""
    if observer is not None or engine != "analytic":
        return None
    if not isinstance(controller, PDController | SlipController):
        return None
    loop = slip_loop(plant, controller)
    c, G1, G2, G3, u_max = loop.c, loop.G1, loop.G2, loop.G3, loop.u_max
    if not (G1 > 0 and G2 > 0):  # the rolling loop c s² + G2 s + G1 must be Hurwitz
        return None
    gamma = _drive_gain(c, G1, G2, G3)
    if not math.isfinite(gamma):
        return None
    common = dict(
        c=c, G1=G1, G2=G2, G3=G3, u_max=u_max, gamma=gamma, gamma_e=_drive_gain(c, G1, G2, G3, "e")
    )
    if type(friction) is Coulomb:
        # holds at the target (e = w = v_s = 0: S = 0 < K_s) whenever K_s > 0
        return Certificate(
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
            # ... that also holds at the target: S_ε = γ ε (state-independent) below c K
            # tanh(s ε). Where it does not, no state passes is_certified and the decisive
            # criterion could never say converged: no certificate (the window criterion).
            S = gamma * z / s
            if not (S < c * K * math.tanh(z) * (1 - 1e-9) and S <= u_max):
                continue
            if _common_lyapunov(loop, K * math.tanh(z) / (z / s), K * s):
                return Certificate(**common, kind="soft", level=K, band=z / s, rate=s, dead=z / s)
    return None


def case_certificate(case: Case, engine: str = "analytic") -> Certificate | None:
    """The certificate of ``case`` on ``engine`` where its proof models the whole case, or None.

    :func:`certificate_for` covers the paper's loop (plant, friction, law, no observer,
    analytic engine); the proof also assumes what a Case can change: a continuous law (no
    control_dt), the paper's road (uniform, flat, no resistance: a grade or drag is a force
    the proof leaves out), ideal sensors and actuator, no friction estimator, a drive (no
    brake). Anything else gets no certificate (the window criterion decides its outcome).
    """
    if (
        case.control_dt is not None
        or not case.road.trivial
        or not case.sensors.ideal
        or not case.actuator.ideal
        or case.estimator is not None
        or getattr(case.controller, "actuator", "drive") != "drive"
    ):
        return None
    return certificate_for(case.plant, case.friction, case.controller, case.observer, engine)


def certified_convergence(
    case: Case, x: ArrayLike, v: ArrayLike, v_s: ArrayLike, engine: str = "analytic"
) -> NDArray[np.bool_]:
    """True where the state (x [m], v [m/s], v_s [m/s]) provably converges to x_r.

    A certificate, exact for the analytic engine with Coulomb or soft Coulomb friction,
    law (18) or (22) with G1, G2 > 0 and no observer, on the paper's road with a continuous
    law and ideal devices (:func:`case_certificate`; otherwise all False). With (*) and
    (**) of the module docstring and S = sup|ū_free| + γ|v_s| (closed form, :func:`_rolling_sup`):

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
    cert = case_certificate(case, engine)
    shape = np.broadcast(*(np.asarray(a, dtype=float) for a in (x, v, v_s))).shape
    if cert is None:
        return np.zeros(shape, dtype=bool)
    return is_certified(cert, case.x_r, x, v, v_s)


def is_certified(cert: Certificate, x_r, x, v, v_s) -> NDArray[np.bool_]:
    """The test of :func:`certified_convergence` with the case's certificate at hand."""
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


def error_bound(cert: Certificate, x_r, x, v, v_s) -> NDArray:
    """A bound on every future |x − x_r| [m] from a certified state; inf where not certified.

    Where :func:`is_certified` holds, the proofs of :func:`certified_convergence` show that
    u stays unsaturated and |v_s| <= V for all later times (V = |v_s| now for Coulomb,
    whose |v_s| only decreases while it sticks; V = ε for soft Coulomb). By (*), e is the
    rolling loop's output driven by v_s, e = e_free + h_e ∗ v_s, with e_free the unforced
    solution of c ë + G2 ė + G1 e = 0 from e(0) = e, ė(0) = w (its sup in closed form,
    :func:`_rolling_sup`) and h_e the impulse response from v_s to e (ė = w − v_s/c), so

        |e(t)| <= sup |e_free| + γ_e V,   γ_e = ∫_0^∞ |h_e| dt.
    """
    x, v, vs = (np.asarray(a, dtype=float) for a in (x, v, v_s))
    e = x - x_r
    w = v + vs / cert.c
    ok = is_certified(cert, x_r, x, v, vs)
    with np.errstate(invalid="ignore", over="ignore"):
        sup = _rolling_sup(e, w, cert.c, cert.G1, cert.G2)
        V = np.abs(vs) if cert.kind == "coulomb" else cert.band
        bound = sup + cert.gamma_e * V
    return np.where(ok & np.isfinite(bound), bound, np.inf)


def slip_growing(v_s: ArrayLike, dead: float, *, growth: float = 0.02, count: int = 3):
    """True where the last ``count`` slip-episode peaks of traces v_s[..., n] grow.

    An episode is a maximal run of samples with |v_s| > dead [m/s] of one sign; its peak is
    its max |v_s|. The episode still running at the end counts with its peak so far (a lower
    bound of its final peak) when that already exceeds the one before; otherwise it is left
    out. Growing: each of the last ``count`` peaks is at least (1 + growth) times the one
    before, or the running episode's peak is (1 + growth)^count times every earlier one (a
    wheel spinning up without reversal, which never completes another episode).
    """
    if not (dead >= 0 and growth > 0 and int(count) == count and count >= 2):
        raise ValueError(
            f"slip_growing: need dead >= 0, growth > 0 and an integer count >= 2, got "
            f"dead={dead!r}, growth={growth!r}, count={count!r}"
        )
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
        running = sgn[-1] != 0  # the trace ends inside its last episode
        if running and len(peaks) >= 2 and peaks[-1] < (1.0 + growth) * peaks[-2]:
            peaks = peaks[:-1]  # a lower bound that says nothing yet: judge the finished ones
        grows = False
        if len(peaks) >= count:
            p = np.asarray(peaks[-count:])
            grows = bool(np.all(p[1:] >= (1.0 + growth) * p[:-1]))
        if running and len(peaks) >= 2:  # a spin-up past every earlier episode
            grows |= bool(peaks[-1] >= (1.0 + growth) ** count * max(peaks[:-1]))
        out[idx] = grows
    return out.reshape(np.shape(v_s)[:-1])
