"""Proved stability regions of the slip loop: a Lyapunov function found by an LMI, checked
numerically, whose level set bounds the steps for which convergence is *proved*.

Lur'e form (:class:`mjtraction.analysis.sliploop.SlipLoop`), ξ = (e, v, v_s), e = x − x_r:
ξ' = A0 ξ + B_a a + B_u u with a = φ(v_s) (friction, sector [k1, k2] on |v_s| <= V) and
u = sat(y_u), y_u = C_u ξ = −G1 e − G2 v − G3 v_s (saturation, sector [u_max/U, 1] on
|y_u| <= U, U >= u_max; U = u_max: the torque limit is never reached). With each channel
written p_i = l_i y_i + ψ_i(y_i), ψ_i in [0, δ_i], the loop closed with the lower bounds is
A_T = A0 + Σ l_i B_i C_i and, with the Lur'e-Postnikov function

    W(ξ) = ξᵀPξ + 2 q ∫_0^{v_s} ψ_a(σ) dσ      (q = 0: the circle criterion),

W' = [ξ; ψ]ᵀ N [ξ; ψ] along the loop, N = [[A_Tᵀ P + P A_T, P B + A_Tᵀ Cᵀ Q],
[·ᵀ, Q C B + Bᵀ Cᵀ Q]], Q = diag(q, 0). The sector conditions ψ_i (ψ_i − δ_i y_i) <= 0
enter by the S-procedure with τ_i >= 0:

    M = N + [[0, Cᵀ T], [T C, −2 T Δ⁻¹]] ≺ 0,   T = diag(τ), Δ⁻¹ = diag(1/δ_i) (0 for δ = ∞),

so that W' <= λmax(M) |(ξ, ψ)|² < 0 for ξ ≠ 0 while both sectors hold. P ≻ 0 and q >= 0
give W >= ξᵀPξ, so the level set {W <= ρ} lies in {ξᵀPξ <= ρ}, which lies in the slabs
|v_s| <= V and |y_u| <= U when ρ <= min(V²/(C_a P⁻¹ C_aᵀ), U²/(C_u P⁻¹ C_uᵀ)). Inside, both
sectors hold, W decreases, the set is invariant and ξ → 0. A step from rest, ξ0 = (−x_r, 0, 0),
has W(ξ0) = P11 x_r² (v_s = 0: no integral term), so every |x_r| <= √(ρ/P11) is proved.

**Non-strict circle criterion** (q = 0, friction sector [k1, ∞]: Coulomb, hysteresis). With
1/δ = 0 the friction's ψ-diagonal of M is 0, so M ≺ 0 is infeasible; M ≼ 0 needs its friction
column to vanish, P B_a + τ_a C_aᵀ = 0, and then W' = [ξ; ψ_u]ᵀ M_r [ξ; ψ_u] − 2τ_a·0 with
M_r (M without that row and column) ≺ 0: W' < 0 for ξ ≠ 0 whenever ψ_a v_s >= 0, i.e.
φ(t) v_s(t) >= k1 v_s(t)² at each instant. That needs no memorylessness (hysteresis: the force
is between its branches, with the sign of v_s; the ideal stick at v_s = 0 gives
ψ_a v_s = 0), and holds for a set-valued force at v_s = 0. Without saturation it is the
Kalman-Yakubovich-Popov lemma's LMI for G_T strictly positive real (Khalil, Lemma 6.3):
G_T Hurwitz, Re G_T(jω) > 0 for all ω, and lim ω² Re G_T(jω) = −C_a A_T (−B_a) > 0 (the
relative degree is 1, C_a(−B_a) = c > 0). The equality is imposed in floating point:
:func:`verify` sets P01 = c P02, P11 = c P12, τ_a = c P22 − P12 and computes the residual r
it leaves exactly (rationals; ~1e-17·|P|). Then W' <= −λ|ξ|² + 2|r| |ψ_a| |ξ| (λ = −λmax(M_r),
|ψ_a| <= K + k1 V): W decreases outside a ball of radius 2|r|(K + k1 V)/λ, about 1e-15 m,
which is what "converges" means for this certificate (:attr:`LyapunovCertificate.residual`).

The saturation gets no Popov term (its y_u(0) = G1 x_r ≠ 0 would add to W(ξ0)); the
friction's is valid for the ideal Coulomb law too (set-valued at v_s = 0: there v_s' = 0
almost everywhere, so W stays absolutely continuous with the same derivative). The LMI is
solved by Clarabel (:mod:`mjtraction.control.conic`) only to *find* (P, q, τ); :func:`verify`
rechecks
it in NumPy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.analysis.absolute import Sector, friction_sector
from mjtraction.analysis.sliploop import SlipLoop, slip_loop
from mjtraction.control.conic import Cone, affine_rows, require_clarabel, solve, svec

__all__ = [
    "LyapunovCertificate",
    "default_slip_ranges",
    "lmi_matrix",
    "prove_case",
    "prove_step",
    "require_solver",
    "solve_lmi",
    "verify",
]

_HINT = "proved regions need clarabel (a dependency of mjtraction): pip install clarabel"
MIN_MARGIN = 1e-12  # −λmax(M)/‖M‖ a certificate must exceed (rounding M costs ~1e-15 ‖M‖)


def require_solver():
    """The imported clarabel module (the LMI's solver), or an ImportError saying so."""
    return require_clarabel(_HINT)


@dataclass(frozen=True)
class LyapunovCertificate:
    """W(ξ) = ξᵀPξ + 2q∫ψ_a, decreasing while |v_s| <= V and |y_u| <= U (module doc).

    loop: the Lur'e loop; sector: the friction's sector on |v_s| <= sector.v_max = V;
    u_range: U [m/s²] (inf without a torque limit); P: (3, 3) [s⁻⁴·…, ξ-weighted];
    q: Popov multiplier [s] (0: circle); tau: S-procedure multipliers (friction, saturation);
    level: ρ, the largest level set inside both slabs; margin: −λmax(M)/‖M‖₂ [-] (> 1e-12);
    x_r_max: the largest proved step √(ρ/P11) [m]; criterion: 'circle' or 'popov';
    residual: max |P B_a + τ_a C_aᵀ| (exact, the non-strict circle criterion's equality;
    0 otherwise).
    """

    loop: SlipLoop
    sector: Sector
    u_range: float
    P: NDArray
    q: float
    tau: tuple[float, ...]
    level: float
    margin: float
    x_r_max: float
    criterion: str
    residual: float = 0.0

    @property
    def spr(self) -> bool:
        """The non-strict circle criterion (unbounded sector, module doc): P B_a = −τ_a C_aᵀ."""
        return self.criterion == "circle" and math.isinf(self.sector.upper)

    def proves(self, x_r: ArrayLike) -> NDArray[np.bool_]:
        """True where the step from rest |x_r| [m] is inside the certified level set."""
        return np.abs(np.asarray(x_r, dtype=float)) <= self.x_r_max

    def proves_start(self, x_r: ArrayLike, v0: ArrayLike = 0.0) -> NDArray[np.bool_]:
        """True where the start at speed v0 [m/s] (wheels rolling, v_s = 0) with step x_r [m],
        ξ0 = (−x_r, v0, 0), is inside the certified level set: W(ξ0) = ξ0ᵀPξ0 <= ρ (no
        integral term at v_s = 0), so it converges. v0 = 0: :meth:`proves`."""
        x_r, v0 = np.broadcast_arrays(np.asarray(x_r, dtype=float), np.asarray(v0, dtype=float))
        xi = np.stack([-x_r, v0, np.zeros_like(x_r)], -1)
        w = np.einsum("...i,ij,...j->...", xi, self.P, xi)
        return np.where(v0 == 0, self.proves(x_r), w <= self.level)

    def value(self, e: ArrayLike, v: ArrayLike, v_s: ArrayLike, friction=None) -> NDArray:
        """W at states (e = x − x_r [m], v [m/s], v_s [m/s]); ``friction`` (the model the
        sector is of) is needed when q > 0, for ∫_0^{v_s} ψ_a = ∫φ − k1 v_s²/2."""
        xi = np.stack(np.broadcast_arrays(*(np.asarray(a, float) for a in (e, v, v_s))), -1)
        w = np.einsum("...i,ij,...j->...", xi, self.P, xi)
        if self.q > 0:
            if friction is None:
                raise ValueError("value: pass the friction model (q > 0 adds its integral)")
            w = w + 2 * self.q * (
                _phi_integral(friction, xi[..., 2]) - 0.5 * self.sector.lower * xi[..., 2] ** 2
            )
        return w


def _phi_integral(model, v_s: NDArray) -> NDArray:
    """∫_0^{v_s} φ [m²/s³] in closed form for the memoryless models of friction_sector."""
    from mjtraction.friction import Coulomb, SoftCoulomb

    K = model.level
    if type(model) is Coulomb:
        return K * np.abs(v_s)
    if type(model) is SoftCoulomb:
        s = model.sharpness
        return K / s * np.logaddexp(s * v_s, -s * v_s) - K / s * math.log(2.0)
    raise ValueError(f"no friction integral for {model.name}")


def _channels(loop: SlipLoop, sector: Sector, u_range: float):
    """[(B_i, C_i, l_i, 1/δ_i)] of the friction and (if U > u_max) the saturation."""
    inv = 0.0 if math.isinf(sector.upper) else 1.0 / sector.width
    ch = [(loop.B_a, loop.C_a, sector.lower, inv)]
    u_lower = 1.0
    if u_range > loop.u_max:
        u_lower = loop.u_max / u_range
        ch.append((loop.B_u, loop.C_u, u_lower, 1.0 / (1.0 - u_lower)))
    return ch, loop.transformed(sector.lower, u_lower)


def lmi_matrix(loop: SlipLoop, sector: Sector, u_range: float, P, q: float, tau) -> NDArray:
    """M of the module doc (NumPy), symmetric, (3 + channels) square."""
    ch, AT = _channels(loop, sector, u_range)
    B = np.stack([c[0] for c in ch], 1)
    C = np.stack([c[1] for c in ch], 0)
    Q = np.diag([q] + [0.0] * (len(ch) - 1))
    T = np.diag(np.asarray(tau, float))
    Dinv = np.diag([c[3] for c in ch])
    m12 = P @ B + AT.T @ C.T @ Q + C.T @ T
    m22 = Q @ C @ B + B.T @ C.T @ Q - 2 * T @ Dinv
    M = np.block([[AT.T @ P + P @ AT, m12], [m12.T, m22]])
    return 0.5 * (M + M.T)


def _slabs(loop: SlipLoop, sector: Sector, u_range: float) -> list[tuple[NDArray, float]]:
    slabs = [(loop.C_a, sector.v_max)]
    if math.isfinite(u_range):
        slabs.append((loop.C_u, u_range))
    return slabs


def verify(cert: LyapunovCertificate) -> LyapunovCertificate | None:
    """The certificate recomputed from its (P, q, τ) in NumPy, or None if it fails.

    Checks P ≻ 0, q >= 0, τ >= 0, λmax(M) < −MIN_MARGIN·‖M‖₂; then recomputes the level
    ρ = min over the slabs of bound²/(h P⁻¹ hᵀ) and x_r_max = √(ρ/P11) from P itself.
    """
    P = 0.5 * (cert.P + cert.P.T)
    tau = cert.tau
    residual = 0.0
    keep: list[int] | None = None  # None: every row and column
    if cert.spr:
        P, tau, residual = _spr_project(cert.loop.c, P, tau)
        keep = [i for i in range(3 + len(tau)) if i != 3]  # drop the friction's ψ row/col
    lam_p = np.linalg.eigvalsh(P)
    if not (lam_p[0] > 0 and cert.q >= 0 and min(tau) >= 0):
        return None
    M = lmi_matrix(cert.loop, cert.sector, cert.u_range, P, cert.q, tau)
    if keep is not None:
        M = M[np.ix_(keep, keep)]
    lam_m = np.linalg.eigvalsh(M)
    margin = -float(lam_m[-1]) / float(np.max(np.abs(lam_m)))
    if not margin > MIN_MARGIN:
        return None
    Pinv = np.linalg.inv(P)
    level = min(
        b * b / float(h @ Pinv @ h) for h, b in _slabs(cert.loop, cert.sector, cert.u_range)
    )
    x_r_max = math.sqrt(level / P[0, 0]) if math.isfinite(level) else math.inf
    return replace(
        cert, P=P, tau=tuple(tau), level=level, margin=margin, x_r_max=x_r_max, residual=residual
    )


def _spr_project(c: float, P: NDArray, tau) -> tuple[NDArray, tuple[float, ...], float]:
    """P and τ_a made to satisfy P B_a + τ_a C_aᵀ = 0 (B_a = (0, 1, −c), C_a = e3):
    P01 = c P02, P11 = c P12, τ_a = c P22 − P12; returns (P, τ, the exact max residual,
    computed in rationals: what rounding the three products leaves, ~1e-17·|P|)."""
    from fractions import Fraction

    P = P.copy()
    P[0, 1] = P[1, 0] = c * P[0, 2]
    P[1, 1] = c * P[1, 2]
    tau_a = c * P[2, 2] - P[1, 2]
    F = [[Fraction(float(x)) for x in row] for row in P]
    fc, ft = Fraction(c), Fraction(tau_a)
    r = [F[i][1] - fc * F[i][2] + (ft if i == 2 else 0) for i in range(3)]
    return P, (tau_a, *tuple(tau)[1:]), float(max(abs(x) for x in r))


_TRIU = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]  # P's free entries, x[:6]


def _unpack(x: NDArray, n_ch: int, popov: bool) -> tuple[NDArray, NDArray, float, float]:
    """(P, τ, q, t) from the LMI's variable vector x = (P's upper triangle, τ, [q], [t])."""
    P = np.zeros((3, 3))
    for k, (i, j) in enumerate(_TRIU):
        P[i, j] = P[j, i] = x[k]
    tau = x[6 : 6 + n_ch]
    q = float(x[6 + n_ch]) if popov else 0.0
    t = float(x[-1]) if len(x) > 6 + n_ch + popov else 1e-7
    return P, tau, q, t


def _lmi_program(loop, sector, U, ch, slabs, popov: bool, polish: float | None, spr: bool):
    """(objective q, constraint blocks) of the LMI for :func:`mjtraction.control.conic.solve`:
    minimise P11 (the largest step), or with ``polish`` (a P11 cap) maximise the margin t of
    M ≼ −t I (module doc). Every constraint is affine in x, so its rows are found by
    evaluating it (:func:`mjtraction.control.conic.affine_rows`), M by :func:`lmi_matrix` itself."""
    n_ch = len(ch)
    nx = 6 + n_ch + popov + (polish is not None)
    n = 3 + n_ch
    weight = np.eye(n)
    if spr:
        weight[3, 3] = 0.0

    def lmi(x):  # −t W − M ≽ 0
        P, tau, q, t = _unpack(x, n_ch, popov)
        return svec(-t * weight - lmi_matrix(loop, sector, U, P, q, tau))

    def p_pos(x):  # P − 1e-7 I ≽ 0
        return svec(_unpack(x, n_ch, popov)[0] - 1e-7 * np.eye(3))

    def slab(h, b):  # [[b², h], [hᵀ, P]] ≽ 0: the level set inside |h ξ| <= b
        def g(x):
            S = np.zeros((4, 4))
            S[0, 0], S[0, 1:], S[1:, 0] = b * b, h, h
            S[1:, 1:] = _unpack(x, n_ch, popov)[0]
            return svec(S)

        return g

    def signs(x):  # τ >= 0, q >= 0; polish: P11 <= cap, t <= 1
        P, tau, q, t = _unpack(x, n_ch, popov)
        out = [*tau, *([q] if popov else [])]
        if polish is not None:
            out += [polish - P[0, 0], 1.0 - t]
        return np.array(out)

    blocks = []
    if spr:  # the friction's ψ column of M vanishes: P B_a + τ_a C_aᵀ = 0 (module doc)

        def column(x):
            P, tau, _, _ = _unpack(x, n_ch, popov)
            return P @ ch[0][0] + tau[0] * ch[0][1]

        blocks.append((Cone("zero", 3), *affine_rows(column, nx)))
    n_sign = n_ch + popov + 2 * (polish is not None)
    blocks.append((Cone("nonneg", n_sign), *affine_rows(signs, nx)))
    blocks.append((Cone("psd", 3), *affine_rows(p_pos, nx)))
    blocks.append((Cone("psd", n), *affine_rows(lmi, nx)))
    blocks += [(Cone("psd", 4), *affine_rows(slab(h, b), nx)) for h, b in slabs]
    objective = np.zeros(nx)
    if polish is None:
        objective[0] = 1.0  # minimise P11
    else:
        objective[-1] = -1.0  # maximise t
    return objective, blocks


def solve_lmi(
    loop: SlipLoop,
    sector: Sector,
    u_range: float | None = None,
    criterion: str = "popov",
    *,
    polish: float | None = None,
) -> LyapunovCertificate | None:
    """The verified certificate with the largest step for this sector and U, or None.

    u_range: U [m/s²] >= u_max (default u_max: no saturation inside the region);
    polish: with a P11 cap (the best P11 times 1 + 1e-3, say), maximise the margin of
    M ≺ 0 instead, for a certificate that rounding cannot break.
    The circle criterion with an unbounded sector (coulomb, hysteresis) is its non-strict
    form (module doc): M's friction column is set to zero, P B_a + τ_a C_aᵀ = 0, and the
    rest of M must be ≺ 0 (KYP: G_T strictly positive real).
    """
    if criterion not in ("circle", "popov"):
        raise ValueError(f"criterion must be 'circle' or 'popov', got {criterion!r}")
    if criterion == "popov" and not sector.memoryless:
        raise ValueError("the Popov criterion needs a memoryless friction; use 'circle'")
    U = loop.u_max if u_range is None else float(u_range)
    if not U >= loop.u_max:
        raise ValueError(f"u_range must be >= u_max = {loop.u_max:g} [m/s²], got {u_range!r}")
    if math.isinf(sector.v_max):
        raise ValueError("the sector must hold on a finite slip range v_max")
    spr = criterion == "circle" and math.isinf(sector.upper)
    ch, _ = _channels(loop, sector, U)
    slabs = _slabs(loop, sector, U)
    popov = criterion == "popov"
    objective, blocks = _lmi_program(loop, sector, U, ch, slabs, popov, polish, spr)
    # "almost solved" is accepted too: verify() decides
    res = solve(None, objective, blocks, _HINT)
    if res.x is None:
        return None
    P, tau, q, _ = _unpack(res.x, len(ch), popov)
    cert = LyapunovCertificate(
        loop=loop,
        sector=sector,
        u_range=U,
        P=P,
        q=max(q, 0.0),
        tau=tuple(max(float(t), 0.0) for t in tau),
        level=math.nan,
        margin=math.nan,
        x_r_max=math.nan,
        criterion=criterion,
    )
    return verify(cert)


def _u_ranges(u_max: float) -> tuple[float, ...]:
    if math.isinf(u_max):
        return (math.inf,)
    return tuple(u_max * f for f in (1.0, 1.25, 1.6, 2.0, 2.5, 3.2, 4.0))


def _golden(attempt, centre: float, ratio: float, best, n: int = 12):
    """Golden-section search of log(argument) in centre·[1/ratio, ratio] for the largest
    x_r_max (n + 2 attempts, each interior point reused); returns the best certificate
    seen (``best`` if none beats it)."""
    lo, hi = math.log(centre / ratio), math.log(centre * ratio)
    g = (math.sqrt(5) - 1) / 2

    def score(c) -> float:
        return c.x_r_max if c is not None else -1.0

    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    ca, cb = attempt(math.exp(a)), attempt(math.exp(b))
    for _ in range(n):
        for c in (ca, cb):
            if c is not None and c.x_r_max > best.x_r_max:
                best = c
        if score(ca) >= score(cb):
            hi, b, cb = b, a, ca
            a = hi - g * (hi - lo)
            ca = attempt(math.exp(a))
        else:
            lo, a, ca = a, b, cb
            b = lo + g * (hi - lo)
            cb = attempt(math.exp(b))
    for c in (ca, cb):
        if c is not None and c.x_r_max > best.x_r_max:
            best = c
    return best


def default_slip_ranges(
    plant, friction, controller, points: int = 25, span: tuple[float, float] = (0.02, 50.0)
) -> NDArray:
    """The slip ranges V [m/s] :func:`prove_step` scans: ``points`` values log-spaced over
    v_ref·span, v_ref = c K G2/G1 (the describing function's amplitude scale)."""
    if not (isinstance(points, int) and points >= 1):
        raise ValueError(f"points must be an integer >= 1, got {points!r}")
    lo, hi = (float(x) for x in span)
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise ValueError(f"span must be (low, high) with 0 < low <= high, got {span!r}")
    v_ref = plant.c * friction.level * max(controller.G2, 1e-3) / max(controller.G1, 1e-9)
    return v_ref * np.geomspace(lo, hi, points)


def prove_case(case, *, criterion: str = "popov", **search) -> LyapunovCertificate | None:
    """:func:`prove_step` for a :class:`mjtraction.Case`, after checking that the certificate
    models it (:data:`mjtraction.analysis.scope.PROVE`: a ValueError naming the first case feature
    it
    does not, e.g. a grade, before any solve). ``search``: prove_step's slip and drive
    ranges. A start at speed case.v0 is then proved where ``cert.proves_start(x_r, v0)``."""
    from mjtraction.analysis.scope import PROVE

    PROVE.check(case)
    return prove_step(case.plant, case.friction, case.controller, criterion=criterion, **search)


def prove_step(
    plant,
    friction,
    controller,
    *,
    criterion: str = "popov",
    slip_ranges: ArrayLike | None = None,
    u_ranges: ArrayLike | None = None,
) -> LyapunovCertificate | None:
    """The certificate proving the largest step from rest for this plant, friction and law.

    Searches the slip range V (default 25 values log-spaced over v_ref·[0.02, 50],
    v_ref = c K G2/G1, the describing function's amplitude scale) and the drive range U
    (default u_max·[1, 1.25, 1.6, 2, 2.5, 3.2, 4]); each (V, U) is one LMI (:func:`solve_lmi`),
    and the best is refined by a golden-section search on log V at its U. None: nothing proved.
    """
    loop = slip_loop(plant, controller)
    if slip_ranges is None:
        slip_ranges = default_slip_ranges(plant, friction, controller)
    vs = np.asarray(slip_ranges, dtype=float)
    us = np.asarray(_u_ranges(loop.u_max) if u_ranges is None else u_ranges, dtype=float)
    if vs.ndim != 1 or vs.size < 1 or not np.all(vs > 0):
        raise ValueError("slip_ranges must be a 1-D array of slip speeds > 0 [m/s]")
    if us.ndim != 1 or us.size < 1 or not np.all(us >= loop.u_max):
        raise ValueError(f"u_ranges must be a 1-D array of drives >= u_max = {loop.u_max:g}")
    friction_sector(friction, float(vs[0]))  # refuse unsupported models before any solve

    def attempt(v: float, u: float) -> LyapunovCertificate | None:
        return solve_lmi(loop, friction_sector(friction, v), u, criterion)

    best: LyapunovCertificate | None = None
    for u in us:
        for v in vs:
            c = attempt(float(v), float(u))
            if c is not None and (best is None or c.x_r_max > best.x_r_max):
                best = c
    if best is None:
        return None
    # golden-section refinement of log V around the best grid point at its U, then of U
    ratio = float(vs[1] / vs[0]) if vs.size > 1 else 2.0
    best = _golden(lambda v: attempt(v, best.u_range), best.sector.v_max, ratio, best)
    if math.isfinite(best.u_range) and us.size > 1:
        v_best = best.sector.v_max
        best = _golden(lambda u: attempt(v_best, max(u, loop.u_max)), best.u_range, 1.25, best)
    cap = (1.0 + 1e-2) * float(best.P[0, 0])  # give up 0.5 % of the step for a robust margin
    polished = solve_lmi(loop, best.sector, best.u_range, criterion, polish=cap)
    return polished if polished is not None else best
