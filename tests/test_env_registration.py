"""The environment found by Gymnasium (make, make_vec) and rendered headless, each in a
fresh process where it matters: nothing of mjtraction imported first, MUJOCO_GL unset.

Gymnasium >= 1.0 has no entry-point plugin loader (0.x's ``gymnasium.envs`` group and
``load_plugin_envs`` were removed), so an id is found after ``import mjtraction.env`` or
through the ``"mjtraction.env:<id>"`` form, which imports it.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the optional extra mjtraction[rl]")

from mjtraction.env import ENV_ID  # noqa: E402


def _run(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    base = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**base, **env},
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_make_and_make_vec_from_a_process_that_imported_nothing_of_mjtraction():
    code = f"""
import sys, gymnasium
assert not any(m.startswith("mjtraction") for m in sys.modules)
env = gymnasium.make("mjtraction.env:{ENV_ID}")
obs, _ = env.reset(seed=0)
envs = gymnasium.make_vec("mjtraction.env:{ENV_ID}", num_envs=2)
vobs, _ = envs.reset(seed=0)
print(type(envs).__name__, obs.shape, vobs.shape)
"""
    p = _run(code)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["SyncVectorEnv", "(4,)", "(2,", "4)"]


def test_the_suite_from_a_process_that_imported_nothing_of_mjtraction():
    # The module-prefixed id imports mjtraction.env, which registers every id; make_vec
    # then takes the ids' vector_entry_point (the native vector env) by default
    code = """
import sys, gymnasium
assert not any(m.startswith("mjtraction") for m in sys.modules)
env = gymnasium.make("mjtraction.env:mjtraction/Braking-v0")
obs, _ = env.reset(seed=0)
envs = gymnasium.make_vec("mjtraction.env:mjtraction/Launch-v0", num_envs=2)
vobs, _ = envs.reset(seed=0)
print(type(envs).__name__, obs.shape, vobs.shape)
"""
    p = _run(code)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["TractionVectorEnv", "(8,)", "(2,", "8)"]


def test_a_bare_id_needs_the_import_first():
    # Gymnasium 1.x loads no plugins: the failure a user meets, stated here so that a
    # Gymnasium that brings entry points back shows up as this test failing
    p = _run("import gymnasium; gymnasium.make('mjtraction/Tracking-v0')")
    assert p.returncode != 0 and "NamespaceNotFound" in p.stderr


def test_make_vec_steps_the_copies_independently():
    envs = gymnasium.make_vec(ENV_ID, num_envs=2)
    assert isinstance(envs, gymnasium.vector.SyncVectorEnv)
    obs, _ = envs.reset(seed=0)
    np.testing.assert_array_equal(obs[0], obs[1])  # the same initial state, at rest
    obs, reward, terminated, truncated, _ = envs.step(np.array([[1.0], [-1.0]]))
    assert obs.shape == (2, 4) and reward.shape == (2,)
    assert not terminated.any() and not truncated.any()
    # opposite torques from rest push opposite ways: the wheels' speeds have opposite signs
    assert obs[0, 2] > 0 > obs[1, 2]
    envs.close()


def _gl_works(backend: str) -> bool:
    probe = (
        "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
        "mujoco.Renderer(m, 8, 8).render()"
    )
    return _run(probe, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend).returncode == 0


@pytest.mark.slow  # a fresh process rendering a frame: about 3 s
def test_rgb_array_renders_headless_with_mujoco_gl_unset():
    code = f"""
import gymnasium, numpy as np
env = gymnasium.make("mjtraction.env:{ENV_ID}", render_mode="rgb_array")
env.reset(seed=0)
for _ in range(5):
    env.step(np.array([1.0]))
frame = env.render()
import os
print(os.environ["MUJOCO_GL"], frame.shape, frame.dtype, int(frame.std() > 1.0))
"""
    p = _run(code)
    if p.returncode != 0:
        if not (_gl_works("egl") or _gl_works("osmesa")):
            pytest.skip("neither EGL nor OSMesa can create an OpenGL context on this machine")
        pytest.fail(f"rendering with MUJOCO_GL unset failed although a backend works:\n{p.stderr}")
    # EGL is the choice (as mjtraction video's); 270 x 480 RGB is the env's default size;
    # a frame of one colour (std <= 1 of 255) would be a blank context, not the scene
    assert p.stdout.split() == ["egl", "(270,", "480,", "3)", "uint8", "1"], p.stdout
