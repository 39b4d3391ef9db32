"""Every figure the docs quote for the unstable Coulomb orbit of law (18) at the paper's
parameters is the one computed source, the closed form of docs/errata.md E10
(tests/reference_coulomb.orbit_closed_form, itself checked against the event-driven
reference in tests/test_analysis.py), rounded to the digits quoted: no two docs can
disagree (issue 24 item 4)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from reference_coulomb import orbit_closed_form

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

HALF_PERIOD, _, AMPLITUDE = orbit_closed_form()
EXACT = {  # unit -> (the exact value, the window of figures that quote it)
    "m/s": (AMPLITUDE, (2.15, 2.25)),
    "rad/s": (math.pi / HALF_PERIOD, (0.88, 0.93)),
    "s": (2 * HALF_PERIOD, (6.8, 7.05)),
}
FIGURE = re.compile(r"(?<![\d.])(\d\.\d+)\s*(m/s|rad/s|s)\b")


def _quotes():
    for path in DOCS:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for m in FIGURE.finditer(line):
                value, unit = float(m.group(1)), m.group(2)
                lo, hi = EXACT[unit][1]
                if lo <= value <= hi:
                    yield f"{path.name}:{n}", m.group(1), unit


def test_the_exact_orbit():
    # The closed form at c = K = G1 = 1, G2 = 1.414 (errata E10): period 4√3 s,
    # Ω = π/(2√3) rad/s, amplitude 2.2031 m/s.
    assert 2 * HALF_PERIOD == pytest.approx(4 * math.sqrt(3), rel=1e-12)
    assert AMPLITUDE == pytest.approx(2.203146, abs=1e-6)


def test_every_quoted_orbit_figure_is_the_exact_one():
    quotes = list(_quotes())
    assert len(quotes) >= 6  # README, atlas, errata, reproduction, analysis quote it
    for where, text, unit in quotes:
        digits = len(text.split(".")[1])
        assert float(text) == round(EXACT[unit][0], digits), (where, text, unit)


def test_a_wrong_figure_would_be_caught():
    # The failure side: the figures the docs quoted before (2.19, 2.191 m/s; 0.904, 0.905
    # rad/s; 6.94 s) and a run's 2.202 are not the exact orbit's at their digits.
    for text, unit in (("2.19", "m/s"), ("2.191", "m/s"), ("2.202", "m/s"), ("0.905", "rad/s"),
                       ("6.94", "s")):  # fmt: skip
        digits = len(text.split(".")[1])
        assert float(text) != round(EXACT[unit][0], digits)


def test_the_measured_orbit_in_the_limit_cycle_table_is_near_the_exact_one():
    # docs/analysis.md's table quotes the shadowing run's measurement (a different
    # quantity, said so under the table): within the 1.5 % that tests/test_reproduce.py
    # allows the report's run (measured −0.5 %, the run leaving the orbit).
    text = (ROOT / "docs" / "analysis.md").read_text(encoding="utf-8")
    rows = [r for r in text.splitlines() if r.startswith("| coulomb |")]
    assert len(rows) == 2  # analytic, mujoco
    for row in rows:
        amp, omega = (float(x) for x in row.split("|")[6].split("/"))
        assert amp == pytest.approx(AMPLITUDE, rel=0.015), row
        assert omega == pytest.approx(math.pi / HALF_PERIOD, rel=0.015), row
