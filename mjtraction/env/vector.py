"""The suite's vector environment: N copies of a task in one process, batched arrays out.

:class:`TractionVectorEnv` is a :class:`gymnasium.vector.VectorEnv` (the ids'
``vector_entry_point``: ``gymnasium.make_vec(id, num_envs=N)`` makes it) over N
:class:`~mjtraction.env.suite.TractionTaskEnv` lanes, each with its own seeded generator
(``reset(seed=s)`` seeds lane i with s + i), stepped in turn. Autoreset is Gymnasium's
default NEXT_STEP mode: the step after a lane's episode ended resets that lane (its
action is ignored, reward 0, neither terminated nor truncated).

Each lane steps its own :class:`~mjtraction.engines.cart.Cart` (the traction injected by
MuJoCo's passive callback), not a ``mujoco.batch.Batch``: the batched engine
(:mod:`mjtraction.engines.cart_batch`) runs whole closed-loop cases and has no public
step-with-a-given-torque API yet. scripts/bench_env.py measures what this costs against
Gymnasium's SyncVectorEnv of the same env.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mjtraction.env.suite import TractionTaskEnv

from gymnasium.vector import AutoresetMode, VectorEnv  # isort: skip
from gymnasium.vector.utils import batch_space  # isort: skip

__all__ = ["TractionVectorEnv"]


class TractionVectorEnv(VectorEnv):
    """N lanes of ``TractionTaskEnv(**kwargs)`` (see module doc).

    num_envs: the number of lanes (>= 1); max_episode_steps: accepted from
    ``gymnasium.make_vec`` and must be None (truncation is each episode's duration)
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any
    ) -> None:
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None:
            raise ValueError(
                "max_episode_steps must be None: the suite truncates at each episode's duration"
            )
        self.num_envs = int(num_envs)
        self.envs = [TractionTaskEnv(**kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self.render_mode = first.render_mode
        self.metadata = {**self.metadata, "render_fps": first.metadata["render_fps"]}
        self._done = np.zeros(self.num_envs, dtype=bool)
        n = len(first.names)
        self._obs = np.zeros((self.num_envs, n))

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or {self.num_envs} seeds, got {seed!r}")
        infos: dict[str, Any] = {}
        for i, (env, s) in enumerate(zip(self.envs, seeds, strict=True)):
            self._obs[i], info = env.reset(seed=s, options=options)
            infos = self._add_info(infos, info, i)
        self._done[:] = False
        return self._obs.copy(), infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.num_envs, 1):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, 1), got shape {actions.shape}"
            )
        reward = np.zeros(self.num_envs)
        term = np.zeros(self.num_envs, dtype=bool)
        trunc = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        for i, env in enumerate(self.envs):
            if self._done[i]:
                self._obs[i], info = env.reset()
            else:
                self._obs[i], reward[i], term[i], trunc[i], info = env.step(actions[i])
            infos = self._add_info(infos, info, i)
        self._done = term | trunc
        return self._obs.copy(), reward, term, trunc, infos

    def render(self) -> tuple[Any, ...] | None:
        frames = tuple(env.render() for env in self.envs)
        return None if self.render_mode is None else frames

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
