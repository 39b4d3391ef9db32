"""The whole reproduction: studies, claims, figures, videos and the report, as one unit.

:func:`run_reproduction` computes (no files); :func:`reproduce` also writes everything into
a folder that appears whole or not at all (:mod:`.outdir`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from .. import __version__
from .claims import judge_claims
from .figures import make_figures, make_videos
from .outdir import building, check_out_dir
from .report import write_report
from .study import Reproduction, Settings, run_studies

__all__ = ["reproduce", "run_reproduction"]


def run_reproduction(
    settings: Settings | None = None, progress: bool = True, tick: Callable | None = None
) -> Reproduction:
    """Run the paper's cases, the describing-function study, the maps; judge the claims."""
    rep = run_studies(settings, progress=progress, tick=tick)
    rep.claims = judge_claims(rep)
    return rep


def _write_manifest(rep: Reproduction, out: Path) -> Path:
    """manifest.json: what run made this folder, and its files (written last: complete)."""
    from ..atomic import write_text

    names = sorted(p.relative_to(out).as_posix() for p in rep.files.values())
    doc = {
        "made_by": f"mjtraction {__version__} reproduce",
        "settings": asdict(rep.settings),
        "claims": {
            k: sum(c.agree == k for c in rep.claims) for k in ("yes", "approximately", "no")
        },
        "files": names,
    }
    return write_text(out / "manifest.json", json.dumps(doc, indent=1, default=float) + "\n")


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
    settings = settings or Settings()
    final = check_out_dir(out)
    notes: list[str] = []
    gl_error = None
    if settings.videos:
        from ..render import RenderError, use_gl

        try:  # before anything imports mujoco: MuJoCo reads MUJOCO_GL only at import
            use_gl(settings.gl)
        except RenderError as e:
            gl_error = str(e)
    with building(final) as tmp:
        rep = run_reproduction(settings, progress=progress)
        for key, err in rep.errors.items():
            notes.append(f"{key} did not run: {err}")
        t0 = time.perf_counter()
        rep.files.update(make_figures(rep, tmp))
        rep.timings["figures"] = time.perf_counter() - t0
        if settings.videos:
            from ..render import RenderError

            t0 = time.perf_counter()
            if gl_error is None:
                try:
                    rep.files.update(make_videos(rep, tmp, progress))
                except RenderError as e:
                    gl_error = str(e)
            if gl_error is not None:
                notes.append(f"Videos not rendered: {gl_error}")
            rep.timings["videos"] = time.perf_counter() - t0
        else:
            notes.append("Videos not requested in this run.")
        rep.notes = notes
        md, page = write_report(rep, tmp, final)
        rep.files["report_md"], rep.files["report_html"] = md, page
        rep.files["manifest"] = _write_manifest(rep, tmp)
    rep.files = {k: final / p.relative_to(tmp) for k, p in rep.files.items()}
    return rep
