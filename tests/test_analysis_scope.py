"""Every analysis checks that it models the case (mjtraction.analysis.scope, issue 26).

Each analysis (prove, critical-step, proved-map, atlas on the command line; prove_case,
predicted_step, proved_steps, critical_step in the API) is run over every case option: it
either refuses before any work (CLI exit 2 with one line naming the option; API ValueError
naming the field) or covers the option, shown here by the answer changing or agreeing with
simulate (prove: --v0, --u-max) or by the option reaching every run (critical-step).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.analysis.scope import CRITICAL_STEP, FEATURES, PROVE
from mjtraction.cli import main

# Every case option with a value away from its default (and what it needs to make sense).
OPTIONS: dict[str, list[str]] = {
    "engine": ["--engine", "mujoco"],
    "contact": ["--engine", "mujoco", "--contact", "native"],
    "physics-dt": ["--engine", "mujoco", "--physics-dt", "0.002"],
    "dt": ["--dt", "0.02"],
    "vehicle": ["--vehicle", "cart4"],
    "drive": ["--drive", "front"],
    "u-max": ["--u-max", "10"],
    "observer": ["--observer", "coulomb"],
    "control-dt": ["--control-dt", "0.01"],
    "road": ["--road", "patch:start=0.5,length=1,scale=0.5"],
    "grade": ["--grade", "30"],
    "rolling": ["--rolling", "0.01"],
    "drag": ["--drag", "0.01"],
    "v0": ["--v0", "5"],
    "sensors": ["--sensors", "noise_v=0.01,seed=1", "--control-dt", "0.01"],
    "actuator": ["--actuator", "lag=0.02", "--control-dt", "0.01"],
    "estimator": ["--estimator", "friction", "--control-dt", "0.01"],
    "step": ["--step", "3"],
    "duration": ["--duration", "45"],
    "output-dt": ["--output-dt", "0.02"],
}
# Models and laws: not FEATURES keys, checked by type.
MODELS: dict[str, list[str]] = {
    "friction lugre": ["--friction", "lugre"],
    "friction adhesion": ["--friction", "adhesion"],
    "controller torque": ["--controller", "torque:u=1"],
    "controller brake": ["--controller", "brake:u=1"],
    "controller tcs": ["--controller", "tcs", "--control-dt", "0.01"],
}


def test_every_case_option_is_listed_here_and_in_the_scopes():
    """A new case option must be declared (scope.FEATURES) and tested here: the options
    add_case_options defines, less the models and plant parameters checked by type."""
    import argparse

    from mjtraction.cli.options import add_case_options

    p = argparse.ArgumentParser()
    add_case_options(p, duration=30.0)
    flags = {s[2:] for a in p._actions for s in a.option_strings if s.startswith("--")}
    flags -= {"help", "c", "g-mu-max", "friction", "controller"}  # always modelled / by type
    assert flags == set(FEATURES) == set(OPTIONS)


def _refused_line(capsys, argv: list[str]) -> str:
    code = main(argv)
    lines = capsys.readouterr().err.strip().splitlines()
    lines = [ln for ln in lines if "--dt is deprecated" not in ln]  # a warning, not the error
    assert code == 2, (code, lines)
    assert len(lines) == 1, lines
    return lines[0]


def _mentions(line: str, argv: list[str]) -> bool:
    # the option itself, or (for --contact/--physics-dt) the --engine it needs
    return any(tok in line for tok in argv if tok.startswith("--"))


@pytest.mark.parametrize("key", [k for k in OPTIONS if k not in PROVE.covers])
def test_prove_refuses_what_the_certificate_does_not_model(capsys, key):
    argv = OPTIONS[key]
    line = _refused_line(capsys, ["prove", "--step", "1", *argv])
    assert line.startswith("mjtraction prove: error: prove: ")
    assert _mentions(line, argv), line
    assert "not modelled" in line or "applies only" in line


def test_prove_refuses_grade_as_the_issue_reported(capsys):
    # issue 26: "--step 1 is inside the proved region" while simulate ends at x = -13,400 m
    line = _refused_line(capsys, ["prove", "--grade", "30", "--step", "1"])
    assert "--grade" in line and "level road" in line and "use simulate" in line


@pytest.mark.parametrize("name", list(MODELS))
def test_prove_refuses_models_it_has_no_sector_for(capsys, name):
    line = _refused_line(capsys, ["prove", *MODELS[name]])
    assert f"--{name} (Case." in line and "not modelled" in line


@pytest.mark.parametrize("key", [k for k in OPTIONS if k not in CRITICAL_STEP.covers])
def test_critical_step_refuses_what_the_search_drops(capsys, key):
    line = _refused_line(capsys, ["critical-step", *OPTIONS[key]])
    assert f"--{key}" in line and "critical-step" in line


@pytest.mark.parametrize("name", ["controller torque", "controller brake", "controller tcs"])
def test_critical_step_refuses_laws_that_do_not_track(capsys, name):
    line = _refused_line(capsys, ["critical-step", *MODELS[name]])
    assert name.replace("controller ", "--controller ") in line and "no step to converge to" in line


# What reaches each run: checked on the case and options simulate receives.
SEEN = {
    "engine": lambda case, engine, opts: engine == "mujoco",
    "contact": lambda case, engine, opts: opts.get("contact") == "native",
    "physics-dt": lambda case, engine, opts: opts.get("physics_dt") == 0.002,
    "dt": lambda case, engine, opts: case.output_dt == 0.02,
    "u-max": lambda case, engine, opts: case.controller.u_max == 10.0,
    "observer": lambda case, engine, opts: case.observer is not None,
    "control-dt": lambda case, engine, opts: case.control_dt == 0.01,
    "road": lambda case, engine, opts: case.road.kind == "patch" and case.road.scale == 0.5,
    "grade": lambda case, engine, opts: case.road.grade == 30.0,
    "rolling": lambda case, engine, opts: case.road.rolling == 0.01,
    "drag": lambda case, engine, opts: case.road.drag == 0.01,
    "v0": lambda case, engine, opts: case.v0 == 5.0,
    "sensors": lambda case, engine, opts: case.sensors.noise_v == 0.01,
    "actuator": lambda case, engine, opts: case.actuator.lag == 0.02,
    "estimator": lambda case, engine, opts: case.estimator is not None,
    "output-dt": lambda case, engine, opts: case.output_dt == 0.02,
}


@pytest.mark.parametrize("key", sorted(CRITICAL_STEP.covers))
def test_critical_step_runs_carry_every_option_it_covers(capsys, monkeypatch, key):
    """The search simulates each option it accepts: every run it makes has it (the runs are
    recorded and judged 'diverged', so the search halves 10 times and answers 0)."""
    import mjtraction.analysis.describing
    import mjtraction.engines

    runs = []
    monkeypatch.setattr(
        mjtraction.engines, "simulate", lambda c, e="analytic", **o: runs.append((c, e, o))
    )
    monkeypatch.setattr(mjtraction.analysis.describing, "outcome", lambda traj: "diverged")
    code = main(["critical-step", *OPTIONS[key]])
    out = capsys.readouterr().out
    assert code == 0 and out.splitlines()[-1] == "0"
    assert len(runs) == 11  # start, then start/2 ... start/2**10
    if key == "duration":
        assert all(c.duration == 45.0 for c, _, _ in runs)
    else:
        assert all(SEEN[key](*r) for r in runs)
    assert [c.x_r for c, _, _ in runs] == [2.0**-k for k in range(11)]


def test_proved_map_and_atlas_take_no_case_option(capsys):
    """Both run fixed cases (law 18 of the paper): every case option is an argparse error
    (exit 2 naming it) before any work."""
    own = {"proved-map": {"--friction", "--engine"}, "atlas": {"--dt"}}  # their own options
    for given in {**OPTIONS, **MODELS}.values():
        argv = [a for a in given if a not in ("--engine", "mujoco")] or given
        for cmd in (["proved-map", "--out", "m.png"], ["atlas", "--out", "d"]):
            if argv[0] in own[cmd[0]]:
                continue
            try:
                code = main([*cmd, *argv])
            except SystemExit as exc:  # argparse: "unrecognized arguments: --grade 30"
                code = exc.code
            err = capsys.readouterr().err
            assert code == 2, (cmd, argv)
            # argparse takes --step for proved-map's own --steps (an abbreviation): refused
            # as a bad --steps axis, before any work all the same
            assert argv[0] in err, err


@pytest.mark.parametrize("friction", ["lugre", "adhesion"])
def test_proved_map_refuses_friction_outside_its_choices(capsys, friction):
    with pytest.raises(SystemExit) as exc:
        main(["proved-map", "--out", "m.png", "--friction", friction])
    assert exc.value.code == 2 and "--friction" in capsys.readouterr().err


# --------------------------------------------------------------------------- the API
CASES: dict[str, dict] = {
    "u-max": dict(u_max=10.0),
    "observer": dict(observer="coulomb"),
    "control-dt": dict(control_dt=0.01),
    "road": dict(road="patch:start=0.5,length=1,scale=0.5"),
    "grade": dict(grade=30.0),
    "rolling": dict(rolling=0.01),
    "drag": dict(drag=0.01),
    "v0": dict(v0=5.0),
    "sensors": dict(sensors="noise_v=0.01,seed=1"),
    "actuator": dict(actuator="lag=0.02"),
    "estimator": dict(estimator="friction"),
}
FIELDS = {
    "u-max": "controller.u_max",
    "observer": "Case.observer",
    "control-dt": "Case.control_dt",
    "road": "Case.road",
    "grade": "Case.road.grade",
    "rolling": "Case.road.rolling",
    "drag": "Case.road.drag",
    "v0": "Case.v0",
    "sensors": "Case.sensors",
    "actuator": "Case.actuator",
    "estimator": "Case.estimator",
}


def test_the_api_cases_cover_every_case_feature():
    from mjtraction.analysis.scope import case_features

    for key, spec in CASES.items():
        assert case_features(Case.from_specs(**spec)) == [key]
    assert case_features(Case()) == []


@pytest.mark.parametrize("key", [k for k in CASES if k not in PROVE.covers])
def test_prove_case_refuses_before_any_solve(monkeypatch, key):
    import mjtraction.analysis.regions as regions

    monkeypatch.setattr(regions, "solve_lmi", lambda *a, **k: pytest.fail("solved"))
    case = Case.from_specs(**CASES[key])
    with pytest.raises(ValueError, match=f"^prove: --{key} \\({FIELDS[key]}"):
        regions.prove_case(case)
    with pytest.raises(ValueError, match=f"--{key}"):
        from mjtraction.studies.provedmap import proved_steps

        proved_steps(case, "controller.G2", [1.0, 2.0])


@pytest.mark.parametrize("key", list(CASES))
def test_predicted_step_refuses_what_the_describing_function_does_not_model(key):
    from mjtraction.studies.provedmap import predicted_step, predicted_steps

    case = Case.from_specs(**CASES[key])
    with pytest.raises(ValueError, match=f"^describing function: --{key} \\({FIELDS[key]}"):
        predicted_step(case)
    with pytest.raises(ValueError, match=f"--{key}"):
        predicted_steps(case, "controller.G2", [1.0, 2.0])


@pytest.mark.parametrize("friction", ["hysteresis", "lugre", "friedland", "adhesion"])
def test_predicted_step_refuses_friction_without_a_real_describing_function(friction):
    from mjtraction.studies.provedmap import predicted_step

    with pytest.raises(ValueError, match=f"--friction {friction}"):
        predicted_step(Case.from_specs(friction=friction))


def test_predicted_step_still_answers_the_paper_case():
    from mjtraction.studies.provedmap import predicted_step

    # the module doc's figure: 2.21 m at the paper's case (Coulomb, G1 = 1, G2 = 1.414)
    assert predicted_step(Case()) == pytest.approx(2.21, abs=0.005)


def test_critical_step_api_refuses_open_loop_before_any_run(monkeypatch):
    import mjtraction.engines
    from mjtraction.analysis.describing import critical_step

    monkeypatch.setattr(mjtraction.engines, "simulate", lambda *a, **k: pytest.fail("ran"))
    with pytest.raises(ValueError, match="--controller torque"):
        critical_step(Case.from_specs(controller="torque:u=1"))


def test_atlas_refuses_a_solref_mujoco_would_raise():
    from mjtraction.studies.atlas import AtlasSettings

    with pytest.raises(ValueError, match="solref values must be >= 2 ms"):
        AtlasSettings(solref=(1e-300,))
    with pytest.raises(ValueError, match="solref"):
        AtlasSettings.quick(solref=(0.0019,))
    assert AtlasSettings.quick(solref=(0.002,)).solref == (0.002,)  # applied as given


def test_atlas_cli_refuses_a_clamped_solref(capsys, tmp_path):
    line = _refused_line(capsys, ["atlas", "--out", str(tmp_path / "a"), "--solref", "1e-300"])
    assert "solref" in line and not (tmp_path / "a").exists()


# --------------------------------------------------------------------------- what prove covers
@pytest.fixture(scope="module")
def paper_cert():
    from mjtraction.analysis.regions import default_slip_ranges, prove_case
    from mjtraction.studies.provedmap import FAST_SEARCH

    case = Case()
    ranges = default_slip_ranges(case.plant, case.friction, case.controller, **FAST_SEARCH)
    return prove_case(case, slip_ranges=ranges)


@pytest.mark.slow
def test_prove_covers_v0_and_simulate_agrees(paper_cert):
    """A start at speed v0 is proved where W(-x_r, v0, 0) <= rho. At step 1 m: v0 = 1 m/s is
    proved and converges in simulate; v0 = 5 m/s (the issue's "diverged") is not proved."""
    from mjtraction import simulate
    from mjtraction.analysis.describing import outcome

    cert = paper_cert
    assert bool(cert.proves_start(1.0, 0.0)) == bool(cert.proves(1.0))
    assert cert.proves_start(1.0, 1.0) and not cert.proves_start(1.0, 5.0)
    # the level set is an ellipse in (e, v): a large enough v0 leaves it either way
    assert not cert.proves_start(1.0, -5.0)
    # W(xi0) = xi0' P xi0, xi0 = (-1, v, 0): the largest proved speed solves
    # P00 - 2 P01 v + P11 v^2 = rho (P indexed from 0)
    P, rho = cert.P, cert.level
    v_hi = (P[0, 1] + math.sqrt(P[0, 1] ** 2 - P[1, 1] * (P[0, 0] - rho))) / P[1, 1]
    assert cert.proves_start(1.0, v_hi * (1 - 1e-9)) and not cert.proves_start(1.0, v_hi * 1.001)
    traj = simulate(Case(x_r=1.0, v0=float(v_hi * (1 - 1e-6)), duration=60.0))
    assert outcome(traj) == "converged"
    assert abs(traj.x[-1] - 1.0) < 1e-6  # the certificate's limit is x_r itself


def test_prove_cli_verdict_uses_v0(capsys):
    assert main(["prove", "--step", "1", "--v0", "5"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == (
        "--step 1 from --v0 5 m/s is outside the proved region"
    )


@pytest.mark.slow
def test_prove_covers_u_max():
    """The drive limit is a sector of its own: the certificate's drive range is finite and
    at least u_max, and a step it proves converges in simulate."""
    from mjtraction import simulate
    from mjtraction.analysis.describing import outcome
    from mjtraction.analysis.regions import default_slip_ranges, prove_case
    from mjtraction.studies.provedmap import FAST_SEARCH

    case = Case.from_specs(controller="slip", u_max=10.0, x_r=1.0, duration=60.0)
    ranges = default_slip_ranges(case.plant, case.friction, case.controller, **FAST_SEARCH)
    cert = prove_case(case, slip_ranges=ranges)
    assert cert is not None and 10.0 <= cert.u_range < math.inf
    x_r = float(0.99 * cert.x_r_max)
    traj = simulate(case.replace(x_r=x_r))
    assert outcome(traj) == "converged" and np.isfinite(traj.x).all()


# --------------------------------------------------------------------------- empty selections
@pytest.mark.parametrize("flag", ["--scenarios", "--controllers"])
@pytest.mark.parametrize("value", ["", " , "])
def test_bench_control_refuses_an_empty_selection(capsys, monkeypatch, tmp_path, flag, value):
    """An empty list used to run the whole benchmark (issue 26)."""
    import mjtraction.studies.benchmark

    monkeypatch.setattr(mjtraction.studies.benchmark, "bench", lambda *a, **k: pytest.fail("ran"))
    out = tmp_path / "b.csv"
    line = _refused_line(capsys, ["bench-control", "--out", str(out), flag, value])
    assert f"{flag} names no" in line and "leave it out for all" in line
    assert not out.exists()


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(controllers={}), "controllers"),
        (dict(names=[]), "names"),
        (dict(names=["brake-dry"], engines=()), "engines"),
    ],
)
def test_bench_refuses_empty_lists_before_any_pool(monkeypatch, kwargs, name):
    import mjtraction.studies.pools
    from mjtraction.studies.benchmark import bench

    monkeypatch.setattr(mjtraction.studies.pools, "new_pool", lambda *a, **k: pytest.fail("pool"))
    with pytest.raises(ValueError, match=f"^{name} is empty"):
        bench(progress=False, **kwargs)


@pytest.mark.slow
def test_proved_map_gives_hysteresis_no_predicted_step_and_says_why():
    """The describing-function step used the real part of hysteresis's complex N: now nan,
    with the reason; the proved step (circle criterion) is still there."""
    import xarray as xr

    from mjtraction.studies.provedmap import proved_map

    ds = xr.Dataset(
        {"outcome": (("controller.G2", "x_r"), [["converged", "diverged"]])},
        coords={"controller.G2": [1.414], "x_r": [0.5, 4.0]},
    )
    m = proved_map(None, None, friction="hysteresis", criterion="circle", outcomes=ds)
    assert np.isnan(m.predicted.values).all()
    assert "--friction hysteresis" in m.predicted.attrs["not_modelled"]
    # docs/stability.md: 0.795 m at G2 = 1.414 (the 25-point scan; this is the 7-point one)
    assert m.proved["x_r_max"].values[0] == pytest.approx(0.795, abs=0.0005)
