"""TractionCart-v1: the paper's step on the MuJoCo cart, raw units (``mjtraction.env``).

>>> import gymnasium, mjtraction.env  # importing registers the environment  # doctest: +SKIP
>>> env = gymnasium.make("mjtraction/TractionCart-v1")  # doctest: +SKIP
>>> envs = gymnasium.make_vec("mjtraction/TractionCart-v1", num_envs=4)  # sync  # doctest: +SKIP

``gymnasium.make("mjtraction.env:mjtraction/TractionCart-v1")`` imports the module for you
(Gymnasium 1.x's way: its entry-point plugin loader was removed in 1.0, so a bare id
needs the import first).

The task: move the cart to the step command x_r with the drive torque alone, the wheels
pushing only through friction. One environment step is ``frame_skip`` physics steps of
:class:`~mjtraction.engines.cart.Cart` with the torque held.

=================  ==========================================================================
Action             Box(-1, 1, (1,), float64): the normalised drive torque a; the motor gets
                   τ = a·τ_max [N m] (τ_max = J·u_max/r, the ``drive`` actuator's
                   ctrlrange, from the case's torque limit u_max; a case without one is
                   refused); a outside [-1, 1] is clipped; another shape, or an a that is
                   not finite, is a ValueError
Observation        Box(float64), shape (4,) or (5,) with ``slip_sensor=True``:
                   ``cart_pos`` x [m] in x_r ± L, L = 10·|x_r| + 10 [m];
                   ``cart_vel`` v [m/s] in ±v_lim; ``axle_vel`` ω [rad/s] in ±v_lim/r;
                   ``drive_torque`` τ [N m] in ±τ_max; and v_s = r ω − v [m/s] in
                   ±2·v_lim (a wheel-speed and a ground-speed sensor, which a real cart
                   may not have). Sensors of the MJCF, unscaled
Reward             r = −Δt·[((x − x_r)/|x_r|)² + w_slip·v_s² + w_effort·a²] per step of
                   Δt = frame_skip·physics_dt [s] (|x_r| read as 1 for x_r = 0); defaults
                   w_slip = 0.1 s²/m², w_effort = 0.01; −10 on a failed simulation
Starting state     the case's initial state, at rest (no randomisation)
Termination        the simulation diverged (:class:`~mjtraction.errors.Diverged`) or failed
                   (info ``diverged``/``failed``), or the observation left its bounds (the
                   cart farther than L from x_r, or v, r ω beyond v_lim: info
                   ``out_of_bounds`` names them; the returned observation is clipped
                   into the box)
Truncation         ``max_episode_steps`` = 1500 of the registration: the default case's
                   30 s of 20 ms steps
=================  ==========================================================================

Versions: v1 (this) normalised the action to [−1, 1] and bounded the observation so that
``gymnasium.utils.env_checker.check_env`` passes with no warning; v0 took the torque [N m]
with ±inf observation bounds (removed: it had no users).

Rendering (``render_mode='rgb_array'``): frames from the MJCF's ``track`` camera. Importing
this module before mujoco selects the headless GL backend as ``mjtraction video`` does
(:func:`mjtraction.render.use_gl`: ``MUJOCO_GL`` if set, else EGL); MuJoCo reads it once,
at its import, so a process that imported mujoco first keeps its own choice.

Everything evolves in the Cart's state, so ``reset`` is exact and episodes are
deterministic: the environment has no randomness of its own (``seed`` is accepted).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjtraction.case import Case  # (the package's __init__ chose the GL backend first)
from mjtraction.engines.cart import Cart
from mjtraction.errors import Diverged, SimulationError
from mjtraction.render.gl import make_renderer

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "mjtraction.env needs Gymnasium: pip install 'mjtraction[rl]' (or gymnasium)"
    ) from e

__all__ = ["ENV_ID", "TractionCartEnv", "default_case"]

ENV_ID = "mjtraction/TractionCart-v1"


def default_case() -> Case:
    """The environment's default task: Coulomb friction, g·μmax = 1, step 5 m, |u| <= 10."""
    return Case.from_specs(u_max=10.0, x_r=5.0, duration=30.0, output_dt=1e-3)


class TractionCartEnv(gymnasium.Env):
    """The traction cart as a Gymnasium environment (see the module doc's table).

    case: plant, friction, step x_r, duration and torque limit (its controller is unused
        except for u_max); default :func:`default_case`
    frame_skip: physics steps per environment step
    slip_sensor: add v_s to the observation
    w_slip [s²/m²], w_effort [-]: reward weights
    v_lim: the observation's bound on the cart's speed and the wheels' rim speed r·ω [m/s]
        (beyond it the episode terminates); the default case's cart, pushed at most
        g·μmax = 1 m/s², reaches 30 m/s in its 30 s
    contact, physics_dt: as :class:`~mjtraction.engines.cart.Cart`
    compiled: as Cart: the frame_skip steps of held torque in the compiled loop (True),
        on the Python path (False), or compiled once the cart's structure has run
        ``compiled.AUTO_STEPS`` physics steps (None); bit-identical either way
    render_mode: None or 'rgb_array' (the MJCF's ``track`` camera; width, height [px])
    """

    # gymnasium.Env declares metadata an instance attribute with a class default
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 50}  # noqa: RUF012
    action_space: spaces.Box
    observation_space: spaces.Box
    _renderer: Any  # a mujoco.Renderer once render() made one (mujoco is untyped), or None

    def __init__(
        self,
        case: Case | None = None,
        *,
        frame_skip: int = 20,
        slip_sensor: bool = False,
        w_slip: float = 0.1,
        w_effort: float = 0.01,
        v_lim: float = 100.0,
        contact: str = "injected",
        physics_dt: float = 1e-3,
        compiled: bool | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 270,
    ) -> None:
        case = default_case() if case is None else case
        if not isinstance(case, Case):
            raise TypeError(f"case must be a mjtraction Case or None, got {type(case).__name__}")
        for name, value in (("frame_skip", frame_skip), ("w_slip", w_slip),
                            ("w_effort", w_effort), ("v_lim", v_lim)):  # fmt: skip
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"{name} must be a number, got {type(value).__name__}")
        if case.controller.u_max is None:
            raise ValueError("the environment needs a torque limit: give the case a u_max")
        if int(frame_skip) != frame_skip or frame_skip < 1:
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        for name, w in (("w_slip", w_slip), ("w_effort", w_effort)):
            if not (math.isfinite(w) and w >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {w!r}")
        if not (math.isfinite(v_lim) and v_lim > 0):
            raise ValueError(f"v_lim must be a finite speed > 0 [m/s], got {v_lim!r}")
        self.case, self.frame_skip, self.slip_sensor = case, int(frame_skip), bool(slip_sensor)
        self.w_slip, self.w_effort = float(w_slip), float(w_effort)
        self.cart = Cart(case, contact=contact, physics_dt=physics_dt, compiled=compiled)
        m = self.cart.model
        lo, hi = (float(v) for v in m.actuator_ctrlrange[m.actuator("drive").id])
        self.tau_lo, self.tau_hi = lo, hi
        self.tau_max = max(abs(lo), abs(hi))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        x_r, r = float(case.x_r), self.cart.r
        reach = 10.0 * abs(x_r) + 10.0
        low = [x_r - reach, -v_lim, -v_lim / r, lo]
        high = [x_r + reach, v_lim, v_lim / r, hi]
        if slip_sensor:
            low.append(-2.0 * v_lim)
            high.append(2.0 * v_lim)
        self.observation_space = spaces.Box(np.array(low), np.array(high), dtype=np.float64)
        self.dt = self.frame_skip * m.opt.timestep
        self.render_mode, self._size, self._renderer = render_mode, (height, width), None
        self._obs = np.zeros(len(low))

    def _observe(self, o: dict[str, float]) -> tuple[np.ndarray, float]:
        """(observation, slip velocity v_s = r ω − v [m/s]) from the sensors."""
        v_s = self.cart.r * o["axle_vel"] - o["cart_vel"]
        vals = [o["cart_pos"], o["cart_vel"], o["axle_vel"], o["drive_torque"]]
        if self.slip_sensor:
            vals.append(v_s)
        return np.array(vals, dtype=np.float64), v_s

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._obs, _ = self._observe(self.cart.reset())
        return self._obs.copy(), {}

    def _action(self, action: Any) -> float:
        """The action as one finite number: shape (1,) (a scalar is taken too), else a
        ValueError naming the shape expected (not the first element of whatever came)."""
        try:
            arr = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"action must be the normalised drive torque in [-1, 1], shape (1,), got {action!r}"
            ) from None
        if arr.shape not in ((1,), ()):
            raise ValueError(
                f"action must have shape (1,) (the normalised drive torque), got shape {arr.shape}"
            )
        a = float(arr.reshape(-1)[0])
        if not math.isfinite(a):
            raise ValueError(f"action must be a finite normalised torque in [-1, 1], got {a}")
        return a

    def torque(self, a: float) -> float:
        """The motor torque [N m] for the normalised action a (clipped to [-1, 1]): the
        actuator's ctrlrange mapped linearly onto [-1, 1]."""
        a = min(max(a, -1.0), 1.0)
        tau = self.tau_lo + 0.5 * (a + 1.0) * (self.tau_hi - self.tau_lo)
        return min(max(tau, self.tau_lo), self.tau_hi)  # exact at the ends, not one ulp out

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = min(max(self._action(action), -1.0), 1.0)
        tau = self.torque(a)
        try:
            o = self.cart.step(tau, self.frame_skip)
        except Diverged as e:
            return self._obs.copy(), -10.0, True, False, {"diverged": str(e)}
        except SimulationError as e:  # a NaN or inf from a model: failed, said as such
            return self._obs.copy(), -10.0, True, False, {"failed": str(e)}
        obs, v_s = self._observe(o)
        x, x_r = o["cart_pos"], self.case.x_r
        scale = abs(x_r) if x_r != 0 else 1.0
        cost = ((x - x_r) / scale) ** 2 + self.w_slip * v_s**2 + self.w_effort * a**2
        info: dict[str, Any] = {"v_s": v_s}
        space = self.observation_space
        out = ~((obs >= space.low) & (obs <= space.high))  # a NaN is out too
        if out.any():
            names = ["cart_pos", "cart_vel", "axle_vel", "drive_torque", "v_s"]
            info["out_of_bounds"] = [n for n, o_ in zip(names, out, strict=False) if o_]
            obs = np.clip(np.nan_to_num(obs), space.low, space.high)
        self._obs = obs
        return obs.copy(), -self.dt * cost, bool(out.any()), False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            import mujoco

            self._renderer = make_renderer(mujoco, self.cart.model, *self._size)
        self._renderer.update_scene(self.cart.data, camera="track")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
