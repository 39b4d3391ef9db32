"""`mjtraction sweep`: the command writes the same table as the Python API; bad input exits 2."""

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.cli import main
from mjtraction.sweep import Grid, SerialExecutor, load_results, sweep


def test_sweep_command_matches_api(tmp_path, capsys):
    out, png = tmp_path / "map.parquet", tmp_path / "map.png"
    pytest.importorskip("pyarrow")
    rc = main(
        [
            "sweep",
            "--grid",
            "controller.G2=1,3",
            "--grid",
            "x_r=1:8:3",
            "--duration",
            "30",
            "--workers",
            "1",
            "--out",
            str(out),
            "--plot",
            str(png),
            "--no-progress",
        ]
    )
    assert rc == 0 and png.stat().st_size > 0
    assert "of 6 cases" in capsys.readouterr().out
    base = Case.from_specs(friction="coulomb", controller="pd", duration=30.0)
    want = sweep(
        base,
        Grid.parse(["controller.G2=1,3", "x_r=1:8:3"]),
        executor=SerialExecutor(),
        progress=False,
    )
    got = load_results(out)
    np.testing.assert_array_equal(got["outcome"].values, want["outcome"].values)
    np.testing.assert_array_equal(got["peak_u"].values, want["peak_u"].values)


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--grid", "controller.G9=1,2"], "controller.G9"),
        (["--grid", "x_r=1:2"], "x_r"),
        (["--grid", "plant.c=0.5,2"], "plant.c"),
        (["--grid", "x_r=1,2", "--chunk-size", "0"], "--chunk-size"),
        (["--grid", "x_r=1,2", "--retries", "-1"], "--retries"),
        (["--grid", "observer.K2=1,2"], "observer.K2"),
    ],
)
def test_bad_input_exits_2_naming_the_parameter(tmp_path, capsys, extra, needle):
    rc = main(["sweep", "--out", str(tmp_path / "m.nc"), "--no-progress", *extra])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err
    assert not (tmp_path / "m.nc").exists()


def test_bad_output_suffix_exits_2(tmp_path, capsys):
    assert main(["sweep", "--grid", "x_r=1,2", "--out", str(tmp_path / "m.xlsx")]) == 2
    assert "--out" in capsys.readouterr().err
