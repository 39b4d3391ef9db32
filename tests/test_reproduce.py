"""The reproduction's content: table entries come from simulations, numbers from closed forms.

One quick reproduction (analytic engine, 3 × 3 map, no videos) is shared by the module;
each test checks one entry against an independent computation.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis import outcome
from mjtraction.paper import (
    Settings,
    measure_periodic_orbit,
    paper_cases,
    reproduce,
    settling_time,
)
from mjtraction.sim import Trajectory


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    # gl="bogus": the videos must fail cleanly and the figures and report still build.
    settings = Settings.quick_settings(videos=True, gl="bogus", engines=("analytic", "mujoco"))
    return reproduce(out, settings, progress=False)


@pytest.fixture(scope="module")
def table(rep):
    """Rows of the claims table in report.md, as lists of cells."""
    text = rep.files["report_md"].read_text(encoding="utf-8")
    section = text.split("## Claims of the paper", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "---" not in r]
    return [[c.strip() for c in re.split(r"(?<!\\)\|", r)[1:-1]] for r in rows[1:]]


def _row(table, where: str, claim_part: str = "") -> list[str]:
    hits = [r for r in table if r[0] == where and claim_part in r[1]]
    assert len(hits) == 1, f"expected one row for {where!r} / {claim_part!r}, got {len(hits)}"
    return hits[0]


def test_figure_outcomes_in_table_match_independent_runs(rep, table):
    for pc in paper_cases():
        traj = simulate(pc.case)  # a fresh run, not the reproduction's trajectory
        got = outcome(traj)
        row = _row(table, pc.figure, pc.claim[:30])
        assert f"analytic: {got}" in row[2]
        assert row[3] == ("yes" if got == pc.paper_outcome else "no")


def test_mujoco_entries_match_independent_mujoco_runs(rep, table):
    assert not rep.errors
    by_key = {pc.key: pc for pc in paper_cases()}
    for key in ("fig5", "fig6b", "fig8b"):
        pc = by_key[key]
        traj = simulate(pc.case.replace(dt=0.001), "mujoco", contact="injected")
        assert f"mujoco: {outcome(traj)}" in _row(table, pc.figure, pc.claim[:30])[2]
    xc = rep.df["coulomb"].critical["mujoco"]
    base = Case.from_specs(x_r=1.0, duration=40.0, dt=0.001)
    assert outcome(simulate(base.replace(x_r=0.995 * xc), "mujoco")) == "converged"
    assert outcome(simulate(base.replace(x_r=1.005 * xc), "mujoco")) != "converged"


def test_fig6_as_stated_is_reported_as_disagreeing_because_it_converges(table):
    # The paper says 3.1 diverges; our engine converges there, and the report says so.
    got = outcome(simulate(Case.from_specs(x_r=3.1, duration=60.0)))
    row = _row(table, "Figure 6 (as stated)")
    assert got == "converged"
    assert row[3] == "no" and "converges here" in row[4]


def test_critical_step_brackets_the_boundary(rep):
    xc = rep.df["coulomb"].critical["analytic"]
    base = Case.from_specs(x_r=1.0, duration=40.0)
    # The quick run bisects to 1e-4; 0.5 % either side is well outside that bracket.
    assert outcome(simulate(base.replace(x_r=0.995 * xc))) == "converged"
    assert outcome(simulate(base.replace(x_r=1.005 * xc))) != "converged"


def test_describing_function_column_is_the_closed_form(rep):
    # Coulomb: N(A) = 4 K/(π A), so N(A*) = G1/(c G2) gives A* = 4 K c G2/(π G1); Ω = √(G1/c).
    study = rep.df["coulomb"]
    assert study.a_star == pytest.approx(4 * 1.0 * 1.0 * 1.414 / (math.pi * 1.0), rel=1e-9)
    assert study.omega == pytest.approx(1.0, rel=1e-12)
    text = rep.files["report_md"].read_text(encoding="utf-8")
    row = next(r for r in text.splitlines() if r.startswith("| coulomb: slip amplitude"))
    assert row.split("|")[2].strip() == f"{study.a_star:.4g}"


def test_orbit_measurement_matches_the_near_critical_run(rep):
    study = rep.df["coulomb"]
    # The shadowed orbit: its slip peaks sit between A* and 2 A*, its period near 2π/Ω.
    assert study.a_star < study.amplitude["analytic"] < 2 * study.a_star
    assert 2 * math.pi / study.omega < study.period["analytic"] < 1.3 * 2 * math.pi / study.omega


def test_observer_map_entries_match_independent_runs(rep):
    m = rep.obs_map
    from mjtraction.paper import minimum_time

    for i, j in ((0, 1), (len(m.scales) - 1, len(m.steps) - 1)):
        case = Case.from_specs(
            friction="soft-coulomb",
            controller="slip",
            observer=f"soft-coulomb:scale={m.scales[i]:g},K1=0,K2=1",
            u_max=10.0,
            x_r=float(m.steps[j]),
            duration=40.0 + 4.0 * minimum_time(m.steps[j], 1.0),
            dt=0.02,
        )
        try:
            got = outcome(simulate(case))
        except Exception:
            got = "diverged"
        assert m.outcomes[i, j] == got


def test_report_html_embeds_every_figure_and_notes_the_gl_failure(rep):
    pngs = sorted(p for k, p in rep.files.items() if p.suffix == ".png")
    # Figures 5-9, one describing-function figure per friction studied, the observer map
    # and the law (18) sweep maps.
    assert len(pngs) == len(paper_cases()) + len(rep.settings.df_frictions) + 2
    page = rep.files["report_html"].read_text(encoding="utf-8")
    assert page.count('src="data:image/png;base64,') == len(pngs)
    md = rep.files["report_md"].read_text(encoding="utf-8")
    for p in pngs:
        assert f"]({p.name})" in md
    assert "Videos not rendered" in md and "MUJOCO_GL" in md
    assert not [p for p in rep.files.values() if p.suffix == ".mp4"]


def test_measure_periodic_orbit_on_a_sinusoid():
    t = np.arange(0, 40, 0.01)
    a, w = 1.7, 0.9
    vs = a * np.sin(w * t)
    traj = Trajectory(t, t * 0, t * 0, vs, t * 0, t * 0, None, Case())
    period, amp = measure_periodic_orbit(traj)
    assert period == pytest.approx(2 * math.pi / w, abs=0.01)  # peak times within one sample
    assert amp == pytest.approx(a, rel=1e-4)  # sampled peak: A cos(ω dt/2) at worst


def test_settling_time_of_an_exponential():
    t = np.arange(0, 20, 0.001)
    x = 2.0 * (1 - np.exp(-t))
    traj = Trajectory(t, x, t * 0, t * 0, t * 0, t * 0, None, Case(x_r=2.0, duration=20.0))
    assert settling_time(traj) == pytest.approx(math.log(50), abs=0.001)  # e^{-t} = 2 %


def test_settings_refuse_bad_values():
    with pytest.raises(ValueError, match="engines"):
        Settings(engines=("bullet",))
    with pytest.raises(ValueError, match="map_steps"):
        Settings(map_steps=(-1.0,))


def test_law18_map_table_brackets_match_per_case_runs(rep):
    # The report's sweep section brackets the critical step of (18) for each G2 on both
    # engines; each bracket's ends are checked with one per-case simulation each.
    text = rep.files["report_md"].read_text(encoding="utf-8")
    section = text.split("## Stability maps at scale", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "---" not in r][1:]
    assert len(rows) == len(rep.settings.pd_map_G2)
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        g2 = float(cells[0])
        for cell, engine in zip(cells[1:], ("analytic", "mujoco"), strict=True):
            lo, hi = (float(v) for v in re.findall(r"[\d.]+", cell)[:2])
            base = Case.from_specs(
                controller=f"pd:G1=1,G2={g2}",
                duration=60.0,
                dt=0.01 if engine == "analytic" else 0.001,
            )
            assert outcome(simulate(base.replace(x_r=lo), engine)) == "converged"
            assert outcome(simulate(base.replace(x_r=hi), engine)) != "converged"
    assert "agree to the grid's resolution in 2 of 2 rows" in section
