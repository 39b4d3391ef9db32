"""`mjtraction sweep`: the command writes the same table as the Python API; bad input exits 2."""

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.cli import main
from mjtraction.studies.sweep import Grid, SerialExecutor, load_results, sweep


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


# --------------------------------------------------------------------------- checked before work
@pytest.fixture
def no_sweep(monkeypatch):
    """Replace the sweep by a recorder: the checks below must refuse before it runs."""
    import mjtraction.studies.sweep

    calls = []
    monkeypatch.setattr(mjtraction.studies.sweep, "sweep", lambda *a, **k: calls.append(a))
    return calls


def _long_name(tmp_path, suffix):
    # One byte over NAME_MAX. (This was a legal NAME_MAX-byte name, refused because the
    # atomic write's temp name added ~10 bytes; temp names are now shortened to fit, so
    # such a name is written: tests/test_atomic.py. The refusal is for a name too long.)
    import os

    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    return tmp_path / ("m" * (limit + 1 - len(suffix)) + suffix)


@pytest.mark.parametrize(
    "paths, needle",
    [
        (lambda p: ["--out", str(p / "m.nc"), "--plot", str(p / "m.png")], "--plot needs"),
        (
            lambda p: [
                "--grid",
                "controller.G2=1,2",
                "--out",
                str(p / "m.nc"),
                "--plot",
                str(p / "f" / "m.png"),
            ],
            "not a folder",
        ),
        (
            lambda p: [
                "--grid",
                "controller.G2=1,2",
                "--out",
                str(p / "m.nc"),
                "--plot",
                str(_long_name(p, ".png")),
            ],
            "--plot",
        ),
        (lambda p: ["--out", str(p / "no" / "m.nc")], "does not exist"),
        (lambda p: ["--out", str(p / "d.nc")], "is a folder"),
        (lambda p: ["--out", str(_long_name(p, ".nc"))], "bytes long"),
    ],
)
def test_outputs_checked_before_work(tmp_path, capsys, no_sweep, paths, needle):
    (tmp_path / "d.nc").mkdir()
    (tmp_path / "f").write_text("a file")
    rc = main(["sweep", "--grid", "x_r=1,2,3", "--no-progress", *paths(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and "Traceback" not in err
    assert no_sweep == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.nc", "f"]  # nothing written


@pytest.mark.parametrize(
    "grid",
    [["x_r=1:2:1000000000"], ["x_r=1:2:2000", "controller.G2=1:2:1000"]],
)
def test_too_large_grid_is_refused(tmp_path, capsys, no_sweep, grid):
    args = [a for g in grid for a in ("--grid", g)]
    rc = main(["sweep", *args, "--out", str(tmp_path / "m.nc"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "1,000,000 allowed" in err and no_sweep == []


@pytest.mark.slow
def test_unreachable_scheduler_exits_2_naming_it(tmp_path, capsys):
    pytest.importorskip("distributed")
    rc = main(
        [
            "sweep",
            "--grid",
            "x_r=1,2",
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--connect-timeout",
            "2",
            "--out",
            str(tmp_path / "m.nc"),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "tcp://127.0.0.1:1" in err and "within 2 s" in err
    assert not (tmp_path / "m.nc").exists()


def test_unreachable_scheduler_makes_no_store(tmp_path, capsys):
    """Refused input leaves nothing behind: the scheduler is reached before the store is
    made (found by tests/test_fuzz_commands.py: a manifest.json was left after exit 2)."""
    pytest.importorskip("distributed")
    store = tmp_path / "store"
    argv = ["sweep", "--grid", "x_r=1,2", "--scheduler", "tcp://127.0.0.1:1"]
    argv += ["--connect-timeout", "0.2", "--store", str(store), "--no-progress"]
    rc = main([*argv, "--out", str(tmp_path / "m.csv")])
    assert rc == 2 and "tcp://127.0.0.1:1" in capsys.readouterr().err
    assert not store.exists() and not (tmp_path / "m.csv").exists()


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--c", "1e300", "--grid", "x_r=1,2"], "c = 1 + m r²/J must be in [1, 1e+06]"),
        (["--grid", "plant.c=1.5,2e4"], "plant.c=20000"),
    ],
)
def test_values_the_engine_refuses_exit_2_before_work(tmp_path, capsys, extra, needle):
    store = tmp_path / "store"
    rc = main(
        [
            "sweep",
            "--engine",
            "mujoco",
            *extra,
            "--duration",
            "1",
            "--store",
            str(store),
            "--out",
            str(tmp_path / "m.nc"),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and "failed" not in err, err
    assert not store.exists()  # refused before the store (and any chunk) was made


def test_outputs_written_as_a_unit(tmp_path, capsys, monkeypatch):
    # The figure's write fails (a full disk): the table must not be left behind either,
    # and an earlier table of the same name stays as it was.
    from matplotlib.figure import Figure

    out, png = tmp_path / "m.csv", tmp_path / "m.png"
    out.write_text("old")

    def full_disk(self, *a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", full_disk)
    rc = main(
        [
            "sweep",
            "--grid",
            "controller.G2=1,3",
            "--grid",
            "x_r=1,8",
            "--duration",
            "20",
            "--workers",
            "1",
            "--out",
            str(out),
            "--plot",
            str(png),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1 and "No space left" in err and "Traceback" not in err
    assert out.read_text() == "old" and not png.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]  # no temp files left


def test_store_write_failure_exits_1_naming_what_was_saved(tmp_path, capsys, monkeypatch):
    # A non-empty folder where chunk 1 must go makes its os.replace fail for real. It is made
    # when chunk 1 is saved, after the store's check (which refuses a folder with anything
    # in it that the store did not write).
    from mjtraction.studies.sweep.store import ChunkStore

    store = tmp_path / "store"
    save = ChunkStore.save

    def blocked(self, index, key, result):
        if index == 1:
            (store / "chunk-00001.npz").mkdir()
            (store / "chunk-00001.npz" / "keep").write_text("x")
        return save(self, index, key, result)

    monkeypatch.setattr(ChunkStore, "save", blocked)
    rc = main(
        [
            "sweep",
            "--grid",
            "x_r=1,2,3",
            "--duration",
            "10",
            "--workers",
            "1",
            "--chunk-size",
            "1",
            "--store",
            str(store),
            "--out",
            str(tmp_path / "m.nc"),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert "could not be saved" in err and "holds chunks 0, 2 of 3" in err
    assert not (tmp_path / "m.nc").exists()
