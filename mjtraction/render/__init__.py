"""Off-screen MP4 videos of recorded runs: the MuJoCo cart replayed beside strip charts.

One frame per ``speed/fps`` simulated seconds: on the left the MJCF cart from its ``track``
camera (:mod:`.scene`: the command gate on the floor, an arrow at the edge while the gate
is out of the picture, the wheels red with slip and that scale's legend), on the right
strip charts of x against x_r, v_s (and v̂_s with an observer) and u up to the frame's
time, which a cursor marks (:mod:`.charts`). :func:`write_comparison` puts two or more
cases side by side with shared chart ranges. Choose the GL backend with :func:`use_gl`
before anything imports mujoco (:mod:`.gl`).

    >>> from mjtraction.render import use_gl, write_video
    >>> use_gl("egl")  # doctest: +SKIP
    >>> write_video(traj, "run.mp4")  # doctest: +SKIP
"""

from __future__ import annotations

from mjtraction.render.charts import ChartLimits, StripCharts, chart_limits
from mjtraction.render.gl import GL_BACKENDS, INSTALL_HINT, RenderError, use_gl
from mjtraction.render.scene import CartScene, project
from mjtraction.render.settings import VideoSettings, frame_times, qpos_track
from mjtraction.render.video import (
    draw_charts,
    iter_frames,
    render_frames,
    write_comparison,
    write_video,
    write_videos,
)

__all__ = [
    "GL_BACKENDS",
    "INSTALL_HINT",
    "CartScene",
    "ChartLimits",
    "RenderError",
    "StripCharts",
    "VideoSettings",
    "chart_limits",
    "draw_charts",
    "frame_times",
    "iter_frames",
    "project",
    "qpos_track",
    "render_frames",
    "use_gl",
    "write_comparison",
    "write_video",
    "write_videos",
]
