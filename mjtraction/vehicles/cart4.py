"""The MuJoCo four-wheel cart, one case: a step-level :class:`Cart4` and the closed loop on it.

``Cart4(case, params)`` compiles models/scene4.xml for the case (:mod:`.model`), settles it
into its suspension and soft contacts, stores that pose as the ``home`` keyframe, and then,
like :class:`mjtraction.engines.cart.Cart`, ``reset()`` / ``step(torque)`` drive it from
one's own loop and ``run()`` runs the case's closed loop (its ``controller`` and
``observer``, sampled at its ``control_dt``), returning a :class:`~.result.Cart4Result`.

What the controller sees: the chassis position x = qpos and velocity v = q̇ along the road
(world x), and per driven wheel the sensed slip r ω_i − v (ω_i the wheel's joint speed, what
an encoder on the axle reads). With an open differential the law gets the mean slip of the
driven wheels and its u drives the total torque τ = J u / r (J the drive inertia,
:meth:`Cart4Params.drive_inertia`), half of an axle's share to each wheel; with
independent wheel torques each driven wheel runs its own copy of the law (own state) on its
own slip and gets τ_i = J u_i / (r n) of the n driven wheels.

Traction (contact ``"native"``): MuJoCo's own contact friction, each wheel's μ the case's
g·μmax / g times the side's ``split`` scale (a split-μ road: left, right).

Traction (contact ``"injected"``): the wheel contacts carry only normal force (condim 1)
and the case's friction model acts per wheel through MuJoCo's passive callback (one
dispatcher for all carts, :mod:`mjtraction.engines.callback`, as the Cart uses it): at
wheel i the force F_i = N_i·a_i/g along the heading at the contact point, a_i the model's
traction per unit mass at the wheel's contact-point slip (:mod:`.wheels`). N_i is the
normal force of MuJoCo's contact solver **from the previous physics step**: the passive
callback runs before this step's constraint forces are solved. Stick models
(``needs_hold``) get the force that would hold the wheel from MuJoCo's dynamics (mass
matrix, bias, springs, actuators, the previous step's constraint forces; :mod:`.wheels`),
not from the reduced model's hold = u/c, so sticking stays right with load transfer or a
brake; each wheel has its own discrete stick correction. A dynamic friction state z_i
advances once per physics step after mj_step with the slip the callback saw. Lateral
contact forces are zero in this mode: straight-line runs only (use native contact for yaw).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from mjtraction.case import Case, Trajectory, whole_multiple
from mjtraction.closedloop import RUNAWAY, ClosedLoop
from mjtraction.engines import callback
from mjtraction.engines.cartmodel import CONTACTS, NativeContact
from mjtraction.errors import Diverged, SimulationError
from mjtraction.params import check_finite, check_positive
from mjtraction.vehicles.model import actuator_wheels, build_cart4
from mjtraction.vehicles.native import native_schedule
from mjtraction.vehicles.params import (
    WHEELS,
    Cart4Params,
    check_differential,
    check_split,
    driven_wheels,
)
from mjtraction.vehicles.result import Cart4Result
from mjtraction.vehicles.wheels import WheelSet, stick_solve

__all__ = ["Cart4", "simulate_cart4"]

SETTLE_TIME = 1.0  # [s] suspension and contacts settle before t = 0 (decay time 0.066 s
# measured on the soft native normal: 0.5 s left 4.6e-4 N of the weight unsettled, 1 s 2e-7 N)
INTEGRATORS4 = ("Euler", "implicitfast")  # one passive-callback call per step


@dataclass(slots=True)
class _State:
    k: int = 0  # physics steps since reset
    z: list = dataclasses.field(default_factory=list)  # friction state per wheel
    u: list = dataclasses.field(default_factory=list)  # held drive per law copy [m/s²]
    q: list = dataclasses.field(default_factory=list)  # law state per copy
    w: list = dataclasses.field(default_factory=list)  # observer state per copy
    v_s_hat: float = math.nan
    phase: int = 0
    calls: int = 0
    ready: bool = False  # the callback applies traction (False while reset measures N)


class Cart4:
    """The MuJoCo four-wheel cart of one case (module doc).

    params: the vehicle (default :class:`Cart4Params`)
    drive: 'rear' (default), 'front' or 'all'; differential: 'open' or 'independent'
    contact: 'injected' (default) or 'native'
    split: (left, right) friction scale factors [-] of a split-μ road, None: uniform
    brake: dry-friction brake torque on every wheel [N m] (joint frictionloss), default 0
    v0: initial speed [m/s], the wheels rolling (ω = v0 / r)
    physics_dt: MuJoCo's step [s]; integrator: 'Euler' or 'implicitfast'
    """

    def __init__(
        self,
        case: Case,
        params: Cart4Params | None = None,
        *,
        drive: str = "rear",
        differential: str = "open",
        contact: str = "injected",
        split: tuple[float, float] | None = None,
        brake: float = 0.0,
        v0: float = 0.0,
        physics_dt: float = 1e-3,
        integrator: str = "Euler",
        native: NativeContact | None = None,
    ) -> None:
        if not isinstance(case, Case):
            raise TypeError(f"case must be a Case, got {type(case).__name__}")
        p = Cart4Params() if params is None else params
        if not isinstance(p, Cart4Params):
            raise ValueError(f"params must be a Cart4Params, got {p!r}")
        if contact not in CONTACTS:
            raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
        if integrator not in INTEGRATORS4:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS4)} for cart4")
        driven = driven_wheels(drive)
        check_differential(differential)
        split = check_split(split)
        dt = check_positive("physics_dt", physics_dt)
        self.v0 = check_finite("v0", v0)
        self.output_every = whole_multiple("output_dt", case.output_dt, "physics_dt", dt)
        self.control_every = (
            1
            if case.control_dt is None
            else whole_multiple("control_dt", case.control_dt, "physics_dt", dt)
        )
        self.case, self.params, self.contact = case, p, contact
        self.drive, self.differential, self.split = drive, differential, split
        self.model = build_cart4(
            p,
            drive=drive,
            differential=differential,
            contact=contact,
            mu=case.plant.g_mu_max / p.g,
            split=split,
            brake=brake,
            u_max=case.controller.u_max,
            dt=dt,
            integrator=integrator,
            native=native,
        )
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.wheels = WheelSet(m, p.radius)
        self.r, self.mass = p.radius, p.mass
        self.inertia = p.drive_inertia(drive)  # J [kg m²]
        self.c = p.c(drive)
        self.torque_per_u = self.inertia / self.r  # τ = J u / r, the total drive torque
        self.driven = tuple(WHEELS.index(w) for w in driven)
        acts = actuator_wheels(drive, differential)
        self.actuators = tuple(acts)
        self._act_ids = [int(m.actuator(a).id) for a in acts]
        self._share = [len(ws) / len(driven) for ws in acts.values()]  # of τ
        self._act_dofs = [
            [(self.wheels.spin_dofs[WHEELS.index(w)], 1.0 / len(ws)) for w in ws]
            for ws in acts.values()
        ]
        self._limits = [
            (float(m.actuator_ctrlrange[i, 0]), float(m.actuator_ctrlrange[i, 1]))
            if m.actuator_ctrllimited[i]
            else (-math.inf, math.inf)
            for i in self._act_ids
        ]
        fr = case.friction
        scales = [1.0] * 4 if split is None else [split[0 if w[1] == "l" else 1] for w in WHEELS]
        self.frictions = [
            fr if s == 1.0 else dataclasses.replace(fr, level=fr.level * s) for s in scales
        ]
        self.loop = ClosedLoop.of_cases([case], c=self.c, physics_dt=dt, lanes=False)
        self._laws = len(self.driven) if differential == "independent" else 1
        self._s = _State()
        self.normal = np.zeros(4)  # N_i [N], the last constraint solve's
        self.slip = np.zeros(4)  # contact-point slip [m/s], the last callback's
        self.traction = np.zeros(4)  # F_i [N] along the heading, the last step's
        self._qfrc_c = np.zeros(m.nv)  # the last solve's constraint force
        self.passive = self._make_passive()
        self._settle()
        callback.register(self)
        self.reset()
        self._schedule = (
            native_schedule(m, self.data, self.wheels, p, case.plant.g_mu_max / p.g, split, native)
            if contact == "native"
            else None
        )
        if contact == "injected":
            self._check_stable(dt)

    # -- state ------------------------------------------------------------------------
    def _settle(self) -> None:
        m, d = self.model, self.data
        key = m.key("home").id
        mujoco.mj_resetDataKeyframe(m, d, key)
        with callback.exclusive():  # no passive callback at all: no traction
            for _ in range(max(1, round(SETTLE_TIME / m.opt.timestep))):
                mujoco.mj_step(m, d)
        home = d.qpos.copy()
        home[0:2] = 0.0
        for w in WHEELS:
            home[m.jnt_qposadr[m.joint(f"spin_{w}").id]] = 0.0
        m.key_qpos[key] = home
        m.key_qvel[key] = 0.0
        m.key_ctrl[key] = 0.0
        self._key = key

    def reset(self) -> dict[str, float]:
        """Back to t = 0: the home keyframe (moving at v0), initial law/observer/friction
        states; the normal forces are measured at this state. Returns the observations."""
        m, d, s, loop = self.model, self.data, self._s, self.loop
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        d.qvel[0] = self.v0
        for dof in self.wheels.spin_dofs:
            d.qvel[dof] = self.v0 / self.r
        s.k, s.phase, s.v_s_hat, s.ready = 0, 0, math.nan, False
        s.z = [f.scalar_z0() for f in self.frictions]
        s.u = [0.0] * self._laws
        s.q = [loop.q0() for _ in range(self._laws)]
        s.w = [loop.w0(0.0, self.v0) for _ in range(self._laws)]
        with callback.shared():
            mujoco.mj_forward(m, d)  # no traction yet: the normal forces at rest
            self.wheels.normal_forces(d, self.normal)
            self._qfrc_c[:] = d.qfrc_constraint
            s.ready = True
            mujoco.mj_forward(m, d)
        return self.observe()

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._s.k * self.model.opt.timestep

    def observe(self) -> dict[str, float]:
        """x [m], v [m/s], yaw [rad], per wheel the joint speed spin_<w> [rad/s] at the
        present state; n_<w> [N] and slip_<w> [m/s] of the last step (its solve, its
        callback)."""
        d = self.data
        out = {"x": float(d.qpos[0]), "v": float(d.qvel[0]), "yaw": _yaw(d.qpos[3:7])}
        for i, w in enumerate(WHEELS):
            out[f"spin_{w}"] = float(d.qvel[self.wheels.spin_dofs[i]])
            out[f"n_{w}"] = float(self.normal[i])
            out[f"slip_{w}"] = float(self.slip[i])
        return out

    def _check_stable(self, dt: float) -> None:
        """The stable explicit step of the friction model at each wheel's c_i = A_ii N_i/g."""
        d, ws = self.data, self.wheels
        with callback.shared():
            mujoco.mj_forward(self.model, d)
        G = ws.jacobians(d).copy()
        X = np.zeros_like(G)
        mujoco.mj_solveM(self.model, d, X, G)
        c_i = np.einsum("ij,ij->i", G, X) * self.normal / self.params.g
        limit = min(f.max_stable_dt(float(c)) for f, c in zip(self.frictions, c_i, strict=True))
        fr = self.case.friction
        if not fr.needs_hold and not fr.n_states:
            # Explicit Euler on v̇_s = −c_i φ'(0) v_s is stable iff c_i φ'(0) dt < 2.
            h, force, v = 1e-7, fr.scalar_force(), max(abs(self.v0), 1e-3)
            for f, c in zip(self.frictions, c_i, strict=True):
                force = f.scalar_force()
                slope = (force(h, 0.0, v, 0.0) - force(-h, 0.0, v, 0.0)) / (2 * h)
                if slope > 0:
                    limit = min(limit, 2.0 / (float(c) * slope))
        if dt >= limit:
            raise ValueError(
                f"physics_dt = {dt:g} s is at or above the stable step of "
                f"{self.case.friction.name} friction at the stiffest wheel (c = "
                f"{max(c_i):.3g}), {limit:.4g} s: take a smaller physics_dt"
            )

    # -- the passive callback -------------------------------------------------------------
    def _make_passive(self):
        m, d, s, ws = self.model, self.data, self._s, self.wheels
        injected = self.contact == "injected"
        g, dt = self.params.g, m.opt.timestep
        slip, normal, F = self.slip, self.normal, self.traction
        forces = [f.scalar_force() for f in self.frictions]
        fr = self.case.friction
        needs_hold = fr.needs_hold
        k_stick = float(getattr(fr, "stick_rate", 0.0) or 0.0) if needs_hold else 0.0
        bias, b = np.zeros(m.nv), np.zeros(m.nv)
        mb, X = np.zeros((1, m.nv)), np.zeros((4, m.nv))
        qfrc_c, act_dofs = self._qfrc_c, self._act_dofs
        act_ids, limits = self._act_ids, self._limits
        zero3, fvec = np.zeros(3), np.zeros(3)
        A = np.zeros((4, 4))

        def force_of(i: int, hold: float) -> float:
            n = normal[i]
            if n <= 0.0:
                return 0.0
            hold_n = g * hold / n
            if k_stick > 0.0:
                c_i = A[i, i] * n / g
                hold_n += (min(k_stick, 1.0 / (c_i * dt)) - k_stick) * slip[i]
            return n * forces[i](slip[i], s.z[i], float(d.qvel[0]), hold_n) / g

        def passive() -> None:
            s.calls += 1
            ws.slips(d, slip)
            if not injected or not s.ready:
                return
            if needs_hold:
                G = ws.jacobians(d)
                mujoco.mj_rne(m, d, 0, bias)
                np.subtract(d.qfrc_passive, bias, out=b)
                np.add(b, qfrc_c, out=b)
                for a, dofs in zip(act_ids, act_dofs, strict=True):
                    lo, hi = limits[act_ids.index(a)]
                    tau = min(max(float(d.ctrl[a]), lo), hi)
                    for dof, coef in dofs:
                        b[dof] += coef * tau
                mujoco.mj_solveM(m, d, mb, b.reshape(1, -1))
                mujoco.mj_solveM(m, d, X, G)
                np.matmul(G, X.T, out=A)
                stick_solve(A, G @ mb[0], F, force_of)
            else:
                v = float(d.qvel[0])
                for i in range(4):
                    n = normal[i]
                    F[i] = n * forces[i](slip[i], s.z[i], v, 0.0) / g if n > 0.0 else 0.0
            e = ws.e
            for i in range(4):
                fvec[0], fvec[1] = F[i] * e[0], F[i] * e[1]
                mujoco.mj_applyFT(m, d, fvec, zero3, ws.points[i], ws.bodies[i], d.qfrc_passive)

        return passive

    # -- stepping -----------------------------------------------------------------------
    def step(self, torque: Any) -> dict[str, float]:
        """One physics step. torque: the total drive torque τ [N m] (split over the
        actuators as the drive does) or one torque per actuator (:attr:`actuators`)."""
        t = np.atleast_1d(np.asarray(torque, dtype=float))
        if t.shape not in ((1,), (len(self.actuators),)) or not np.all(np.isfinite(t)):
            raise ValueError(
                f"torque must be one finite number or {len(self.actuators)} (one per actuator "
                f"{', '.join(self.actuators)}), got {torque!r}"
            )
        ctrl = [float(t[0]) * sh for sh in self._share] if t.shape == (1,) else list(t)
        with callback.shared():
            self._steps(1, ctrl)
        return self.observe()

    def _steps(self, n: int, ctrl: list | None = None, log: list | None = None) -> None:
        """n physics steps: the closed loop (ctrl None) or fixed actuator torques [N m]."""
        m, d, s, loop, ws = self.model, self.data, self._s, self.loop, self.wheels
        dt, every, r, tq = m.opt.timestep, self.control_every, self.r, self.torque_per_u
        driven, spin = self.driven, ws.spin_dofs
        advances = [f.scalar_advance() for f in self.frictions]
        injected, inv_m = self.contact == "injected", 1.0 / self.mass
        uses, schedule = self._laws, self._schedule
        for _ in range(n):
            x, v = float(d.qpos[0]), float(d.qvel[0])
            if ctrl is None:
                if not (abs(x) < RUNAWAY and abs(v) < RUNAWAY):
                    self._diverged(s.k, f"state ran away (x={x:g}, v={v:g})")
                if s.phase == 0:
                    sensed = [r * float(d.qvel[spin[i]]) - v for i in driven]
                    slips = [sum(sensed) / len(sensed)] if uses == 1 else sensed
                    for j in range(uses):
                        s.u[j], s.q[j], s.w[j], s.v_s_hat = loop.sample(
                            s.k * dt, x, v, slips[j], s.q[j], s.w[j]
                        )
                    taus = (
                        [tq * s.u[0] * sh for sh in self._share]
                        if uses == 1
                        else [tq * uj / uses for uj in s.u]
                    )
                    for a, tau, (lo, hi) in zip(self._act_ids, taus, self._limits, strict=True):
                        d.ctrl[a] = min(max(tau, lo), hi)
                s.phase = s.phase + 1 if s.phase + 1 < every else 0
            else:
                for a, tau, (lo, hi) in zip(self._act_ids, ctrl, self._limits, strict=True):
                    d.ctrl[a] = min(max(tau, lo), hi)
            if schedule is not None:
                schedule()
            calls = s.calls
            mujoco.mj_step(m, d)
            if s.calls == calls:
                raise SimulationError(
                    "MuJoCo's passive callback did not run for this cart: something replaced "
                    "mjtraction's callback (mujoco.set_mjcb_passive) while it was stepping"
                )
            for i, adv in enumerate(advances):
                if adv is not None:
                    s.z[i] = adv(float(self.slip[i]), s.z[i], dt)
            ws.normal_forces(d, self.normal)
            if injected:
                self._qfrc_c[:] = d.qfrc_constraint
            else:
                ws.tractions(d, self.traction)
            if log is not None and s.k % self.output_every == 0:
                mean_slip = sum(float(self.slip[i]) for i in driven) / len(driven)
                u = sum(s.u) / len(s.u)
                log.append(
                    (x, v, mean_slip, u, float(self.traction.sum()) * inv_m, s.v_s_hat,
                     self.normal[0] + self.normal[1], self.normal[2] + self.normal[3],
                     *self.slip, _yaw(d.qpos[3:7]))
                )  # fmt: skip
            s.k += 1
            if s.k % 256 == 0:
                self._check_warnings()

    def run(self) -> Cart4Result:
        """Simulate case.duration from the present state, sampled every output_dt (t from 0)."""
        case, s = self.case, self._s
        steps = (case.n_samples - 1) * self.output_every + 1
        s.phase = 0
        k0, s.k = s.k, 0
        log: list = []
        try:
            with callback.shared():
                self._steps(steps, None, log)
            self._check_warnings()
        finally:
            s.k += k0
        cols = np.array(log).T
        if not np.all(np.isfinite(cols[:5])):
            self._diverged(s.k, "the trajectory has NaN or inf")
        traj = Trajectory(
            t=case.t, x=cols[0], v=cols[1], v_s=cols[2], u=cols[3], f=cols[4],
            v_s_hat=None if case.observer is None else cols[5], case=case,
            engine=f"mujoco-cart4-{self.contact}",
        )  # fmt: skip
        return Cart4Result(
            trajectory=traj,
            n_front=cols[6],
            n_rear=cols[7],
            slip=dict(zip(WHEELS, cols[8:12], strict=True)),
            yaw=cols[12],
        )

    def _check_warnings(self) -> None:
        bad = [
            mujoco.mjtWarning(i).name
            for i in (
                mujoco.mjtWarning.mjWARN_BADQACC,
                mujoco.mjtWarning.mjWARN_BADQPOS,
                mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_CNSTRFULL,
            )
            if self.data.warning[int(i)].number > 0
        ]
        if bad:
            self._diverged(self._s.k, "MuJoCo warned: " + ", ".join(bad))

    def _diverged(self, k: int, why: str) -> None:
        t = k * self.model.opt.timestep
        raise Diverged(f"MuJoCo cart4 simulation diverged (at t = {t:.6g} s): {why}", t)


def _yaw(quat) -> float:
    w, x, y, z = (float(q) for q in quat)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def simulate_cart4(case: Case, params: Cart4Params | None = None, **options: Any) -> Cart4Result:
    """Run ``case`` on the MuJoCo four-wheel cart (options: those of :class:`Cart4`)."""
    return Cart4(case, params, **options).run()
