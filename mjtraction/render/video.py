"""Frames and MP4s: the 3-D view beside its strip charts, one case or several side by side.

Frames are made one at a time and streamed to the encoder (a pipe to the ffmpeg binary of
imageio-ffmpeg: no system ffmpeg needed), so memory does not grow with the duration, and
the file is written whole or not at all (a temp file renamed at the end).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Trajectory
from mjtraction.files.atomic import atomic_path
from mjtraction.render.charts import StripCharts, chart_limits
from mjtraction.render.gl import RenderError
from mjtraction.render.scene import CartScene
from mjtraction.render.settings import VideoSettings, frame_times

__all__ = [
    "draw_charts",
    "iter_frames",
    "render_frames",
    "write_comparison",
    "write_video",
    "write_videos",
]

SEPARATOR = np.array([20, 20, 20], dtype=np.uint8)


def draw_charts(
    trajs: Trajectory | Sequence[Trajectory], settings: VideoSettings | None = None
) -> list[StripCharts] | None:
    """The strip charts :func:`iter_frames` draws for ``trajs`` (shared ranges), or None
    when ``settings.charts`` is off.

    Drawing needs matplotlib (about 40 MB in a process); passed as ``charts=`` to
    :func:`iter_frames`, :func:`write_video` or :func:`write_comparison`, possibly in another
    process (they pickle: numpy images), they spare the process that renders the frames
    matplotlib: the reproduction draws them before handing the videos to its worker.
    """
    settings = settings or VideoSettings()
    trajs = [trajs] if isinstance(trajs, Trajectory) else list(trajs)
    if not settings.charts:
        return None
    limits = chart_limits(trajs)
    return [StripCharts(tr, settings.chart_width, settings.height, limits) for tr in trajs]


def _check_charts(charts, trajs: list[Trajectory], settings: VideoSettings) -> None:
    if not settings.charts:
        raise ValueError("charts were given, but settings.charts is False")
    if len(charts) != len(trajs):
        raise ValueError(f"charts: {len(charts)} given for {len(trajs)} trajectories")
    for i, (c, tr) in enumerate(zip(charts, trajs, strict=True)):
        if (c.width, c.height) != (settings.chart_width, settings.height):
            raise ValueError(
                f"charts[{i}] is {c.width} x {c.height} px; these settings draw "
                f"{settings.chart_width} x {settings.height} (draw_charts with the same settings)"
            )
        if not (np.array_equal(c.traj.t, tr.t) and np.array_equal(c.traj.x, tr.x)):
            raise ValueError(f"charts[{i}] were drawn for another trajectory")


def iter_frames(
    trajs: Trajectory | Sequence[Trajectory],
    settings: VideoSettings | None = None,
    labels: Sequence[str] | None = None,
    charts: Sequence[StripCharts] | None = None,
) -> Iterator[NDArray]:
    """Yield the frames, (height, n·width, 3) uint8, of n trajectories side by side.

    Each case gets ``settings.width`` × ``settings.height``: its 3-D view, then its charts.
    The charts of all cases share their axis ranges, so equal heights mean equal values.
    Frames run from the earliest start to the latest end, every speed/fps seconds; a case
    that ends sooner holds its last pose. labels: one text line per case on its view.
    charts: :func:`draw_charts` of the same trajectories and settings, drawn beforehand
    (None: drawn here).
    """
    settings = settings or VideoSettings()
    trajs = [trajs] if isinstance(trajs, Trajectory) else list(trajs)
    if not trajs:
        raise ValueError("trajs must hold at least one trajectory")
    labels = list(labels) if labels is not None else [""] * len(trajs)
    if len(labels) != len(trajs):
        raise ValueError(f"labels: {len(labels)} given for {len(trajs)} trajectories")
    if charts is not None:
        _check_charts(charts, trajs, settings)
    limits = chart_limits(trajs)
    t0, t1 = limits.t
    times = frame_times(t1 - t0, settings.fps, settings.speed) + t0
    h, wv = settings.height, settings.view_width
    with contextlib.ExitStack() as stack:
        scenes = [
            stack.enter_context(CartScene(tr, wv, h, settings, label))
            for tr, label in zip(trajs, labels, strict=True)
        ]
        if charts is None:
            charts = draw_charts(trajs, settings)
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


def ffmpeg_command(path: Path, shape: tuple[int, int], fps: int) -> list[str]:
    """The ffmpeg command that reads raw RGB frames of ``shape`` (height, width) on stdin
    and writes H.264 (yuv420p, x264's default quality, ENCODER_ARGS) to ``path``.

    mediapy.VideoWriter's command for the same arguments, flag for flag (so the files are
    the same bytes); not mediapy itself, whose import loads matplotlib.pyplot and IPython
    (47 MB: scripts/bench_video.py --memory) for a pipe to ffmpeg.
    """
    import imageio_ffmpeg

    h, w = shape
    return [
        imageio_ffmpeg.get_ffmpeg_exe(),
        *("-v", "error", "-f", "rawvideo", "-vcodec", "rawvideo", "-pix_fmt", "rgb24"),
        *("-s", f"{w}x{h}", "-r", f"{fps}", "-i", "-", "-an"),
        *("-vcodec", "h264", "-pix_fmt", "yuv420p", *ENCODER_ARGS, "-y", str(path)),
    ]


def _encode(frames: Iterator[NDArray], path: Path, shape: tuple[int, int], fps: int) -> Path:
    import subprocess

    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video file must end in .mp4, got {path.name!r}")
    try:
        with atomic_path(path) as tmp:
            # Its own process group: Ctrl-C at a terminal reaches Python (an interruption,
            # which stops ffmpeg below), not ffmpeg first (a failed write, exit status 1).
            proc = subprocess.Popen(
                ffmpeg_command(tmp, shape, fps),
                stdin=subprocess.PIPE,
                stderr=subprocess.PIPE,
                process_group=0,
            )
            try:
                assert proc.stdin is not None and proc.stderr is not None
                for frame in frames:
                    if frame.shape != (*shape, 3) or frame.dtype != np.uint8:
                        raise RenderError(
                            f"could not write {path}: a frame of shape {frame.shape} "
                            f"{frame.dtype}, expected {(*shape, 3)} uint8"
                        )
                    try:
                        proc.stdin.write(np.ascontiguousarray(frame).data)
                    except BrokenPipeError:  # ffmpeg exited: its message says why
                        break
                with contextlib.suppress(BrokenPipeError):
                    proc.stdin.close()
                if proc.wait():
                    raise RenderError(
                        f"could not write {path}: ffmpeg exited with status {proc.returncode}: "
                        f"{proc.stderr.read().decode(errors='replace').strip()}"
                    )
            finally:  # interrupted or failed: stop ffmpeg before the temp file goes
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
                for pipe in (proc.stdin, proc.stderr):
                    with contextlib.suppress(OSError):
                        pipe.close()  # type: ignore[union-attr]
    except RenderError:  # from the frames (no GL context) or from ffmpeg, as it says
        raise
    except OSError as e:
        raise RenderError(f"could not write {path}: {e}") from e
    return path


def write_video(
    traj: Trajectory,
    path: str | os.PathLike,
    settings: VideoSettings | None = None,
    charts: StripCharts | None = None,
) -> Path:
    """Render ``traj`` and write an H.264 MP4 at ``path``, whole or not at all.

    charts: ``draw_charts(traj, settings)[0]`` drawn beforehand (None: drawn here)."""
    settings = settings or VideoSettings()
    given = None if charts is None else [charts]
    if given is not None:  # before any work (iter_frames checks only once it runs)
        _check_charts(given, [traj], settings)
    frames = iter_frames([traj], settings, charts=given)
    return _encode(frames, Path(path), (settings.height, settings.width), settings.fps)


def write_videos(
    videos: Mapping[str, tuple[Trajectory, str | os.PathLike, StripCharts | None]],
    settings: VideoSettings | None = None,
) -> dict[str, Path]:
    """Several MP4s, one per key: (trajectory, path, charts or None) as :func:`write_video`
    takes them; returns the paths by key. A plain function of plain data, for a worker
    process (the reproduction's, which is given the charts drawn)."""
    return {
        key: write_video(traj, path, settings, charts)
        for key, (traj, path, charts) in videos.items()
    }


def write_comparison(
    trajs: Sequence[Trajectory],
    path: str | os.PathLike,
    settings: VideoSettings | None = None,
    labels: Sequence[str] | None = None,
    charts: Sequence[StripCharts] | None = None,
) -> Path:
    """Several cases side by side in one MP4 (each ``settings.width`` wide), whole or not at all.

    The charts share their ranges; labels name each case on its view. charts:
    ``draw_charts(trajs, settings)`` drawn beforehand (None: drawn here).
    """
    settings = settings or VideoSettings()
    trajs = list(trajs)
    if len(trajs) < 2:
        raise ValueError(f"a comparison needs at least two trajectories, got {len(trajs)}")
    if settings.width * len(trajs) > 8192:
        raise ValueError(
            f"{len(trajs)} cases of width {settings.width} make a frame wider than 8192 px"
        )
    if charts is not None:
        _check_charts(charts, trajs, settings)
    frames = iter_frames(trajs, settings, labels, charts)
    shape = (settings.height, settings.width * len(trajs))
    return _encode(frames, Path(path), shape, settings.fps)
