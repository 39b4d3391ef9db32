"""A model-predictive traction controller: the baseline an optimiser gives (its QP solved
by Clarabel directly, :mod:`mjtraction.control.conic`; a base dependency).

Each sample it solves, over a horizon of N samples of period T, the slip-tracking problem
on the reduced plant (docs/roads.md: v̇_s = u − c a(v_s) on a flat road), linearised
about the present slip s0 with the controller's own *nominal* adhesion model
â(v_s) = level·φ1(v_s / max(|v|, v_min)) (Pacejka's shape, the speed held over the
horizon):

    minimise   Σ_k (s_k − s*)² + r Σ_k (u_k − u_{k−1})²
    subject to s_{k+1} = the exact sample of ṡ = u_k − c (â(s0) + â'(s0)(s − s0)),  s_0 = v_s
               0 <= u_k <= request

with s* = ρ* max(|v|, v_min) the target slip. The first u is applied (receding horizon).
The QP's matrices are written out each sample, x = (u_0..u_{N−1}, s_1..s_N), and solved
cold (each solve is a function of its numbers alone);
:func:`solve_times` reports what the solves took.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from mjtraction.control.conic import Cone, solve
from mjtraction.control.laws import Controller
from mjtraction.control.slipcontrol import NOMINAL_TARGET
from mjtraction.errors import SimulationError
from mjtraction.friction.kernels import magic_formula

__all__ = ["MPCController", "solve_times"]

_HINT = "the mpc controller needs clarabel (a dependency of mjtraction): pip install clarabel"
_objectives: dict[tuple, NDArray] = {}  # (N, r) -> the QP's P: a cache
_times: list[float] = []  # wall time of each solve [s], this process
_lock = threading.Lock()


def solve_times() -> np.ndarray:
    """The wall time [s] of every MPC solve in this process so far."""
    return np.array(_times)


def _objective(n: int, r: float) -> NDArray:
    """P of ½xᵀPx, x = (u_0..u_{N−1}, s_1..s_N): Σ (s_k − s*)² + r Σ (u_k − u_{k−1})²."""
    key = (n, r)
    with _lock:
        if key not in _objectives:
            D = np.eye(n) - np.eye(n, k=-1)  # (Du)_0 = u_0 (u_prev enters q), then differences
            P = np.zeros((2 * n, 2 * n))
            P[:n, :n] = 2 * r * D.T @ D
            P[n:, n:] = 2 * np.eye(n)
            _objectives[key] = P
        return _objectives[key]


def _solve_qp(n: int, r: float, v: dict[str, float]) -> tuple[float, str]:
    """The first drive u_0 of the QP of the module doc and Clarabel's status."""
    P = _objective(n, r)
    q = np.concatenate([np.zeros(n), np.full(n, -2.0 * v["target"])])
    q[0] = -2.0 * r * v["u_prev"]
    # s_{k+1} − α s_k − β u_k = γ (s_0 = s_init moves to the right-hand side)
    A_eq = np.zeros((n, 2 * n))
    A_eq[:, :n] = -v["beta"] * np.eye(n)
    A_eq[:, n:] = np.eye(n) - v["alpha"] * np.eye(n, k=-1)
    b_eq = np.full(n, v["gamma"])
    b_eq[0] += v["alpha"] * v["s_init"]
    box = np.zeros((2 * n, 2 * n))
    box[:n, :n] = -np.eye(n)  # −u + s = 0, s >= 0: u >= 0
    box[n:, :n] = np.eye(n)  # u + s = request: u <= request
    b_box = np.concatenate([np.zeros(n), np.full(n, v["request"])])
    res = solve(P, q, [(Cone("zero", n), A_eq, b_eq), (Cone("nonneg", 2 * n), box, b_box)], _HINT)
    return (float(res.x[0]) if res.x is not None else math.nan), res.status


@dataclass(frozen=True)
class MPCController(Controller):
    """Model-predictive slip control (see the module doc); a drive (traction) controller.

    request: the driver's request, the drive's upper bound [m/s²]
    target: slip ratio ρ* [-] (nominal, :data:`~mjtraction.control.slipcontrol.NOMINAL_TARGET`);
    level: the nominal traction level â [m/s²] (a dry road's, 9.81; with a friction
    estimator on the case, its estimate Â each sample instead); c: the plant's
    inertia ratio as the controller knows it [-] (nominal: the default vehicle's, 2);
    horizon: N samples; r: the weight of drive changes [s²/m² per (m/s²)²... relative to
    slip error]; v_min [m/s]
    B, C, E: the nominal adhesion shape (default: a dry road's)
    """

    request: float = 5.0
    target: float = NOMINAL_TARGET
    level: float = 9.81
    c: float = 2.0
    horizon: float = 10.0
    r: float = 1e-4  # tuned: scripts/tune_controllers.py
    v_min: float = 0.5
    B: float = 10.0
    C: float = 1.9
    E: float = 0.97
    u_max: float | None = None

    name: ClassVar[str] = "mpc"
    uses_slip: ClassVar[bool] = True
    signals: ClassVar[frozenset[str] | None] = frozenset({"v", "v_s"})
    uses_estimate: ClassVar[bool] = True
    n_states: ClassVar[int] = 1  # the drive applied last sample
    tracks: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("request", "target", "level", "c", "horizon", "r", "v_min", "B", "C", "E")
        self._positive("request", "target", "level", "horizon", "v_min", "B", "C")
        if self.c < 1:
            raise ValueError(f"mpc.c must be >= 1, got {self.c:g}")
        if self.r < 0 or not float(self.horizon).is_integer() or not 1 <= self.horizon <= 200:
            raise ValueError("mpc.horizon must be a whole number in 1..200 and mpc.r >= 0")

    def _shape(self, rho: float) -> tuple[float, float]:
        """φ1(ρ) (the adhesion model's kernel) and its derivative dφ1/dρ."""
        y = self.B * rho
        arg = y - self.E * (y - math.atan(y))
        darg = self.B * ((1 - self.E) + self.E / (1 + y * y))
        inner = self.C * math.atan(arg)
        phi = magic_formula(self.B, self.C, self.E, rho)
        return phi, math.cos(inner) * self.C / (1 + arg * arg) * darg

    def update(
        self,
        t: Any,
        x_r: Any,
        x: Any,
        v: Any,
        v_s: Any,
        q: Any,
        dt: float | None,
        level: float | None = None,
    ) -> tuple[Any, Any]:
        """One sample; ``level`` [m/s²]: an estimate of the road's level (the case's
        friction estimator) in place of the nominal ``level``."""
        if np.ndim(v) or np.ndim(v_s):  # lanes: one problem per lane
            out = np.empty(np.shape(v_s))
            qn = np.array(q, dtype=float, copy=True)
            for i in np.ndindex(out.shape):
                li = None if level is None else float(np.broadcast_to(level, out.shape)[i])
                u, qi = self.update(t, x_r, x[i], float(v[i]), float(v_s[i]), q[i], dt, li)
                out[i], qn[i] = u, qi
            return out, qn
        dt = self._period(dt)
        scale = max(abs(v), self.v_min)
        phi, dphi = self._shape(v_s / scale)
        lvl = self.level if level is None else max(float(level), 1e-9)
        a0, slope = lvl * phi, lvl * dphi / scale
        lam = self.c * slope
        alpha = math.exp(-lam * dt)
        beta = dt if abs(lam * dt) < 1e-9 else -math.expm1(-lam * dt) / lam
        values = {
            "s_init": v_s,
            "target": self.target * scale,
            "alpha": alpha,
            "beta": beta,
            "gamma": beta * self.c * (slope * v_s - a0),
            "u_prev": float(q[..., 0]),
            "request": self.request,
        }
        t0 = time.perf_counter()
        # Clarabel (interior point) from its own start each time: a solve must not depend on
        # what this process solved before (a warm start from another run's answer once left
        # the solver "inaccurate"); OSQP's default tolerance left some solves "inaccurate"
        first, status = _solve_qp(int(self.horizon), float(self.r), values)
        with _lock:
            _times.append(time.perf_counter() - t0)
        if status != "Solved" or not math.isfinite(first):  # say so, never hold silently
            raise SimulationError(f"the MPC's QP at t = {float(t):.6g} s ended {status!r}")
        first = min(max(first, 0.0), self.request)
        return first, np.full(np.shape(q), first)
