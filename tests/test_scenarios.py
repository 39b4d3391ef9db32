"""The scenario library and the controller benchmark (a 2-seed, 2-scenario, short run)."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from mjtraction.cli import main
from mjtraction.engines import simulate_batch
from mjtraction.friction.surfaces import surface
from mjtraction.studies import benchmark, scenarios
from mjtraction.studies.benchmark.runs import engine_options, row_metrics

G = 9.81
SHORT = 0.2  # [s] the tests' runs: enough to exercise every path, not to stop


def test_the_library_has_ten_scenarios_that_load_and_build():
    names = scenarios.names()
    plain = [n for n in names if not scenarios.load(n).four_wheel]
    assert len(plain) >= 10
    for n in names:
        sc = scenarios.load(n)
        case = sc.make_case()
        assert sc.kind in scenarios.KINDS and case.duration > 0
        if sc.kind == "brake" and not sc.four_wheel:
            assert case.v0 == pytest.approx(100 / 3.6, abs=0.01)  # 100 km/h
            assert case.controller.actuator == "brake"


def test_every_launch_asks_more_than_its_road_and_every_brake_can_lock():
    """By hand from vehicles.toml: a launch's demand r τ/(J + m r²) (no slip) exceeds
    g μ_peak of its surface (net of the grade's g sin θ); the brake's 1500 N m exceeds the
    r m g μ_peak that keeps a wheel rolling on the driest surface."""
    veh = scenarios.vehicle("passenger-car")
    m, r = veh.mass, veh.radius
    assert (m, r, veh.wheel_inertia, veh.brake_torque) == (225.0, 0.3, 1.0, 1500.0)
    for n in scenarios.names():
        sc = scenarios.load(n)
        if sc.four_wheel:
            continue
        mu = surface(sc.surface).mu_peak
        if sc.kind == "accelerate":
            demand = r * sc.request / (veh.drive_inertia + m * r**2)
            assert demand > G * mu * np.cos(np.arctan(sc.grade / 100)), n
        else:
            assert veh.brake_torque > r * m * G * mu, n


def test_benchmark_columns_sense_only_the_declared_sensors():
    """Information honesty (issue 22): every default column gets its scenario's production
    sensors (no position; the ground speed only from an undriven wheel on a launch, never
    while braking); only the columns handed the true optimal slip get ideal sensors."""
    from mjtraction.studies.benchmark.runs import FULL_INFO

    for name in scenarios.names():
        sc = scenarios.load(name)
        if sc.raw:
            continue
        for label, spec in benchmark.CONTROLLERS.items():
            s = sc.make_case(spec, seed=1, full_info=FULL_INFO in spec).sensors
            if FULL_INFO in spec:
                assert "full info" in label
                assert s.position and s.ground_speed and s.noise_v == 0 and s.noise_wheel == 0
                continue
            assert s.wheel and not s.position, (name, label)
            assert s.counts > 0 and s.delay > 0 and s.noise_wheel > 0  # a real encoder
            assert s.ground_speed is (sc.kind == "accelerate"), (name, label)  # undriven wheel
            assert s.accelerometer is (sc.kind == "brake"), (name, label)
            assert s.radius == scenarios.vehicle(sc.vehicle).radius


def test_controller_placeholders_are_the_vehicle_in_plant_units():
    sc = scenarios.load("brake-wet")
    vals = sc.values()
    assert vals["capacity"] == pytest.approx(0.3 * 1500 / 1.0)  # u = r τ/J
    assert vals["c"] == pytest.approx(1 + 225 * 0.3**2 / 1.0)
    assert vals["slip_opt"] == surface("wet-asphalt").slip_peak
    assert sc.controller_spec("abs:capacity={capacity}") == "abs:capacity=450"
    with pytest.raises(ValueError, match=r"unknown placeholder.*torque"):
        sc.controller_spec("abs:capacity={torque}")


def test_unknown_scenario_and_vehicle_name_the_allowed():
    with pytest.raises(ValueError, match="unknown scenario 'x'; allowed: brake-"):
        scenarios.load("x")
    with pytest.raises(ValueError, match="unknown vehicle 'bus'; allowed: passenger-car"):
        scenarios.vehicle("bus")
    with pytest.raises(ValueError, match="unknown surface"):
        scenarios.Scenario("s", "d", "brake", surface="moon", v0=1.0)


def test_draws_are_nominal_first_then_within_their_spread_and_reproducible():
    sc = scenarios.load("brake-wet")
    reps = benchmark.draws(5, sc)
    assert reps == benchmark.draws(5, sc)
    assert reps[0] == benchmark.Replicate(1, 225.0, 1.0)
    assert [r.seed for r in reps] == [1, 2, 3, 4, 5]
    assert all(0.9 * 225 <= r.mass <= 1.1 * 225 and 0.9 <= r.mu_scale <= 1.1 for r in reps)
    assert len({r.mass for r in reps}) == 5
    with pytest.raises(ValueError, match="samples"):
        benchmark.draws(0, sc)


def test_a_replicate_changes_the_plant_the_surface_and_the_noise():
    sc = scenarios.load("brake-wet-noisy")
    a = sc.make_case(seed=1)
    b = sc.make_case(seed=2, mass=250.0, mu_scale=0.9)
    assert b.plant.c == pytest.approx(1 + 250 * 0.09 / 1.0)
    assert b.friction.level == pytest.approx(0.9 * a.friction.level)
    assert (a.sensors.seed, b.sensors.seed) == (1, 2) and a.sensors.noise_wheel == 0.3


def test_benchmark_rows_equal_independent_runs_of_their_cases():
    controllers = {"abs": "abs:capacity={capacity}", "brake (locked)": "brake:u={capacity}"}
    controllers["tcs"] = "tcs:request={request}"
    names = ["brake-wet-noisy", "launch-snow"]
    with ThreadPoolExecutor(2) as ex:
        rows = benchmark.bench(
            controllers, names, ["analytic"], samples=2, duration=SHORT, executor=ex,
            progress=False,
        )  # fmt: skip
    assert [(r["scenario"], r["controller"], r["seed"]) for r in rows] == [
        ("brake-wet-noisy", "abs", 1), ("brake-wet-noisy", "abs", 2),
        ("brake-wet-noisy", "brake (locked)", 1), ("brake-wet-noisy", "brake (locked)", 2),
        ("launch-snow", "tcs", 1), ("launch-snow", "tcs", 2),
    ]  # fmt: skip
    for r in rows:
        assert r["status"] == "ok" and r["path"].startswith("batch")
        sc = scenarios.load(r["scenario"])
        case = sc.make_case(
            controllers[r["controller"]], seed=r["seed"], mass=r["mass"],
            mu_scale=r["mu_scale"], duration=SHORT,
        )  # fmt: skip
        traj = simulate_batch([case], **engine_options(case, "analytic")).trajectory(0)
        m = row_metrics(sc, traj, r["mu_scale"])
        for key, val in m.items():
            assert r[key] == pytest.approx(val, rel=1e-12, nan_ok=True), key
    noisy = [r["slip_error"] for r in rows if r["controller"] == "abs"]
    assert noisy[0] != noisy[1]  # another seed, mass and level: another run
    table = benchmark.markdown_table(rows, "analytic")
    assert "| abs |" in table and "never (2/2)" in table  # 0.2 s: no stop, no 8 m
    summary = benchmark.summarise(rows)
    peak = [s for s in summary if s["metric"] == "peak_slip" and s["controller"] == "tcs"]
    vals = [r["peak_slip"] for r in rows if r["controller"] == "tcs"]
    assert peak[0]["mean"] == pytest.approx(np.mean(vals)) and peak[0]["unit"] == "m/s"
    assert "launch-snow" in benchmark.what_wins_where(rows, "analytic")
    assert benchmark.plot_benchmark(rows, "analytic").axes


@pytest.mark.slow
def test_abs_stops_shorter_than_the_locked_wheel_on_wet_asphalt():
    """The physics the benchmark rests on, on its nominal replicate: a locked wheel keeps
    μ(1)/μ_peak = 0.64 of wet asphalt's peak, so it stops at >= 1/0.64 ≈ 1.5× the ideal;
    ABS at the nominal 0.15 target (wet's peak is at 0.13, μ there within 1 % of the peak)
    with ideal sensors stops within 10 % of the ideal: measured 1.08 with the gains
    scripts/tune_controllers.py chose (Kp 10; it was within 5 % at the earlier Kp 40), the
    rest lost to regulating through the 10 ms brake lag.
    Behind the scenario's production sensors (encoder + accelerometer) it must estimate the
    vehicle's speed: it loses to full information but still beats the locked wheel by far
    (measured 1.19 against 1.55)."""
    ratio = {}
    for key, spec, full in (
        ("abs", "abs:capacity={capacity}", True),
        ("abs sensed", "abs:capacity={capacity}", False),
        ("bra", "brake:u={capacity}", True),
    ):
        _, m = scenarios.run("brake-wet", spec, full_info=full)
        ratio[key] = m["stop_ratio"]
    locked = 1 / surface("wet-asphalt").locked_over_peak
    assert 1.0 <= ratio["abs"] <= 1.10
    assert ratio["bra"] == pytest.approx(locked, rel=0.05)  # locked from the first ms, nearly
    assert ratio["abs"] < ratio["abs sensed"] < 0.85 * ratio["bra"]


def test_split_mu_braking_yaws_toward_the_high_mu_side():
    """Left wheels on μ 0.82, right on 0.16: the left brakes harder, the yaw moment
    (track/2)(F_left − F_right) turns the nose left, +yaw. The scenario's brake locks the
    low-μ wheels only; the two rolling left wheels stand in line and their lateral grip holds
    the heading (tests/test_cart4.py derives it), so the yaw is small: measured 2.9e-6 rad
    with the wheel-floor pairs (1.79e-3 before them was a softer stiction's creep)."""
    _, m = scenarios.run("split-mu-brake", engine="mujoco")
    assert 0.0 < m["yaw"] < 1e-4 and m["peak_yaw_rate"] > 0
    with pytest.raises(ValueError, match="mujoco engine only"):
        scenarios.run("split-mu-brake", engine="analytic")


def test_cli_scenario_run_writes_the_metrics(tmp_path, capsys):
    out = tmp_path / "m.json"
    argv = ["scenario", "run", "launch-ice", "--engine", "analytic", "--out", str(out)]
    assert main(argv) == 0
    m = json.loads(out.read_text())
    assert m["time_to"] > 0 and "slip_error" in m
    assert "time_to" in capsys.readouterr().out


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
        (["bench-control", "--out", "b.csv", "--samples", "0"], "--samples must be in"),
        (["bench-control", "--out", "b.csv", "--duration", "-1"], "--duration must be"),
        (["bench-control", "--out", "b.csv", "--summary", "s.txt"], "--summary must end"),
    ],
)
def test_cli_bad_input_exits_2_before_any_run(argv, msg, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert msg in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_bench_control_writes_parquet_with_units_and_scenarios(tmp_path):
    pd = pytest.importorskip("pandas")
    pq = pytest.importorskip("pyarrow.parquet")
    out, summ, md = tmp_path / "b.parquet", tmp_path / "s.csv", tmp_path / "b.md"
    argv = ["bench-control", "--scenarios", "brake-dry", "--controllers", "abs", "--jobs", "1"]
    argv += ["--engines", "analytic", "--samples", "2", "--duration", str(SHORT)]
    argv += ["--out", str(out), "--summary", str(summ), "--markdown", str(md), "--no-progress"]
    assert main(argv) == 0
    df = pd.read_parquet(out)
    assert list(df["controller"]) == ["abs", "abs"] and list(df["seed"]) == [1, 2]
    meta = pq.read_schema(out).metadata
    assert json.loads(meta[b"units"])["stop_ratio"] == "-"
    sc = json.loads(meta[b"scenarios"])["brake-dry"]
    assert sc["surface"] == "dry-asphalt" and sc["vehicle_data"]["mass"] == 225.0
    s = pd.read_csv(summ)
    assert {"mean", "ci_lo", "ci_hi", "unit", "rank"} <= set(s.columns)
    assert "What wins where" in md.read_text()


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


def test_a_cell_whose_worker_dies_is_run_again_alone(tmp_path, monkeypatch):
    """The failure side: the first attempt of one cell kills its worker (os._exit); the
    benchmark re-executes that cell alone in a fresh pool and gets the same rows as an
    independent run, and the innocent cell is not blamed."""
    flag = tmp_path / "died"
    monkeypatch.setenv("MJT_TEST_DIED", str(flag))
    monkeypatch.setattr(benchmark, "run_entry", _dying_run_entry)  # forked workers inherit it
    controllers = {"abs": "abs:capacity={capacity}", "brake (locked)": "brake:u={capacity}"}
    rows = benchmark.bench(
        controllers, ["brake-dry"], ["analytic"], samples=1, duration=SHORT, jobs=2,
        progress=False,
    )  # fmt: skip
    assert flag.exists()  # the first attempt really died
    assert [r["status"] for r in rows] == ["ok", "ok"]
    again = _REAL_RUN_ENTRY(benchmark.entries({"abs": controllers["abs"]}, ["brake-dry"],
                                               ["analytic"], 1, SHORT)[0])  # fmt: skip
    assert rows[0]["peak_slip"] == again[0]["peak_slip"]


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
    # the report's excerpt: every applicable controller on a braking and a launch scenario
    from mjtraction.paper.study import REPORT_SCENARIOS

    assert {r["scenario"] for r in rep.bench} == set(REPORT_SCENARIOS)
    assert {r["kind"] for r in rep.bench} == {"brake", "accelerate"}
    assert len(rep.bench) >= 10 and all(r["status"] == "ok" for r in rep.bench)
