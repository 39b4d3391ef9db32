"""Figures and videos of one reproduction: data in (a :class:`Reproduction`), files out."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mjtraction.analysis.describing import describing_function, outcome
from mjtraction.case import Case, Trajectory
from mjtraction.files.atomic import save_figure
from mjtraction.paper.records import Reproduction

__all__ = ["VIDEO_CASES", "make_figures", "make_videos", "render_videos", "video_trajectories"]

VIDEO_CASES = (("fig6b", "diverging"), ("fig7", "converging"))  # (case key, what it shows)


def _save_png(fig, path: Path) -> Path:
    return save_figure(fig, path, dpi=100)


def make_figures(rep: Reproduction, out: Path) -> dict[str, Path]:
    """Figures 5-9 (both engines overlaid), the describing-function study and the map."""
    import matplotlib.pyplot as plt

    from mjtraction.render.plots import (
        ENGINE_STYLE,
        plot_describing_function,
        plot_near_critical,
        plot_outcome_map,
        plot_trajectory,
    )

    files: dict[str, Path] = {}
    for pc in rep.cases:
        panels = None
        fig = None
        for engine, traj in rep.runs.get(pc.key, {}).items():
            fig = plot_trajectory(
                traj,
                panels,
                label=f"{engine} ({outcome(traj)})",
                style=ENGINE_STYLE.get(engine, "-."),
                title=f"{pc.figure}: {pc.title}",
            )
            panels = fig.axes[:5]
        if fig is not None:
            files[pc.key] = _save_png(fig, out / f"{pc.key}.png")

    amps = np.logspace(-2, 2, 200)
    for fr, study in rep.df.items():
        model = Case.from_specs(friction=fr).friction
        fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout="constrained")
        plot_describing_function(
            amps,
            {fr: describing_function(model, amps).real},
            study.n_star,
            {fr: study.a_star},
            {e: a for e, a in study.amplitude.items() if math.isfinite(a)},
            ax=axes[0],
        )
        sub = axes[1].get_subplotspec().subgridspec(2, 1)
        axes[1].remove()
        pair = [fig.add_subplot(sub[0]), fig.add_subplot(sub[1])]
        if study.near:
            plot_near_critical(study.near, study.shadow, study.omega, study.a_star, axes=pair)
        fig.suptitle(f"Describing function vs simulation, law (18), {fr}", fontsize=10)
        files[f"df_{fr}"] = _save_png(fig, out / f"describing_function_{fr}.png")

    m = rep.obs_map
    files["observer_map"] = _save_png(
        plot_outcome_map(m.steps, m.scales, m.outcomes, boundary=m.boundary),
        out / "observer_map.png",
    )
    if rep.pd_maps:
        from mjtraction.studies.sweep import plot_stability_map

        fig, axes = plt.subplots(
            1,
            len(rep.pd_maps),
            figsize=(6.5 * len(rep.pd_maps), 4.5),
            layout="constrained",
            squeeze=False,
        )
        for ax, (engine, ds) in zip(axes[0], rep.pd_maps.items(), strict=True):
            plot_stability_map(
                ds,
                x="x_r",
                y="controller.G2",
                ax=ax,
                title=f"law (18), {engine}: outcome over G2 × step",
            )
        files["pd_map"] = _save_png(fig, out / "pd_map.png")
    from mjtraction.paper.proved import write_files

    files.update(write_files(rep, out, _save_png))
    if rep.bench:
        from mjtraction.studies.benchmark import plot_benchmark, rows_to_columns

        files["bench"] = _save_png(plot_benchmark(rep.bench, "mujoco"), out / "bench.png")
        import pandas as pd

        path = out / "bench.csv"
        pd.DataFrame(rows_to_columns(rep.bench)).to_csv(path, index=False)
        files["bench_csv"] = path
    return files


def make_videos(rep: Reproduction, out: Path, progress: bool = True) -> dict[str, Path]:
    """MP4s of Fig. 6 (diverging) and Fig. 7 (converging), MuJoCo runs where available.

    Raises RenderError when no GL backend works (the caller notes it in the report).
    """
    return render_videos(video_trajectories(rep.runs, rep.settings), rep.settings, out)


def video_trajectories(runs: dict[str, dict[str, Trajectory]], settings) -> dict[str, Trajectory]:
    """The runs the videos show: per VIDEO_CASES key its MuJoCo run (else analytic), cut
    to 2 s in quick mode."""
    out = {}
    for key, _what in VIDEO_CASES:
        traj = runs.get(key, {}).get("mujoco") or runs.get(key, {}).get("analytic")
        if traj is not None:
            out[key] = _head(traj, 2.0) if settings.quick else traj
    return out


def video_jobs(trajs: dict[str, Trajectory], settings, out: Path) -> tuple[dict, Any]:
    """(jobs, VideoSettings) for :func:`mjtraction.render.write_videos`: per key its
    trajectory, ``out``/KEY.mp4 and its strip charts, drawn here (matplotlib), so that the
    process writing the videos needs no matplotlib; the settings' video size and fps."""
    from mjtraction.render import VideoSettings, draw_charts

    size = settings.video_size
    video = VideoSettings(width=size[0], height=size[1], fps=settings.fps)
    jobs = {}
    for key, traj in trajs.items():
        charts = draw_charts(traj, video)
        first = None if charts is None else charts[0]
        jobs[f"video_{key}"] = (traj, Path(out) / f"{key}.mp4", first)
    return jobs, video


def render_videos(trajs: dict[str, Trajectory], settings, out: Path) -> dict[str, Path]:
    """Write ``out``/KEY.mp4 for each trajectory at the settings' video size and fps (the
    reproduction runs :func:`video_jobs`' jobs in a background process instead)."""
    from mjtraction.render import write_videos

    return write_videos(*video_jobs(trajs, settings, out))


def _head(traj: Trajectory, seconds: float) -> Trajectory:
    """The first ``seconds`` of a trajectory (for tiny test videos)."""
    n = int(np.searchsorted(traj.t, traj.t[0] + seconds, side="right"))
    cols: dict[str, Any] = {k: (None if v is None else v[:n]) for k, v in traj.columns().items()}
    cols.setdefault("v_s_hat", None)
    return Trajectory(
        **cols, case=traj.case.replace(duration=float(traj.t[n - 1])), engine=traj.engine
    )
