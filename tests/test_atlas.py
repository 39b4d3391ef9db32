"""The atlas (mjtraction.studies.atlas, ``mjtraction atlas``): its numbers against independent
per-case runs, the native settings reaching MuJoCo, bad input refused before any work."""

from __future__ import annotations

import mujoco
import pandas as pd
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis.describing import outcome
from mjtraction.cli import main
from mjtraction.engines.cartmodel import NativeContact, build_model, physical_params
from mjtraction.studies.atlas import AtlasSettings, run_job


def test_native_settings_reach_the_compiled_model():
    phys = physical_params(Case())
    default = build_model(phys, "native")
    assert default.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC  # the MJCF's choice, kept
    m = build_model(
        phys,
        "native",
        dt=2e-3,
        native=NativeContact(cone="pyramidal", impratio=10.0, noslip_iterations=10,
                             solref=(0.02, 1.0)),
    )  # fmt: skip
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m.opt.impratio == 10.0 and m.opt.noslip_iterations == 10 and m.opt.timestep == 2e-3
    wheel = m.geom("wheel_left")
    assert tuple(wheel.solref) == (0.02, 1.0)
    with pytest.raises(ValueError, match="cone must be one of"):
        NativeContact(cone="round")


def _brackets(case: Case, xc: float, rtol: float, **options) -> None:
    """xc converges and a step (1 + 2 rtol) xc does not: per-case runs, outcome as
    critical_step judges it (runs lengthened up to 8x while undecided)."""

    def converges(x: float) -> bool:
        d = case.duration
        while True:
            res = outcome(simulate(case.replace(x_r=x, duration=d), "mujoco", **options))
            if res != "undecided" or d >= 8 * case.duration:
                return res == "converged"
            d *= 2

    assert converges(xc)
    assert not converges(xc * (1 + 2 * rtol))


def test_a_native_entry_brackets_its_boundary_in_independent_runs():
    # solref 20 ms (softer than the default 10 ms): the entry's step converges and one
    # 2 rtol above it does not, in runs built here from NativeContact directly.
    rtol = 1e-2
    row = run_job("law18", "native", "solref", 0.02, rtol)
    assert 3.0 < row.critical_step < 3.6  # the analytic 3.281, within MuJoCo's regularisation
    case = Case.from_specs(duration=60.0, output_dt=1e-3)
    _brackets(
        case, row.critical_step, rtol, contact="native", native=NativeContact(solref=(0.02, 1.0))
    )


@pytest.mark.slow
def test_quick_atlas_cli_sample_matches_independent_runs(tmp_path, capsys):
    rc = main(["atlas", "--out", str(tmp_path / "a"), "--quick", "--no-progress"])
    assert rc == 0
    t = pd.read_csv(tmp_path / "a" / "atlas.csv", keep_default_na=False)
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == [
        ".mjtraction.json",  # the marker: made by atlas, holding the three (test_outdirs.py)
        "atlas.csv",
        "atlas.md",
        "atlas.png",
    ]
    get = {(r.way, r.setting, str(r.value)): float(r.critical_step) for r in t.itertuples()}
    # the describing function's step: A*/a_Ω of mjtraction.studies.provedmap (2.205 at this case,
    # docs/stability.md), and the analytic engine: the exact event-driven 3.28103 within
    # the atlas's rtol (docs/errata.md)
    assert get[("df", "", "")] == pytest.approx(2.205, abs=1e-3)
    assert get[("analytic", "", "")] == pytest.approx(3.28103, rel=1.1e-2)
    assert get[("analytic", "", "")] <= 3.28103 * (1 + 1e-4)  # bisection's lower end
    case = Case.from_specs(duration=60.0, output_dt=1e-3)
    _brackets(case, get[("injected", "", "")], 1e-2, contact="injected")
    # The pyramidal cone with the shipped contact (issue 24's friction reference, which its
    # rows ignore: docs/mujoco.md) throws the spinning wheel off the floor: the search finds
    # no converging step, and independent runs at small steps diverge.
    pyramidal = {"contact": "native", "native": NativeContact(cone="pyramidal")}
    assert get[("native", "cone", "pyramidal")] < 0.5
    run = simulate(case.replace(x_r=0.5, duration=20.0), "mujoco", **pyramidal)
    assert outcome(run) == "diverged"
    case2 = Case.from_specs(duration=60.0, output_dt=2e-3)
    _brackets(case2, get[("native", "dt", "0.002")], 1e-2, contact="native", physics_dt=2e-3)
    md = (tmp_path / "a" / "atlas.md").read_text()
    assert "| MuJoCo, native contact |" in md and "cone = pyramidal" in md
    assert t[t.way == "df"]["change"].iloc[0] == ""  # no change for a non-native way (NaN)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--out", "{f}"], "is a file"),
        (["--out", "{d}/x/y"], "does not exist"),
        (["--out", "{d}/a", "--cone", "round"], "cone values"),
        (["--out", "{d}/a", "--dt", "0.01"], "<= 4 ms"),
        (["--out", "{d}/a", "--impratio", "1,a"], "--impratio"),
        (["--out", "{d}/a", "--boundaries", "law19"], "boundaries"),
        (["--out", "{d}/a", "--jobs", "0"], "--jobs"),
        (["--out", "{d}/a", "--rtol", "0.5"], "rtol"),
    ],
)
def test_bad_input_exits_2_before_any_work(tmp_path, capsys, monkeypatch, argv, message):
    import mjtraction.studies.atlas as atlas

    monkeypatch.setattr(atlas, "run_atlas", lambda *a, **k: pytest.fail("work started"))
    f = tmp_path / "file"
    f.write_text("x")
    rc = main(["atlas", *[a.format(d=tmp_path, f=f) for a in argv]])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_outputs_are_all_or_none(tmp_path, monkeypatch, capsys):
    import mjtraction.studies.atlas as atlas
    from mjtraction.studies.atlas import AtlasRow

    rows = [AtlasRow("law18", "df", "", None, 2.2), AtlasRow("law18", "native", "", None, 3.3)]
    monkeypatch.setattr(atlas, "run_atlas", lambda *a, **k: rows)
    import matplotlib.figure

    def fail(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", fail)
    # one line, exit 1 (an OSError out of main was a traceback for a user: issue 25)
    assert main(["atlas", "--out", str(tmp_path / "a"), "--no-progress"]) == 1
    assert capsys.readouterr().err.strip() == "mjtraction atlas: disk full"
    assert not (tmp_path / "a").exists() or list((tmp_path / "a").iterdir()) == []
    assert [p.name for p in tmp_path.iterdir()] == []  # no temp sibling either


def test_settings_refuse_bad_values():
    with pytest.raises(ValueError, match="noslip"):
        AtlasSettings(noslip=(1.5,))
    with pytest.raises(ValueError, match="impratio"):
        AtlasSettings(impratio=(0.0,))


def test_rows_name_the_solref_the_model_applied(tmp_path, monkeypatch):
    # A solref of 1e-300 at dt = 1 ms: the model raises the time constant to 2·dt = 2 ms
    # (MuJoCo's floor); the row was written under 1e-300. AtlasSettings (and so the CLI)
    # now refuses such a value before any work; a row made by run_job directly says 2 ms,
    # and that 1e-300 was asked for. The bisection is stubbed (the record is what is tested).
    import mjtraction.analysis.describing as analysis
    from mjtraction.studies.atlas import atlas_frame, markdown_tables, run_job

    got = []

    def stub(case, engine, **options):
        got.append(options)
        return 3.0

    with pytest.raises(ValueError, match="solref"):
        AtlasSettings(solref=(1e-300,))
    out = tmp_path / "a"
    assert main(["atlas", "--out", str(out), "--quick", "--solref", "1e-300"]) == 2
    assert not out.exists()
    monkeypatch.setattr(analysis, "critical_step", stub)
    rows = [run_job("law18", "native", "", None, 0.01),
            run_job("law18", "native", "solref", 1e-300, 0.01)]  # fmt: skip
    t = atlas_frame(rows)
    row = t[t.setting == "solref"].iloc[0]
    model = build_model(physical_params(Case()), "native", dt=1e-3,
                        native=NativeContact(solref=(1e-300, 1.0)))  # fmt: skip
    applied = float(model.geom("wheel_left").solref[0])
    assert applied == 2e-3  # 2·dt exactly (both are the double 2 * 1e-3)
    assert float(row.value) == applied and float(row.requested) == 1e-300
    assert (t[t.setting != "solref"].requested == "").all()  # nothing else was changed
    natives = [o["native"] for o in got if o.get("contact") == "native"]
    assert natives[-1].solref[0] == 2e-3  # what the run got
    assert "solref = 2 ms (asked 1e-297 ms" in markdown_tables(rows)


def test_applied_native_settings():
    n = NativeContact(solref=(1e-3, 0.7))
    assert n.applied(1e-3).solref == (2e-3, 0.7) and n.applied(5e-4) is n
    with pytest.raises(ValueError, match="dt"):
        n.applied(0.0)
