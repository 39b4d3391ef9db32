"""Without clarabel (the solver of the mpc controller and of the proved regions, a base
dependency) the commands leave those pieces out with one line, never a traceback."""

from __future__ import annotations

import builtins
import importlib.util

import pytest

from mjtraction.cli import main


@pytest.fixture
def no_clarabel(monkeypatch):
    real_import, real_find = builtins.__import__, importlib.util.find_spec

    def fake_import(name, *a, **kw):
        if name == "clarabel" or name.startswith("clarabel."):
            raise ModuleNotFoundError("No module named 'clarabel'")
        return real_import(name, *a, **kw)

    def fake_find(name, *a, **kw):
        return None if name == "clarabel" else real_find(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    monkeypatch.setattr(importlib.util, "find_spec", fake_find)


def _one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_simulate_with_mpc_says_what_is_missing_in_one_line(no_clarabel, tmp_path, capsys):
    argv = ["simulate", "--controller", "mpc", "--control-dt", "0.01", "--duration", "0.1"]
    assert main([*argv, "--out", str(tmp_path / "x.csv")]) == 1
    line = _one_line(capsys.readouterr().err)
    assert "needs clarabel" in line and "pip install clarabel" in line
    assert not (tmp_path / "x.csv").exists()


def test_prove_says_what_is_missing_in_one_line(no_clarabel, capsys):
    assert main(["prove"]) == 2  # cmd_prove reports it as a usage error
    assert "clarabel" in _one_line(capsys.readouterr().err)


def test_bench_control_leaves_mpc_out_with_one_line(no_clarabel, tmp_path, capsys, monkeypatch):
    import mjtraction.studies.benchmark as benchmark

    ran = {}

    def fake_bench(controllers, names, engines, **kw):
        ran.update(controllers)
        return []

    monkeypatch.setattr(benchmark, "bench", fake_bench)
    monkeypatch.setattr(benchmark, "rows_to_columns", lambda rows: {"controller": []})
    argv = ["bench-control", "--out", str(tmp_path / "r.csv"), "--engines", "analytic"]
    assert main([*argv, "--controllers", "mpc,tcs", "--no-progress"]) == 0
    assert list(ran) == ["tcs"]
    err = capsys.readouterr().err
    assert (
        _one_line(err) == "bench-control: leaving out mpc: it needs clarabel (pip install clarabel)"
    )
    assert main([*argv, "--controllers", "mpc"]) == 2  # nothing left: bad input, one line
    assert "no controller left" in _one_line(capsys.readouterr().err)


def test_reproduce_notes_the_proved_regions_as_left_out(no_clarabel):
    from mjtraction.paper.proved import run_proved

    errors: dict[str, str] = {}
    assert run_proved({"analytic": object()}, errors) == {}
    assert "needs clarabel" in errors["proved regions"]
