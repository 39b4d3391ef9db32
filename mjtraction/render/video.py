"""Frames and MP4s: the 3-D view beside its strip charts, one case or several side by side.

Frames are made one at a time and streamed to the encoder (mediapy, with the ffmpeg binary
of imageio-ffmpeg: no system ffmpeg needed), so memory does not grow with the duration, and
the file is written whole or not at all (a temp file renamed at the end).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..atomic import atomic_path
from ..case import Trajectory
from .charts import StripCharts, chart_limits
from .gl import RenderError
from .scene import CartScene
from .settings import VideoSettings, frame_times

__all__ = ["iter_frames", "render_frames", "write_comparison", "write_video"]

SEPARATOR = np.array([20, 20, 20], dtype=np.uint8)


def iter_frames(
    trajs: Trajectory | Sequence[Trajectory],
    settings: VideoSettings | None = None,
    labels: Sequence[str] | None = None,
) -> Iterator[NDArray]:
    """Yield the frames, (height, n·width, 3) uint8, of n trajectories side by side.

    Each case gets ``settings.width`` × ``settings.height``: its 3-D view, then its charts.
    The charts of all cases share their axis ranges, so equal heights mean equal values.
    Frames run from the earliest start to the latest end, every speed/fps seconds; a case
    that ends sooner holds its last pose. labels: one text line per case on its view.
    """
    settings = settings or VideoSettings()
    trajs = [trajs] if isinstance(trajs, Trajectory) else list(trajs)
    if not trajs:
        raise ValueError("trajs must hold at least one trajectory")
    labels = list(labels) if labels is not None else [""] * len(trajs)
    if len(labels) != len(trajs):
        raise ValueError(f"labels: {len(labels)} given for {len(trajs)} trajectories")
    limits = chart_limits(trajs)
    t0, t1 = limits.t
    times = frame_times(t1 - t0, settings.fps, settings.speed) + t0
    h, wv, wc = settings.height, settings.view_width, settings.chart_width
    with contextlib.ExitStack() as stack:
        scenes = [
            stack.enter_context(CartScene(tr, wv, h, settings, label))
            for tr, label in zip(trajs, labels, strict=True)
        ]
        charts = [StripCharts(tr, wc, h, limits) for tr in trajs] if settings.charts else None
        frame = np.empty((h, settings.width * len(trajs), 3), dtype=np.uint8)
        for t in times:
            for i, tr in enumerate(trajs):
                tk = float(np.clip(t, tr.t[0], tr.t[-1]))
                c0 = i * settings.width
                frame[:, c0 : c0 + wv] = scenes[i].at(tk)
                if charts is not None:
                    frame[:, c0 + wv : c0 + settings.width] = charts[i].at(tk)
                if i:
                    frame[:, c0 : c0 + 2] = SEPARATOR
            yield frame.copy()


def render_frames(traj: Trajectory, settings: VideoSettings | None = None) -> NDArray:
    """The frames, shape (n, height, width, 3) uint8, of ``traj`` replayed off-screen.

    Call :func:`use_gl` first (or set MUJOCO_GL) in a process that has not imported mujoco.
    Raises RenderError with installation hints when no GL context can be made.
    """
    return np.stack(list(iter_frames([traj], settings)))


# x264's "veryfast" preset: 3.2 against 5.5 ms per frame for the default ("medium") on
# the reproduction's 960 × 432 frames, at a file 4 % smaller (measured on 150 frames of
# Figure 7; scripts/bench_video.py times the encoder with these arguments).
ENCODER_ARGS = ("-preset", "veryfast")


def _encode(frames: Iterator[NDArray], path: Path, shape: tuple[int, int], fps: int) -> Path:
    import imageio_ffmpeg
    import mediapy

    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video file must end in .mp4, got {path.name!r}")
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    try:
        with (
            atomic_path(path) as tmp,
            mediapy.VideoWriter(tmp, shape, fps=fps, ffmpeg_args=ENCODER_ARGS) as writer,
        ):
            for frame in frames:
                writer.add_image(frame)
    except RenderError:
        raise
    except (OSError, RuntimeError) as e:
        raise RenderError(f"could not write {path}: {e}") from e
    return path


def write_video(
    traj: Trajectory, path: str | os.PathLike, settings: VideoSettings | None = None
) -> Path:
    """Render ``traj`` and write an H.264 MP4 at ``path``, whole or not at all."""
    settings = settings or VideoSettings()
    frames = iter_frames([traj], settings)
    return _encode(frames, Path(path), (settings.height, settings.width), settings.fps)


def write_comparison(
    trajs: Sequence[Trajectory],
    path: str | os.PathLike,
    settings: VideoSettings | None = None,
    labels: Sequence[str] | None = None,
) -> Path:
    """Several cases side by side in one MP4 (each ``settings.width`` wide), whole or not at all.

    The charts share their ranges; labels name each case on its view.
    """
    settings = settings or VideoSettings()
    trajs = list(trajs)
    if len(trajs) < 2:
        raise ValueError(f"a comparison needs at least two trajectories, got {len(trajs)}")
    if settings.width * len(trajs) > 8192:
        raise ValueError(
            f"{len(trajs)} cases of width {settings.width} make a frame wider than 8192 px"
        )
    frames = iter_frames(trajs, settings, labels)
    shape = (settings.height, settings.width * len(trajs))
    return _encode(frames, Path(path), shape, settings.fps)
