"""``mjtraction proved-map``: its table against independent per-case proofs and runs, bad
input refused before any work (exit 2), outputs all or none."""

from __future__ import annotations

import pandas as pd
import pytest

from mjtraction import Case, simulate
from mjtraction.analysis.describing import outcome
from mjtraction.analysis.regions import prove_step
from mjtraction.cli import main
from mjtraction.studies.provedmap import predicted_step


def test_table_matches_independent_proofs_predictions_and_runs(tmp_path, capsys):
    png, csv, md = tmp_path / "m.png", tmp_path / "m.csv", tmp_path / "m.md"
    rc = main(
        ["proved-map", "--out", str(png), "--csv", str(csv), "--markdown", str(md),
         "--steps", "1:7:7", "--gains", "1:3:3", "--no-progress"]
    )  # fmt: skip
    assert rc == 0 and png.stat().st_size > 10_000
    t = pd.read_csv(csv)
    assert list(t["G2"]) == [1.0, 2.0, 3.0]
    assert sum(line.startswith("| ") for line in md.read_text().splitlines()) == 1 + 3
    for r in t.itertuples():
        case = Case.from_specs(controller=f"pd:G1=1,G2={r.G2}", duration=60.0)
        cert = prove_step(case.plant, case.friction, case.controller)  # the 25-point scan
        # the command's 7-point scan: 1.1e-6 relative of the full one (measured)
        assert r.proved_x_r == pytest.approx(cert.x_r_max, rel=1e-5)
        assert r.predicted_x_r == pytest.approx(predicted_step(case), rel=1e-12)
        assert outcome(simulate(case.replace(x_r=r.simulated_lower))) == "converged"
        assert outcome(simulate(case.replace(x_r=r.simulated_upper))) != "converged"
        # and the proof holds where the simulation says: a step at the bound converges
        assert outcome(simulate(case.replace(x_r=r.proved_x_r))) == "converged"
        assert r.proved_x_r < r.simulated_lower
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--out", "{d}/m.jpg"], "--out must end in .png"),
        (["--out", "{d}/m.png", "--csv", "{d}/m.txt"], "--csv must end in .csv"),
        (["--out", "{d}/nope/m.png"], "does not exist"),
        (["--out", "{d}/m.png", "--steps", "1:2:x"], "--steps"),
        (["--out", "{d}/m.png", "--gains", "2"], "--gains needs at least two values"),
        (["--out", "{d}/m.png", "--steps", "0.1:5:1000", "--gains", "1:2:100"], "at most"),
        (["--out", "{d}/m.png", "--friction", "hysteresis", "--criterion", "popov"], "memory"),
        (["--out", "{d}/m.png", "--markdown", "{d}/m.csv"], "--markdown must end in .md"),
    ],
)
def test_bad_input_exits_2_before_any_work(tmp_path, capsys, monkeypatch, argv, message):
    import mjtraction.studies.provedmap as pm

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(pm, "proved_map", boom)
    rc = main(["proved-map", *[a.format(d=tmp_path) for a in argv]])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_outputs_are_all_or_none(tmp_path, monkeypatch, capsys):
    # The CSV fails to write after the figure did: neither file is left.
    import pandas

    def fail(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(pandas.DataFrame, "to_csv", fail)
    png, csv = tmp_path / "m.png", tmp_path / "m.csv"
    # one line, exit 1 (an OSError out of main was a traceback for a user: issue 25)
    assert main(["proved-map", "--out", str(png), "--csv", str(csv), "--steps", "1:4:2",
                 "--gains", "1:2:2", "--no-progress"]) == 1  # fmt: skip
    assert capsys.readouterr().err.strip().endswith("mjtraction proved-map: disk full")
    assert list(tmp_path.iterdir()) == []
