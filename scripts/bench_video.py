"""Time a video frame's parts: the strip charts two ways, the 3-D view, the encoder; or
(--memory) the peak memory of rendering a whole video.

    MUJOCO_GL=egl PYTHONPATH=. python scripts/bench_video.py [--frames 60] [--repeat 5]
    MUJOCO_GL=egl PYTHONPATH=. python scripts/bench_video.py --memory [--repeat 3]

Charts, as mjtraction.render.charts draws them: matplotlib renders the axes twice per video
(traces in full and none), then each frame is numpy copies of pixel blocks, a cursor and
dots. Against it, the obvious way: one matplotlib figure, its lines' data cut at t and the
cursor moved, redrawn (canvas.draw) and copied out for every frame. Also the one-off set-up
of the charts, the 3-D view with its gate, ruler, arrow and legend (CartScene.at), and
H.264 encoding of whole frames. Prints min and median per frame [ms] of --repeat
interleaved rounds of --frames frames each, at the default frame (960 × 432: view
576 × 432, charts 384 × 432).

--memory: peak memory of fresh processes, --repeat interleaved rounds (min, median) of

- "one process": simulate the CLI's default case, draw its charts and render its video in a
  single process (what ``mjtraction video`` did before it forked its simulation);
- "mjtraction video": the command with its defaults (``--out`` only): the simulation and the
  charts in forked children, the rendering in the command's process;
- "reproduction worker": the reproduction's video worker as mjtraction.paper.pipeline starts
  it (spawned, charts drawn by the parent), writing one 40 s video at the reproduction's
  size (law (22), step 50 m, as the timings above).

Each reports the peak RSS of its largest process (the largest VmHWM in its process tree:
the command or the worker, their children, ffmpeg), the peak of the summed PSS of its whole process
tree, ffmpeg included (PSS splits the pages processes share, so the sum is what the tree
occupies), both sampled every 20 ms, and the wall time [s].
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from mjtraction import Case, simulate
from mjtraction.render import VideoSettings, use_gl
from mjtraction.render.video import _encode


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


ONE_PROCESS = """
import sys
from mjtraction import Case, simulate
from mjtraction.render import use_gl, write_video
use_gl(None)
write_video(simulate(Case.from_specs(duration=30.0)), sys.argv[1])
"""


def _tree(root: int) -> list[int]:
    pids, todo = [], [root]
    while todo:
        pid = todo.pop()
        pids.append(pid)
        try:
            for task in os.listdir(f"/proc/{pid}/task"):
                with open(f"/proc/{pid}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            pass
    return pids


def _status_kb(pid: int, field: str) -> int:
    try:
        with open(f"/proc/{pid}/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith(field))
    except (OSError, StopIteration):
        return 0


def _pss_kb(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("Pss:"))
    except (OSError, StopIteration):
        return 0


class TreeSampler:
    """Samples a process tree every 20 ms: the largest VmHWM of any of its processes [kB]
    (a high-water mark, so a sample after the peak still sees it) and the peak of their
    summed PSS [kB]. Not ru_maxrss: an exec'd child's counts the RSS of the process that
    started it (the kernel keeps the pre-exec mm's high-water mark), here this script's."""

    def __init__(self, root: int) -> None:
        self.root, self.hwm, self.pss = root, 0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            pids = _tree(self.root)
            self.hwm = max([self.hwm] + [_status_kb(p, "VmHWM:") for p in pids])
            self.pss = max(self.pss, sum(_pss_kb(p) for p in pids))
            time.sleep(0.02)

    def stop(self) -> tuple[float, float]:
        """(largest VmHWM [MB], peak summed PSS [MB])."""
        self._stop.set()
        self._thread.join()
        return self.hwm / 1024, self.pss / 1024


def measure_command(cmd: list[str]) -> tuple[float, float, float]:
    """(peak RSS of its largest process [MB], peak summed PSS of its tree [MB], wall [s])."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    sampler = TreeSampler(proc.pid)
    while proc.poll() is None:  # sample the live tree, then reap
        time.sleep(0.02)
    wall = time.perf_counter() - t0
    hwm, pss = sampler.stop()
    if proc.returncode:
        raise SystemExit(f"{cmd} failed with status {proc.returncode}")
    return hwm, pss, wall


def measure_worker(out: Path) -> tuple[float, float, float]:
    """The reproduction's video worker (spawned, as the pipeline starts it), one 40 s video."""
    from mjtraction.paper.figures import video_jobs
    from mjtraction.paper.records import Settings
    from mjtraction.render import write_videos
    from mjtraction.studies.pools import new_pool, timed

    traj = simulate(Case.from_specs(controller="slip", u_max=10.0, x_r=50.0, duration=40.0))
    jobs, video = video_jobs({"fig7": traj}, Settings(), out)
    t0 = time.perf_counter()
    pool = new_pool(1, "spawn")
    try:
        pool.submit(int, 0).result()  # started: its pid is known
        (pid,) = list(pool._processes)  # the stdlib's own record of its processes
        sampler = TreeSampler(pid)
        pool.submit(timed, write_videos, jobs, video).result()
        hwm, pss = sampler.stop()
    finally:
        pool.shutdown()
    return hwm, pss, time.perf_counter() - t0


def memory(repeat: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        runs = {
            "one process (simulate, charts, render)": lambda: measure_command(
                [sys.executable, "-c", ONE_PROCESS, str(out / "a.mp4")]
            ),
            "mjtraction video (defaults)": lambda: measure_command(
                [sys.executable, "-m", "mjtraction.cli", "video", "--out", str(out / "b.mp4")]
            ),
            "reproduction worker (40 s video)": lambda: measure_worker(out),
        }
        got: dict[str, list[tuple[float, float, float]]] = {k: [] for k in runs}
        for _ in range(repeat):
            for name, run in runs.items():
                got[name].append(run())
    print(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}; {repeat} interleaved rounds; min / median")
    print(f"  {'':40s} {'peak RSS [MB]':>15s} {'tree PSS [MB]':>15s} {'wall [s]':>13s}")
    for name, rows in got.items():
        cols = list(zip(*rows, strict=True))
        cells = [f"{min(c):6.0f} / {statistics.median(c):<6.0f}" for c in cols[:2]]
        cells.append(f"{min(cols[2]):5.1f} / {statistics.median(cols[2]):<5.1f}")
        print(f"  {name:40s} {cells[0]:>15s} {cells[1]:>15s} {cells[2]:>13s}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames per round")
    ap.add_argument("--repeat", type=int, help="interleaved rounds (default 5; --memory: 3)")
    ap.add_argument("--memory", action="store_true", help="peak memory of whole videos instead")
    args = ap.parse_args()
    use_gl(None)  # before mujoco is imported; the subprocesses inherit MUJOCO_GL
    if args.memory:
        memory(args.repeat or 3)
        return
    args.repeat = args.repeat or 5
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

    def encode():  # as the videos are written: a pipe to ffmpeg with ENCODER_ARGS
        with tempfile.TemporaryDirectory() as d:
            _encode(iter(frames), Path(d) / "b.mp4", (h, settings.width), 30)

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
