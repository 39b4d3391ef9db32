"""Gymnasium environments on the MuJoCo cart (the optional extra ``mjtraction[rl]``).

>>> import gymnasium  # doctest: +SKIP
>>> env = gymnasium.make("mjtraction.env:mjtraction/Tracking-v0")  # doctest: +SKIP
>>> envs = gymnasium.make_vec("mjtraction.env:mjtraction/Launch-v0", num_envs=8)  # doctest: +SKIP

The ``"mjtraction.env:<id>"`` form imports this package, which registers every id: Gymnasium
1.x has no entry-point plugin loader (0.x's ``gymnasium.envs`` entry-point group and
``load_plugin_envs`` were removed in 1.0; gymnasium/envs/registration.py of 1.4 has
neither), so a bare ``"mjtraction/<id>"`` needs ``import mjtraction.env`` first.

The ids (docs/env.md tables each):

- ``mjtraction/TractionCart-v1``: the paper's step in raw units (:mod:`.cart`)
- ``mjtraction/Tracking-v0``, ``mjtraction/Launch-v0``, ``mjtraction/Braking-v0``: the suite
  (:mod:`.suite`, :mod:`.tasks`), scaled observations, randomised tasks, each with
  :class:`~.vector.TractionVectorEnv` as its ``vector_entry_point``

Importing this package before mujoco selects the headless GL backend as ``mjtraction video``
does (:func:`mjtraction.render.use_gl`: ``MUJOCO_GL`` if set, else EGL); MuJoCo reads it once,
at its import, so a process that imported mujoco first keeps its own choice.
"""

from __future__ import annotations

import sys

from mjtraction.render.gl import RenderError, use_gl

if "mujoco" not in sys.modules:  # before the engines import it: MuJoCo reads MUJOCO_GL once
    try:
        use_gl(None)
    except RenderError:  # an unusable MUJOCO_GL: render() says so when asked to render
        pass

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "mjtraction.env needs Gymnasium: pip install 'mjtraction[rl]' (or gymnasium)"
    ) from e

from mjtraction.env.cart import ENV_ID, TractionCartEnv, default_case
from mjtraction.env.randomise import Draw, Randomisation
from mjtraction.env.suite import TractionTaskEnv
from mjtraction.env.tasks import TASKS, Task
from mjtraction.env.vector import TractionVectorEnv

__all__ = [
    "ENV_ID",
    "SUITE",
    "TASKS",
    "Draw",
    "Randomisation",
    "Task",
    "TractionCartEnv",
    "TractionTaskEnv",
    "TractionVectorEnv",
    "default_case",
    "register",
]

SUITE = {
    "mjtraction/Tracking-v0": "tracking",
    "mjtraction/Launch-v0": "launch",
    "mjtraction/Braking-v0": "braking",
}


def register() -> None:
    """Register every id with Gymnasium (done on import; repeated calls are no-ops)."""
    if ENV_ID not in gymnasium.registry:
        case = default_case()
        gymnasium.register(
            id=ENV_ID,
            entry_point="mjtraction.env.cart:TractionCartEnv",
            max_episode_steps=round(case.duration / (20 * 1e-3)),
        )
    for env_id, task in SUITE.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="mjtraction.env.suite:TractionTaskEnv",
            vector_entry_point="mjtraction.env.vector:TractionVectorEnv",
            kwargs={"task": task},
            # no max_episode_steps: each episode truncates at its own duration
        )


register()
