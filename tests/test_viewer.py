"""The interactive viewer, for real, on a virtual display (Xvfb) where one is installed."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import time
import types

import numpy as np
import pytest

# The Xvfb tests are long subprocesses (marked slow, not in -m 'not slow'); the colouring test
# runs view() in-process on a stand-in for mujoco.viewer, so it needs no display.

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


@pytest.mark.slow
def test_view_runs_a_case_live_to_its_end(display):
    # 1 s of law (18) at 4x real time: the viewer opens, the cart runs the whole case
    # through its closed loop, and the command reports where it ended.
    res = _view(display, "--step", "1", "--duration", "1", "--speed", "4")
    assert res.returncode == 0, res.stderr
    assert "viewed 1 s" in res.stdout and "(duration)" in res.stdout
    x = float(res.stdout.split("x = ")[1].split()[0])
    assert 0.1 < x < 1.0  # moving towards the step, as simulate says at t = 1 s


@pytest.mark.slow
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


class _StandInViewer:
    """What view() uses of mujoco.viewer's passive handle; records the wheels' rgba at
    every sync beside the slip velocity computed here from the cart's state."""

    def __init__(self, model, data, carts, log):
        self.cam = types.SimpleNamespace(type=None, fixedcamid=None)
        self.model, self.data, self.carts, self.log = model, data, carts, log

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def is_running(self):
        return True

    def lock(self):
        return contextlib.nullcontext()

    def sync(self):
        m, d, cart = self.model, self.data, self.carts[0]
        v = d.qvel[m.jnt_dofadr[m.joint("slide").id]]
        omega = d.qvel[m.jnt_dofadr[m.joint("axle").id]]
        tyres = [m.geom(n).id for n in ("tyre_left", "tyre_right")]
        self.log.append((cart.r * omega - v, m.geom_rgba[tyres].copy()))


def test_viewer_colours_the_wheels_as_the_video_does(monkeypatch):
    # Law (18) at step 3.5 spins the wheels up (|v_s| from 0 to 1.7 m/s in 1 s): the
    # viewer's tyres must go from their material's dark colour (rolling) to red in
    # proportion to |v_s| / slip_full, the video scene's colouring (cartmodel.slip_rgba),
    # not jump to the geom's light grey.
    pytest.importorskip("mujoco.viewer")
    import mujoco.viewer

    import mjtraction.render.viewer as viewer
    from mjtraction import Case
    from mjtraction.engines.cartmodel import SLIP_RED

    carts, log = [], []

    class RecordedCart(viewer.Cart):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            carts.append(self)

    monkeypatch.setenv("DISPLAY", ":stand-in")
    monkeypatch.setattr(viewer, "FRAME", 1e-3)  # a sync every 10 physics steps at speed 10
    monkeypatch.setattr(viewer, "Cart", RecordedCart)
    monkeypatch.setattr(
        mujoco.viewer,
        "launch_passive",
        lambda m, d, **k: _StandInViewer(m, d, carts, log),
    )
    slip_full = 0.5
    case = Case.from_specs(x_r=3.5, duration=1.0)
    res = viewer.view(case, speed=10.0, slip_full=slip_full)
    assert res.stopped == "duration" and len(log) == 100
    m = carts[0].model
    dark = m.mat_rgba[m.geom_matid[m.geom("tyre_right").id]]
    shares = []
    for v_s, rgba in log:
        share = min(1.0, abs(v_s) / slip_full)
        shares.append(share)
        # the blend written out here, independently of slip_rgba; 1e-12: float rounding
        np.testing.assert_allclose(rgba, [(1 - share) * dark + share * SLIP_RED] * 2, atol=1e-12)
    assert min(shares) < 0.05 and max(shares) == 1.0  # both ends of the scale were exercised
