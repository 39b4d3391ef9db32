"""A model-predictive traction controller: the baseline an optimiser gives (extra
``mjtraction[mpc]``: cvxpy with its default QP solver).

Each sample it solves, over a horizon of N samples of period T, the slip-tracking problem
on the reduced plant (docs/roads.md: v̇_s = u − c a(v_s) on a flat road), linearised
about the present slip s0 with the controller's own *nominal* adhesion model
â(v_s) = level·φ1(v_s / max(|v|, v_min)) (Pacejka's shape, the speed held over the
horizon):

    minimise   Σ_k (s_k − s*)² + r Σ_k (u_k − u_{k−1})²
    subject to s_{k+1} = s_k + T (u_k − c (â(s0) + â'(s0) (s_k − s0))),   s_0 = measured v_s
               0 <= u_k <= request

with s* = ρ* max(|v|, v_min) the target slip. The first u is applied (receding horizon).
The problem is built once per (N, T, r) with cvxpy Parameters, so each sample only updates
numbers and re-solves (cold: each solve is a function of its numbers alone);
:func:`solve_times` reports what the solves took.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .laws import Controller
from .slipcontrol import DRY_PEAK

__all__ = ["MPCController", "solve_times"]

_HINT = "the mpc controller needs cvxpy: pip install 'mjtraction[mpc]'"
_problems: dict[tuple, Any] = {}  # (N, T, r) -> (problem, parameters, variable): a cache
_times: list[float] = []  # wall time of each solve [s], this process
_lock = threading.Lock()


def solve_times() -> np.ndarray:
    """The wall time [s] of every MPC solve in this process so far."""
    return np.array(_times)


def _problem(n: int, dt: float, r: float):
    key = (n, dt, r)
    with _lock:
        if key in _problems:
            return _problems[key]
        try:
            import cvxpy as cp
        except ImportError as e:
            raise ImportError(_HINT) from e
        u = cp.Variable(n)
        s = cp.Variable(n + 1)
        # DPP form (parameters enter affinely): s_{k+1} = s_k + T u_k − g s_k − h with
        # g = T c â'(s0), h = T c (â(s0) − â'(s0) s0), so cvxpy compiles the problem once.
        names = ("s_init", "target", "g", "h", "u_prev", "request")
        p = {name: cp.Parameter(nonneg=name == "request") for name in names}
        cons = [s[0] == p["s_init"], u >= 0, u <= p["request"]]
        for k in range(n):
            cons.append(s[k + 1] == s[k] + dt * u[k] - p["g"] * s[k] - p["h"])
        du = cp.hstack([u[0] - p["u_prev"], u[1:] - u[:-1]])
        cost = cp.sum_squares(s[1:] - p["target"]) + r * cp.sum_squares(du)
        prob = cp.Problem(cp.Minimize(cost), cons)
        _problems[key] = (prob, p, u)
        return _problems[key]


@dataclass(frozen=True)
class MPCController(Controller):
    """Model-predictive slip control (see the module doc); a drive (traction) controller.

    request: the driver's request, the drive's upper bound [m/s²]
    target: slip ratio ρ* [-]; level: the nominal traction level â [m/s²] (with a friction
    estimator on the case, its estimate Â each sample instead); c: the plant's
    inertia ratio as the controller knows it [-]; horizon: N samples; r: the weight of
    drive changes [s²/m² per (m/s²)²... relative to slip error]; v_min [m/s]
    B, C, E: the nominal adhesion shape (default: a dry road's)
    """

    request: float = 5.0
    target: float = DRY_PEAK
    level: float = 1.962
    c: float = 2.0
    horizon: float = 10.0
    r: float = 1e-4
    v_min: float = 0.5
    B: float = 10.0
    C: float = 1.9
    E: float = 0.97
    u_max: float | None = None

    name: ClassVar[str] = "mpc"
    uses_slip: ClassVar[bool] = True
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
        """φ1(ρ) and dφ1/dρ of the nominal curve."""
        y = self.B * rho
        arg = y - self.E * (y - math.atan(y))
        darg = self.B * ((1 - self.E) + self.E / (1 + y * y))
        inner = self.C * math.atan(arg)
        return math.sin(inner), math.cos(inner) * self.C / (1 + arg * arg) * darg

    def update(self, t, x_r, x, v, v_s, q, dt, level=None):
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
        prob, p, u = _problem(int(self.horizon), float(dt), float(self.r))
        scale = max(abs(v), self.v_min)
        phi, dphi = self._shape(v_s / scale)
        lvl = self.level if level is None else max(float(level), 1e-9)
        a0, slope = lvl * phi, lvl * dphi / scale
        values = {
            "s_init": v_s,
            "target": self.target * scale,
            "g": dt * self.c * slope,
            "h": dt * self.c * (a0 - slope * v_s),
            "u_prev": float(q[..., 0]),
            "request": self.request,
        }
        t0 = time.perf_counter()
        with _lock:
            for name, val in values.items():
                p[name].value = val
            # no warm start: a solve must not depend on what this process solved before
            # (warm-started from another run's answer, the solver stopped "inaccurate")
            prob.solve(warm_start=False)
            first = u.value[0] if u.value is not None else math.nan
        _times.append(time.perf_counter() - t0)
        if not math.isfinite(first):
            first = float(q[..., 0])  # no solution: hold the last drive (reported as is)
        first = min(max(first, 0.0), self.request)
        return first, np.full(np.shape(q), first)
