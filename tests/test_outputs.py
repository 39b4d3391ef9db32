"""Outputs that carry their case: a run saved as .csv, .nc or .parquet loads back with the
case, engine and options it ran with (mjtraction.load); sweep results keep their base case
and units through every format; one version number, printed by `mjtraction --version`."""

from __future__ import annotations

import ast
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import mjtraction
from mjtraction import Case, Trajectory, load, simulate
from mjtraction.files.caseio import case_from_dict, case_from_json, case_to_dict, read_metadata

ROOT = Path(__file__).resolve().parent.parent
pytest.importorskip("pyarrow")


def _full_case() -> Case:
    """A case with every part away from its default: friction, controller and gains,
    observer, road, sensors, actuator, estimator."""
    return Case.from_specs(
        c=1.5,
        g_mu_max=2.0,
        friction="lugre:scale=0.9,stiction=1.3",
        controller="slip:G1=1.2,G2=3.5,G3=0.4",
        observer="soft-coulomb:scale=0.8,K1=2,K2=1",
        u_max=10.0,
        x_r=2.5,
        duration=0.5,
        output_dt=0.01,
        control_dt=0.01,
        road="patch:start=0.1,length=3,scale=0.3",
        grade=2.0,
        rolling=0.01,
        drag=0.001,
        v0=0.2,
        sensors="noise_v=0.01,delay=0.02,seed=3",
        actuator="lag=0.02,rate=500",
        estimator="friction:window=0.2",
    )


@pytest.fixture(scope="module")
def run() -> Trajectory:
    return simulate(_full_case(), "analytic", rtol=1e-7, atol=1e-9)


def test_every_part_of_the_case_differs_from_the_default():
    """The round trip below proves something only if each part is not a default one."""
    case, default = _full_case(), Case()
    for name in ("plant", "friction", "controller", "road", "sensors", "actuator", "x_r"):
        assert getattr(case, name) != getattr(default, name), name
    assert case.observer is not None and case.estimator is not None


@pytest.mark.parametrize("suffix", [".csv", ".nc", ".parquet"])
def test_a_saved_run_loads_back_with_its_case(tmp_path, run, suffix):
    path = run.save(tmp_path / f"run{suffix}")
    back = load(path)
    assert back.case == run.case  # every model, every field (dataclass equality)
    assert back.engine == "analytic"
    assert dict(back.options) == {"rtol": 1e-7, "atol": 1e-9}
    assert back.columns().keys() == run.columns().keys()
    for k, a in run.columns().items():  # %.17g text and binary both keep every bit
        assert np.array_equal(getattr(back, k), a), k
    meta = read_metadata(path)
    assert json.loads(meta["units"])["u"] == "m/s^2"
    versions = json.loads(meta["versions"])
    assert versions["mjtraction"] == mjtraction.__version__
    assert versions["mujoco"] and versions["numpy"]


def test_the_csv_stays_readable_by_numpy_and_pandas(tmp_path, run):
    """The case goes in '# key: value' lines after the rows: numpy's reader skips them
    as they are; pandas with comment='#'."""
    import pandas as pd

    path = run.save(tmp_path / "run.csv")
    arr = np.genfromtxt(path, delimiter=",", names=True)
    assert np.array_equal(arr["x"], run.x)
    assert np.array_equal(pd.read_csv(path, comment="#")["v_s"].to_numpy(), run.v_s)


def test_pandas_and_xarray_see_the_case_too(tmp_path, run):
    import pandas as pd
    import xarray as xr

    df = pd.read_parquet(run.save(tmp_path / "run.parquet"))
    assert case_from_json(df.attrs["mjtraction_case"]) == run.case
    assert df.attrs["units"]["x"] == "m"
    with xr.open_dataset(run.save(tmp_path / "run.nc"), engine="scipy") as ds:
        assert case_from_json(ds.attrs["mjtraction_case"]) == run.case
        assert ds["v"].attrs["units"] == "m/s"


def test_every_friction_and_controller_round_trips():
    from mjtraction.friction import FRICTION_MODELS
    from mjtraction.specstrings import CONTROLLERS

    for name in FRICTION_MODELS:
        case = Case.from_specs(friction=name, x_r=2.0)
        assert case_from_dict(case_to_dict(case)) == case, name
    for name in CONTROLLERS:
        case = Case.from_specs(controller=name, x_r=2.0, control_dt=0.01)
        assert case_from_dict(case_to_dict(case)) == case, name


def test_load_refuses_files_without_a_case_and_foreign_classes(tmp_path, run):
    path = run.save(tmp_path / "run.npz")  # NPZ holds the columns alone
    with pytest.raises(ValueError, match="no case in the file"):
        load(path)
    doc = case_to_dict(run.case)
    doc["case"]["fields"]["friction"]["__class__"] = "os:system"
    with pytest.raises(ValueError, match="not one of mjtraction's own"):
        case_from_dict(doc)
    with pytest.raises(ValueError, match="not a case written by mjtraction"):
        case_from_dict({"format": "something/9"})
    with pytest.raises(ValueError, match="not valid JSON"):
        case_from_json("{broken")


@pytest.mark.parametrize("suffix", [".nc", ".parquet", ".csv"])
def test_sweep_results_keep_their_base_case_and_units(tmp_path, suffix):
    from mjtraction.studies.sweep.grid import Grid
    from mjtraction.studies.sweep.results import METRICS, load_results, make_dataset, save_results

    base = _full_case()
    grid = Grid.of({"x_r": [1.0, 2.0], "controller.G2": [3.0, 4.0, 5.0]})
    parts = [{"outcome": np.array(["converged"] * 6), **{k: np.arange(6.0) for k in METRICS}}]
    ds = make_dataset(
        base,
        grid,
        "mujoco",
        parts,
        window=0.2,
        tol=0.01,
        options={"physics_dt": 1e-3},
        resumed=0,
        retried=0,
    )
    back = load_results(save_results(ds, tmp_path / f"sweep{suffix}"))
    assert case_from_json(back.attrs["base_case"]) == base
    assert back.attrs["engine"] == "mujoco"
    assert json.loads(back.attrs["engine_options"]) == {"physics_dt": 1e-3}
    assert json.loads(back.attrs["versions"])["mjtraction"] == mjtraction.__version__
    for k, unit in METRICS.items():
        assert back[k].attrs["units"] == unit, k
    assert np.array_equal(back["settling_time"].values, ds["settling_time"].values)


def test_version_is_read_from_pyproject_alone():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert mjtraction.__version__ == project["version"] == "0.2.0"
    # no second copy: no module assigns a version string literal
    for path in (ROOT / "mjtraction").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
                names = [t.id for t in node.targets if isinstance(t, ast.Name)]
                assert "__version__" not in names, path


def test_cli_version_prints_it_and_exits_0(capsys):
    from mjtraction.cli import main

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"mjtraction {mjtraction.__version__}"


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--out", "x.csv"],
        ["critical-step"],
        ["sweep", "--grid", "x_r=1:2:2", "--out", "x.nc"],
        ["reproduce"],
        ["video", "--out", "x.mp4"],
        ["scenario", "run", "ice-patch"],
        ["bench-control", "--out", "x.csv"],
        ["prove"],
        ["proved-map", "--out", "x.png"],
        ["atlas", "--out", "x"],
    ],
)
def test_every_long_command_accepts_no_progress(argv):
    from mjtraction.cli import build_parser

    args = build_parser().parse_args([*argv, "--no-progress"])
    assert args.no_progress is True


def test_critical_step_passes_no_progress_on(monkeypatch, capsys):
    import mjtraction.analysis.describing as analysis
    from mjtraction.cli import main

    seen = {}

    def fake(case, engine, **kw):
        seen.update(kw)
        return 1.5

    monkeypatch.setattr(analysis, "critical_step", fake)
    assert main(["critical-step", "--no-progress"]) == 0
    assert seen["progress"] is False
    assert capsys.readouterr().out.strip().endswith("1.5")


def test_report_errata_come_from_docs_errata_md():
    """The report lists docs/errata.md's entries (ten: E1-E10, counted here by their own
    headings), with no literal TeX left in the template for markdown-it to show raw."""
    from mjtraction.paper.errata import count_word, errata

    text = (ROOT / "docs" / "errata.md").read_text(encoding="utf-8")
    headings = [line for line in text.splitlines() if line.startswith("## E")]
    assert [label for label, _ in errata()] == [f"E{i}" for i in range(1, len(headings) + 1)]
    assert len(headings) == 10 and count_word(10) == "Ten" and count_word(25) == "25"
    assert errata("## E1 — one\n## Smaller slips\n## E2 - two\n") == [("E1", "one"), ("E2", "two")]
    template = (ROOT / "mjtraction" / "paper" / "templates" / "report.md.j2").read_text()
    assert "^{" not in template and "Six of" not in template


def test_trajectory_panels_do_not_autoscale_into_round_off(run):
    """A slip flat to round-off (1e-16 m/s) is drawn on at least MIN_SPAN; a real signal
    overlaid afterwards still rescales its panel."""
    import dataclasses

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjtraction.render.plots import MIN_SPAN, plot_trajectory

    flat = dataclasses.replace(run, v_s=1e-16 * np.sin(np.arange(len(run.t))), v_s_hat=None)
    fig = plot_trajectory(flat)
    lo, hi = fig.axes[2].get_ylim()
    assert hi - lo >= MIN_SPAN["v_s"] * (1 - 1e-12)
    big = dataclasses.replace(flat, v_s=0.3 * np.sin(run.t * 20))
    plot_trajectory(big, fig.axes[:5])
    fig.canvas.draw()
    lo, hi = fig.axes[2].get_ylim()
    assert hi - lo > 0.5  # the 0.3 m/s signal's own scale (matplotlib's 5 % margins)
    plt.close(fig)


def test_a_case_json_cannot_hold_is_saved_by_its_repr(tmp_path, run):
    """A model of one's own with a function in it still saves (its repr); load says the
    file holds no case, the columns read back."""
    import dataclasses

    from mjtraction.control.laws import PDController

    @dataclasses.dataclass(frozen=True)
    class Shaped(PDController):
        shape: object = abs

    odd = dataclasses.replace(run, case=run.case.replace(controller=Shaped()))
    path = odd.save(tmp_path / "odd.csv")
    assert "Shaped" in read_metadata(path)["case_repr"]
    with pytest.raises(ValueError, match="no case in the file"):
        load(path)
    assert np.array_equal(Trajectory.load_columns(path)["x"], run.x)
