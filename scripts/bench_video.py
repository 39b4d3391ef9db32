"""Time a video frame's parts: the strip charts two ways, the 3-D view, the encoder.

    MUJOCO_GL=egl PYTHONPATH=. python scripts/bench_video.py [--frames 60] [--repeat 5]

Charts, as mjtraction.render.charts draws them: matplotlib renders the axes twice per video
(traces in full and none), then each frame is numpy copies of pixel blocks, a cursor and
dots. Against it, the obvious way: one matplotlib figure, its lines' data cut at t and the
cursor moved, redrawn (canvas.draw) and copied out for every frame. Also the one-off set-up
of the charts, the 3-D view with its gate, ruler, arrow and legend (CartScene.at), and
H.264 encoding of whole frames. Prints min and median per frame [ms] of --repeat
interleaved rounds of --frames frames each, at the default frame (960 × 432: view
576 × 432, charts 384 × 432).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from mjtraction import Case, simulate
from mjtraction.render import VideoSettings, use_gl
from mjtraction.render.video import ENCODER_ARGS


def redraw_charts(traj, width: int, height: int):
    """The per-frame-redraw alternative: returns draw(t) -> RGB array."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    lines, cursors = [], []
    for ax, y in zip(axes, (traj.x, traj.v_s, traj.u), strict=True):
        (ln,) = ax.plot(traj.t, y, lw=1.2)
        ax.set_xlim(traj.t[0], traj.t[-1])
        ax.set_ylim(float(np.min(y)) - 1, float(np.max(y)) + 1)
        lines.append((ln, y))
        cursors.append(ax.axvline(0.0, color="k"))

    def draw(t: float):
        n = int(np.searchsorted(traj.t, t, side="right"))
        for ln, y in lines:
            ln.set_data(traj.t[:n], y[:n])
        for c in cursors:
            c.set_xdata([t, t])
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    return draw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames per round")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved rounds")
    args = ap.parse_args()
    use_gl(None)
    from mjtraction.render.charts import StripCharts
    from mjtraction.render.scene import CartScene

    settings = VideoSettings()
    case = Case.from_specs(controller="slip", u_max=10.0, x_r=50.0, duration=40.0)
    traj = simulate(case)
    h, wv, wc = settings.height, settings.view_width, settings.chart_width
    times = np.linspace(0.0, 40.0, args.frames)

    t0 = time.perf_counter()
    charts = StripCharts(traj, wc, h)
    setup = time.perf_counter() - t0
    redraw = redraw_charts(traj, wc, h)
    scene = CartScene(traj, wv, h, settings)
    frames = [np.hstack([scene.at(t), charts.at(t)]) for t in times]

    def encode():
        import imageio_ffmpeg
        import mediapy

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
        with tempfile.TemporaryDirectory() as d:
            with mediapy.VideoWriter(
                Path(d) / "b.mp4", (h, settings.width), fps=30, ffmpeg_args=ENCODER_ARGS
            ) as w:
                for f in frames:
                    w.add_image(f)

    fns = {
        "charts, pre-rendered (numpy per frame)": lambda: [charts.at(t) for t in times],
        "charts, matplotlib redraw per frame": lambda: [redraw(t) for t in times],
        "3-D view (mj_forward, render, overlay)": lambda: [scene.at(t) for t in times],
        "H.264 encoding of whole frames": encode,
    }
    rounds: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(args.repeat):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            rounds[name].append((time.perf_counter() - t) / args.frames * 1e3)
    scene.close()
    print(
        f"frame {settings.width} x {h} (view {wv}, charts {wc}); {args.frames} frames x "
        f"{args.repeat} rounds; per frame [ms]:"
    )
    for name, ms in rounds.items():
        print(f"  {name:42s} min {min(ms):7.2f}   median {statistics.median(ms):7.2f}")
    print(f"  charts set-up, once per video: {setup * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
