"""The paper's case study (Figures 5-9 and its describing-function claims), run and judged.

What a reader of Friedland's paper wants first: its cases run on both engines, every claim
beside the number this run measured, and an honest verdict. Nothing in the report is typed
in by hand: each "reproduced" entry is computed from the simulations of the same run.

- :mod:`.cases` — the paper's runs as :class:`PaperCase` objects (:func:`paper_cases`);
- :mod:`.records` — the data types (:class:`Settings`, :class:`Reproduction`, the
  studies' results, :class:`Claim`);
- :mod:`.study` — running the cases and the studies (the describing-function study, the
  observer map, the measurements);
- :mod:`.claims` — the paper's claims beside the measurements (:func:`judge_claims`);
- :mod:`.figures` — figures and videos; :mod:`.report` — report.md (a Jinja2 template)
  and report.html (markdown-it-py); :mod:`.outdir` — the output folder, whole or nothing;
- :mod:`.pipeline` — :func:`run_reproduction` (compute) and :func:`reproduce` (all files).
"""

from mjtraction.paper.cases import (
    ENGINE_DT,
    OBSERVER_OVER,
    OBSERVER_UNDER,
    STEP_ABOVE,
    U_MAX,
    PaperCase,
    paper_cases,
    slip_case,
)
from mjtraction.paper.claims import judge_claims
from mjtraction.paper.figures import VIDEO_CASES, make_figures, make_videos
from mjtraction.paper.outdir import check_out_dir
from mjtraction.paper.pipeline import reproduce, run_reproduction
from mjtraction.paper.records import Claim, DFStudy, ObserverMap, Reproduction, Settings
from mjtraction.paper.report import render_html, render_markdown, write_report
from mjtraction.paper.study import measure_periodic_orbit, minimum_time, run_studies, settling_time

__all__ = [
    "ENGINE_DT",
    "OBSERVER_OVER",
    "OBSERVER_UNDER",
    "STEP_ABOVE",
    "U_MAX",
    "VIDEO_CASES",
    "Claim",
    "DFStudy",
    "ObserverMap",
    "PaperCase",
    "Reproduction",
    "Settings",
    "check_out_dir",
    "judge_claims",
    "make_figures",
    "make_videos",
    "measure_periodic_orbit",
    "minimum_time",
    "paper_cases",
    "render_html",
    "render_markdown",
    "reproduce",
    "run_reproduction",
    "run_studies",
    "settling_time",
    "slip_case",
    "write_report",
]
