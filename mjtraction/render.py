"""Off-screen MP4 videos of a recorded run: the MuJoCo cart replayed from a Trajectory.

Any trajectory plays, from either engine: the cart's slide joint is x(t) and the drive
axle's angle is ∫ ω dt with ω = (v + v_s)/r, so the wheel turns faster than the cart rolls
exactly when it slips. What a viewer sees:

- the MJCF's ``track`` camera, which follows the cart (at ``distance`` from it);
- the commanded position x_r as a red gate on the floor (scene user geoms, drawn into the
  ``mjvScene`` after ``update_scene``, so the model itself is not changed);
- slip: the wheels go from grey (rolling) to red (|v_s| >= ``slip_full`` m/s), and a text
  line shows t, x, x_r and v_s.

OpenGL backend. MuJoCo picks its GL backend from ``MUJOCO_GL`` once, when ``mujoco`` is
first imported (``mujoco/rendering/classic/gl_context.py`` reads it at import), and
PyOpenGL fixes its platform on its own first import too. So the variable must be set in the
process before anything imports mujoco: :func:`use_gl` does that, and refuses, with the
reason, when mujoco was already imported with another backend. ``egl`` is the default (it
works without a display, on a GPU or Mesa's llvmpipe); ``osmesa`` is the pure-software
fallback. Frames are encoded with mediapy, using the ffmpeg binary of imageio-ffmpeg (no
system ffmpeg needed), and written whole or not at all.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .atomic import atomic_path
from .case import Trajectory

__all__ = [
    "GL_BACKENDS",
    "RenderError",
    "VideoSettings",
    "frame_times",
    "qpos_track",
    "render_frames",
    "use_gl",
    "write_video",
]

GL_BACKENDS = ("egl", "osmesa", "glfw")
INSTALL_HINT = (
    "Off-screen rendering needs an OpenGL backend for MuJoCo, chosen with the environment "
    "variable MUJOCO_GL (or --gl): MUJOCO_GL=egl needs libEGL (Debian/Ubuntu: apt-get "
    "install libegl1 libgl1, and libegl-mesa0 for software rendering without a GPU); "
    "MUJOCO_GL=osmesa needs OSMesa (apt-get install libosmesa6). PyOpenGL must be installed "
    "(it comes with mujoco)."
)


class RenderError(RuntimeError):
    """No working OpenGL backend, or a video that cannot be written."""


def use_gl(backend: str | None = None) -> str:
    """Select MuJoCo's GL backend before mujoco is imported; return the one in force.

    backend: 'egl' or 'osmesa' ('glfw' needs a display); None keeps MUJOCO_GL if set,
    else 'egl'. Raises RenderError if the name is unknown or mujoco was already imported
    with a different MUJOCO_GL (it cannot switch backends afterwards).
    """
    current = os.environ.get("MUJOCO_GL", "").strip().lower()
    chosen = (backend or current or "egl").strip().lower()
    if chosen not in GL_BACKENDS:
        raise RenderError(
            f"MUJOCO_GL={chosen!r} is not a backend this tool can render with; allowed: "
            f"{', '.join(GL_BACKENDS)}. {INSTALL_HINT}"
        )
    if "mujoco" in sys.modules and current != chosen:
        raise RenderError(
            f"mujoco was imported with MUJOCO_GL={current or '(unset)'!s} before "
            f"{chosen!r} could be selected, and MuJoCo reads it only at import; set "
            f"MUJOCO_GL={chosen} in the environment before starting Python"
        )
    os.environ["MUJOCO_GL"] = chosen
    if chosen in ("egl", "osmesa"):
        # MuJoCo refuses a PYOPENGL_PLATFORM that differs from MUJOCO_GL (an inherited
        # 'egl' breaks --gl osmesa): make them agree.
        os.environ["PYOPENGL_PLATFORM"] = chosen
    return chosen


@dataclass(frozen=True)
class VideoSettings:
    """width, height: frame size [px] (even, for H.264); fps: frames per second [1/s];
    speed: simulated seconds per video second [-]; slip_full: |v_s| drawn fully red [m/s];
    distance: the track camera's distance from the cart [m]; overlay: draw the t/x/v_s text line."""

    width: int = 640
    height: int = 360
    fps: int = 30
    speed: float = 1.0
    slip_full: float = 0.5
    distance: float = 3.0
    overlay: bool = True

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 16 or v > 4096 or v % 2:
                raise ValueError(f"{name} must be an even integer in [16, 4096] pixels, got {v!r}")
        if not isinstance(self.fps, int) or not 1 <= self.fps <= 240:
            raise ValueError(f"fps must be an integer in [1, 240], got {self.fps!r}")
        for name in ("speed", "slip_full", "distance"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")


def frame_times(duration: float, fps: int, speed: float = 1.0) -> NDArray:
    """Simulated times [s] of the frames: one every speed/fps seconds, from 0 to duration."""
    n = math.floor(duration * fps / speed + 1e-9) + 1
    return np.arange(n) * (speed / fps)


def qpos_track(traj: Trajectory, r: float) -> tuple[NDArray, NDArray]:
    """(x [m], axle angle [rad]) at the trajectory's samples, for r the wheel radius [m].

    The angle integrates ω = (v + v_s)/r by the trapezoid rule from 0.
    """
    omega = (np.asarray(traj.v) + np.asarray(traj.v_s)) / r
    theta = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(traj.t))))
    return np.asarray(traj.x, dtype=float), theta


def _scene_model(traj: Trajectory):
    from .engines.cart import Cart

    # The same cart MuJoCo simulates for this case (its r, and its settled height).
    cart = Cart(traj.case.replace(output_dt=0.001), contact="injected")
    return cart.model, cart.data, cart.physical.r


def _overlay(frame: NDArray, text: str) -> NDArray:
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    size = max(10, frame.shape[0] // 22)
    font = ImageFont.load_default(size=size)
    pad = max(2, size // 4)
    box = draw.textbbox((pad, pad), text, font=font)
    draw.rectangle((box[0] - pad, box[1] - pad, box[2] + pad, box[3] + pad), fill=(0, 0, 0))
    draw.text((pad, pad), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


def render_frames(traj: Trajectory, settings: VideoSettings | None = None) -> NDArray:
    """The frames, shape (n, height, width, 3) uint8, of ``traj`` replayed off-screen.

    Call :func:`use_gl` first (or set MUJOCO_GL) in a process that has not imported mujoco.
    Raises RenderError with installation hints when no GL context can be made.
    """
    settings = settings or VideoSettings()
    use_gl(None)
    try:
        import mujoco
    except Exception as e:  # e.g. an invalid MUJOCO_GL makes the import itself fail
        raise RenderError(
            f"cannot import mujoco with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: "
            f"{type(e).__name__}: {e}. {INSTALL_HINT}"
        ) from e

    model, data, r = _scene_model(traj)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, settings.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, settings.height)
    # Software GL (llvmpipe) is the common case here: shadows, reflections and 4× MSAA
    # would cost 10× per frame (0.19 s vs 0.02 s at 640 × 360 on one core).
    model.vis.quality.offsamples = 0
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        renderer = mujoco.Renderer(model, settings.height, settings.width)
    except Exception as e:
        raise RenderError(
            f"could not create an off-screen OpenGL context with MUJOCO_GL={backend}: "
            f"{type(e).__name__}: {e}. {INSTALL_HINT}"
        ) from e

    ix = model.jnt_qposadr[model.joint("slide").id]
    ia = model.jnt_qposadr[model.joint("axle").id]
    qpos0 = data.qpos.copy()
    wheels = [
        model.geom(n).id
        for n in ("wheel_left", "wheel_right", "tyre_left", "tyre_right")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) >= 0
    ]
    grey = model.geom_rgba[wheels].copy()
    red = np.array([0.9, 0.1, 0.1, 1.0])

    # The MJCF's own "track" camera (it follows the cart's centre of mass), moved along
    # its line of sight to the asked distance.
    cam = model.camera("track").id
    offset = model.cam_pos[cam].copy()
    model.cam_pos[cam] = offset * (settings.distance / np.linalg.norm(offset))

    x, theta = qpos_track(traj, r)
    times = frame_times(float(traj.t[-1] - traj.t[0]), settings.fps, settings.speed) + traj.t[0]
    xs, ths = np.interp(times, traj.t, x), np.interp(times, traj.t, theta)
    vss = np.interp(times, traj.t, traj.v_s)
    x_r = traj.case.x_r
    frames = np.empty((len(times), settings.height, settings.width, 3), dtype=np.uint8)
    try:
        for k, (t, xk, th, vs) in enumerate(zip(times, xs, ths, vss, strict=True)):
            data.qpos[:] = qpos0
            data.qpos[ix], data.qpos[ia] = xk, th
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            share = min(1.0, abs(vs) / settings.slip_full)
            model.geom_rgba[wheels] = (1 - share) * grey + share * red
            renderer.update_scene(data, camera=cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            _add_goal(mujoco, renderer.scene, x_r)
            frame = renderer.render()
            if settings.overlay:
                frame = _overlay(
                    frame,
                    f"t = {t:5.2f} s   x = {xk:7.3f} m   x_r = {x_r:g} m   v_s = {vs:+.3f} m/s",
                )
            frames[k] = frame
    finally:
        renderer.close()
    return frames


def _add_goal(mujoco, scene, x_r: float) -> None:
    """The commanded position: a red stripe across the floor and a post, as user geoms."""
    eye = np.eye(3).ravel()
    for size, pos, rgba in (
        ([0.025, 0.4, 0.002], [x_r, 0.0, 0.002], [0.9, 0.1, 0.1, 1.0]),
        ([0.01, 0.01, 0.25], [x_r, 0.42, 0.25], [0.9, 0.1, 0.1, 1.0]),
    ):
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            mujoco.mjtGeom.mjGEOM_BOX,
            np.array(size, dtype=float),
            np.array(pos, dtype=float),
            eye,
            np.array(rgba, dtype=np.float32),
        )
        scene.ngeom += 1


def write_video(
    traj: Trajectory, path: str | os.PathLike, settings: VideoSettings | None = None
) -> Path:
    """Render ``traj`` and write an H.264 MP4 at ``path``, whole or not at all."""
    import imageio_ffmpeg
    import mediapy

    settings = settings or VideoSettings()
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video file must end in .mp4, got {path.name!r}")
    frames = render_frames(traj, settings)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    try:
        with atomic_path(path) as tmp:
            mediapy.write_video(tmp, frames, fps=settings.fps)
    except Exception as e:
        raise RenderError(f"could not write {path}: {e}") from e
    return path
