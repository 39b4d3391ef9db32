"""The closed loop, composed once: friction + drive law + observer + how traction acts.

Every engine runs this one definition (the analytic engines integrate :meth:`ClosedLoop.rhs`;
the MuJoCo engines call :meth:`ClosedLoop.sample` and :meth:`ClosedLoop.traction` in their
step loop), so a friction model, a law or an observer written once runs everywhere.

Lanes first: the loop's parameters are the models of one case (``lanes=False``: floats, the
per-step scalar path of one cart stepped from Python) or of many cases of one structure
stacked into *lane models* (``lanes=True``: the same model classes whose differing fields
are (N,) arrays; the models broadcast). One case is a batch of one.

The reduced plant (eqs. 15-17) in the state y = [x, v, v_s, z...]:

    ẋ = v,   v̇ = a,   v̇_s = c (hold − a),   hold = u / c,

a = the friction's traction per unit mass (g·μ). Writing v̇_s as c (hold − a) makes a
sticking contact (a = hold) give exactly zero slip acceleration.

The drive u comes from the law either in continuous time (``control_dt`` None: u is a
function of the state, and an observer's w is a state of the ODE) or sampled (u computed at
t_k = k·control_dt and held; the observer's w is advanced by one Euler step of eq. (25) per
sample). A fixed-step engine (MuJoCo) with ``control_dt`` None samples every physics step.

Discrete-time stick correction (fixed-step engines): a stick term k·v_s (Coulomb,
hysteresis) is limited to the fastest stable discrete decay, k_eff = min(k, 1/(c·dt)): the
discrete slip update v_s ← v_s (1 − c dt k) is stable and monotone only for c dt k <= 1, and
k_eff = 1/(c dt) zeroes the slip in one step (deadbeat sticking).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.control.devices import Actuator, Sensors, estimator_slot, initial_state, wrap_sample
from mjtraction.control.laws import Controller, saturate
from mjtraction.control.observer import Observer
from mjtraction.friction import FrictionModel, stick_correction
from mjtraction.road import Road
from mjtraction.scalar.lanes import scalar_or_array, stack, structure_key

__all__ = [
    "BRAKE_RATE",
    "RUNAWAY",
    "ClosedLoop",
    "saturate",
    "stack",
    "structure_key",
]

RUNAWAY = 1e8
"""|x| [m], |v|, |v_s| [m/s] (or any state) beyond this: the closed loop diverged."""

BRAKE_RATE = 1000.0
"""k_b [1/s] of the regularised dry-friction brake b = clip(k_b·rω, −B, B): a locked wheel
creeps at rω = (what holding needs)/k_b, about 1 mm/s at 1 g (fixed-step engines use
min(k_b, 1/dt), the fastest stable discrete decay, as for the tyre's stick term)."""


# --------------------------------------------------------------------------- the loop
@dataclass(frozen=True)
class ClosedLoop:
    """Friction, law and observer of one case (``lanes`` False) or of N lanes (True).

    c: the plant's inertia ratio as the engine integrates it [-] (float or (N,))
    x_r: step command [m] (float or (N,))
    control_dt: the law's sample period [s], None for continuous time
    physics_dt: a fixed-step engine's time step [s] (stick correction, and the sample
        period when control_dt is None); None for the analytic engines
    lanes: True when the models are lane models and the signals (N,) arrays
    road: the road (:class:`~mjtraction.road.Road`; None: the paper's, uniform and flat)
    v0: initial speed [m/s], wheels rolling (float or (N,))
    sensors, actuator: what the law reads and drives through (:mod:`mjtraction.control.devices`;
        None: ideal); their state is appended to the law's q
    estimator: an online friction estimator (:mod:`mjtraction.control.estimator`) or None; it
        sees the sensed signals, its state is appended to q, :meth:`mu_hat` reads it

    The pieces every engine calls, bound at construction (they run every step):

    - ``traction(v_s, z, v, hold)``: traction per unit mass a [m/s²] on the plant, the
      friction model's force with the discrete stick correction (``dk``) folded in;
    - ``advance(v_s, z, physics_dt)``: the friction state one physics step later (None for
      static friction and for the analytic engines);
    - :meth:`sample`: one sample of the law and the observer.
    """

    friction: FrictionModel
    controller: Controller
    observer: Observer | None
    c: Any
    x_r: Any
    control_dt: float | None = None
    physics_dt: float | None = None
    lanes: bool = False
    road: Road = field(default_factory=Road)  # None is taken too (the default road)
    v0: Any = 0.0
    sensors: Sensors = field(default_factory=Sensors)  # None is taken too (ideal)
    actuator: Actuator = field(default_factory=Actuator)  # None is taken too (ideal)
    estimator: Any = None

    if TYPE_CHECKING:  # derived in __post_init__ (not fields at run time): for the checker
        braking: bool = field(init=False)
        extended: bool = field(init=False)
        brake_rate: float = field(init=False)
        scaled_traction: Callable[..., Any] = field(init=False)
        dk: Any = field(init=False)
        traction: Callable[..., Any] = field(init=False)
        advance: Callable[..., Any] | None = field(init=False)
        devices: bool = field(init=False)
        _estimator_slot: int | None = field(init=False)
        _level_cell: list[Any] | None = field(init=False)

    def __post_init__(self) -> None:
        if self.controller.sampled and self.control_dt is None:
            raise ValueError(
                f"controller {self.controller.name or type(self.controller).__name__} has a "
                "state and is sampled: set the case's control_dt [s]"
            )
        fr, _obs = self.friction, self.observer
        if self.lanes:

            def force(vs, z, v, hold):
                return fr.force(vs, z, v=v, hold=hold)

            def advance_lanes(vs, z, dt):
                return fr.advance(vs, z, dt)

            f, adv = force, (advance_lanes if fr.n_states else None)
        else:
            f, adv = fr.scalar_force(), fr.scalar_advance()
        dk = stick_correction(fr, self.c, self.physics_dt)
        if np.ndim(dk) == 0 and dk == 0.0:
            traction = f
        else:

            def traction(v_s, z, v, hold):
                return f(v_s, z, v, hold + dk * v_s)

        advance = None if self.physics_dt is None else adv
        set_ = object.__setattr__
        road = self.road if self.road is not None else Road()
        braking = self.controller.actuator == "brake"
        if braking and self.observer is not None:
            raise ValueError(
                "a slip observer with a brake controller is not supported: eq. (25) assumes "
                "the drive u is the wheel's only input"
            )
        set_(self, "road", road)
        set_(self, "braking", braking)
        set_(self, "extended", braking or not road.trivial)
        rate = BRAKE_RATE if self.physics_dt is None else min(BRAKE_RATE, 1.0 / self.physics_dt)
        set_(self, "brake_rate", rate)
        if not self.lanes:
            fs = fr.scalar_scaled_force()
            if np.ndim(dk) == 0 and dk == 0.0:
                scaled = fs
            else:

                def scaled(s, v_s, z, v, hold):
                    return fs(s, v_s, z, v, hold + dk * v_s)

            set_(self, "scaled_traction", scaled)
        set_(self, "dk", dk)
        set_(self, "traction", traction)
        set_(self, "advance", advance)
        sensors = self.sensors if self.sensors is not None else Sensors()
        actuator = self.actuator if self.actuator is not None else Actuator()
        set_(self, "sensors", sensors)
        set_(self, "actuator", actuator)
        set_(self, "devices", not (sensors.ideal and actuator.ideal) or self.estimator is not None)
        slot = None
        if self.estimator is not None and self.sample_dt is not None:  # where Â sits in q
            slot = estimator_slot(sensors, actuator, self.sample_dt, self.controller.n_states)
        set_(self, "_estimator_slot", slot)
        uses = self.estimator is not None and self.controller.uses_estimate
        set_(self, "_level_cell", [None] if uses else None)
        sample = self._make_sample()
        if self.devices:
            if self.sample_dt is None:
                raise ValueError(
                    "sensors and an actuator other than ideal need a sampled law: set the "
                    "case's control_dt [s] (noise and delay have no meaning in continuous time)"
                )
            sample = wrap_sample(
                sample,
                sensors,
                actuator,
                self.sample_dt,
                self.controller.n_states,
                self.estimator,
                self._level_cell,
                self.controller,
            )
        set_(self, "sample", sample)  # shadows the method: one call less

    @classmethod
    def of_cases(
        cls,
        cases: Sequence[Any],
        *,
        c: Any = None,
        physics_dt: float | None = None,
        lanes: bool = True,
    ) -> ClosedLoop:
        """The loop of cases of one structure (``lanes=False``: exactly one case).

        c: the inertia ratio the engine integrates (default: the cases' plant c)
        """
        cases = list(cases)
        if len({structure_key(k) for k in cases}) != 1:
            raise ValueError("ClosedLoop.of_cases needs cases of one structure")
        if not lanes:
            if len(cases) != 1:
                raise ValueError("a scalar closed loop is one case")
            k = cases[0]
            return cls(
                k.friction,
                k.controller,
                k.observer,
                float(k.plant.c if c is None else c),
                float(k.x_r),
                k.control_dt,
                physics_dt,
                lanes=False,
                road=k.road,
                v0=float(k.v0),
                sensors=k.sensors,
                actuator=k.actuator,
                estimator=k.estimator,
            )
        obs = [k.observer for k in cases]
        return cls(
            stack([k.friction for k in cases]),
            stack([k.controller for k in cases]),
            None if obs[0] is None else stack(obs),
            np.array([k.plant.c for k in cases]) if c is None else np.asarray(c, dtype=float),
            np.array([k.x_r for k in cases], dtype=float),
            cases[0].control_dt,
            physics_dt,
            lanes=True,
            road=cases[0].road,
            v0=scalar_or_array(np.array([k.v0 for k in cases], dtype=float)),
            sensors=cases[0].sensors,
            actuator=cases[0].actuator,
            estimator=cases[0].estimator,
        )

    # -- sizes and initial states -----------------------------------------------------
    @property
    def n_z(self) -> int:
        return self.friction.n_states

    @property
    def sample_dt(self) -> float | None:
        """The period of :meth:`sample` [s] (None: continuous time)."""
        return self.control_dt if self.control_dt is not None else self.physics_dt

    @property
    def continuous(self) -> bool:
        """True when u is a function of the state (no sampling at all)."""
        return self.sample_dt is None

    def z0(self, n: int | None = None) -> Any:
        """The friction state at rest: scalar form for one lane, (n, n_z) for lanes."""
        if n is None:
            return self.friction.scalar_z0()
        return self.friction.z0((n,))

    def q0(self, n: int | None = None) -> Any:
        """The law's initial state ((n_states,) or (n, n_states)), the sensors' and the
        actuator's appended (:mod:`mjtraction.control.devices`)."""
        shape = () if n is None else (n,)
        q = self.controller.initial_state(shape)
        if not self.devices:
            return q
        v0 = self.v0 if n is None else np.broadcast_to(self.v0, shape)
        dt = self.sample_dt
        assert dt is not None  # devices need a sampled law: __post_init__ refused it else
        extra = initial_state(self.sensors, self.actuator, dt, v0, shape, self.estimator)
        return np.concatenate([q, extra], axis=-1)

    def mu_hat(self, q: Any) -> Any:
        """The friction estimator's μ̂ [-] from the law's state q (NaN without one)."""
        if self.estimator is None:
            return math.nan
        return self.estimator.mu_hat(np.asarray(q)[..., self._estimator_slot :])

    def w0(self, x: Any = 0.0, v: Any = None) -> Any:
        """The observer state that believes there is no slip (NaN without an observer), at
        position x [m] and speed v [m/s] (default: the initial speed v0, shaped like x)."""
        if self.observer is None:
            return math.nan
        if v is None:
            v = self.v0 + np.zeros(np.shape(x)) if np.ndim(x) else self.v0
        w = self.observer.w0(x, v)
        return float(w) if np.ndim(w) == 0 else w

    # -- the pieces every engine calls --------------------------------------------------
    def sample(self, t: Any, x: Any, v: Any, v_s: Any, q: Any, w: Any) -> tuple:
        """One sample of the law (and observer) at time t [s]: (u, q, w, v̂_s).

        u [m/s²] is saturated; the observer's w [m/s] advances one sample period (its
        ``update``); v̂_s is NaN without an observer. The law sees v̂_s when there is an
        observer, the true v_s when it uses slip, and 0 otherwise. (Each instance's own
        ``sample``, bound at construction, stands in front of this method.)
        """
        return self._make_sample()(t, x, v, v_s, q, w)

    def _make_sample(self):
        """sample() with everything that does not change bound (it runs every step).

        A memoryless law (``update`` not overridden) is called as ``law`` directly: the
        same result as the base ``update``, one Python call less per sample.
        """
        ctrl, obs, dt, x_r, u_max = (
            self.controller,
            self.observer,
            self.sample_dt,
            self.x_r,
            self.controller.u_max,
        )
        memoryless = type(ctrl).update is Controller.update
        law: Callable[..., Any] = ctrl.law
        update: Callable[..., tuple[Any, Any]] = ctrl.update
        cell = self._level_cell
        if cell is not None:  # the estimator's Â, set by the devices' wrapper each sample
            # uses_estimate: this law's update takes level= (the base signature does not)
            update_level: Callable[..., tuple[Any, Any]] = ctrl.update

            def update_estimated(t, x_r, x, v, v_s, q, dt):
                return update_level(t, x_r, x, v, v_s, q, dt, level=cell[0])

            update = update_estimated
        kern = ctrl.kernel()
        if kern is not None and not self.lanes:
            fn, params = kern
            law = functools.partial(fn, *params)
        if obs is None:
            uses_slip, nan = ctrl.uses_slip, math.nan

            def sample_law(t, x, v, v_s, q, w):
                if memoryless:
                    u = law(x_r, x, v, v_s if uses_slip else 0.0)
                else:
                    u, q = update(t, x_r, x, v, v_s if uses_slip else 0.0, q, dt)
                return (u if u_max is None else saturate(u, u_max)), q, w, nan

            return sample_law
        estimate = obs.estimate
        if self.lanes or dt is None:

            def advance_w(x, v, w, u, vh):
                # dt None (continuous time) never gets here: those engines integrate dw
                return obs.update(x, v, w, u, dt)  # type: ignore[arg-type]

        else:
            advance_w = obs.scalar_update(dt)

        def sample(t, x, v, v_s, q, w):
            vh = estimate(x, v, w)
            if memoryless:
                u = law(x_r, x, v, vh)
            else:
                u, q = update(t, x_r, x, v, vh, q, dt)
            if u_max is not None:
                u = saturate(u, u_max)
            return u, q, advance_w(x, v, w, u, vh), vh

        return sample

    # -- the analytic engines' ODE --------------------------------------------------------
    @property
    def n_y(self) -> int:
        """Length of the analytic state y: x, v, v_s, z..., and w in continuous time."""
        return 3 + self.n_z + (1 if self.observer is not None and self.continuous else 0)

    def y0(self, n: int = 1) -> NDArray:
        """Analytic state at rest, (n, n_y): unloaded friction, the observer seeing no slip."""
        y = np.zeros((n, self.n_y))
        y[:, 1] = self.v0
        if self.n_z:
            y[:, 3 : 3 + self.n_z] = self.friction.z0((n,))
        if self.observer is not None and self.continuous:  # n_y > 3 + n_z: w in y
            y[:, -1] = self.observer.w0(y[:, 0], y[:, 1])
        return y

    def drive(self, t: Any, y: NDArray) -> tuple[Any, Any]:
        """Continuous-time (u, v̂_s) at states y (N, n_y): the law evaluated on the state."""
        x, v, vs = y[:, 0], y[:, 1], y[:, 2]
        ctrl, obs = self.controller, self.observer
        if obs is not None:
            vh = obs.estimate(x, v, y[:, -1])
            u, _ = ctrl.update(t, self.x_r, x, v, vh, None, None)
        else:
            vh = None
            u, _ = ctrl.update(t, self.x_r, x, v, vs if ctrl.uses_slip else 0.0, None, None)
        return np.broadcast_to(saturate(u, ctrl.u_max), x.shape), vh

    def rhs(self, t: Any, y: NDArray, u: Any = None) -> NDArray:
        """dy/dt at states y (N, n_y); u: the held drive (sampled), None: continuous."""
        if u is None:
            u, _ = self.drive(t, y)
        v = y[:, 1]
        a, e, hold = self.forces(y, u)
        dy = np.empty_like(y)
        dy[:, 0] = v
        dy[:, 1] = a if e is None else a - e
        dy[:, 2] = self.c * (hold - a)
        if self.n_z:
            dy[:, 3 : 3 + self.n_z] = self.friction.dz(y[:, 2], y[:, 3 : 3 + self.n_z])
        if self.observer is not None and self.continuous:  # n_y > 3 + n_z: w in y
            dy[:, -1] = self.observer.dw(y[:, 0], v, y[:, -1], u)
        return dy

    def forces(self, y: NDArray, u: Any) -> tuple[Any, Any, Any]:
        """(a, e, hold) at states y (N, n_y) under the held command u [m/s²]: the traction,
        the road's resistance e (None on the paper's road: v̇ = a exactly as before) and
        hold = (u − b + e)/c (the traction that keeps v_s constant; u/c on the paper's road
        without a brake). Continuous time: no stick correction. See mjtraction.road."""
        x, v, vs = y[:, 0], y[:, 1], y[:, 2]
        z = y[:, 3 : 3 + self.n_z] if self.n_z else None
        if not self.extended:
            hold = u / self.c
            return self.friction.force(vs, z, v=v, hold=hold), None, hold
        drive, b = self.actuation(u, v + vs)
        road = self.road
        e = road.resistance(v) if road.resists else 0.0 * v
        hold = (drive - b + e) / self.c
        fr = self.friction
        if not (road.uniform and road.flat):
            fr = fr.scaled(road.level_scale(x))
        return fr.force(vs, z, v=v, hold=hold), e, hold

    def actuation(self, u: Any, w_r: Any) -> tuple[Any, Any]:
        """(drive, b) [m/s²] from the command u: the drive, or (a brake's controller) 0 and
        the brake's torque b = clip(k_b·rω, −B, B) [as u = rτ/J], B = max(u, 0) its
        capacity, w_r = rω [m/s] (a regularised dry-friction brake: :data:`BRAKE_RATE`)."""
        if not self.braking:
            return u, 0.0 * u
        cap = np.maximum(u, 0.0)
        return 0.0 * u, np.clip(self.brake_rate * w_r, -cap, cap)

    def blame(self, t: float, y: NDArray, u: Any = None) -> str | None:
        """What produced NaN or inf at the finite state y (one lane, (n_y,)) at t [s], as a
        reason naming it and the time ("friction model coulomb returned nan at t = 0.31
        s"), or None if every piece is finite there. u: the held drive (sampled), None:
        the law is evaluated on y. For a one-lane loop (lanes=True of one case, or
        ``lanes=False``); the engines call it on the last finite state of a failed lane.
        """
        y = np.asarray(y, dtype=float).reshape(1, -1)
        at = f"at t = {t:.6g} s"
        ctrl, fr, obs = self.controller, self.friction, self.observer
        law = f"control law {ctrl.name or type(ctrl).__name__}"
        model = f"friction model {fr.name or type(fr).__name__}"

        def bad(a: Any) -> str | None:
            a = np.asarray(a, dtype=float)
            return None if np.all(np.isfinite(a)) else f"{a.ravel()[~np.isfinite(a.ravel())][0]:g}"

        with np.errstate(all="ignore"):
            if (val := bad(y)) is not None:
                return f"the state is {val} {at}"
            if obs is not None and self.continuous and (val := bad(
                obs.estimate(y[:, 0], y[:, 1], y[:, -1])
            )) is not None:  # fmt: skip
                name = type(obs).__name__
                return f"observer {name} estimated the slip as {val} {at}"
            if u is None:
                u, _ = self.drive(t, y)
            if (val := bad(u)) is not None:
                return f"{law} returned {val} {at}"
            a, e, _hold = self.forces(y, u)
            if e is not None and (val := bad(e)) is not None:
                return f"the road's resistance is {val} {at}"
            if (val := bad(a)) is not None:
                return f"{model} returned {val} {at}"
            if self.n_z and (val := bad(fr.dz(y[:, 2], y[:, 3 : 3 + self.n_z]))) is not None:
                return f"{model}'s state rate dz returned {val} {at}"
            if obs is not None and self.continuous and (val := bad(
                obs.dw(y[:, 0], y[:, 1], y[:, -1], u)
            )) is not None:  # fmt: skip
                return f"observer {type(obs).__name__}'s rate dw returned {val} {at}"
        return None

    def stiff_columns(self) -> list[int]:
        """States whose own rates can be stiff: v_s, the friction state, the observer's w."""
        return list(range(2, self.n_y))
