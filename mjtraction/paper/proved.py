"""The reproduction's proved-region study: law (18)'s analytic outcome map with the proved
and predicted boundaries drawn on it (:mod:`mjtraction.studies.provedmap`), and the proved steps at
the paper's gains beside the describing function's and the simulated critical step.

Beyond the paper. It reuses the run's analytic law (18) map (no new simulation) and solves
LMIs only: about 1.5 s at the default 16 gains (measured; docs/stability.md). Without
clarabel (a base dependency; an install without it) it is skipped and the report says why.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any

from mjtraction.paper.records import fmt

__all__ = ["figure_text", "proved_context", "run_proved", "write_files"]


def run_proved(pd_maps: dict, errors: dict[str, str]) -> dict[str, Any]:
    """{'map': ProvedMap, and :func:`mjtraction.studies.provedmap.key_numbers`'s keys}; {} (with
    the reason in ``errors['proved regions']``) when it cannot run."""
    if "analytic" not in pd_maps:
        errors["proved regions"] = "no analytic law (18) map in this run"
        return {}
    if importlib.util.find_spec("clarabel") is None:
        errors["proved regions"] = "needs clarabel (a mjtraction dependency): pip install clarabel"
        return {}
    from mjtraction.studies.provedmap import key_numbers, proved_map

    try:
        out = {"map": proved_map(None, None, outcomes=pd_maps["analytic"])}
        out.update(key_numbers())
    except Exception as e:  # beyond the paper: noted, never fatal to the reproduction
        errors["proved regions"] = f"{type(e).__name__}: {e}"
        return {}
    return out


def figure_text(proved: dict) -> tuple[str, str]:
    """(alt text, caption) of proved_map.png."""
    m = proved["map"]
    n = m.proved.sizes[m.AXIS]
    return (
        "Law (18) outcome map over step command (x axis) and velocity gain G2 (y axis), "
        "analytic engine, cells coloured converged or diverged; a hatched region from zero "
        "step to a solid blue line marks the steps proved to converge, a dashed purple line "
        "the describing function's predicted critical step, a black line the simulated "
        "boundary; the three lines rise with G2, proved left of predicted left of simulated",
        f"Proved (Popov certificate, hatched), predicted (describing function, dashed) and "
        f"simulated (black) boundaries of law (18), Coulomb, G1 = 1, c = 1, at {n} values of "
        "G2. Every step in the hatched region is proved to converge.",
    )


def proved_context(rep, figs: dict, xc: float) -> dict[str, Any]:
    """The template's variables of the proved section (``xc``: the simulated critical step
    of law (18) at the paper's gains, analytic)."""
    p = rep.proved
    if not p:
        return {"proved_figure": None, "proved_rows": [], "proved_table": ""}
    slip_ok = {k: _outcome(rep.extra[k]) for k in rep.extra if k.startswith("slip_")}
    rows = [
        [
            "law (18), Coulomb, G2 = 1.414: largest step [m]",
            fmt(p["pd_proved"], 3),
            fmt(p["pd_predicted"], 3),
            fmt(xc, 3),
        ],
        [
            "law (22), Coulomb, G2 = 4, G3 = 25, |u| <= 10: largest step [m]",
            fmt(p["slip_proved"], 3),
            "none (no limit cycle)",
            ", ".join(f"{k[5:]} m {v}" for k, v in slip_ok.items()) or "not run",
        ],
    ]
    return {
        "proved_figure": figs.get("proved_map"),
        "proved_rows": rows,
        "proved_table": p["map"].markdown().strip(),
        "proved_ratio": p["pd_proved"] / xc if math.isfinite(xc) and xc > 0 else math.nan,
    }


def _outcome(traj) -> str:
    from mjtraction.analysis.describing import outcome

    return str(outcome(traj))


def write_files(rep, out: Path, save_png) -> dict[str, Path]:
    """proved_map.png and proved_map.csv of the run (none without the study)."""
    if not rep.proved:
        return {}
    m = rep.proved["map"]
    files = {"proved_map": save_png(m.plot(), out / "proved_map.png")}
    path = out / "proved_map.csv"
    m.frame().to_csv(path, index=False)
    files["proved_map_csv"] = path
    return files
