r"""The reduced (analytic) model of the four-wheel cart: longitudinal dynamics, per-axle slip
and friction, quasi-static load transfer; integrated with SciPy's ``solve_ivp``.

Derivation (straight road, left and right alike, so each axle a ∈ {f, r} is one wheel pair
with spin speed ω_a; x forward, z up, the centre of mass at height h, l_f behind the front
axle and l_r ahead of the rear one, L = l_f + l_r, total mass m):

1. Translation of the whole vehicle: the only horizontal external forces are the axles'
   tractions F_f, F_r [N], so m v̇ = F_f + F_r, a := v̇.
2. Spin of axle a (both wheels, spin inertia J_a = 2 (I_w + armature on a driven axle)):
   J_a ω̇_a = τ_a − r F_a, τ_a the axle's drive torque. With the slip v_s,a = r ω_a − v,
   v̇_s,a = r (τ_a − r F_a) / J_a − a   (for one driven axle and F = m a this is the
   paper's eq. 17, v̇_s = u − c a with u = r τ / J and c = 1 + m r² / J).
3. Vertical force and pitch moment, quasi-static (no pitch or heave acceleration, the
   suspension settled): N_f + N_r = m g, and moments about the centre of mass,
   N_r l_r − N_f l_f − (F_f + F_r) h = 0 (the tractions act at the ground, h below it).
   With F_f + F_r = m a:
       N_f = m g l_r / L − m a h / L,    N_r = m g l_f / L + m a h / L.
   Neglected: the wheels' spin angular momentum, whose rate Σ I_w ω̇ adds I a / r to the
   pitch moment (relative size Σ I_w / (m r h), 0.5 % at the defaults; armature, a rotor
   fixed in the chassis in MuJoCo's joint-space model, has no such reaction), and the
   change of h with pitch and sag.
4. Friction per axle: F_a = N_a φ_a / g, φ_a = the case's friction model's traction per
   unit mass at the axle's slip (its level g μ is the traction per unit mass at the
   paper's normal force m g, so F = μ N). Inserting 3 into 1:
       m a = (m g l_r / L − m a h / L) φ_f / g + (m g l_f / L + m a h / L) φ_r / g
       ⇒  a = (l_r φ_f + l_f φ_r) / (L + h (φ_f − φ_r) / g),
   explicit in the state: no algebraic loop. The denominator stays positive while
   h |φ_f − φ_r| < g L; a negative N (a wheel lifting) ends the run with an error.
5. Drive: the law gives u [m/s²]; τ = J u / r with J the drive inertia (driven axles), split
   to each driven axle in proportion to its wheels (open differential). With independent
   wheel torques each axle's wheels run the law on the axle's own slip.

State y = [x, v, v_s,f, v_s,r, z_f..., z_r...]; dynamic friction states evolve by the
model's dz per axle. Stick models (``needs_hold``: coulomb, hysteresis) are refused: their
hold is a two-axle complementarity problem that this smooth model does not solve (MuJoCo's
injected contact does, mjtraction.vehicles.wheels); use e.g. soft-coulomb or lugre.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from mjtraction.case import Case, Trajectory
from mjtraction.closedloop import RUNAWAY, ClosedLoop
from mjtraction.errors import Diverged, SimulationError
from mjtraction.vehicles.params import WHEELS, Cart4Params, check_differential, driven_wheels
from mjtraction.vehicles.result import Cart4Result

__all__ = ["Reduced4", "simulate_reduced4"]


class Reduced4:
    """The reduced four-wheel model of one case (module doc); :meth:`rhs` is dy/dt."""

    def __init__(
        self,
        case: Case,
        params: Cart4Params | None = None,
        *,
        drive: str = "rear",
        differential: str = "open",
        v0: float = 0.0,
    ) -> None:
        if not isinstance(case, Case):
            raise TypeError(f"case must be a Case, got {type(case).__name__}")
        p = Cart4Params() if params is None else params
        if not isinstance(p, Cart4Params):
            raise ValueError(f"params must be a Cart4Params, got {p!r}")
        driven = driven_wheels(drive)
        check_differential(differential)
        fr = case.friction
        if fr.needs_hold:
            raise ValueError(
                f"the reduced four-wheel model does not resolve sticking; {fr.name} friction "
                "needs it (use soft-coulomb, lugre, adhesion, ...; MuJoCo's cart4 takes any)"
            )
        if case.observer is not None or case.controller.sampled or case.control_dt is not None:
            raise ValueError(
                "the reduced four-wheel model runs memoryless laws in continuous time: no "
                "observer, no control_dt (the MuJoCo cart4 takes them)"
            )
        self.case, self.params, self.drive, self.differential = case, p, drive, differential
        self.v0 = float(v0)
        self.loop = ClosedLoop.of_cases([case], lanes=False)
        self.driven_axles = tuple(a for a in ("f", "r") if any(w[0] == a for w in driven))
        self.J = {
            a: 2.0 * (p.wheel_inertia + (p.armature if a in self.driven_axles else 0.0))
            for a in ("f", "r")
        }
        self.torque_per_u = p.drive_inertia(drive) / p.radius
        self.n_z = fr.n_states
        self._force = fr.scalar_force()

    # -- pieces ----------------------------------------------------------------------------
    def y0(self) -> np.ndarray:
        y = np.zeros(4 + 2 * self.n_z)
        y[1] = self.v0
        if self.n_z:
            z0 = np.reshape(self.case.friction.z0(()), (self.n_z,))
            y[4 : 4 + self.n_z] = z0
            y[4 + self.n_z :] = z0
        return y

    def _z(self, y: np.ndarray, axle: int):
        if not self.n_z:
            return 0.0
        z = y[4 + axle * self.n_z : 4 + (axle + 1) * self.n_z]
        return float(z[0]) if self.n_z == 1 else z

    def drive_torques(self, t: float, y: np.ndarray) -> tuple[float, float, float]:
        """(τ_f, τ_r [N m], u [m/s²]) at state y: the law (saturated) and the split."""
        x, v, sf, sr = y[0], y[1], y[2], y[3]
        slips = {"f": sf, "r": sr}
        axles, sample = self.driven_axles, self.loop.sample
        if self.differential == "open":
            vs = sum(slips[a] for a in axles) / len(axles)
            u = sample(t, x, v, vs, None, math.nan)[0]
            us = {a: u for a in axles}
        else:
            us = {a: sample(t, x, v, slips[a], None, math.nan)[0] for a in axles}
            u = sum(us.values()) / len(us)
        per_axle = self.torque_per_u / len(axles)  # each driven axle has two of the wheels
        return (
            per_axle * us.get("f", 0.0) if "f" in axles else 0.0,
            per_axle * us.get("r", 0.0) if "r" in axles else 0.0,
            u,
        )

    def forces(self, y: np.ndarray) -> tuple[float, float, float, float, float]:
        """(a [m/s²], N_f, N_r, F_f, F_r [N]) at state y: steps 3-4 of the module doc."""
        p = self.params
        v, g, L, h = y[1], p.g, p.wheelbase, p.cg_height
        phi_f = self._force(y[2], self._z(y, 0), v, 0.0)
        phi_r = self._force(y[3], self._z(y, 1), v, 0.0)
        a = (p.cg_rear * phi_f + p.cg_front * phi_r) / (L + h * (phi_f - phi_r) / g)
        m = p.mass
        n_f = m * g * p.cg_rear / L - m * a * h / L
        n_r = m * g * p.cg_front / L + m * a * h / L
        if n_f < 0.0 or n_r < 0.0:
            raise SimulationError(
                f"an axle lifts off (N_f = {n_f:.4g} N, N_r = {n_r:.4g} N): the quasi-static "
                "load transfer no longer holds"
            )
        return a, n_f, n_r, n_f * phi_f / g, n_r * phi_r / g

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        r = self.params.radius
        tau_f, tau_r, _ = self.drive_torques(t, y)
        a, _, _, F_f, F_r = self.forces(y)
        dy = np.empty_like(y)
        dy[0] = y[1]
        dy[1] = a
        dy[2] = r * (tau_f - r * F_f) / self.J["f"] - a
        dy[3] = r * (tau_r - r * F_r) / self.J["r"] - a
        if self.n_z:
            fr, nz = self.case.friction, self.n_z
            for axle in (0, 1):
                z = y[4 + axle * nz : 4 + (axle + 1) * nz]
                dy[4 + axle * nz : 4 + (axle + 1) * nz] = np.ravel(fr.dz(y[2 + axle], z))
        return dy

    # -- the whole case ---------------------------------------------------------------------
    def run(self, *, method: str = "LSODA", rtol: float = 1e-8, atol: float = 1e-10):
        """Integrate case.duration; a :class:`Cart4Result` sampled every output_dt."""
        case = self.case
        t = case.t

        def runaway(_t, y):
            return RUNAWAY - np.max(np.abs(y))

        runaway.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads the event's flag
        sol = solve_ivp(
            self.rhs,
            (0.0, float(t[-1])),
            self.y0(),
            method=method,
            t_eval=t,
            rtol=rtol,
            atol=atol,
            max_step=case.output_dt,
            events=runaway,
        )
        if sol.status == 1:
            t_run = float(sol.t_events[0][0])
            raise Diverged(f"state ran away past {RUNAWAY:g} at t = {t_run:.4g} s", t_run)
        if sol.status != 0:
            raise SimulationError(f"solve_ivp ({method}) failed: {sol.message}")
        y = sol.y
        u, f, n_f, n_r = (np.empty(len(t)) for _ in range(4))
        for k in range(len(t)):
            _, _, u[k] = self.drive_torques(float(t[k]), y[:, k])
            f[k], n_f[k], n_r[k], _, _ = self.forces(y[:, k])
        axles = self.driven_axles
        mean_slip = sum(y[2 if a == "f" else 3] for a in axles) / len(axles)
        traj = Trajectory(
            t=t, x=y[0], v=y[1], v_s=mean_slip, u=u, f=f, v_s_hat=None, case=case,
            engine="analytic-cart4",
        )  # fmt: skip
        slip = {w: y[2] if w[0] == "f" else y[3] for w in WHEELS}
        return Cart4Result(traj, n_f, n_r, slip, np.zeros(len(t)))


def simulate_reduced4(case: Case, params: Cart4Params | None = None, **options) -> Cart4Result:
    """Run ``case`` on the reduced four-wheel model (options: drive, differential, v0)."""
    return Reduced4(case, params, **options).run()
