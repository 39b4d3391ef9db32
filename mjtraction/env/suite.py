"""The suite's environment: one :class:`~mjtraction.env.tasks.Task` on the MuJoCo cart.

``TractionTaskEnv(task)`` steps :class:`~mjtraction.engines.cart.Cart` ``frame_skip``
physics steps per action, the normalised torque a ∈ [−1, 1] held (τ = a·τ_max, τ_max the
``drive`` actuator's ctrlrange from u_max = task.u_max_ratio·g·μ_peak). A reset draws the
episode (:mod:`mjtraction.env.randomise`) from the env's seeded generator; one Cart per
(surface, mass) is built once and kept. The observation (all in [−OBS_BOUND, OBS_BOUND];
beyond it the episode terminates, charged the worst cost for the time left):

- ``full``: [error, v/V, rω/V, v_s/V, λ, a_prev, goal, t/T] (8)
- ``vehicle``: what a car senses: [error (tracking: a position sensor; else 0), rω/V (wheel
  speed), v̇/A (accelerometer, over the last env step), a_prev, t/T] (5)

with the task's scales (T, L, V, A: :class:`~mjtraction.env.tasks.Scales`) and Gaussian
sensor noise of the drawn standard deviation on the sensed terms (not on a_prev, goal, t/T).
Truncation: at t ≥ T, the case's duration over the env step frame_skip·physics_dt.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjtraction.case import Case
from mjtraction.engines.cart import Cart
from mjtraction.engines.cartmodel import C_ONE, DEFAULT_M, DEFAULT_R
from mjtraction.env.randomise import PAPER, Draw, Randomisation
from mjtraction.env.tasks import TASKS, G, Scales, Task, level_of, slip_ratio
from mjtraction.errors import Diverged, SimulationError
from mjtraction.friction.surfaces import SURFACES
from mjtraction.params import PhysicalParams
from mjtraction.render.gl import make_renderer

import gymnasium  # isort: skip  (the extra's; mjtraction.env's __init__ says so if absent)
from gymnasium import spaces  # isort: skip

__all__ = ["OBSERVATIONS", "OBS_BOUND", "TractionTaskEnv"]

OBS_BOUND = 5.0  # [-] the scaled observation's box
OBSERVATIONS = {
    "full": ("error", "v", "wheel_speed", "v_s", "slip_ratio", "a_prev", "goal", "time"),
    "vehicle": ("error", "wheel_speed", "accel", "a_prev", "time"),
}
_NOISY = {"error", "v", "wheel_speed", "v_s", "slip_ratio", "accel"}
J_WHEELS = DEFAULT_M * DEFAULT_R**2 / (C_ONE - 1.0)  # [kg m²] the paper's cart's (c = 1)


class TractionTaskEnv(gymnasium.Env):
    """A task of the suite as a Gymnasium environment (see module doc and docs/env.md).

    task: a name of :data:`~mjtraction.env.tasks.TASKS` or a Task
    observation: 'full' or 'vehicle'
    randomisation: overrides the task's distribution
    frame_skip: physics steps per env step; physics_dt: MuJoCo's step [s]; None: the task's
    compiled: the carts' ``compiled`` option (:class:`~mjtraction.env.cart.TractionCartEnv`)
    render_mode: None or 'rgb_array' (the ``track`` camera; width, height [px])
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 50}  # noqa: RUF012
    action_space: spaces.Box
    observation_space: spaces.Box
    _renderer: Any
    _render_model: Any  # the mujoco.MjModel the renderer was made for (mujoco is untyped)

    def __init__(
        self,
        task: str | Task = "tracking",
        *,
        observation: str = "full",
        randomisation: Randomisation | None = None,
        frame_skip: int | None = None,
        physics_dt: float | None = None,
        compiled: bool | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 270,
    ) -> None:
        if isinstance(task, str):
            if task not in TASKS:
                raise ValueError(f"task must be one of {', '.join(TASKS)}, got {task!r}")
            task = TASKS[task]
        if not isinstance(task, Task):
            raise ValueError(f"task must be a task name or a Task, got {task!r}")
        if randomisation is not None:
            if not isinstance(randomisation, Randomisation):
                raise ValueError(f"randomisation must be a Randomisation, got {randomisation!r}")
            task = Task(**{**task.__dict__, "randomisation": randomisation})
        if observation not in OBSERVATIONS:
            raise ValueError(
                f"observation must be one of {', '.join(OBSERVATIONS)}, got {observation!r}"
            )
        frame_skip = task.frame_skip if frame_skip is None else frame_skip
        physics_dt = task.physics_dt if physics_dt is None else physics_dt
        if int(frame_skip) != frame_skip or frame_skip < 1:
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
        if not (math.isfinite(physics_dt) and physics_dt > 0):
            raise ValueError(f"physics_dt must be > 0 [s], got {physics_dt!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task, self.observation = task, observation
        if compiled not in (None, True, False):
            raise ValueError(f"compiled must be None, True or False, got {compiled!r}")
        self.frame_skip, self.physics_dt = int(frame_skip), float(physics_dt)
        self.compiled = compiled
        self.dt = self.frame_skip * self.physics_dt
        self.names = OBSERVATIONS[observation]
        n = len(self.names)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(n,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        self.render_mode, self._size, self._renderer = render_mode, (height, width), None
        self._carts: dict[tuple[str, float], Cart] = {}
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        self.cart: Cart | None = None
        self._noisy = np.array([name in _NOISY for name in self.names])

    # -- the episode's cart -----------------------------------------------------------
    def _cart(self, d: Draw) -> Cart:
        key = (d.surface, d.mass)
        cart = self._carts.get(key)
        if cart is None:
            level = level_of(d.surface)
            friction = "coulomb" if d.surface == PAPER else SURFACES[d.surface].friction(g=G)
            case = Case.from_specs(
                g_mu_max=level,
                friction=friction,
                u_max=self.task.u_max_ratio * level,
                output_dt=self.physics_dt,
            )
            physical = PhysicalParams(m=d.mass, J=J_WHEELS, r=DEFAULT_R, g=G, mu_max=level / G)
            cart = self._carts[key] = Cart(
                case, physics_dt=self.physics_dt, physical=physical, compiled=self.compiled
            )
        return cart

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        d = self.draw = self.task.randomisation.draw(self.np_random, options)
        self.scales: Scales = self.task.scales(d)
        cart = self.cart = self._cart(d)
        m = cart.model
        lo, hi = (float(v) for v in m.actuator_ctrlrange[m.actuator("drive").id])
        self.tau_lo, self.tau_hi = lo, hi
        cart.reset()
        if d.v0:  # rolling at v0 without slip: the integration state's qvel (after time, qpos)
            buf, s = cart.get_state()
            off = 1 + m.nq
            buf[off + int(m.jnt_dofadr[m.joint("slide").id])] = d.v0
            buf[off + int(m.jnt_dofadr[m.joint("axle").id])] = d.v0 / cart.r
            cart.set_state((buf, s))
        o = cart.observe()
        self._k, self._n = 0, max(1, round(self.scales.T / self.dt))
        self._a, self._v_prev, self._x0 = 0.0, o["cart_vel"], o["cart_pos"]
        self._noise_std = d.noise
        obs, _ = self._observe(o)
        self._obs = obs
        return obs.copy(), {"draw": d, "max_steps": self._n}

    # -- stepping ---------------------------------------------------------------------
    def _observe(self, o: dict[str, float]) -> tuple[np.ndarray, dict[str, float]]:
        assert self.cart is not None
        s, d = self.scales, self.draw
        x, v, rw = o["cart_pos"], o["cart_vel"], self.cart.r * o["axle_vel"]
        lam = slip_ratio(v, rw)
        terms = {
            "error": self.task.error(d, s, x, lam),
            "v": v / s.V,
            "wheel_speed": rw / s.V,
            "v_s": (rw - v) / s.V,
            "slip_ratio": lam,
            "a_prev": self._a,
            "goal": self.task.goal(d),
            "time": self._k / self._n,
            "accel": (v - self._v_prev) / (self.dt * s.A),
        }
        if self.observation == "vehicle" and self.task.name != "tracking":
            terms["error"] = 0.0  # a car does not sense its slip ratio
        obs = np.array([terms[name] for name in self.names], dtype=np.float64)
        if self._noise_std > 0:
            obs += self._noisy * self.np_random.normal(0.0, self._noise_std, len(obs))
        return obs, {"x": x, "v": v, "rw": rw, "lam": lam}

    def torque(self, a: float) -> float:
        """The motor torque [N m] for the normalised action a (clipped to [−1, 1])."""
        a = min(max(a, -1.0), 1.0)
        tau = self.tau_lo + 0.5 * (a + 1.0) * (self.tau_hi - self.tau_lo)
        return min(max(tau, self.tau_lo), self.tau_hi)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.cart is None:
            raise RuntimeError("call reset() before step()")
        arr = np.asarray(action, dtype=float).reshape(-1)
        if arr.shape != (1,) or not math.isfinite(arr[0]):
            raise ValueError(f"action must be one finite number in [-1, 1], got {action!r}")
        a = min(max(float(arr[0]), -1.0), 1.0)
        tau, task, s = self.torque(a), self.task, self.scales
        x0 = self._x0
        left = 1.0 - self._k / self._n  # the episode's time left before this step, [-]
        try:
            o = self.cart.step(tau, self.frame_skip)
        except (Diverged, SimulationError) as e:
            worst = -task.worst_rate() * left
            return self._obs.copy(), worst, True, False, {"failed": str(e)}
        self._k += 1
        self._a = a
        obs, st = self._observe(o)
        self._v_prev, self._x0 = st["v"], st["x"]
        d = self.draw
        reward = task.reward(d, s, self.dt, x0, st["x"], st["rw"] - st["v"], st["lam"], a)
        info: dict[str, Any] = {"x": st["x"], "v": st["v"], "slip_ratio": st["lam"]}
        out = ~(np.abs(obs) <= OBS_BOUND)  # a NaN is out too
        terminated = bool(out.any())
        if terminated:
            info["out_of_bounds"] = [n for n, o_ in zip(self.names, out, strict=True) if o_]
            obs = np.clip(np.nan_to_num(obs), -OBS_BOUND, OBS_BOUND)
            reward -= task.worst_rate() * (1.0 - self._k / self._n)
        elif task.name == "braking" and st["v"] <= 0.01 * max(d.v0, 0.1):
            terminated, info["stopped"] = True, True
        truncated = not terminated and self._k >= self._n
        if truncated and task.name == "braking":  # the ideal stop from here, still to come
            reward -= max(st["v"], 0.0) ** 2 / (2.0 * s.A) / s.X
        self._obs = obs
        return obs.copy(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.cart is None:
            return None
        if self._renderer is not None and self._render_model is not self.cart.model:
            self.close()  # another surface's cart: a renderer is made for one model
        if self._renderer is None:
            import mujoco

            self._renderer = make_renderer(mujoco, self.cart.model, *self._size)
            self._render_model = self.cart.model
        self._renderer.update_scene(self.cart.data, camera="track")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
