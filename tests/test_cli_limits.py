"""Bad input is refused before any work, outputs are written as a unit, and valid input that
once failed or hung now runs (regression tests from the reliability issue)."""

from __future__ import annotations

import numpy as np
import pytest

import mjtraction.cli.commands as commands
from mjtraction.case import Case
from mjtraction.cli import main


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a command starts simulating."""

    def refuse(*a, **k):
        raise AssertionError("the command simulated before refusing its input")

    monkeypatch.setattr(commands, "simulate", refuse)


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["simulate", "--step=1e300", "--out", "x.csv"], "x_r"),
        (["simulate", "--step=1e-300", "--out", "x.csv"], "x_r"),
        (["simulate", "--controller", "pd:G1=1e308,G2=1e308", "--out", "x.csv"], "pd.G1"),
        (["simulate", "--friction", "reset-integrator:z_max=1e-300", "--out", "x.csv"], "z_max"),
        (["simulate", "--friction", "coulomb:scale=1e9", "--out", "x.csv"], "level"),
        (["simulate", "--duration", "2", "--output-dt", "0.3", "--out", "x.csv"], "multiple"),
        (["simulate", "--duration", "1e9", "--out", "x.csv"], "duration"),
        (["critical-step", "--rtol=5e-324"], "--rtol"),
        (["critical-step", "--start", "nan"], "--start"),
        (["critical-step", "--start=1e300"], "--start"),
    ],
)
def test_bad_values_exit_2_naming_them_before_any_work(argv, named, no_work, tmp_path, capsys):
    argv = [str(tmp_path / a) if a.endswith(".csv") else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err


@pytest.mark.parametrize("bad", ["missing/x.csv", "adir"])
def test_unusable_output_paths_exit_2_before_any_work(bad, no_work, tmp_path, capsys):
    (tmp_path / "adir").mkdir()
    assert main(["simulate", "--out", str(tmp_path / bad)]) == 2
    assert "--out" in capsys.readouterr().err
    plot = tmp_path / "missing" / "p.png"
    assert main(["simulate", "--out", str(tmp_path / "ok.csv"), "--plot", str(plot)]) == 2
    assert not (tmp_path / "ok.csv").exists()


def test_csv_and_plot_are_written_both_or_neither(tmp_path, monkeypatch, capsys):
    # The figure fails to save after the CSV is written to its temp file: neither target
    # may appear, and no temp file stays behind. The full disk is one line, exit 1 (it
    # was an OSError out of main, a traceback for a user: issue 25).
    import matplotlib.figure

    def broken(self, *a, **k):
        raise OSError(28, "No space left on device", str(tmp_path / ".run.png.mjtraction-tmp-x"))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    out, plot = tmp_path / "run.csv", tmp_path / "run.png"
    assert main(["simulate", "--duration", "2", "--out", str(out), "--plot", str(plot)]) == 1
    err = capsys.readouterr().err
    assert err.strip() == f"mjtraction simulate: No space left on device: {plot}"
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_negative_numbers_are_option_values(tmp_path):
    out = tmp_path / "neg.csv"
    assert main(["simulate", "--step", "-1e3", "--duration", "1", "--out", str(out)]) == 0
    x = np.genfromtxt(out, delimiter=",", names=True)["x"]
    assert x[-1] < 0  # moving towards −1000 m


def test_a_long_converging_run_converges():
    # 600 s of the default case: the state decays into subnormal numbers (1e-297), where
    # LSODA's history breaks down; the engine restarts from the last finite sample with
    # those components zeroed, and the run is the converged run it is.
    from mjtraction import simulate
    from mjtraction.analysis.describing import outcome

    traj = simulate(Case(duration=600.0, output_dt=0.05))
    assert np.all(np.isfinite(traj.x)) and outcome(traj) == "converged"
    assert abs(traj.x[-1] - 1.0) < 1e-12


@pytest.mark.parametrize("speed", ["1e-6", "1e-300"])
def test_a_video_of_too_many_frames_is_refused_before_any_work(speed, no_work, tmp_path, capsys):
    # found by tests/test_fuzz_commands.py: 0.5 s at 1 fps and --speed 1e-6 is 500,001
    # frames (it rendered for hours); 1e-300 overflowed in NumPy ("Maximum allowed size")
    out = tmp_path / "v.mp4"
    argv = ["video", "--duration", "0.5", "--fps", "1", "--speed", speed, "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--speed" in err and "frames" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ work sized before it starts
def test_a_sweep_over_max_cases_is_refused_before_any_work(no_work, tmp_path, capsys, monkeypatch):
    import mjtraction.studies.sweep as sweep_mod

    monkeypatch.setattr(sweep_mod, "sweep", lambda *a, **k: pytest.fail("the sweep started"))
    out = tmp_path / "s.csv"
    argv = ["sweep", "--grid", "x_r=1:2:4", "--out", str(out), "--max-cases", "3"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--grid gives 4 cases, more than --max-cases 3" in err and "Traceback" not in err
    assert not out.exists()


class Started(Exception):
    """The command got past its checks and started the work (a stand-in for it)."""


def _start(*a, **k):
    raise Started


def test_a_sweep_of_max_cases_starts(tmp_path, monkeypatch):
    import mjtraction.studies.sweep as sweep_mod

    monkeypatch.setattr(sweep_mod, "sweep", _start)
    argv = ["sweep", "--grid", "x_r=1:2:3", "--out", str(tmp_path / "s.csv"), "--max-cases", "3"]
    with pytest.raises(Started):
        main(argv)


def test_the_default_limits_are_stated_and_take_the_default_work():
    from mjtraction.cli import sizing
    from mjtraction.studies.atlas import AtlasSettings, atlas_size

    # critical-step's default --rtol 1e-4: 2^-14 = 6.1e-5 <= 1e-4 < 2^-13
    assert sizing.bisection_runs(1e-4) == 14 <= sizing.MAX_BISECTION_RUNS
    assert sizing.bisection_runs(1e-12) == 40 > sizing.MAX_BISECTION_RUNS
    # the default atlas: 2 boundaries × (df, analytic, injected, native default + the 10
    # values of AtlasSettings' five settings that differ from NativeContact's defaults:
    # impratio 3 (its default is 1e6), solref 3 (5 ms), cone 1, noslip 1, dt 2)
    assert atlas_size(AtlasSettings()) == 28 <= sizing.MAX_ATLAS_ENTRIES


@pytest.mark.parametrize(("rtol", "runs"), [("1e-12", 40), ("0.01", 7)])
def test_critical_step_over_max_runs_is_refused_before_any_work(rtol, runs, monkeypatch, capsys):
    import mjtraction.analysis.describing as describing

    monkeypatch.setattr(describing, "critical_step", lambda *a, **k: pytest.fail("it ran"))
    assert main(["critical-step", "--rtol", rtol, "--max-runs", str(runs - 1)]) == 2
    err = capsys.readouterr().err
    assert f"gives {runs} bisection runs, more than --max-runs {runs - 1}" in err
    assert f"--max-runs {runs} to run" in err and "Traceback" not in err


def test_critical_step_of_max_runs_starts(monkeypatch):
    import mjtraction.analysis.describing as describing

    monkeypatch.setattr(describing, "critical_step", _start)
    # --rtol 0.25: ceil(log2 4) = 2 bisection runs, exactly the limit
    with pytest.raises(Started):
        main(["critical-step", "--rtol", "0.25", "--max-runs", "2"])


def test_an_atlas_over_max_entries_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    import mjtraction.studies.atlas as atlas

    monkeypatch.setattr(atlas, "run_atlas", lambda *a, **k: pytest.fail("the atlas started"))
    out = tmp_path / "a"
    # --quick: law (18) only, df, analytic, injected, native default + 5 changed settings
    assert main(["atlas", "--out", str(out), "--quick", "--max-entries", "8"]) == 2
    err = capsys.readouterr().err
    assert "gives 9 entries, more than --max-entries 8" in err and "Traceback" not in err
    assert not out.exists()
