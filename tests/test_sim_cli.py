"""Case/Trajectory API, output files and the command line contract."""

import numpy as np
import pytest

from mjtraction import Case, SimulationError, Trajectory, simulate
from mjtraction.cli import main
from mjtraction.params import PlantParams
from mjtraction.specstrings import SpecError, make_friction, make_observer


@pytest.fixture(scope="module")
def traj():
    return simulate(
        Case.from_specs(
            friction="soft-coulomb",
            controller="slip",
            u_max=5.0,
            observer="soft-coulomb:scale=0.8",
            x_r=2.0,
            duration=5.0,
        )
    )


def test_trajectory_is_frozen(traj):
    with pytest.raises(ValueError, match="read-only"):
        traj.x[0] = 1.0
    with pytest.raises(AttributeError):
        traj.engine = "mujoco"


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_save_round_trip(traj, tmp_path, suffix):
    path = traj.save(tmp_path / f"run{suffix}")
    cols = Trajectory.load_columns(path)
    assert list(cols) == ["t", "x", "v", "v_s", "u", "f", "v_s_hat"]
    for k, a in traj.columns().items():
        np.testing.assert_array_equal(cols[k], a)  # %.17g round-trips doubles exactly
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"run{suffix}"]  # no temp files


def test_save_refuses_nan_and_leaves_no_file(traj, tmp_path):
    bad = Trajectory(
        t=traj.t,
        x=np.full_like(traj.x, np.nan),
        v=traj.v,
        v_s=traj.v_s,
        u=traj.u,
        f=traj.f,
        v_s_hat=None,
        case=traj.case,
    )
    with pytest.raises(SimulationError, match="non-finite"):
        bad.save(tmp_path / "bad.csv")
    assert list(tmp_path.iterdir()) == []


def test_spec_levels_and_errors():
    m = make_friction("soft-coulomb:scale=0.5,sharpness=20", g_mu_max=2.0)
    assert (m.level, m.sharpness) == (1.0, 20.0)
    obs = make_observer("coulomb:scale=0.8,K2=3", PlantParams(c=1.5, g_mu_max=2.0))
    assert (obs.friction.level, obs.K2, obs.c) == (pytest.approx(1.6), 3.0, 1.5)
    for spec, msg in [
        ("nope", "allowed: adhesion"),
        ("lugre:sigma9=1", "allowed: scale"),
        ("coulomb:scale=-1", "scale"),
        ("coulomb:eps", "key=value"),
    ]:
        with pytest.raises(SpecError, match=msg):
            make_friction(spec)
    with pytest.raises(SpecError, match="static"):
        make_observer("lugre", PlantParams())


def test_case_validation():
    with pytest.raises(ValueError, match="duration"):
        Case(duration=-1.0)
    with pytest.raises(ValueError, match="x_r"):
        Case(x_r=float("nan"))
    with pytest.raises(ValueError, match="dt"):
        Case(output_dt=2.0, duration=1.0)


def test_cli_simulate_writes_the_contract_columns(tmp_path, capsys):
    out = tmp_path / "o.csv"
    rc = main(
        [
            "simulate",
            "--friction",
            "soft-coulomb",
            "--controller",
            "slip",
            "--observer",
            "soft-coulomb:scale=0.8,K2=2",
            "--u-max",
            "5",
            "--step",
            "2",
            "--duration",
            "4",
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "o.png"),
        ]
    )
    assert rc == 0
    assert out.read_text().splitlines()[0] == "t,x,v,v_s,u,f,v_s_hat"
    # The plot is the trajectory the file holds: the same figure drawn from the API's run
    # has identical pixels (Agg is deterministic), and a different step does not.
    import matplotlib.image as mpimg

    from mjtraction.files.atomic import save_figure
    from mjtraction.render.plots import plot_trajectory

    got = mpimg.imread(tmp_path / "o.png")
    # The file holds what the Python API computes for the same case.
    ref = simulate(
        Case.from_specs(
            friction="soft-coulomb",
            controller="slip",
            u_max=5.0,
            observer="soft-coulomb:scale=0.8,K2=2",
            x_r=2.0,
            duration=4.0,
        )
    )
    np.testing.assert_allclose(Trajectory.load_columns(out)["x"], ref.x, rtol=0, atol=0)
    for step, same in ((2.0, True), (2.5, False)):
        other = ref if same else simulate(ref.case.replace(x_r=step))
        fig = plot_trajectory(other, title="analytic: step 2")
        want = mpimg.imread(save_figure(fig, tmp_path / f"ref{step}.png"))
        assert got.shape == want.shape and np.array_equal(got, want) == same
    assert "wrote" in capsys.readouterr().out


def test_cli_npz_without_observer_has_no_estimate(tmp_path):
    out = tmp_path / "o.npz"
    assert main(["simulate", "--duration", "2", "--out", str(out)]) == 0
    assert sorted(Trajectory.load_columns(out)) == ["f", "t", "u", "v", "v_s", "x"]


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--friction", "ice"], "unknown friction 'ice'"),
        (["--friction", "soft-coulomb:sharp=2"], "sharp"),
        (["--controller", "pid"], "unknown controller 'pid'"),
        (["--controller", "pd:G3=1"], "G3"),
        (["--c", "0.5"], "c = 1 + m r²/J must be in [1, 1e+06]"),
        (["--g-mu-max", "-1"], "g_mu_max"),
        (["--u-max", "0"], "u_max"),
        (["--dt", "0"], "dt"),
        (["--engine", "mujoco", "--contact", "native", "--friction", "lugre"], "--contact native"),
        (["--contact", "native"], "--contact applies only"),
        (["--observer", "lugre"], "static"),
    ],
)
def test_cli_bad_input_exits_2_naming_it(argv, msg, tmp_path, capsys):
    rc = main(["simulate", *argv, "--out", str(tmp_path / "o.csv")])
    assert rc == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()


def test_cli_bad_output_suffix(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path / "o.txt")]) == 2
    assert ".csv, .npz, .nc, .parquet" in capsys.readouterr().err  # the allowed formats


def test_cli_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["simulate", "--step", "big", "--out", "x.csv"])
    assert e.value.code == 2


@pytest.mark.slow
def test_cli_critical_step_prints_the_exact_boundary_last(capsys):
    from reference_coulomb import XC_SOFT

    rc = main(["critical-step", "--friction", "soft-coulomb", "--rtol", "1e-4"])
    assert rc == 0
    value = float(capsys.readouterr().out.strip().splitlines()[-1])
    # Against the tight long-run reference (tests/reference_coulomb.py): at most the
    # bisection width 1e-4 below, plus LSODA's 2e-5 at rtol 1e-8 either way; printed to 6
    # digits (1.5e-6). The paper's 3.1 would fail by 5 %.
    assert XC_SOFT * (1 - 1.2e-4) <= value <= XC_SOFT * (1 + 2e-5)


def test_outputs_get_ordinary_permissions(traj, tmp_path):
    import os

    umask = os.umask(0)
    os.umask(umask)
    path = traj.save(tmp_path / "perm.csv")
    # mkstemp creates 0600 files; a saved result must be readable like any new file.
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_overlaid_plot_draws_the_command_once(traj):
    from mjtraction.render.plots import plot_trajectory

    fig = plot_trajectory(traj, label="a")
    plot_trajectory(traj, fig.axes, label="b", style="--")
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert labels.count("command x_r") == 1 and {"a", "b"} <= set(labels)


def test_default_friction_follows_the_plants_level():
    # Case(plant=...) alone must not keep a friction level of 1 when g·μmax is 2.
    case = Case(plant=PlantParams(g_mu_max=2.0))
    assert type(case.friction).__name__ == "Coulomb" and case.friction.level == 2.0
    assert Case().friction.level == 1.0


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".nc", ".parquet"])
def test_every_output_format_reads_back_the_same_columns(suffix, tmp_path):
    # One trajectory, four formats: each reads back the same columns to the last bit
    # (CSV is written with 17 significant digits, the others are binary).
    traj = simulate(
        Case.from_specs(controller="slip", observer="soft-coulomb:scale=0.8", duration=2.0)
    )
    path = traj.save(tmp_path / f"run{suffix}")
    back = Trajectory.load_columns(path)
    assert list(back) == list(traj.columns())
    for k, a in traj.columns().items():
        np.testing.assert_array_equal(back[k], a, err_msg=k)


def test_xarray_and_pandas_carry_the_units():
    traj = simulate(Case.from_specs(duration=1.0))
    ds = traj.to_xarray()
    assert ds["x"].attrs["units"] == "m" and ds["t"].attrs["units"] == "s"
    assert ds["f"].attrs["units"] == "m/s^2" and "v_s_hat" not in ds
    np.testing.assert_array_equal(ds["v_s"].values, traj.v_s)
    df = traj.to_pandas()
    assert list(df.columns) == ["t", "x", "v", "v_s", "u", "f"]
    assert df.attrs["units"]["v_s"] == "m/s"
    np.testing.assert_array_equal(df["u"].to_numpy(), traj.u)
