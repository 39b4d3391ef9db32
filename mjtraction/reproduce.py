"""Deprecated alias of :mod:`mjtraction.paper` (the reproduction moved there).

``from mjtraction.reproduce import reproduce`` keeps working, with a DeprecationWarning;
import from ``mjtraction.paper`` instead.
"""

import warnings

from .paper import (
    ENGINE_DT,
    OBSERVER_OVER,
    OBSERVER_UNDER,
    STEP_ABOVE,
    U_MAX,
    VIDEO_CASES,
    Claim,
    DFStudy,
    ObserverMap,
    PaperCase,
    Reproduction,
    Settings,
    judge_claims,
    make_figures,
    make_videos,
    measure_periodic_orbit,
    minimum_time,
    paper_cases,
    reproduce,
    run_reproduction,
    settling_time,
    write_report,
)

warnings.warn(
    "mjtraction.reproduce is deprecated; import from mjtraction.paper instead",
    DeprecationWarning,
    stacklevel=2,
)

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
    "judge_claims",
    "make_figures",
    "make_videos",
    "measure_periodic_orbit",
    "minimum_time",
    "paper_cases",
    "reproduce",
    "run_reproduction",
    "settling_time",
    "write_report",
]
