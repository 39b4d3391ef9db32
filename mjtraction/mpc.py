"""A model-predictive traction controller: the baseline an optimiser gives (extra
``mjtraction[mpc]``: cvxpy with its Clarabel solver).

Each sample it solves, over a horizon of N samples of period T, the slip-tracking problem
on the reduced plant (docs/roads.md: v̇_s = u − c a(v_s) on a flat road), linearised
about the present slip s0 with the controller's own *nominal* adhesion model
â(v_s) = level·φ1(v_s / max(|v|, v_min)) (Pacejka's shape, the speed held over the
horizon):

    minimise   Σ_k (s_k − s*)² + r Σ_k (u_k − u_{k−1})²
    subject to s_{k+1} = the exact sample of ṡ = u_k − c (â(s0) + â'(s0)(s − s0)),  s_0 = v_s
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

from .errors import SimulationError
from .friction.kernels import magic_formula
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
        # The linearised slip dynamics ṡ = u − c (â0 + â'(s − s0)) over one sample, exactly
        # (explicit Euler is unstable here: c â' T reaches 7 at low speed):
        # s_{k+1} = α s_k + β u_k + γ, α = e^{−λT}, β = (1 − α)/λ, γ = β c (â' s0 − â0),
        # λ = c â'. DPP form (parameters × variables only): compiled once.
        names = ("s_init", "target", "alpha", "beta", "gamma", "u_prev", "request")
        p = {name: cp.Parameter(nonneg=name in ("request", "alpha", "beta")) for name in names}
        cons = [s[0] == p["s_init"], u >= 0, u <= p["request"]]
        for k in range(n):
            cons.append(s[k + 1] == p["alpha"] * s[k] + p["beta"] * u[k] + p["gamma"])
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
        prob, p, u = _problem(int(self.horizon), float(dt), float(self.r))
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
        with _lock:
            for name, val in values.items():
                p[name].value = val
            # no warm start: a solve must not depend on what this process solved before
            # (warm-started from another run's answer, the solver stopped "inaccurate")
            # Clarabel (interior point, installed with cvxpy): OSQP's default tolerance left
            # some solves "inaccurate" here
            prob.solve(solver="CLARABEL", warm_start=False)
            status = prob.status
            first = u.value[0] if u.value is not None else math.nan
        _times.append(time.perf_counter() - t0)
        if status != "optimal" or not math.isfinite(first):  # say so, never hold silently
            raise SimulationError(f"the MPC's QP at t = {float(t):.6g} s ended {status!r}")
        first = min(max(first, 0.0), self.request)
        return first, np.full(np.shape(q), first)
