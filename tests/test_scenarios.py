"""The scenario library, its metrics and the controller benchmark."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from mjtraction import Case, Trajectory
from mjtraction.cli import main
from mjtraction.studies import benchmark, scenarios

G = 9.81


def test_every_scenario_loads_and_builds_its_case():
    names = scenarios.names()
    assert {"hill-start", "ice-patch", "mu-jump", "brake-dry", "brake-wet", "brake-ice"} <= set(
        names
    )
    for n in names:
        sc = scenarios.load(n)
        case = sc.make_case()
        assert sc.kind in scenarios.KINDS and case.duration > 0
        if sc.kind == "brake":
            assert case.v0 > 0
            assert sc.vehicle is not None or case.controller.actuator == "brake"


def test_split_mu_braking_yaws_toward_the_high_mu_side():
    """Left wheels on μ 0.82, right on 0.16: the left brakes harder, the yaw moment
    (track/2)(F_left − F_right) turns the nose left, +yaw."""
    _, m = scenarios.run("split-mu-brake", engine="mujoco")
    assert m["yaw"] > 1e-3 and m["peak_yaw_rate"] > 0  # measured 1.79e-3 rad
    with pytest.raises(ValueError, match="mujoco engine only"):
        scenarios.run("split-mu-brake", engine="analytic")


def test_unknown_scenario_names_the_allowed():
    with pytest.raises(ValueError, match="unknown scenario 'x'; allowed: brake-dry"):
        scenarios.load("x")


def test_metrics_of_a_constant_deceleration_have_their_closed_forms():
    """x = v0 t − a t²/2 until v0/a; "stopped" is v <= 0.05 m/s (the module doc), reached at
    t = (v0 − 0.05)/a after (v0² − 0.05²)/(2a), to the sampling's resolution."""
    v0, a, dt = 10.0, 4.0, 1e-3
    case = Case.from_specs(
        controller="brake:u=1", v0=v0, x_r=0.0, duration=4.0, output_dt=dt, g_mu_max=a
    )
    t = case.t
    v = np.maximum(v0 - a * t, 0.0)
    x = np.where(t < v0 / a, v0 * t - 0.5 * a * t**2, v0**2 / (2 * a))
    z = np.zeros_like(t)
    traj = Trajectory(
        t=t, x=x, v=v, v_s=z, u=z + 1, f=np.where(v > 0, -a, 0.0), v_s_hat=None, case=case
    )
    sc = scenarios.Scenario("synthetic", "test", "brake", "brake:u=1")
    m = scenarios.metrics(sc, traj)
    assert m["stop_distance"] == pytest.approx((v0**2 - 0.05**2) / (2 * a), abs=v0 * dt)
    assert m["stop_time"] == pytest.approx((v0 - 0.05) / a, abs=dt)
    assert m["ideal"] == pytest.approx(v0**2 / (2 * a))  # Coulomb: peak = level = a
    assert m["utilisation"] == pytest.approx(1.0)
    assert m["effort"] == 1.0 and m["longest_lock"] == 0.0


def test_no_brake_beats_the_ideal_stop():
    _, m = scenarios.run("brake-wet", "abs:capacity=30")
    assert 1.0 <= m["stop_ratio"] <= 1.07  # the ideal is a bound; ABS within 7 %


def test_benchmark_rows_equal_independent_runs():
    controllers = {"abs": "abs:capacity=30", "brake (locked)": "brake:u=30", "tcs": "tcs"}
    with ThreadPoolExecutor(2) as ex:
        rows = benchmark.bench(
            controllers, ["brake-dry"], ["analytic"], executor=ex, progress=False
        )
    assert [r["controller"] for r in rows] == ["abs", "brake (locked)"]  # tcs: not a brake
    for r in rows:
        _, m = scenarios.run("brake-dry", r["spec"], "analytic")
        for key, val in m.items():
            assert r[key] == pytest.approx(val, rel=1e-12, nan_ok=True), key
    table = benchmark.markdown_table(rows, "analytic")
    abs_row = next(r for r in rows if r["controller"] == "abs")
    assert f"{abs_row['stop_ratio']:.3g}×" in table
    fig = benchmark.plot_benchmark(rows, "analytic")
    assert fig.axes


def test_cli_scenario_run_writes_the_metrics(tmp_path, capsys):
    out, traj = tmp_path / "m.json", tmp_path / "t.csv"
    argv = ["scenario", "run", "brake-ice", "--engine", "mujoco", "--out", str(out)]
    assert main([*argv, "--trajectory", str(traj)]) == 0
    m = json.loads(out.read_text())
    assert m["stop_ratio"] >= 1.0 and traj.exists()
    assert "stop_distance" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["scenario", "run"], "needs a NAME"),
        (["scenario", "run", "moon"], "unknown scenario 'moon'"),
        (["scenario", "run", "brake-dry", "--out", "m.txt"], "--out must end in .json"),
        (["scenario", "run", "brake-dry", "--controller", "abs:capacity=-1"], "abs.capacity"),
        (["bench-control", "--out", "b.txt"], "--out must end in .csv or .parquet"),
        (["bench-control", "--out", "b.csv", "--engines", "gpu"], "--engines must name"),
        (["bench-control", "--out", "b.csv", "--controllers", "magic"], "unknown controller label"),
        (["bench-control", "--out", "b.csv", "--scenarios", "moon"], "unknown scenario"),
    ],
)
def test_cli_bad_input_exits_2_before_any_run(argv, msg, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert msg in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_bench_control_writes_parquet(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    out = tmp_path / "b.parquet"
    argv = ["bench-control", "--scenarios", "brake-dry", "--controllers", "abs", "--jobs", "1"]
    assert main([*argv, "--engines", "mujoco", "--out", str(out), "--no-progress"]) == 0
    df = pd.read_parquet(out)
    _, m = scenarios.run("brake-dry", "abs:capacity=30", "mujoco")
    assert list(df["controller"]) == ["abs"]
    assert df["stop_distance"][0] == m["stop_distance"]


@pytest.mark.slow
def test_cli_bench_control_writes_all_three(tmp_path):
    paths = [tmp_path / n for n in ("b.csv", "b.md", "b.png")]
    argv = ["bench-control", "--scenarios", "brake-dry", "--controllers", "abs,brake (locked)"]
    argv += ["--engines", "analytic", "--out", str(paths[0]), "--markdown", str(paths[1])]
    assert main([*argv, "--figure", str(paths[2]), "--no-progress", "--jobs", "2"]) == 0
    assert all(p.stat().st_size > 0 for p in paths)
    assert "| abs |" in paths[1].read_text()


@pytest.mark.slow
def test_the_reproduction_report_carries_the_benchmark(tmp_path):
    """The report's benchmark section is the rows' own table (no hand-typed number)."""
    from mjtraction.paper import reproduce
    from mjtraction.paper.records import Settings

    settings = Settings.quick_settings(engines=("analytic", "mujoco"), bench=True)
    rep = reproduce(tmp_path / "out", settings, progress=False)
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Beyond the paper: traction and braking controllers × scenarios" in text
    assert benchmark.markdown_table(rep.bench, "mujoco").strip() in text
    assert (tmp_path / "out" / "bench.png").stat().st_size > 0
    assert len(rep.bench) >= 20 and all(r["status"] == "ok" for r in rep.bench)


_REAL_RUN_ENTRY = benchmark.run_entry


def _dying_run_entry(entry):
    """run_entry, but the first abs entry kills its worker (a module-level function: the
    pool pickles what it runs by name)."""
    import os
    from pathlib import Path

    flag = Path(os.environ["MJT_TEST_DIED"])
    if entry.spec.startswith("abs:") and not flag.exists():
        flag.write_text("x")
        os._exit(1)
    return _REAL_RUN_ENTRY(entry)


def test_a_run_whose_worker_dies_is_run_again_alone(tmp_path, monkeypatch):
    """The failure side: the first attempt of one entry kills its worker (os._exit); the
    benchmark re-executes that entry alone in a fresh pool and gets the same row as an
    independent run, and the innocent entries are not blamed."""
    flag = tmp_path / "died"
    monkeypatch.setenv("MJT_TEST_DIED", str(flag))
    monkeypatch.setattr(benchmark, "run_entry", _dying_run_entry)  # forked workers inherit it
    controllers = {"abs": "abs:capacity=30", "brake (locked)": "brake:u=30"}
    rows = benchmark.bench(controllers, ["brake-dry"], ["mujoco"], jobs=2, progress=False)
    assert flag.exists()  # the first attempt really died
    assert [r["status"] for r in rows] == ["ok", "ok"]
    _, m = scenarios.run("brake-dry", "abs:capacity=30", "mujoco")
    assert rows[0]["stop_distance"] == m["stop_distance"]
