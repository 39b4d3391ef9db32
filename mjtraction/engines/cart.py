"""The MuJoCo engine, one cart: a step-level :class:`Cart` and the closed loop run on it.

``Cart(case)`` compiles the MJCF cart for the case (:mod:`mjtraction.engines.cartmodel`),
settles it into its soft contacts where it has any (native contact, or ``wheel_contacts=True``;
injected mode is contact-free by default) and stores that pose as the model's ``home``
keyframe. Then:

- ``reset()`` and ``step(torque)`` drive it from your own loop: one physics step with the
  drive torque τ [N m] (clamped to the motor's ``ctrlrange``), returning the named
  observations of the MJCF's sensors (``cart_pos`` [m], ``cart_vel`` [m/s], ``axle_vel``
  [rad/s], ``drive_torque`` [N m]) at the new state;
- ``closed_loop_step()`` is one physics step of the case's own closed loop (law, observer,
  at the case's ``control_dt``), and ``run()`` is the whole case, logged as a
  :class:`~mjtraction.case.Trajectory` every ``output_dt``.

Traction (contact ``"injected"``): the case's friction model acts through MuJoCo's passive
callback (:mod:`mjtraction.engines.callback` dispatches it to this cart's data only), +m·a on
the slide joint and −r·m·a on the axle, from the state at the start of the step. A dynamic
model's state z advances once per physics step, after mj_step, with the slip velocity the
callback saw (exact for frozen slip). The callback is a pure function of (qvel, z, hold):
extra mj_forward calls (rendering, RK4 stages) recompute the same force and change nothing.

Discrete-time details (each matters for agreement with the analytic engine):

- MuJoCo's Euler step is semi-implicit: v_{k+1} = v_k + dt·v̇(q_k, v_k), so the slip obeys
  v_s,k+1 = v_s,k + dt·(u_k − c·a_k) exactly, with a_k computed from the state at step k.
- ``needs_hold`` models get hold = u/c with the model's c (u = τ·r/J of the applied torque)
  and the discrete stick correction of :mod:`mjtraction.closedloop`.

Everything that evolves (MuJoCo's state, z, the law's state, the observer's w, the held u)
is in :meth:`Cart.get_state`; :meth:`Cart.set_state` continues bit-identically.
"""

from __future__ import annotations

import contextlib
import math
import threading
from typing import Any

import mujoco
import numpy as np

from mjtraction.case import Case, Trajectory, whole_multiple
from mjtraction.closedloop import RUNAWAY, ClosedLoop
from mjtraction.engines import callback, cartmodel, contactpairs, failures
from mjtraction.engines import compiled as _compiled
from mjtraction.engines.cartmodel import (
    CONTACTS,
    SENSORS,
    NativeContact,
    build_model,
    physical_params,
)
from mjtraction.engines.loopstate import LoopState, assign_state, copy_state
from mjtraction.engines.paths import warn_native_friction
from mjtraction.engines.roadforces import road_passive
from mjtraction.errors import SimulationError
from mjtraction.params import PhysicalParams, check_positive

__all__ = ["Cart", "simulate_mujoco"]

SETTLE_TIME = 0.3  # [s] the cart sinks into its soft contacts before t = 0
WARNINGS_EVERY = _compiled.CHUNK  # physics steps between checks of MuJoCo's warning counters


class Cart:
    """The MuJoCo cart of one case, stepped one physics step at a time (see module doc).

    contact: 'injected' (case.friction through the passive callback) or 'native'
        (MuJoCo's contact friction, μ = g_mu_max / g; a case.friction of its own warns once)
    physics_dt: MuJoCo's time step [s]; case.output_dt and case.control_dt must be whole
        multiples of it
    physical: the physical cart; default m = 1 kg, r = 0.1 m, g = 9.81, J from c
    integrator: 'Euler' (default), 'implicitfast' or 'RK4' (passive-callback forces are
        explicit in every integrator, google-deepmind/mujoco #2433; under RK4 the friction
        state is frozen over the four stages and the logged f is the last stage's)
    native: contact settings for 'native' (default :class:`NativeContact`; a dict of its
        fields is taken as ``NativeContact(**native)``)
    compiled: True compiles the closed loop (:mod:`mjtraction.engines.compiled`; a ValueError
        says why where it cannot), False steps it from Python, None (default) compiles once this
        structure has run ``compiled.AUTO_STEPS`` steps. Bit-identical; Trajectory.path says.
    wheel_contacts: simulate MuJoCo's wheel-floor contacts. None (default): only for
        'native'; 'injected' is then contact-free (no ``lift`` joint, no contact pipeline,
        the weight carried analytically as the traction assumes: about 2x faster physics,
        the same x, v, ω and traction to rounding; cartmodel.build_model derives why).
        True with 'injected': frictionless condim-1 contacts carry the weight (the model
        before contact-free mode). False with 'native' is refused.
    """

    def __init__(
        self,
        case: Case,
        *,
        contact: str = "injected",
        physics_dt: float = 1e-3,
        physical: PhysicalParams | None = None,
        integrator: str = "Euler",
        native: NativeContact | dict[str, Any] | None = None,
        compiled: bool | None = None,
        wheel_contacts: bool | None = None,
    ) -> None:
        if not isinstance(case, Case):
            raise TypeError(f"case must be a Case, got {type(case).__name__}")
        if contact not in CONTACTS:
            raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
        dt = check_positive("physics_dt", physics_dt)
        native = NativeContact.of(native)  # a mapping of its fields too
        self.output_every = whole_multiple("output_dt", case.output_dt, "physics_dt", dt)
        self.control_every = (
            1
            if case.control_dt is None
            else whole_multiple("control_dt", case.control_dt, "physics_dt", dt)
        )
        self.case, self.contact = case, contact
        self.physical = physical_params(case, physical)
        self.model = build_model(
            self.physical,
            contact,
            dt=dt,
            integrator=integrator,
            native=native,
            u_max=case.controller.u_max,
            grade=case.road.grade,
            wheel_contacts=wheel_contacts,
        )
        self.wheel_contacts = cartmodel.has_contacts(self.model)
        self.native = native  # (contactpairs: the per-step schedule)
        self.data = mujoco.MjData(self.model)
        m = self.model
        # Python ints: indexing with NumPy integers is slower.
        self._ix = int(m.jnt_qposadr[m.joint("slide").id])
        self._iv = int(m.jnt_dofadr[m.joint("slide").id])
        self._iw = int(m.jnt_dofadr[m.joint("axle").id])
        self._act = int(m.actuator("drive").id)
        self._ctrl_lo, self._ctrl_hi = (
            (float(m.actuator_ctrlrange[self._act, 0]), float(m.actuator_ctrlrange[self._act, 1]))
            if m.actuator_ctrllimited[self._act]
            else (-math.inf, math.inf)
        )
        # The masses MuJoCo integrates with, read back from its mass matrix.
        with callback.exclusive():  # no passive callback at all, a foreign one included
            mujoco.mj_forward(m, self.data)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.data, full)
        self.mass = float(full[self._iv, self._iv])  # m [kg]
        self.inertia = float(full[self._iw, self._iw])  # J [kg m²]
        if abs(full[self._iv, self._iw]) > 1e-12 * self.mass:
            raise SimulationError("slide and axle are inertially coupled: check models/cart.xml")
        self.r = self.physical.r
        self.c = 1.0 + self.mass * self.r**2 / self.inertia
        self.torque_per_u = self.inertia / self.r  # τ = J u / r
        self.normal = self.mass * self.physical.g  # m g [N], the paper's normal force
        limit = case.friction.max_stable_dt(self.c) if contact == "injected" else math.inf
        if dt >= limit:
            raise ValueError(
                f"physics_dt = {dt:g} s is at or above the stable step of {case.friction.name} "
                f"friction with explicit Euler, {limit:.4g} s (its docstring derives it): "
                "take a smaller physics_dt"
            )
        self.loop = ClosedLoop.of_cases([case], c=self.c, physics_dt=dt, lanes=False)
        warn_native_friction(case, contact)
        why = _compiled.why_not(self)
        self._why = _compiled.decide(self.loop, why, compiled)  # the Python path's reason
        self._compiled = False if why is not None else compiled
        self._compiled_key = None if why is not None else _compiled.key(self)
        self._s = LoopState()
        self._busy = threading.Lock()
        self._injected = contact == "injected"
        self.passive = self._make_passive()
        self._make_steppers()
        self._settle()
        callback.register(self)
        self.reset()

    # -- state ------------------------------------------------------------------------
    def _settle(self) -> None:
        """The rest pose (cartmodel.rest_pose: settled into the soft contacts where there
        are any) as the ``home`` keyframe, and the rolling radius r_eff = r − δ/2: the
        contact point sits at mid-penetration δ (issue 9, item 2; δ = 0 contact-free)."""
        m = self.model
        home, sink = cartmodel.rest_pose(m, self.data, SETTLE_TIME)
        self.rolling_radius = self.r - 0.5 * sink
        key = m.key("home").id
        m.key_qpos[key] = home
        m.key_qvel[key] = 0.0
        m.key_ctrl[key] = 0.0
        self._key = key

    def _native_brake(self) -> None:
        """MuJoCo's friction loss on the axle as the loop state's brake says (native)."""
        if self.loop.braking and not self._injected:
            self.model.dof_frictionloss[self._iw] = self.inertia / self.r * self._s.brake

    @property
    def home(self) -> np.ndarray:
        """The settled rest pose (the ``home`` keyframe's qpos)."""
        return self.model.key_qpos[self._key].copy()

    def reset(self) -> dict[str, float]:
        """Back to t = 0: the home keyframe, friction state z0, the law's and observer's
        initial states (the observer believes there is no slip). Returns the observations."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        loop = self.loop
        if loop.v0:  # rolling at v0, no slip: native contact rolls on r − δ/2
            d.qvel[self._iv] = loop.v0
            d.qvel[self._iw] = loop.v0 / (self.r if self._injected else self.rolling_radius)
        assign_state(self._s, LoopState(z=loop.z0(), q=loop.q0(), w=loop.w0(), calls=self._s.calls))
        self._native_brake()
        with callback.shared():  # a foreign callback must not see this data
            mujoco.mj_forward(m, d)
        return self.observe()

    def get_state(self) -> tuple[np.ndarray, LoopState]:
        """A snapshot (MuJoCo's integration state and the loop state) for set_state."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, buf, spec)
        return buf, copy_state(self._s)

    def set_state(self, state: tuple[np.ndarray, LoopState]) -> None:
        """Restore a :meth:`get_state` snapshot; stepping continues bit-identically."""
        buf, s = state
        mujoco.mj_setState(self.model, self.data, buf, mujoco.mjtState.mjSTATE_INTEGRATION)
        calls = self._s.calls
        assign_state(self._s, copy_state(s))
        self._s.calls = calls
        self._native_brake()
        with callback.shared():
            mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._s.k * self.model.opt.timestep

    def observe(self) -> dict[str, float]:
        """The MJCF sensors' values at the present state (cart_pos [m], cart_vel [m/s],
        axle_vel [rad/s], drive_torque [N m]: the torque applied over the last step)."""
        d = self.data
        values = (d.qpos[self._ix], d.qvel[self._iv], d.qvel[self._iw], d.actuator_force[self._act])
        return {name: float(x) for name, x in zip(SENSORS, values, strict=True)}

    # -- the passive callback -----------------------------------------------------------
    def _make_passive(self):
        """The injected traction: +m a on the slide, −r m a on the axle (see module doc).

        A closure over this cart's buffers and constants (attribute lookups cost as much as
        the physics here); it reads the state, hold and z, writes only forces and the
        traction, so calling it more than once per step changes nothing.
        """
        if self.loop.extended:
            return road_passive(self)
        qvel, qfrc = memoryview(self.data.qvel), memoryview(self.data.qfrc_passive)
        iv, iw, r, mass = self._iv, self._iw, self.r, self.mass
        traction, s, injected = self.loop.traction, self._s, self._injected

        def passive() -> None:
            s.calls += 1
            if not injected:
                return
            v = qvel[iv]
            a = traction(r * qvel[iw] - v, s.z, v, s.hold)
            s.a = a
            if a - a != 0.0:  # NaN or inf: kept for the step loop to report
                s.bad_a = a
            f = mass * a
            qfrc[iv] += f
            qfrc[iw] -= r * f

        return passive

    # -- stepping -----------------------------------------------------------------------
    def step(self, torque: float, n: int = 1) -> dict[str, float]:
        """n physics steps with drive torque τ [N m] held; the observations after them
        (one call of n steps is n calls of one, bit for bit, without their overhead)."""
        torque = float(torque)
        if not math.isfinite(torque):
            raise ValueError(f"torque must be finite, got {torque!r}")
        if int(n) != n or n < 1:
            raise ValueError(f"n must be an integer >= 1 (physics steps), got {n!r}")
        n = int(n)
        went = _compiled.wanted(self, n)
        with self._using(dispatcher=not went):
            if went:
                self._hold(torque)
                _compiled.run(self, n, n // self.output_every + 2, held=True)
            else:
                self._steps(n, torque)
        return self.observe()

    def closed_loop_step(self, n: int = 1) -> None:
        """n physics steps of the case's closed loop (a control sample when one is due)."""
        with self._using():
            self._steps(int(n))

    @contextlib.contextmanager
    def _using(self, dispatcher: bool = True):
        """This thread owns the cart for the block (and the callback is installed)."""
        if not self._busy.acquire(blocking=False):
            raise RuntimeError("this Cart is being stepped from another thread; use one Cart each")
        try:
            with callback.shared() if dispatcher else contextlib.nullcontext():
                yield
        finally:
            self._busy.release()

    def _make_steppers(self) -> None:
        """``_steps(n, torque=None, log=None)``: n physics steps, the one definition of a
        step of this cart (step(), closed_loop_step() and run() all call it).

        torque None: the closed loop (a sample of the law and observer every control_dt,
        the torque held between); a number: that drive torque [N m] (the caller's loop).
        log: lists that get x, v, v_s, u, f, v̂_s appended every output_dt.
        The loop state is kept in locals while stepping and written back after.
        """
        m, d, s, loop = self.model, self.data, self._s, self.loop
        ctrl: memoryview[float]  # float64 ('d') buffers: typeshed's default item is int
        frictionloss: memoryview[float]
        qpos, qvel, ctrl = memoryview(d.qpos), memoryview(d.qvel), memoryview(d.ctrl)
        qfrc_c = memoryview(d.qfrc_constraint)
        ix, iv, iw, iact, r = self._ix, self._iv, self._iw, self._act, self.r
        lo, hi = self._ctrl_lo, self._ctrl_hi
        inv_tc = 1.0 / (self.torque_per_u * self.c)  # hold = u/c = τ/(τ_per_u · c)
        tq, dt, every = self.torque_per_u, m.opt.timestep, self.control_every
        out_every, inv_m = self.output_every, 1.0 / self.mass
        advance, sample, injected = loop.advance, loop.sample, self._injected
        mj_step = mujoco.mj_step
        warn = self._warn = [d.warning[int(w)] for w in failures.BAD_WARNINGS]
        extended, braking = loop.extended, loop.braking
        estimating, mu_hat = loop.estimator is not None, loop.mu_hat
        native_brake = braking and not injected
        frictionloss, j_over_r = memoryview(m.dof_frictionloss), self.inertia / self.r
        native_step = None if injected else contactpairs.native_stepper(
            m, self.native, self.c * self.physical.g_mu_max,
            None if loop.road.uniform else loop.road.profile, self.physical.mu_max,
        )  # fmt: skip

        ctrl_, fr_ = loop.controller, loop.friction
        law_name = f"control law {ctrl_.name or type(ctrl_).__name__}"
        fr_name = f"friction model {fr_.name or type(fr_).__name__}"

        def hold(torque: float) -> None:
            """Apply the caller's drive torque [N m] (clamped to the ctrlrange), held."""
            tau = lo if torque < lo else (hi if torque > hi else torque)
            ctrl[iact] = tau
            s.hold = tau * inv_tc
            if extended:
                s.tau = tau

        def steps(n: int, torque: float | None = None, log: tuple | None = None) -> None:
            if torque is not None:
                hold(torque)
            k, z, u, q, w, vh, phase = s.k, s.z, s.u, s.q, s.w, s.v_s_hat, s.phase
            cap = s.brake
            try:
                for _i in range(n):
                    x, v = qpos[ix], qvel[iv]
                    v_s = r * qvel[iw] - v
                    if torque is None:
                        if not (abs(x) < RUNAWAY and abs(v) < RUNAWAY and abs(v_s) < RUNAWAY):
                            self._runaway(k)
                        if phase == 0:
                            u, q, w, vh = sample(k * dt, x, v, v_s, q, w)
                            if u - u != 0.0:  # NaN or inf (u - u is NaN exactly then)
                                self._failed(k, f"{law_name} returned {u:g}")
                            if braking:
                                cap, req = (u if u > 0.0 else 0.0), 0.0
                            else:
                                req = tq * u
                        phase = phase + 1 if phase + 1 < every else 0
                    if torque is None and (phase == 1 or every == 1):
                        tau = lo if req < lo else (hi if req > hi else req)
                        ctrl[iact] = tau
                        s.hold = tau * inv_tc
                        if extended:
                            s.tau = tau
                            if braking:
                                s.brake = cap
                                if native_brake:  # MuJoCo's dry friction on the axle
                                    frictionloss[iw] = j_over_r * cap
                    if native_step is not None:  # the road's μ, the friction reference
                        native_step(x, v_s, ctrl[iact] / tq)
                    calls = s.calls
                    mj_step(m, d)
                    if s.bad_a != 0.0:  # before MuJoCo's warnings are read
                        self._failed(k, f"{fr_name} returned {s.bad_a:g}")
                    if s.calls == calls and injected:
                        raise SimulationError(
                            "MuJoCo's passive callback did not run for this cart: something "
                            "replaced mjtraction's callback (mujoco.set_mjcb_passive) while "
                            "it was stepping"
                        )
                    if advance is not None:
                        z = s.z = advance(v_s, z, dt)
                    if log is not None and k % out_every == 0:
                        log[0].append(x)
                        log[1].append(v)
                        log[2].append(v_s)
                        log[3].append(u)
                        log[4].append(s.a if injected else qfrc_c[iv] * inv_m)
                        log[5].append(vh)
                        if estimating:
                            log[6].append(mu_hat(q))
                    k += 1
                    if k % WARNINGS_EVERY == 0:
                        self._check_warnings(warn, k)
            finally:
                s.k, s.z, s.u, s.q, s.w, s.v_s_hat, s.phase = k, z, u, q, w, vh, phase

        self._steps, self._hold = steps, hold

    # -- the whole case -------------------------------------------------------------------
    def run(self) -> Trajectory:
        """Simulate case.duration from the present state, sampled every output_dt.

        The trajectory's t restarts at 0 (times relative to this run's start); a run after
        :meth:`reset` is the case from rest. The control phase restarts with each run.
        """
        case, s = self.case, self._s
        n = case.n_samples
        steps = (n - 1) * self.output_every + 1
        s.phase = 0
        k0 = s.k
        s.k = 0  # output samples are every output_every steps from this run's start
        went = _compiled.wanted(self, steps)
        path, reason = _compiled.path_fields(went, self._why)
        try:
            mu = None
            if went:
                with self._using(dispatcher=False):
                    cols = _compiled.run(self, steps, n)
            else:
                log: tuple[list[float], ...] = ([], [], [], [], [], [], [])
                with self._using():
                    self._steps(steps, None, log)
                    self._check_warnings(self._warn, s.k)
                cols = np.array(log[:6])
                mu = np.array(log[6]) if case.estimator is not None else None
        finally:
            s.k += k0
        if not np.all(np.isfinite(cols[:5])):
            self._failed(s.k, "the trajectory has NaN or inf")
        return Trajectory(
            t=case.t,
            x=cols[0],
            v=cols[1],
            v_s=cols[2],
            u=cols[3],
            f=cols[4],
            v_s_hat=None if case.observer is None else cols[5],
            case=case,
            engine=f"mujoco-{self.contact}",
            mu_hat=mu,
            path=path,
            path_reason=reason,
        )

    def _runaway(self, k: int) -> None:
        """Raise Diverged if the state is beyond RUNAWAY, SimulationError if it is not finite
        (at step k): a runaway diverged, a NaN or inf is a numerical failure."""
        x, v = self.data.qpos[self._ix], self.data.qvel[self._iv]
        v_s = self.r * self.data.qvel[self._iw] - v
        if not all(math.isfinite(a) for a in (x, v, v_s)):
            self._failed(k, f"the state is not finite (x={x:g}, v={v:g}, v_s={v_s:g})")
        if not (abs(x) < RUNAWAY and abs(v) < RUNAWAY and abs(v_s) < RUNAWAY):
            self._diverged(k, f"state ran away or is not finite (x={x:g}, v={v:g}, v_s={v_s:g})")

    def _check_warnings(self, warn: list, k: int) -> None:
        why = failures.warned(warn, k, WARNINGS_EVERY, self.model.opt.timestep)
        if why is not None:
            self._diverged(k, why)

    def _failed(self, k: int, why: str) -> None:
        raise failures.failure(why, k, self.model.opt.timestep)

    def _diverged(self, k: int, why: str) -> None:
        raise failures.divergence(why, k, self.model.opt.timestep)


def simulate_mujoco(case: Case, *, control_dt: float | None = None, **options: Any) -> Trajectory:
    """Run ``case`` on the MuJoCo cart (options: those of :class:`Cart`).

    control_dt: deprecated; set it on the case.
    Raises Diverged on divergence (runaway, MuJoCo warnings), SimulationError naming the
    piece and time where a law, friction model or the state goes NaN or inf.
    """
    if control_dt is not None:
        case = case.replace(control_dt=control_dt)
    return Cart(case, **options).run()
