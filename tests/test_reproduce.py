"""The reproduction's content: table entries come from simulations, numbers from closed forms.

One quick reproduction (analytic engine, 3 × 3 map, no videos) is shared by the module;
each test checks one entry against an independent computation.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import select
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from mjtraction import Case, Trajectory, simulate
from mjtraction.analysis.describing import outcome
from mjtraction.paper import (
    Settings,
    measure_periodic_orbit,
    paper_cases,
    reproduce,
    settling_time,
)

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'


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
    base = Case.from_specs(x_r=1.0, duration=40.0, output_dt=0.001)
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
    from reference_coulomb import orbit_closed_form

    study = rep.df["coulomb"]
    # The shadowed orbit against the exact one (closed form, docs/errata.md E10: half
    # period 2√3 s, slip amplitude 2.2031 m/s). The report's run shadows it from up to 1e-4
    # inside the boundary and leaves it slowly: measured −1.2 % in amplitude and −0.7 % in
    # period in quick mode, so 1.5 % and 0.06 s (0.9 %).
    half_period, _, amplitude = orbit_closed_form()
    assert study.amplitude["analytic"] == pytest.approx(amplitude, rel=0.015)
    assert study.period["analytic"] == pytest.approx(2 * half_period, abs=0.06)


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
            duration=math.ceil((40.0 + 4.0 * minimum_time(m.steps[j], 1.0)) / 0.02) * 0.02,
            output_dt=0.02,
        )
        try:
            got = outcome(simulate(case))
        except Exception:
            got = "diverged"
        assert m.outcomes[i, j] == got


def test_observer_boundary_is_bisected_and_brackets_independent_runs(rep):
    # Quick mode: 3× fails inside the grid (5 converges, 50 does not), so its boundary is
    # bisected to 5 % on the batched engine; independent per-case LSODA runs (built here,
    # not by the map) converge just below the lower end and fail just above the boundary.
    # "Just": 1 %, the two integrators' disagreement at a boundary (the default map's
    # bisections on both put 2× at 28.9 and 29.1, 3× at 10.23 and 10.31: <= 0.8 %).
    # The levels that never fail have no boundary.
    m = rep.obs_map
    i = int(np.argmax(m.scales))
    assert m.scales[i] == 3.0 and np.isfinite(m.boundary[i])
    assert 5.0 <= m.lower[i] < m.boundary[i] <= 50.0
    assert m.boundary[i] - m.lower[i] <= 0.05 * m.lower[i]
    assert np.isnan(m.boundary[m.scales < 1.0]).all()

    def run(x_r):
        case = Case.from_specs(
            friction="soft-coulomb",
            controller="slip",
            observer="soft-coulomb:scale=3,K1=0,K2=1",
            u_max=10.0,
            x_r=float(x_r),
            duration=math.ceil((40.0 + 8.0 * math.sqrt(x_r)) / 0.02) * 0.02,
            output_dt=0.02,
        )
        try:
            return outcome(simulate(case))
        except Exception:
            return "diverged"

    assert run(m.lower[i] / 1.01) == "converged"
    assert run(m.boundary[i] * 1.01) != "converged"
    claim = next(c for c in rep.claims if "overestimated: unstable" in c.claim)
    assert f"3× fails from step {m.boundary[i]:.3g}" in claim.reproduced


def test_report_html_embeds_every_figure_and_notes_the_gl_failure(rep):
    pngs = sorted(p for k, p in rep.files.items() if p.suffix == ".png")
    # Figures 5-9, one describing-function figure per friction studied, the observer map
    # and the law (18) sweep maps, and the proved-region map (clarabel: a base dependency).
    assert rep.proved  # clarabel is a base dependency: the section ran
    assert len(pngs) == len(paper_cases()) + len(rep.settings.df_frictions) + 2 + 1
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
                output_dt=0.01 if engine == "analytic" else 0.001,
            )
            assert outcome(simulate(base.replace(x_r=lo), engine)) == "converged"
            assert outcome(simulate(base.replace(x_r=hi), engine)) != "converged"
    assert "agree to the grid's resolution in 2 of 2 rows" in section


# --------------------------------------------------------------------------- report layout
def _ids_and_links(page: str) -> tuple[set[str], list[str]]:
    return set(re.findall(r'\bid="([^"]+)"', page)), re.findall(r'href="#([^"]+)"', page)


def test_report_index_links_every_section_and_resolves(rep):
    md = rep.files["report_md"].read_text(encoding="utf-8")
    page = rep.files["report_html"].read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    ids, links = _ids_and_links(page)
    # GitHub's anchor rule, written out here: lower case, drop all but word characters,
    # spaces and hyphens, then spaces to hyphens ("step × G2" -> "step--g2").
    expect = [re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings]
    assert links == expect  # the index lists every section, in order
    assert set(links) <= ids  # and each link has its target in the HTML


def test_report_figures_have_alt_text_and_captions(rep):
    page = rep.files["report_html"].read_text(encoding="utf-8")
    figures = re.findall(r"<figure>(.*?)</figure>", page, flags=re.S)
    pngs = [p for p in rep.files.values() if p.suffix == ".png"]
    assert len(figures) == len(pngs)
    for fig in figures:
        alt = re.search(r'<img src="data:image/png;base64,[^"]+" alt="([^"]*)"', fig)
        cap = re.search(r"<figcaption>(.*?)</figcaption>", fig, flags=re.S)
        assert alt and len(alt.group(1)) > 40  # a description, not a file name
        assert cap and re.sub(r"<[^>]+>", "", cap.group(1)).strip()
    md = rep.files["report_md"].read_text(encoding="utf-8")
    for p in pngs:  # Markdown: the image, then its caption in italics on the next line
        assert re.search(rf"!\[[^\]]{{40,}}\]\({re.escape(p.name)}\)\n\*[^*\n]+", md)


def test_claims_table_rows_are_classed_by_verdict(rep):
    page = rep.files["report_html"].read_text(encoding="utf-8")
    table = page.split('id="claims-of-the-paper"', 1)[1].split("</table>", 1)[0]
    rows = re.findall(r"<tr( class=\"[^\"]*\")?>\s*(.*?)</tr>", table, flags=re.S)[1:]
    assert len(rows) == len(rep.claims)
    # The brief's classes: agree / approx / no, on the row and on its verdict cell.
    want = {"yes": "agree", "approximately": "approx", "no": "no"}
    for (row_cls, cells), claim in zip(rows, rep.claims, strict=True):
        verdict = re.findall(r"<td[^>]*>(.*?)</td>", cells, flags=re.S)[3]
        assert verdict == claim.agree
        assert row_cls == f' class="{want[claim.agree]}"'
        assert f'<td class="{want[claim.agree]}">{claim.agree}</td>' in cells


# --------------------------------------------------------------------------- in a browser
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
needs_chromium = pytest.mark.skipif(
    not os.access(CHROMIUM, os.X_OK),
    reason=f"{CHROMIUM} not installed (Debian: apt-get install chromium)",
)


class _DevTools:
    """Headless Chromium driven by the DevTools protocol over --remote-debugging-pipe.

    No websocket: Chromium reads commands on fd 3 and writes answers and events on fd 4,
    one JSON message each, NUL-terminated.
    """

    def __init__(self, profile: Path, width: int, height: int, timeout: float = 60.0) -> None:
        child_in, self._w = os.pipe()
        self._r, child_out = os.pipe()

        def to_fds_3_and_4() -> None:  # in the child, before exec
            a, b = os.dup(child_in), os.dup(child_out)
            os.dup2(a, 3)
            os.dup2(b, 4)

        cmd = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}"]
        cmd += [f"--window-size={width},{height}", "--remote-debugging-pipe", "about:blank"]
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=False,
            preexec_fn=to_fds_3_and_4,
        )
        os.close(child_in)
        os.close(child_out)
        self.timeout, self.events, self._buf, self._id = timeout, [], b"", 0

    def _message(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError("Chromium did not answer")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise EOFError("Chromium closed its DevTools pipe")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            m = self._message(deadline)
            if m.get("id") == self._id:
                assert "error" not in m, f"{method}: {m.get('error')}"
                return m["result"]
            self.events.append(m)

    def wait_for(self, method: str) -> dict:
        deadline = time.monotonic() + self.timeout
        while not any(m.get("method") == method for m in self.events):
            self.events.append(self._message(deadline))
        return next(m for m in self.events if m.get("method") == method)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.send("Browser.close")
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)


# What the page reports about itself, evaluated in it after the load event.
_PAGE_CHECK = """JSON.stringify({
  client: document.documentElement.clientWidth,
  scroll: document.documentElement.scrollWidth,
  images: [...document.images].map(i => ({ok: i.complete, w: i.naturalWidth,
    alt: i.alt, caption: (i.closest('figure')?.querySelector('figcaption')?.textContent
    || '').trim()})),
  tables: [...document.querySelectorAll('table')].map(t => t.getBoundingClientRect().right),
  links: [...document.querySelectorAll('a[href^="#"]')].map(a =>
    !!document.getElementById(a.getAttribute('href').slice(1))),
  verdicts: Object.fromEntries(['agree', 'approx', 'no'].map(c => [c,
    [...new Set([...document.querySelectorAll('td.' + c)].map(td =>
      getComputedStyle(td).backgroundColor))]])),
})"""


@needs_chromium
def test_html_report_in_headless_chromium(rep, tmp_path):
    page = rep.files["report_html"]
    pngs = [p for p in rep.files.values() if p.suffix == ".png"]
    # A screenshot from Chromium's command line: a real, non-blank render of the page.
    shot = tmp_path / "report.png"
    cmd = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile-shot'}"]
    cmd += [f"--screenshot={shot}", "--window-size=1280,2400", page.as_uri()]
    subprocess.run(
        cmd,
        capture_output=True,
        timeout=120,
        check=True,
    )
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1280, 2400)
        assert np.asarray(im.convert("L")).std() > 10  # text and figures, not a blank page

    browser = _DevTools(tmp_path / "profile", 1280, 900)
    try:
        target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        sid = browser.send("Target.attachToTarget", {"targetId": target, "flatten": True})
        sid = sid["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            browser.send(f"{domain}.enable", session=sid)
        results = {}
        for width in (1280, 640):  # a desktop window and a narrow one
            metrics = {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": False}
            browser.send("Emulation.setDeviceMetricsOverride", metrics, session=sid)
            browser.events.clear()
            browser.send("Page.navigate", {"url": page.as_uri()}, session=sid)
            browser.wait_for("Page.loadEventFired")
            got = browser.send(
                "Runtime.evaluate", {"expression": _PAGE_CHECK, "returnByValue": True}, sid
            )
            results[width] = json.loads(got["result"]["value"])
            problems = [
                m
                for m in browser.events
                if m.get("method") == "Runtime.exceptionThrown"
                or (
                    m.get("method") == "Runtime.consoleAPICalled"
                    and m["params"]["type"] in ("error", "warning", "assert")
                )
                or (
                    m.get("method") == "Log.entryAdded"
                    and m["params"]["entry"]["level"] in ("error", "warning")
                )
            ]
            assert not problems, f"console errors at width {width}: {problems}"
    finally:
        browser.close()
    for width, r in results.items():
        assert len(r["images"]) == len(pngs)
        for img in r["images"]:
            assert img["ok"] and img["w"] > 0, f"an image did not load: {img['alt'][:60]}"
            assert img["alt"] and img["caption"]
        # Tables (and so the page) no wider than the window: no sideways scrolling.
        assert r["client"] <= width  # the window, less a vertical scroll bar if any
        assert max(r["tables"]) <= r["client"] + 0.5  # sub-pixel layout
        assert r["scroll"] <= r["client"]
        assert r["links"] and all(r["links"])
    # The verdict colours: one colour per class, three different colours.
    colours = results[1280]["verdicts"]
    assert all(len(colours[c]) == 1 for c in ("agree", "approx", "no"))
    assert len({colours[c][0] for c in colours}) == 3


# --------------------------------------------------------------------------- whole or nothing
def _snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    return {
        p.relative_to(folder).as_posix(): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def previous(tmp_path):
    """A previous run's folder: its report, a figure, a file no new run makes, and the
    marker a run writes, listing them (a folder without it is refused: tests/test_outdirs.py)."""
    from mjtraction.files.marker import write_marker

    root = tmp_path / "parent"
    out = root / "out"
    out.mkdir(parents=True)
    (out / "report.md").write_text("# an older report\n", encoding="utf-8")
    (out / "fig5.png").write_bytes(b"old figure")
    (out / "stale.png").write_bytes(b"from a run with other settings")
    write_marker(out, "reproduce")
    return out


def _fresh(rep):
    """A copy of the module's run that reproduce() can fill in again (no files yet)."""
    import dataclasses

    return dataclasses.replace(
        rep, files={}, notes=[], timings=dict(rep.timings), claims=list(rep.claims)
    )


def test_a_run_failing_in_a_study_leaves_the_previous_folder_untouched(previous, monkeypatch):
    import mjtraction.paper.study as study

    before = _snapshot(previous)

    def broken(*args, **kwargs):
        raise RuntimeError("the observer map broke")

    monkeypatch.setattr(study, "run_observer_map", broken)
    with pytest.raises(RuntimeError, match="observer map broke"):
        reproduce(previous, Settings.quick_settings(), progress=False)
    assert _snapshot(previous) == before
    assert sorted(p.name for p in previous.parent.iterdir()) == ["out"]  # no temp folder


def test_a_run_failing_after_its_figures_leaves_the_previous_folder_untouched(
    rep, previous, monkeypatch
):
    import mjtraction.paper.pipeline as pipeline

    before = _snapshot(previous)
    written = []

    def broken_report(rep_, out, final=None):
        written.extend(sorted(p.name for p in Path(out).iterdir()))
        raise OSError("disk full")

    monkeypatch.setattr(pipeline, "run_reproduction", lambda *a, **k: _fresh(rep))
    monkeypatch.setattr(pipeline, "write_report", broken_report)
    with pytest.raises(OSError, match="disk full"):
        reproduce(previous, rep.settings, progress=False)
    assert "fig5.png" in written  # the new figures were there, in the temporary folder
    assert _snapshot(previous) == before
    assert sorted(p.name for p in previous.parent.iterdir()) == ["out"]


def test_a_finished_run_replaces_the_previous_folder_whole(rep, previous, monkeypatch):
    import mjtraction.paper.pipeline as pipeline

    # A temporary folder left by a killed run (a process id no system has) is cleared.
    leftover = previous.parent / ".out.tmp-999999999-abcdefgh"
    leftover.mkdir()
    (leftover / "fig5.png").write_bytes(b"half a run")
    monkeypatch.setattr(pipeline, "run_reproduction", lambda *a, **k: _fresh(rep))
    new = reproduce(previous, rep.settings, progress=False)
    names = sorted(p.relative_to(previous).as_posix() for p in previous.rglob("*"))
    assert "stale.png" not in names
    assert (previous / "fig5.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    manifest = json.loads((previous / "manifest.json").read_text(encoding="utf-8"))
    # The manifest lists exactly what else is there (but the marker, which lists them all).
    assert sorted([*manifest["files"], "manifest.json", ".mjtraction.json"]) == names
    marker = json.loads((previous / ".mjtraction.json").read_text(encoding="utf-8"))
    assert marker["command"] == "reproduce"
    assert sorted([*marker["files"], ".mjtraction.json"]) == names
    assert all(p.parent == previous and p.is_file() for p in new.files.values())
    assert sorted(p.name for p in previous.parent.iterdir()) == ["out"]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: (d / "f").write_text("x"), "not a folder"),  # --out is a file
        (lambda d: (d / "f").write_text("x") and "f/sub", "is not a folder"),  # under a file
        (lambda d: (d / "f").mkdir() or (d / "f" / "mine.txt").write_text("x"), "not a previous"),
        (lambda d: "n" * 240, "too long"),  # legal alone, not with the temporary suffix
    ],
)
def test_cli_refuses_an_unusable_out_before_any_work(tmp_path, capsys, monkeypatch, make, message):
    import mjtraction.paper.pipeline as pipeline
    from mjtraction.cli import main

    name = make(tmp_path)
    out = tmp_path / (name if isinstance(name, str) else "f")
    before = sorted(p.name for p in tmp_path.rglob("*"))

    def no_work(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(pipeline, "run_reproduction", no_work)
    assert main(["reproduce", "--out", str(out), "--quick", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write to a read-only-mode folder")
def test_cli_refuses_an_out_in_an_unwritable_folder(tmp_path, capsys):
    from mjtraction.cli import main

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert main(["reproduce", "--out", str(locked / "out"), "--quick"]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        locked.chmod(0o755)


# --------------------------------------------------------------------------- packaging
TEMPLATES = ("report.md.j2", "report.html.j2", "report.css")


def test_templates_are_package_data():
    import fnmatch
    import tomllib
    from importlib.resources import files

    folder = files("mjtraction.paper") / "templates"
    for name in TEMPLATES:
        assert (folder / name).is_file()
    # pyproject ships them: each file of the folder matches a package-data pattern.
    root = Path(__file__).resolve().parent.parent
    conf = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    assert "mjtraction.paper" in conf["setuptools"]["packages"]
    patterns = conf["setuptools"]["package-data"]["mjtraction.paper"]
    for entry in folder.iterdir():
        assert any(fnmatch.fnmatch(f"templates/{entry.name}", p) for p in patterns), entry.name


def test_templates_are_found_in_an_installed_wheel(tmp_path):
    import shutil
    import sys
    import zipfile

    root = Path(__file__).resolve().parent.parent
    src = tmp_path / "src"  # a copy, so the build leaves no build/ in the checkout
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(root / name, src / name)
    for name in ("mjtraction", "models"):
        shutil.copytree(root / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    (src / "docs").mkdir()  # docs/errata.md ships as mjtraction.docs (the report's errata)
    shutil.copy(root / "docs" / "errata.md", src / "docs" / "errata.md")
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if built.returncode != 0 and "No matching distribution" in built.stderr:
        pytest.skip(f"no build backend available: {built.stderr.strip()[-200:]}")
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = tmp_path.glob("mjtraction-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {f"mjtraction/paper/templates/{n}" for n in TEMPLATES} <= set(names)
    assert "mjtraction/docs/errata.md" in names
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)  # what pip install puts in site-packages
    probe = (
        "import mjtraction, pathlib; from importlib.resources import files; "
        "from mjtraction.paper import render_html; "
        f"assert pathlib.Path(mjtraction.__file__).is_relative_to({str(site)!r}); "
        "assert (files('mjtraction.paper') / 'templates' / 'report.md.j2').is_file(); "
        "page = render_html('# t', pathlib.Path('.')); "
        "assert '<h1 id=\"t\">t</h1>' in page and 'td.agree' in page; print('ok')"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    run = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, cwd=tmp_path
    )
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]


def test_sigterm_midway_leaves_the_previous_folder_and_no_temp_folder(previous):
    import signal
    import sys

    before = _snapshot(previous)
    script = (
        "import sys, time\n"
        "import mjtraction.paper.study as study\n"
        "from mjtraction.paper import Settings, reproduce\n"
        "def stuck(*a, **k):\n"
        "    print('midway', flush=True)\n"
        "    time.sleep(600)\n"
        "study.run_observer_map = stuck\n"
        "reproduce(sys.argv[1], Settings.quick_settings(), progress=False)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(previous)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "midway"
        assert len(list(previous.parent.iterdir())) == 2  # out and the temporary folder
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) == 128 + signal.SIGTERM
    finally:
        proc.kill()
        proc.wait()
    assert _snapshot(previous) == before
    assert sorted(p.name for p in previous.parent.iterdir()) == ["out"]


def test_report_shows_a_video_as_a_captioned_player_with_a_link(rep, tmp_path):
    import dataclasses
    import shutil

    from mjtraction.paper import write_report

    files = {}
    for key, p in rep.files.items():
        if p.suffix == ".png":
            files[key] = Path(shutil.copy(p, tmp_path / p.name))
    (tmp_path / "fig6b.mp4").write_bytes(b"not decoded by the report")
    files["video_fig6b"] = tmp_path / "fig6b.mp4"
    md, page = write_report(dataclasses.replace(rep, files=files), tmp_path)
    text = md.read_text(encoding="utf-8")
    assert "[fig6b: diverging (red gate: the command; red wheel: slip)](fig6b.mp4)" in text
    assert "No videos in this run" not in text
    html = page.read_text(encoding="utf-8")
    player = r'<figure><video controls src="fig6b.mp4"></video>\s*<figcaption>(.*?)</fig'
    fig = re.search(player, html)
    assert fig and '<a href="fig6b.mp4">fig6b: diverging' in fig.group(1)


def test_proved_section_numbers_match_independent_proofs_and_runs(rep):
    # The proved-region section: its key numbers recomputed here with the default
    # (25-point) search, not the report's 7-point one (they agree to 1.1e-6, measured), and
    # the simulated column is the describing-function study's critical step.
    from mjtraction.analysis.regions import prove_step
    from mjtraction.studies.provedmap import predicted_step

    text = rep.files["report_md"].read_text(encoding="utf-8")
    section = text.split("## Beyond the paper: proved", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if r.startswith("| law (")]
    cells = [[c.strip() for c in re.split(r"(?<!\\)\|", r)[1:-1]] for r in rows]
    pd = Case.from_specs(controller="pd")
    cert = prove_step(pd.plant, pd.friction, pd.controller)
    assert float(cells[0][1]) == pytest.approx(cert.x_r_max, rel=5e-3)  # 3 digits printed
    assert float(cells[0][2]) == pytest.approx(predicted_step(pd), rel=5e-3)
    assert float(cells[0][3]) == pytest.approx(rep.df["coulomb"].critical["analytic"], rel=5e-3)
    # Law (22): the report's 7-point search proves 31.79, the default 25-point one 31.60
    # since the LMIs are solved by Clarabel directly (through cvxpy they agreed to 1.1e-6).
    # Both are proofs (lower bounds of the region), so the printed value is checked against
    # the report's own search, whose certificate is re-verified here in NumPy, and the two
    # searches against each other to 1 % (measured 0.60 %).
    from mjtraction.analysis.regions import verify
    from mjtraction.studies.provedmap import key_numbers

    slip = Case.from_specs(controller="slip", u_max=10.0)
    cert22 = prove_step(slip.plant, slip.friction, slip.controller)
    fast22 = key_numbers()["slip_cert"]
    checked = verify(fast22)
    assert checked is not None and checked.x_r_max == pytest.approx(fast22.x_r_max, rel=1e-9)
    assert float(cells[1][1]) == pytest.approx(fast22.x_r_max, rel=5e-3)  # 3 digits printed
    assert fast22.x_r_max == pytest.approx(cert22.x_r_max, rel=1e-2)
    assert (
        "proved_map.png" in section
        and (rep.files["proved_map"].parent / "proved_map.csv").is_file()
    )
