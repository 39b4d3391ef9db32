"""The reduced analytic model, eqs. (15)-(17), in closed loop, integrated with SciPy.

State: y = [x, v, v_s, z (friction state, if any), w (observer state, if any)].

    ẋ = v,   v̇ = a,   v̇_s = c (hold − a) = u − c a,   hold = u / c

where a is the friction model's traction per unit mass (g·μ). Writing v̇_s as c (hold − a)
makes a sticking contact (a = hold) give exactly zero slip acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from .control import Controller
from .friction import FrictionModel
from .observer import SlipObserver
from .params import PlantParams

__all__ = ["ClosedLoop", "SimulationError", "rolling_acceleration"]


class SimulationError(RuntimeError):
    """A simulation that failed numerically (NaN, runaway state, solver failure)."""


def rolling_acceleration(u: float, plant: PlantParams) -> float:
    """Cart acceleration [m/s²] rolling without slipping, eq. (13): v̇ = u / c."""
    return u / plant.c


@dataclass(frozen=True)
class ClosedLoop:
    """The plant (15)-(17) with its friction, a controller and an optional observer."""

    plant: PlantParams
    friction: FrictionModel
    controller: Controller
    observer: SlipObserver | None = None
    x_r: float = 1.0

    @property
    def n_z(self) -> int:
        return self.friction.n_states

    @property
    def n_states(self) -> int:
        return 3 + self.n_z + (1 if self.observer is not None else 0)

    def initial_state(self, x0: float = 0.0, v0: float = 0.0, v_s0: float = 0.0) -> NDArray:
        """At rest by default; the observer starts believing there is no slip."""
        y = np.zeros(self.n_states)
        y[:3] = x0, v0, v_s0
        y[3 : 3 + self.n_z] = self.friction.z0()
        if self.observer is not None:
            y[-1] = self.observer.w0(x0, v0)
        return y

    def signals(self, y: NDArray) -> dict[str, NDArray]:
        """Control, traction and the slip estimate at states y (shape (n_states,) or (n, N))."""
        y = np.asarray(y, dtype=float)
        x, v, vs = y[0], y[1], y[2]
        z = np.moveaxis(y[3 : 3 + self.n_z], 0, -1) if self.n_z else None
        if self.observer is not None:
            vs_hat = self.observer.estimate(x, v, y[-1])
            vs_used = vs_hat
        else:
            vs_hat = None
            vs_used = vs
        u = self.controller(self.x_r, x, v, vs_used)
        hold = u / self.plant.c
        a = self.friction.force(vs, z, v=v, hold=hold)
        return {"u": u, "hold": hold, "f": a, "v_s_hat": vs_hat, "z": z}

    def rhs(self, t: float, y: NDArray) -> NDArray:
        s = self.signals(y)
        dy = np.empty_like(y)
        dy[0] = y[1]
        dy[1] = s["f"]
        dy[2] = self.plant.c * (s["hold"] - s["f"])
        if self.n_z:
            dy[3 : 3 + self.n_z] = self.friction.dz(y[2], s["z"])
        if self.observer is not None:
            dy[-1] = self.observer.dw(y[0], y[1], y[-1], s["u"])
        return dy

    def integrate(
        self,
        t_eval: NDArray,
        y0: NDArray | None = None,
        *,
        method: str = "LSODA",
        rtol: float = 1e-8,
        atol: float = 1e-10,
        max_step: float | None = None,
        bound: float = 1e8,
    ) -> NDArray:
        """States at the times ``t_eval`` [s], shape (n_states, len(t_eval)).

        LSODA switches to a stiff (BDF) method where the friction is stiff (LuGre, sharp
        soft Coulomb, the observer) and back. ``max_step`` defaults to the output interval,
        so the solver cannot step over a narrow stick band. A state beyond ``bound`` or a
        solver failure raises SimulationError.
        """
        t_eval = np.asarray(t_eval, dtype=float)
        y0 = self.initial_state() if y0 is None else np.asarray(y0, dtype=float)
        if max_step is None:
            max_step = float(np.min(np.diff(t_eval))) if len(t_eval) > 1 else np.inf

        def runaway(t: float, y: NDArray) -> float:
            return bound - np.max(np.abs(y))

        runaway.terminal = True
        sol = solve_ivp(
            self.rhs,
            (t_eval[0], t_eval[-1]),
            y0,
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            events=runaway,
        )
        if sol.status == 1:
            raise SimulationError(
                f"state ran away past {bound:g} at t = {sol.t_events[0][0]:.4g} s: "
                "the closed loop diverged numerically"
            )
        if sol.status != 0:
            raise SimulationError(f"solve_ivp ({method}) failed: {sol.message}")
        if not np.all(np.isfinite(sol.y)):
            raise SimulationError("the analytic simulation produced NaN or inf")
        return sol.y
