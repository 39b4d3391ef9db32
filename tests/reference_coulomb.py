"""Exact event-driven integration of the Coulomb closed loop under law (18): a test reference.

Independent of mjtraction's engines (no ODE solver, no regularized friction): the loop

    ẋ = v,   v̇ = a,   v̇_s = u − c a,   u = G1 (x_r − x) − G2 v            (15)-(18)

with Coulomb friction and stiction (eqs. 3-4, exact sign, no band) is piecewise linear, and
each piece has a closed-form solution:

- sliding with sign σ = sgn v_s: a = σK, so v and x are polynomials of degree 1 and 2 in
  the time τ since the phase began, u = u0 + u1 τ + u2 τ² with
  u0 = −G1 e0 − G2 v0, u1 = −G1 v0 − G2 σK, u2 = −G1 σK/2 (e = x − x_r), and
  v_s = v_s0 + (u0 − cσK) τ + u1 τ²/2 + u2 τ³/3. The phase ends at the first τ > 0 where this
  cubic vanishes (numpy's companion-matrix roots, polished by Newton steps).
- rolling (v_s ≡ 0, the contact sticks): a = u/c, so c ë + G2 ė + G1 e = 0, solved with the
  eigenvalues of that linear system. The phase ends at the first τ where |u/c| reaches the
  stiction bound Ks: located by scanning the closed form on a grid of 1/400 of the slowest
  time scale, with every local extremum of u (zero of u̇, also closed form) checked so that
  a tangential touch is not missed, and polished by brentq to 1e-15 s.

At v_s = 0 after a slide the contact sticks if |u/c| <= Ks, and otherwise slides the other
way; from rolling it breaks away in the direction of u. A rolling phase that provably never
breaks away ends the run as converged: along the rolling loop the quadratic Lyapunov function
V = y'Py (A'P + PA = −I, y = (e, v)) never increases, and |C y| <= √(V · C P⁻¹ C') for
u = C y (Cauchy-Schwarz in the P metric), so once √(V·CP⁻¹C') < c·Ks the bound cannot be
reached again. This is exact: the scan covers the whole time before that instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import brentq

# Law (18) at the paper's parameters (c = 1, g·μmax = 1, G1 = 1, G2 = 1.414), recorded:
XC_COULOMB = 3.281031527556479  # critical_step(xtol=1e-10) below, about 1 s
# soft_critical_step(xtol=1e-8) below: Radau at rtol 1e-11, 400 s per run, 2 minutes; at
# rtol 1e-10 it decides x_c (1 ± 1e-6) the same way (tests/test_analysis.py checks ±3e-5).
XC_SOFT = 3.2698892474174506


def orbit_closed_form(c=1.0, K=1.0, G1=1.0, G2=1.414):
    """The symmetric slip-reversal orbit of law (18) on Coulomb (docs/errata.md, E10).

    A slide from v_s = 0 at (e0, v0) that ends at (−e0, −v0) has v0 + K T = −v0, so
    T = −2 v0/K and e1 = e0 + v0 T + K T²/2 = e0: symmetry forces e0 = 0. Zero net slip,
    ∫ (u − cK) dτ = G1 K T³/12 − c K T = 0, gives T = 2 √(3c/G1), v0 = −K √(3c/G1).
    The slip peaks where u = cK: G1 K τ²/2 + (G1 v0 + G2 K) τ + G2 v0 + c K = 0.
    Returns (half period [s], v0 [m/s], slip amplitude [m/s]).
    """
    T = 2 * math.sqrt(3 * c / G1)
    v0 = -K * T / 2
    qa, qb, qc = G1 * K / 2, G1 * v0 + G2 * K, G2 * v0 + c * K
    tau = (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    amp = -G1 * (v0 * tau**2 / 2 + K * tau**3 / 6) - G2 * (v0 * tau + K * tau**2 / 2) - c * K * tau
    return T, v0, amp


@dataclass(frozen=True)
class Phase:
    """One piece of the trajectory: from t0, state (x0, v0, v_s0), mode σ (0: rolling)."""

    t0: float
    x0: float
    v0: float
    vs0: float
    sigma: int
    t1: float = math.inf


@dataclass(frozen=True)
class CoulombLoop:
    """Law (18) on the plant (15)-(17) with exact Coulomb friction and stiction.

    c [-], K: Coulomb level g·μmax [m/s²], Ks: stiction level [m/s²] (>= K),
    G1 [1/s²], G2 [1/s], x_r: step command [m].
    """

    c: float = 1.0
    K: float = 1.0
    Ks: float | None = None
    G1: float = 1.0
    G2: float = 1.414
    x_r: float = 1.0
    _A: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.Ks is None:
            object.__setattr__(self, "Ks", self.K)
        if not (self.c >= 1 and self.K > 0 and self.Ks >= self.K and self.G1 > 0 and self.G2 > 0):
            raise ValueError("need c >= 1, K > 0, Ks >= K, G1 > 0, G2 > 0")
        A = np.array([[0.0, 1.0], [-self.G1 / self.c, -self.G2 / self.c]])
        object.__setattr__(self, "_A", A)

    # ------------------------------------------------------------------ rolling closed form
    @property
    def C(self) -> np.ndarray:
        """u = C·(e, v) while rolling."""
        return np.array([-self.G1, -self.G2])

    def roll_state(self, e0: float, v0: float, tau: np.ndarray) -> np.ndarray:
        """(e, v) at times tau [s] after a rolling phase began at (e0, v0); shape (2, n)."""
        lam, vec = np.linalg.eig(self._A)
        coef = np.linalg.solve(vec, np.array([e0, v0], dtype=complex))
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        return np.real(vec @ (coef[:, None] * np.exp(np.outer(lam, tau))))

    def u_bound(self, e: float, v: float) -> float:
        """Upper bound on |u| over the whole future of a rolling phase from (e, v) [m/s²]."""
        P = solve_continuous_lyapunov(self._A.T, -np.eye(2))
        y = np.array([e, v])
        C = self.C
        return math.sqrt(max(y @ P @ y, 0.0) * (C @ np.linalg.solve(P, C)))

    def _roll_breakaway(self, e0: float, v0: float) -> float:
        """First τ > 0 where |u| = c Ks while rolling from (e0, v0); inf if never."""
        lim = self.c * self.Ks
        lam = np.linalg.eigvals(self._A)
        scale = 1.0 / np.min(np.abs(lam))  # slowest time scale [s]
        h = scale / 400.0
        # Scan chunk by chunk until the Lyapunov bound from the chunk's end is below c Ks.
        tau_end, chunk = 0.0, 200 * h
        for _ in range(100_000):
            tau = tau_end + h * np.arange(201)
            e, v = self.roll_state(e0, v0, tau)
            u = self.C @ np.vstack([e, v])
            du = self.C @ (self._A @ np.vstack([e, v]))
            g = np.abs(u) - lim
            for k in range(len(tau) - 1):
                if g[k + 1] >= 0 and g[k] < 0:
                    return self._polish(e0, v0, tau[k], tau[k + 1], math.copysign(lim, u[k + 1]))
                if du[k] * du[k + 1] < 0:  # an extremum of u inside the cell
                    tm = brentq(
                        lambda s: float(self.C @ (self._A @ self.roll_state(e0, v0, s)[:, 0])),
                        tau[k],
                        tau[k + 1],
                        xtol=1e-15,
                    )
                    um = float(self.C @ self.roll_state(e0, v0, tm)[:, 0])
                    if abs(um) >= lim:
                        return self._polish(e0, v0, tau[k], tm, math.copysign(lim, um))
            if self.u_bound(e[-1], v[-1]) < lim * (1 - 1e-12):
                return math.inf
            tau_end += chunk
        raise RuntimeError("rolling phase neither broke away nor settled")

    def _polish(self, e0, v0, a, b, level):
        f = lambda s: float(self.C @ self.roll_state(e0, v0, s)[:, 0]) - level  # noqa: E731
        if f(a) * f(b) > 0:  # touch at the extremum itself
            return b
        return brentq(f, a, b, xtol=1e-15, rtol=1e-15)

    # ------------------------------------------------------------------ sliding closed form
    def _slide_coeffs(self, x0, v0, vs0, sigma):
        e0 = x0 - self.x_r
        K = sigma * self.K
        u0, u1, u2 = -self.G1 * e0 - self.G2 * v0, -self.G1 * v0 - self.G2 * K, -self.G1 * K / 2
        # v_s(τ) = vs0 + (u0 − cK) τ + u1 τ²/2 + u2 τ³/3, highest power first
        return np.array([u2 / 3, u1 / 2, u0 - self.c * K, vs0]), (u0, u1, u2)

    def _slide_end(self, x0, v0, vs0, sigma) -> float:
        p, _ = self._slide_coeffs(x0, v0, vs0, sigma)
        if vs0 == 0.0:
            roots = np.roots(p[:-1])  # v_s/τ: the root τ = 0 divided out
        else:
            roots = np.roots(p)
        dp = np.polyder(p)
        best = math.inf
        for r in roots:
            if abs(r.imag) > 1e-7 * max(1.0, abs(r.real)) or r.real <= 0:
                continue
            t = r.real
            for _ in range(3):  # Newton polish on the cubic itself
                d = np.polyval(dp, t)
                if d != 0:
                    t -= np.polyval(p, t) / d
            if t > 1e-12:
                best = min(best, t)
        return best

    # ------------------------------------------------------------------ the run
    def _start_mode(self, x, v) -> int:
        u = -self.G1 * (x - self.x_r) - self.G2 * v
        if abs(u / self.c) <= self.Ks:
            return 0
        return 1 if u > 0 else -1

    def run(self, t_end: float, x0: float = 0.0, v0: float = 0.0):
        """Phases from rest up to ``t_end`` [s] and the outcome.

        Returns (phases, outcome) with outcome "converged" (a rolling phase that provably
        never breaks away), or "running" (still slipping at t_end; the caller judges the
        slip history, e.g. with :func:`slip_peaks`).
        """
        phases: list[Phase] = []
        t, x, v, vs = 0.0, x0, v0, 0.0
        sigma = self._start_mode(x, v)
        while t < t_end:
            if sigma == 0:
                dt = self._roll_breakaway(x - self.x_r, v)
                phases.append(Phase(t, x, v, 0.0, 0, t + dt))
                if math.isinf(dt):
                    return phases, "converged"
                e, v = self.roll_state(x - self.x_r, v, dt)[:, 0]
                x, t = e + self.x_r, t + dt
                u = -self.G1 * e - self.G2 * v
                sigma = 1 if u > 0 else -1
            else:
                dt = self._slide_end(x, v, vs, sigma)
                phases.append(Phase(t, x, v, vs, sigma, t + dt))
                K = sigma * self.K
                x, v, vs = x + v * dt + K * dt * dt / 2, v + K * dt, 0.0
                t += dt
                u = -self.G1 * (x - self.x_r) - self.G2 * v
                if abs(u / self.c) <= self.Ks:
                    sigma = 0
                else:
                    sigma = 1 if u > 0 else -1
        return phases, "running"

    def sample(self, phases: list[Phase], t: np.ndarray) -> np.ndarray:
        """(x, v, v_s) at times t [s] (within the phases), shape (3, len(t))."""
        t = np.asarray(t, dtype=float)
        out = np.full((3, len(t)), np.nan)
        starts = np.array([p.t0 for p in phases])
        idx = np.searchsorted(starts, t, side="right") - 1
        for k in np.unique(idx):
            p = phases[k]
            m = idx == k
            tau = t[m] - p.t0
            if p.sigma == 0:
                e, v = self.roll_state(p.x0 - self.x_r, p.v0, tau)
                out[0, m], out[1, m], out[2, m] = e + self.x_r, v, 0.0
            else:
                K = p.sigma * self.K
                coeffs, _ = self._slide_coeffs(p.x0, p.v0, p.vs0, p.sigma)
                out[0, m] = p.x0 + p.v0 * tau + K * tau**2 / 2
                out[1, m] = p.v0 + K * tau
                out[2, m] = np.polyval(coeffs, tau)
        return out

    def slip_peaks(self, phases: list[Phase]) -> np.ndarray:
        """max |v_s| of each complete slide [m/s], in time order (closed form)."""
        peaks = []
        for p in phases:
            if p.sigma == 0 or math.isinf(p.t1):
                continue
            coeffs, _ = self._slide_coeffs(p.x0, p.v0, p.vs0, p.sigma)
            crit = [r.real for r in np.roots(np.polyder(coeffs)) if abs(r.imag) < 1e-12]
            taus = [0.0, p.t1 - p.t0] + [r for r in crit if 0 < r < p.t1 - p.t0]
            peaks.append(max(abs(np.polyval(coeffs, s)) for s in taus))
        return np.array(peaks)


def decide(loop: CoulombLoop, t_end: float = 400.0, blowup: float = 100.0) -> str:
    """What an infinitely long run does: "converged" or "diverged".

    Converged is exact (the Lyapunov certificate). Diverged: still slipping at t_end with
    the last slip peak above ``blowup`` × the first. Near the critical step the run shadows
    the unstable limit cycle and leaves it geometrically (multiplier > 1 per cycle), so a
    run that is neither after t_end raises instead of guessing.
    """
    phases, out = loop.run(t_end)
    if out == "converged":
        return out
    peaks = loop.slip_peaks(phases)
    if len(peaks) >= 2 and peaks[-1] > blowup * peaks[0]:
        return "diverged"
    raise RuntimeError(f"undecided after {t_end} s: slip peaks {peaks[-3:]}")


def critical_step(xtol: float = 1e-9, lo: float = 3.0, hi: float = 3.5, **params) -> float:
    """Largest converging step [m] of law (18) on exact Coulomb friction, by bisection."""
    ok = lambda x_r: decide(CoulombLoop(x_r=x_r, **params)) == "converged"  # noqa: E731
    if not (ok(lo) and not ok(hi)):
        raise ValueError("bracket [lo, hi] does not straddle the critical step")
    while hi - lo > xtol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def soft_decide(
    x_r: float,
    *,
    c: float = 1.0,
    K: float = 1.0,
    sharpness: float = 100.0,
    G1: float = 1.0,
    G2: float = 1.414,
    t_end: float = 400.0,
    rtol: float = 1e-11,
) -> str:
    """Converged or diverged for law (18) on soft Coulomb a = K tanh(s v_s), by a long run.

    Its own right-hand side (not mjtraction's), Radau at rtol 1e-11 with the step bounded by
    0.05 s (a tenth of the fastest slip time scale the orbit visits is far below that; the
    bound only stops the solver from stepping over a reversal). Diverged: |v_s| reaches
    1e3 × the step (a runaway stops the run); converged: |x − x_r| < 1e-6 x_r and
    |v_s| < 1e-6 over the last 100 s. Anything else raises.
    """
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        x, v, vs = y
        a = K * math.tanh(sharpness * vs)
        u = G1 * (x_r - x) - G2 * v
        return [v, a, u - c * a]

    def runaway(t, y):
        return 1e3 * x_r - abs(y[2])

    runaway.terminal = True
    t_eval = np.linspace(t_end - 100.0, t_end, 1001)
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        [0.0, 0.0, 0.0],
        method="Radau",
        rtol=rtol,
        atol=1e-13,
        max_step=0.05,
        t_eval=t_eval,
        events=runaway,
    )
    if sol.status == 1:
        return "diverged"
    if not sol.success:
        raise RuntimeError(sol.message)
    if np.max(np.abs(sol.y[0] - x_r)) < 1e-6 * x_r and np.max(np.abs(sol.y[2])) < 1e-6:
        return "converged"
    raise RuntimeError(f"soft Coulomb run at x_r = {x_r} undecided after {t_end} s")


def soft_critical_step(lo: float = 3.2, hi: float = 3.35, xtol: float = 1e-7, **params) -> float:
    """Largest converging step [m] of law (18) on soft Coulomb friction, by bisection."""
    ok = lambda x_r: soft_decide(x_r, **params) == "converged"  # noqa: E731
    if not (ok(lo) and not ok(hi)):
        raise ValueError("bracket [lo, hi] does not straddle the critical step")
    while hi - lo > xtol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo
