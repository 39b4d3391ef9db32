"""Harmonic balance of dynamic friction: the describing function N(A, ω) of a state model.

A dynamic friction model (eqs. 6-7) a = φ(v_s, z), ż = γ(v_s, z) driven by the slip
v_s = A sin ωt settles into a periodic z(t); the first harmonic of the traction along it,

    a(t) ≈ b1 sin ωt + a1 cos ωt,      N(A, ω) = (b1 + j a1) / A      [1/s],

is the describing function, with the convention of
:func:`mjtraction.analysis.describing.describing_function`
(a linear element G gives N = G(jω)). Unlike a static curve it depends on ω: the state lags.

How the periodic state is found (derivation). Write θ = ωt. Every model here is odd,
φ(−v, −z) = −φ(v, z) and γ(−v, −z) = −γ(v, z), and v_s(θ + π) = −v_s(θ), so the orbit of
half-wave symmetry, z(θ + π) = −z(θ), is periodic. Let h be the half-period map z(0) ↦ z(π).
A scalar ODE's flow preserves order, and so does each discrete step used here (``advance``:
LuGre's and eq. (9)'s exact step multiplies z by e^{−b dt} > 0; the reset integrator's clip is
monotone), so h is nondecreasing and g(z0) = h(z0) + z0 is strictly increasing: the symmetric
orbit z0 = −h(z0) is unique. With B = |h(0)|, g(−B) <= h(0) − B <= 0 <= h(0) + B <= g(B), a
bracket; regula falsi (Illinois) on it is exact in one step for the affine maps of LuGre and
eq. (9). This replaces "integrate periods until periodic" by solving for the fixed point the
iteration converges to (the period map h∘h has the same fixed point when it contracts, as it
does for LuGre and eq. (9): its slope is the product of the e^{−b dt} < 1), and it is exact for
the reset integrator in presliding, where iterating would never settle (every z0 is periodic
there and the symmetric one is what the odd describing function assumes).

Why the exact step (``model.advance``) on a fixed phase grid and not an adaptive solver: LuGre
relaxes at σ0|v_s|/g ≈ 1e5 1/s, so an explicit step is unstable and an implicit one with
error control takes its smallest steps exactly where the branch switches (sign of v_s, the
reset integrator's hold, the sign of z in eq. 8) sit. The exact step is stable for any dt, the
grid has a node at every zero of v_s (θ = 0, π), so no step straddles the |v_s| kink, and it
is geometrically refined next to those zeros (ratio ``ratio`` from ``theta_min``), where the
presliding transition and the switches happen. The slip frozen in each step is chosen so
that the step is exact for a slip linear over it (see ``_march``): second order for short
steps, quasi-static for long ones. The first harmonic is the trapezoid rule on the same nodes,
with the few steps where the force jumps sub-stepped.
The whole (A, ω) grid marches in one vectorized pass per bracket step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.analysis.sliploop import slip_loop
from mjtraction.control.laws import LinearLaw
from mjtraction.friction import FrictionModel
from mjtraction.params import PlantParams

__all__ = [
    "HarmonicBalance",
    "PhaseGrid",
    "harmonic_balance",
    "slip_loop_response",
]


@dataclass(frozen=True)
class PhaseGrid:
    """Nodes in phase θ on [0, π] (one half period) for the march.

    n_uniform: uniform nodes [-]; ratio: growth of the geometric refinement next to θ = 0 and
    θ = π [-], > 1; theta_min: first refined node [rad], in (0, 1e-2]
    """

    n_uniform: int = 2048
    ratio: float = 1.003
    theta_min: float = 1e-10

    def __post_init__(self) -> None:
        if not (isinstance(self.n_uniform, int) and self.n_uniform >= 16):
            raise ValueError(f"n_uniform must be an int >= 16, got {self.n_uniform!r}")
        if not (math.isfinite(self.ratio) and 1.0 < self.ratio <= 1.5):
            raise ValueError(f"ratio must be in (1, 1.5], got {self.ratio!r}")
        if not (0.0 < self.theta_min <= 1e-2):
            raise ValueError(f"theta_min must be in (0, 1e-2] rad, got {self.theta_min!r}")

    def nodes(self) -> NDArray[np.float64]:
        """Sorted unique nodes [rad], 0 and π included."""
        n_geo = math.ceil(math.log((math.pi / 2) / self.theta_min) / math.log(self.ratio))
        geo = self.theta_min * self.ratio ** np.arange(n_geo + 1)
        geo = geo[geo < math.pi / 2]
        th = np.concatenate(
            ([0.0, math.pi], geo, math.pi - geo, np.linspace(0.0, math.pi, self.n_uniform + 1))
        )
        th = np.unique(th)
        # drop near-duplicates from the union (they would only cost time)
        keep = np.concatenate(([True], np.diff(th) > 1e-15))
        return th[keep]


@dataclass(frozen=True)
class HarmonicBalance:
    """The symmetric periodic steady state under v_s = A sin ωt and its first harmonic.

    N: describing function (b1 + j a1)/A [1/s]; z0: state at θ = 0 [state unit];
    residual: |h(z0) + z0|, the periodicity defect [state unit]; all of the broadcast shape
    of (A, ω).
    """

    amplitude: NDArray[np.float64]
    omega: NDArray[np.float64]
    N: NDArray[np.complex128]
    z0: NDArray[np.float64]
    residual: NDArray[np.float64]


def _check_state_model(model: FrictionModel) -> None:
    if not isinstance(model, FrictionModel):
        raise ValueError(f"model must be a FrictionModel, got {model!r}")
    if model.n_states != 1:
        raise ValueError(
            f"harmonic balance needs a friction model with one state (LuGre, friedland, "
            f"reset-integrator); {model.name} has {model.n_states}"
        )
    if model.needs_hold or model.needs_velocity:
        raise ValueError(f"{model.name} friction needs more than v_s and z; no N(A, ω)")


def _broadcast(amplitude: ArrayLike, omega: ArrayLike) -> tuple[NDArray, NDArray]:
    amps = np.asarray(amplitude, dtype=float)
    oms = np.asarray(omega, dtype=float)
    if np.any(~np.isfinite(amps)) or np.any(amps <= 0):
        raise ValueError("amplitude must be finite and > 0 [m/s]")
    if np.any(~np.isfinite(oms)) or np.any(oms <= 0):
        raise ValueError("omega must be finite and > 0 [rad/s]")
    try:
        amps, oms = np.broadcast_arrays(amps, oms)
    except ValueError:
        raise ValueError(f"amplitude {amps.shape} and omega {oms.shape} do not broadcast") from None
    return amps.ravel().copy(), oms.ravel().copy()


def _relaxation_rate(model, v, z):
    """b = −∂ż/∂z [1/s] where ż = v − b z is affine in z near z (LuGre, eq. 9), else 0.

    From the public ``dz`` by chords at z ± δ; where the two disagree (the reset integrator
    at its limit) or b < 0 the step falls back to the midpoint slip (b = 0).
    """
    d = 1e-7 * np.maximum(np.abs(z), 1e-300)
    f0, fu, fd = model.dz(v, np.stack([z, z + d, z - d]))  # one call: the march is per step
    up = (f0 - fu) / d
    dn = (fd - f0) / d
    ok = (up >= 0) & (np.abs(up - dn) <= 1e-5 * np.maximum(np.abs(up), 1e-300))
    return np.where(ok, up, 0.0)[..., 0]


def _hold_weight(x):
    """w(x) = 1/(1 − e^{−x}) − 1/x: 1/2 at x → 0, 1 as x → ∞ (see _march)."""
    small = x < 1e-6
    xs = np.where(small, 1.0, x)
    return np.where(small, 0.5 + x / 12.0, 1.0 / -np.expm1(-xs) - 1.0 / xs)


_SUBSTEPS = 256


def _step(model, amps, oms, th0, th1, z):
    """One exact step from phase th0 to th1 (first-order hold on the slip, see _march)."""
    h = (th1 - th0) / oms
    v0, v1 = amps * math.sin(th0), amps * math.sin(th1)
    v_mid = amps * math.sin(0.5 * (th0 + th1))
    b = _relaxation_rate(model, v_mid, z)
    v_eff = np.where(b > 0, v0 + _hold_weight(b * h) * (v1 - v0), v_mid)
    return model.advance(v_eff, z, h)


def _march(model, th, amps, oms, z0, *, with_force: bool):
    """z(π) from z(0) = z0 along v_s = A sin θ (and the first-harmonic integrals).

    Each step is ``model.advance`` with the slip frozen at v* = v_k + w(b h)(v_{k+1} − v_k):
    for ż = v(t) − b z with v linear over the step (length h) the exact solution is
    z0 e^{−bh} + v*(1 − e^{−bh})/b exactly when w(x) = 1/(1 − e^{−x}) − 1/x, x = b h
    (∫_0^h s e^{−b(h−s)} ds = h/b − (1 − e^{−bh})/b²). w = 1/2 (the midpoint, second order)
    when the step is short against 1/b and w → 1 when it is long, where z then sits on its
    quasi-static value v_{k+1}/b instead of lagging half a step: the ω → 0 limit is the
    static curve to rounding, not to O(dθ).
    """
    z = z0[:, None]
    s_int = np.zeros_like(amps)
    c_int = np.zeros_like(amps)
    sin_th, cos_th = np.sin(th), np.cos(th)
    f_prev: Any = model.force(amps * sin_th[0], z) if with_force else None  # None: unused
    df_prev = np.zeros_like(amps)
    h_prev = 1.0
    for k in range(len(th) - 1):
        z_k = z
        z = _step(model, amps, oms, th[k], th[k + 1], z)
        if not with_force:
            continue
        f = model.force(amps * sin_th[k + 1], z)
        dth = th[k + 1] - th[k]
        df = f - f_prev
        # A jump of the force inside the step (the reset integrator reaching z_max, a sign
        # switch of eq. 8) costs the trapezoid O(h·jump): spot it as a change much larger
        # than the previous step's (scaled by the step ratio) and sub-step those lanes, if
        # the error it can cause, |jump|·h/2, matters (1e-10 of the level: not the rounding
        # flicker of the reset integrator's |z| = z_max test in the first 1e-9 rad).
        jump = (np.abs(df) > 8.0 * np.abs(df_prev) * (dth / h_prev)) & (
            np.abs(df) * dth > 1e-10 * model.level
        )
        if np.any(jump):
            idx = np.nonzero(jump)[0]
            sub = np.linspace(th[k], th[k + 1], _SUBSTEPS + 1)
            zi, fi = z_k[idx], f_prev[idx]
            si, ci = np.zeros(len(idx)), np.zeros(len(idx))
            for j in range(_SUBSTEPS):
                zi = _step(model, amps[idx], oms[idx], sub[j], sub[j + 1], zi)
                fj = model.force(amps[idx] * math.sin(sub[j + 1]), zi)
                ds = sub[j + 1] - sub[j]
                si += 0.5 * ds * (fi * math.sin(sub[j]) + fj * math.sin(sub[j + 1]))
                ci += 0.5 * ds * (fi * math.cos(sub[j]) + fj * math.cos(sub[j + 1]))
                fi = fj
            s_int[idx] += si
            c_int[idx] += ci
            z[idx], f[idx] = zi, fi
            keep = ~jump
        else:
            keep = slice(None)
        s_int[keep] += (0.5 * dth * (f_prev * sin_th[k] + f * sin_th[k + 1]))[keep]
        c_int[keep] += (0.5 * dth * (f_prev * cos_th[k] + f * cos_th[k + 1]))[keep]
        df_prev, h_prev, f_prev = f - f_prev, dth, f
    return z[:, 0], s_int, c_int


def harmonic_balance(
    model: FrictionModel,
    amplitude: ArrayLike,
    omega: ArrayLike,
    *,
    grid: PhaseGrid | None = None,
    max_iter: int = 60,
) -> HarmonicBalance:
    """N(A, ω) [1/s] of a one-state friction model by harmonic balance (see module doc).

    amplitude: slip amplitude A [m/s] > 0; omega: frequency ω [rad/s] > 0 (broadcast together).
    """
    _check_state_model(model)
    grid = PhaseGrid() if grid is None else grid
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter must be an int >= 1, got {max_iter!r}")
    shape = np.broadcast_shapes(np.shape(amplitude), np.shape(omega))
    amps, oms = _broadcast(amplitude, omega)
    th = grid.nodes()

    def g(z0):
        return _march(model, th, amps, oms, z0, with_force=False)[0] + z0

    beta = _march(model, th, amps, oms, np.zeros_like(amps), with_force=False)[0]
    # g(0) = h(0) = β, so the root lies in [−|β|, 0] when β > 0 and in [0, |β|] otherwise
    bound = np.abs(beta)
    tol = 1e-12 * bound
    lo = np.where(beta > 0, -bound, 0.0)
    hi = np.where(beta > 0, 0.0, bound)
    f_lo = np.where(beta > 0, g(lo), beta)
    f_hi = np.where(beta > 0, beta, g(hi))
    z0 = np.where(np.abs(f_lo) <= np.abs(f_hi), lo, hi)
    res = np.minimum(np.abs(f_lo), np.abs(f_hi))
    side = np.zeros_like(amps)
    for _ in range(max_iter):
        done = (res <= tol) | (hi - lo <= 4 * np.finfo(float).eps * bound)
        if np.all(done):
            break
        denom = f_hi - f_lo
        z_new = np.where(denom > 0, hi - f_hi * (hi - lo) / np.where(denom > 0, denom, 1.0), z0)
        z_new = np.where((z_new >= lo) & (z_new <= hi), z_new, 0.5 * (lo + hi))
        f_new = g(z_new)
        below = f_new < 0
        # Illinois: halve the stale end's value when the same end moves twice running
        f_hi = np.where(below & (side < 0), 0.5 * f_hi, f_hi)
        f_lo = np.where(~below & (side > 0), 0.5 * f_lo, f_lo)
        lo, f_lo = np.where(below, z_new, lo), np.where(below, f_new, f_lo)
        hi, f_hi = np.where(below, hi, z_new), np.where(below, f_hi, f_new)
        side = np.where(below, -1.0, 1.0)
        better = ~done & (np.abs(f_new) < res)
        z0 = np.where(better, z_new, z0)
        res = np.where(better, np.abs(f_new), res)
    z_end, s_int, c_int = _march(model, th, amps, oms, z0, with_force=True)
    # half-wave symmetry: (1/π)∫_0^{2π} = (2/π)∫_0^π for both harmonics
    n = (2.0 / math.pi) * (s_int + 1j * c_int) / amps
    return HarmonicBalance(
        amplitude=amps.reshape(shape),
        omega=oms.reshape(shape),
        N=n.reshape(shape),
        z0=z0.reshape(shape),
        residual=np.abs(z_end + z0).reshape(shape),
    )


def slip_loop_response(
    plant: PlantParams, controller: LinearLaw, omega: ArrayLike
) -> NDArray[np.complex128]:
    """G(jω) of the slip loop: the linear part the friction's N closes around [s].

    Derivation (eqs. 15-17 with law (18) or (22), x_r constant, so deviations): ẋ = v,
    v̇ = a, v̇_s = u − c a, u = −G1 x − G2 v − G3 v_s (G3 = 0 for law 18). In Laplace
    x = a/s², v = a/s, (s + G3) v_s = −(c s² + G2 s + G1) a / s², so

        v_s = −G(s) a,    G(s) = (c s² + G2 s + G1) / (s² (s + G3)),

    a negative-feedback loop with a = N v_s: 1 + G(s) N = 0 is s²(s + G3) + N(c s² + G2 s + G1),
    the characteristic polynomial of
    :func:`mjtraction.analysis.describing.characteristic_polynomial`.
    A limit cycle (A, ω) solves G(jω) N(A, ω) = −1.
    """
    loop = slip_loop(plant, controller)  # a clear error for laws without the gains G1, G2 (G3)
    w = np.asarray(omega, dtype=float)
    if np.any(~np.isfinite(w)) or np.any(w <= 0):
        raise ValueError("omega must be finite and > 0 [rad/s]")
    return loop.response(1j * w)
