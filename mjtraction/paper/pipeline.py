"""The whole reproduction: studies, claims, figures, videos and the report, as one unit.

:func:`run_reproduction` computes (no files); :func:`reproduce` also writes everything into
a folder that appears whole or not at all (:mod:`.outdir`).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from mjtraction import __version__
from mjtraction.paper.claims import judge_claims
from mjtraction.paper.figures import make_figures
from mjtraction.paper.outdir import building, check_out_dir
from mjtraction.paper.records import Reproduction, Settings
from mjtraction.paper.report import write_report
from mjtraction.paper.study import run_studies

__all__ = ["reproduce", "run_reproduction"]


def run_reproduction(
    settings: Settings | None = None,
    progress: bool = True,
    tick: Callable | None = None,
    after_cases: Callable | None = None,
    first: Sequence[str] = (),
) -> Reproduction:
    """Run the paper's cases, the describing-function study, the maps; judge the claims.

    after_cases, first: as :func:`.study.run_studies`'s."""
    rep = run_studies(settings, progress=progress, tick=tick, after_cases=after_cases, first=first)
    rep.claims = judge_claims(rep)
    return rep


def _write_manifest(rep: Reproduction, out: Path) -> Path:
    """manifest.json: what run made this folder, and its files (written last: complete)."""
    from mjtraction.files.atomic import write_text

    names = sorted(p.relative_to(out).as_posix() for p in rep.files.values())
    doc = {
        "made_by": f"mjtraction {__version__} reproduce",
        "settings": asdict(rep.settings),
        "wall_time_s": rep.wall_time,
        "claims": {
            k: sum(c.agree == k for c in rep.claims) for k in ("yes", "approximately", "no")
        },
        "files": names,
    }
    return write_text(out / "manifest.json", json.dumps(doc, indent=1, default=float) + "\n")


# The video workers are background work: at nice 10 they run on the cycles the studies
# leave (the studies' serial phases, the end), instead of slowing the studies' own path.
# llvmpipe rasterizes in the calling thread (LP_NUM_THREADS=0): 15 against 18 ms of CPU per
# 3-D view with its default of one thread per core, at about the same wall time
# (576 × 432, measured with time.process_time over 200 frames); with both cores busy the
# CPU time is what counts, and each video has its own worker.
VIDEO_NICE = 10
VIDEO_ENV = {"LP_NUM_THREADS": "0"}


class _Videos:
    """The two videos, rendered in a background process while the studies run.

    Rendering (OpenGL on the CPU and H.264) is serial, and so are the paper cases and the
    describing-function study that follow: on a machine with two cores the videos cost
    next to nothing beside them. ``start(runs)``, as soon as the paper cases the videos
    show exist (``keys``: the studies run them first), draws the videos' strip charts here
    (matplotlib: 0.15 s each once imported) and starts a worker per video, side by side,
    that dies with the parent; ``result()`` waits for them and returns (files, error or
    None, seconds the rendering took, summed over the videos). A worker that dies or
    raises is an error the report notes, as a missing GL backend is; leaving the block
    early kills it.

    The worker is spawned, not forked: a fresh interpreter that imports only what writing
    a video needs (mjtraction.render, mujoco; no SciPy, numba or matplotlib), so its memory
    is the renderer's, about 185 MB, not a copy of this process's; and a fresh one for
    each video (a second renderer in the same process peaked 11 MB higher, on what the
    first left in the heap). scripts/bench_video.py --memory measures it. It inherits
    MUJOCO_GL as use_gl set it here.
    """

    def __init__(self, settings: Settings, out: Path, enabled: bool) -> None:
        from mjtraction.paper.figures import VIDEO_CASES

        self.settings, self.out = settings, out
        self.enabled = enabled and settings.videos
        # the paper cases the videos show: the studies run them first and call start()
        self.keys = tuple(key for key, _ in VIDEO_CASES) if self.enabled else ()
        self.pool: Any = None
        self.futures: list[Any] = []

    def start(self, runs: dict) -> None:
        if not self.enabled:
            return
        from mjtraction.paper.figures import video_jobs, video_trajectories
        from mjtraction.render import write_videos
        from mjtraction.studies.pools import background, new_pool

        jobs, video = video_jobs(video_trajectories(runs, self.settings), self.settings, self.out)
        # one worker per video, side by side: whichever core the studies leave free works
        self.pool = new_pool(max(1, len(jobs)), "spawn", max_tasks_per_child=1)
        self.futures = [
            self.pool.submit(
                background, write_videos, {key: job}, video, nice=VIDEO_NICE, env=VIDEO_ENV
            )
            for key, job in jobs.items()
        ]

    def result(self) -> tuple[dict, str | None, float]:
        if self.pool is None:  # never started (no paper case ran): render here
            return {}, "the paper cases did not run", 0.0
        files: dict = {}
        seconds = 0.0
        try:
            for future in self.futures:
                written, took = future.result()
                files.update(written)
                seconds += took
            return files, None, seconds
        except Exception as e:  # RenderError, a dead worker (BrokenProcessPool), ...
            return {}, f"{type(e).__name__}: {e}", math.nan

    def __enter__(self) -> _Videos:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            from mjtraction.studies.pools import kill_pool

            if exc[0] is None:
                self.pool.shutdown()
            else:
                kill_pool(self.pool)


def reproduce(
    out: str | os.PathLike, settings: Settings | None = None, progress: bool = True
) -> Reproduction:
    """Everything: runs, figures, videos, report.md/report.html and manifest.json in ``out``.

    ``out`` is checked first (:func:`.outdir.check_out_dir`: ValueError if unusable) and
    written whole or not at all: the run builds a temporary sibling and swaps it in at the
    end; a run that fails or is stopped leaves a previous ``out`` as it was. A missing
    engine or GL backend is noted in the report, not fatal: the analytic figures and the
    report always build.
    """
    start = time.perf_counter()
    settings = settings or Settings()
    final = check_out_dir(out)
    notes: list[str] = []
    gl_error = None
    if settings.videos:
        from mjtraction.render import RenderError, use_gl

        try:  # before anything imports mujoco: MuJoCo reads MUJOCO_GL only at import
            use_gl(settings.gl)
        except RenderError as e:
            gl_error = str(e)
    with building(final) as tmp, _Videos(settings, tmp, gl_error is None) as videos:
        rep = run_reproduction(
            settings, progress=progress, after_cases=videos.start, first=videos.keys
        )
        for key, err in rep.errors.items():
            notes.append(f"{key} did not run: {err}")
        t0 = time.perf_counter()
        rep.files.update(make_figures(rep, tmp))
        rep.timings["figures"] = time.perf_counter() - t0
        if settings.videos:
            t0 = time.perf_counter()
            if gl_error is None:
                files, gl_error, rep.timings["videos (background)"] = videos.result()
                rep.files.update(files)
            if gl_error is not None:
                notes.append(f"Videos not rendered: {gl_error}")
            rep.timings["videos (waited for)"] = time.perf_counter() - t0
        else:
            notes.append("Videos not requested in this run.")
        rep.notes = notes
        rep.wall_time = time.perf_counter() - start  # the report's header: the run's own time
        md, page = write_report(rep, tmp, final)
        rep.files["report_md"], rep.files["report_html"] = md, page
        rep.files["manifest"] = _write_manifest(rep, tmp)
    rep.files = {k: final / p.relative_to(tmp) for k, p in rep.files.items()}
    return rep
