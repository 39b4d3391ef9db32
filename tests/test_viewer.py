"""The interactive viewer, for real, on a virtual display (Xvfb) where one is installed."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'

XVFB = shutil.which("Xvfb")


@pytest.fixture(scope="module")
def display():
    if XVFB is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb): no display to test on")
    for n in range(90, 100):
        if not os.path.exists(f"/tmp/.X11-unix/X{n}"):
            break
    proc = subprocess.Popen(
        [XVFB, f":{n}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for _ in range(100):
        if os.path.exists(f"/tmp/.X11-unix/X{n}"):
            break
        time.sleep(0.05)
    yield f":{n}"
    proc.terminate()
    proc.wait(10)


def _view(display: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "DISPLAY": display, "MUJOCO_GL": "glfw"}
    return subprocess.run(
        [sys.executable, "-m", "mjtraction.cli", "view", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_view_runs_a_case_live_to_its_end(display):
    # 1 s of law (18) at 4x real time: the viewer opens, the cart runs the whole case
    # through its closed loop, and the command reports where it ended.
    res = _view(display, "--step", "1", "--duration", "1", "--speed", "4")
    assert res.returncode == 0, res.stderr
    assert "viewed 1 s" in res.stdout and "(duration)" in res.stdout
    x = float(res.stdout.split("x = ")[1].split()[0])
    assert 0.1 < x < 1.0  # moving towards the step, as simulate says at t = 1 s


def test_view_without_a_display_says_why():
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MUJOCO_GL"] = "glfw"
    res = subprocess.run(
        [sys.executable, "-m", "mjtraction.cli", "view", "--duration", "0.1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 1
    assert "display" in res.stderr and "Traceback" not in res.stderr
