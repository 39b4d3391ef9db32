"""Run a case live in MuJoCo's interactive viewer (``mjtraction view``).

The cart steps in real time (or ``speed`` times it) through its own closed loop
(:meth:`~mjtraction.engines.cart.Cart.closed_loop_step`) in this thread, while
``mujoco.viewer.launch_passive`` draws it from the MJCF's ``track`` camera; the wheels go
from grey to red with the slip velocity, as in the videos. The viewer needs a display
(GLFW): on a server, run it under Xvfb (Debian's ``xvfb``: ``xvfb-run mjtraction view``).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass

from mjtraction.case import Case
from mjtraction.engines.cart import Cart
from mjtraction.errors import Diverged, SimulationError

__all__ = ["ViewResult", "view"]

FRAME = 1.0 / 60.0  # [s] of wall-clock time between viewer syncs


@dataclass(frozen=True)
class ViewResult:
    """What a viewer session ran: simulated time [s], final x [m], and why it stopped."""

    t: float
    x: float
    stopped: str  # 'duration', 'closed' (the window) or 'diverged: ...'


def view(
    case: Case,
    *,
    contact: str = "injected",
    physics_dt: float = 1e-3,
    speed: float = 1.0,
    slip_full: float = 0.5,
) -> ViewResult:
    """Show ``case`` live until its duration ends or the window is closed.

    speed: simulated seconds per wall-clock second [-]; slip_full: |v_s| drawn fully red
    [m/s]. Raises RuntimeError (with the reason) when no viewer window can be opened.
    """
    for name, value in (("speed", speed), ("slip_full", slip_full)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise RuntimeError(
            "no display (DISPLAY is not set): MuJoCo's viewer needs one; on a server run "
            "'xvfb-run mjtraction view ...' (Debian: apt-get install xvfb)"
        )
    import mujoco
    import mujoco.viewer

    from mjtraction.engines.cartmodel import rest_rgba, slip_rgba

    cart = Cart(case, contact=contact, physics_dt=physics_dt)
    cart.reset()
    m, d = cart.model, cart.data
    wheels = [m.geom(n).id for n in ("wheel_left", "wheel_right", "tyre_left", "tyre_right")]
    grey = rest_rgba(m, wheels)  # the materials' colours: geom_rgba would override them
    per_frame = max(1, round(FRAME * speed / m.opt.timestep))
    stopped = "duration"
    try:
        handle = mujoco.viewer.launch_passive(m, d, show_left_ui=False, show_right_ui=False)
    except Exception as e:  # GLFW without a display, no GL
        raise RuntimeError(
            f"cannot open MuJoCo's viewer ({e}); it needs a display: on a server run "
            "'xvfb-run mjtraction view ...' (Debian: apt-get install xvfb)"
        ) from None
    with handle as v:
        v.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        v.cam.fixedcamid = m.camera("track").id
        start = time.perf_counter()
        left = round(case.duration / m.opt.timestep)  # physics steps still to run
        while left > 0:
            if not v.is_running():
                stopped = "closed"
                break
            try:
                n = min(per_frame, left)
                cart.closed_loop_step(n)
                left -= n
            except Diverged as e:
                stopped = f"diverged: {e}"
                break
            except SimulationError as e:  # a NaN or inf from a model or law
                stopped = f"failed: {e}"
                break
            v_s = cart.r * d.qvel[cart._iw] - d.qvel[cart._iv]
            with v.lock():
                m.geom_rgba[wheels] = slip_rgba(grey, v_s, slip_full)
            v.sync()
            lag = cart.time / speed - (time.perf_counter() - start)
            if lag > 0:
                time.sleep(lag)
    return ViewResult(t=cart.time, x=float(d.qpos[cart._ix]), stopped=stopped)
