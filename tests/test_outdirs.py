"""Output folders that are ours alone: a command replaces or fills a folder only if it made
it for the same command (the marker, mjtraction.files.marker), and the output swap
(mjtraction.paper.outdir) loses neither copy when the process is SIGKILLed at any step."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from mjtraction.cli import main
from mjtraction.files.atomic import TEMP_MARK
from mjtraction.files.marker import MARKER, foreign_entry, read_marker, write_marker
from mjtraction.paper.outdir import KILL_AFTER_ENV, SWAP_STEPS, building, check_out_dir


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every entry under ``folder``: a file's bytes, None for a folder."""
    return {
        p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
        for p in sorted(folder.rglob("*"))
    }


def _users_folder(root: Path) -> Path:
    """A folder of a user's: the issue's thesis.txt and data/, and a stray report.md."""
    d = root / "mine"
    (d / "data").mkdir(parents=True)
    (d / "thesis.txt").write_text("three years of work")
    (d / "data" / "runs.csv").write_text("a,b\n1,2\n")
    (d / "report.md").write_text("# my report")  # what the old check took for an output
    return d


# --------------------------------------------------------------------------- the marker
def test_marker_tells_ours_from_anything_else(tmp_path):
    d = tmp_path / "d"
    assert foreign_entry(d, "reproduce") is None  # missing
    d.mkdir()
    assert foreign_entry(d, "reproduce") is None  # empty
    (d / "sub").mkdir()
    (d / "sub" / "a.txt").write_text("a")
    (d / "b.txt").write_text("b")
    assert "'b.txt'" in foreign_entry(d, "reproduce")  # no marker: the first entry named
    (d / "empty").mkdir()  # an empty folder the command made is listed too
    write_marker(d, "reproduce")
    assert read_marker(d).files == ("b.txt", "empty", "sub/a.txt")
    assert foreign_entry(d, "reproduce") is None
    assert "made by 'mjtraction reproduce'" in foreign_entry(d, "atlas")
    (d / f".b.txt{TEMP_MARK}abcdef-1-0123abcd.txt").write_text("")  # a killed write's temp
    (d / "sub" / "a.txt.bak").mkdir()  # an empty folder, not in place of one of ours
    assert "folder 'sub/a.txt.bak'" in foreign_entry(d, "reproduce")
    (d / "sub" / "a.txt.bak").rmdir()
    (d / "empty" / "x").write_text("mine")  # filled by the user: no longer ours
    assert "file 'empty/x'" in foreign_entry(d, "reproduce")
    (d / "empty" / "x").unlink()
    (d / "sub" / "notes.txt").write_text("mine")  # a user's file in our folder
    assert "file 'sub/notes.txt'" in foreign_entry(d, "reproduce")
    (d / "sub" / "notes.txt").unlink()
    (d / "link").symlink_to(d / "b.txt")  # a symlink is an entry of its own
    assert "'link'" in foreign_entry(d, "reproduce")
    (d / "link").unlink()
    (d / MARKER).write_text("{not json")  # a broken marker is no marker
    assert "holds 'b.txt' and no mjtraction marker" in foreign_entry(d, "reproduce")
    for p in (d / "b.txt", d / "sub" / "a.txt", d / "sub", d / "empty"):
        p.unlink() if p.is_file() else p.rmdir()
    assert "unreadable" in foreign_entry(d, "reproduce")  # the marker and a temp file alone


# --------------------------------------------------------------------------- every command
def test_reproduce_refuses_a_users_folder_and_leaves_it(tmp_path, capsys, monkeypatch):
    import mjtraction.paper.pipeline as pipeline

    monkeypatch.setattr(pipeline, "run_reproduction", lambda *a, **k: pytest.fail("work started"))
    d = _users_folder(tmp_path)
    before = _snapshot(tmp_path)
    assert main(["reproduce", "--out", str(d), "--quick", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(d) in err and "'data'" in err
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("extra", ["thesis.txt", "data/runs.csv"])
def test_reproduce_refuses_a_previous_output_holding_a_users_file(tmp_path, capsys, extra):
    d = tmp_path / "out"
    d.mkdir()
    (d / "report.md").write_text("# a previous run")
    write_marker(d, "reproduce")
    (d / extra).parent.mkdir(exist_ok=True)
    (d / extra).write_text("mine")
    before = _snapshot(tmp_path)
    assert main(["reproduce", "--out", str(d), "--quick", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{extra.split('/')[0]!r}" in err and "Traceback" not in err
    assert _snapshot(tmp_path) == before


def test_reproduce_refuses_another_commands_folder(tmp_path, capsys):
    d = tmp_path / "out"
    d.mkdir()
    (d / "atlas.csv").write_text("x")
    write_marker(d, "atlas")
    assert main(["reproduce", "--out", str(d), "--quick", "--no-progress"]) == 2
    assert "made by 'mjtraction atlas'" in capsys.readouterr().err
    assert (d / "atlas.csv").read_text() == "x"


def test_atlas_refuses_a_users_folder_and_leaves_it(tmp_path, capsys, monkeypatch):
    import mjtraction.studies.atlas as atlas

    monkeypatch.setattr(atlas, "run_atlas", lambda *a, **k: pytest.fail("work started"))
    d = _users_folder(tmp_path)
    before = _snapshot(tmp_path)
    assert main(["atlas", "--out", str(d), "--quick", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(d) in err and "'data'" in err
    assert _snapshot(tmp_path) == before


def test_sweep_store_refuses_a_users_folder_and_leaves_it(tmp_path, capsys):
    d = _users_folder(tmp_path)
    before = _snapshot(tmp_path)
    argv = ["sweep", "--grid", "x_r=1:2:2", "--duration", "1", "--out", str(tmp_path / "r.csv")]
    assert main([*argv, "--store", str(d), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(d) in err and "'data'" in err
    assert _snapshot(tmp_path) == before


# --------------------------------------------------------------------------- SIGKILL at any step
_SCRIPT = """
import sys
from mjtraction.paper.outdir import building
out, tag = sys.argv[1], sys.argv[2]
with building(out) as tmp:
    (tmp / "a.txt").write_text(tag)
    (tmp / "sub").mkdir()
    (tmp / "sub" / "b.txt").write_text(tag)
"""


def _build(out: Path, tag: str, fail: bool = False) -> None:
    """What the script does, in this process; ``fail``: the block raises before the swap."""
    with building(out) as tmp:
        (tmp / "a.txt").write_text(tag)
        if fail:
            raise RuntimeError("a run that fails")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.txt").write_text(tag)


def _complete(out: Path) -> str | None:
    """The tag of the whole output in ``out`` (its marker, both files, the same tag)."""
    marker = read_marker(out)
    if marker is None or marker.command != "reproduce":
        return None
    if marker.files != ("a.txt", "sub/b.txt") or foreign_entry(out, "reproduce") is not None:
        return None
    tags = {(out / f).read_text() for f in marker.files}
    return tags.pop() if len(tags) == 1 else None


@pytest.mark.slow  # a subprocess per step
@pytest.mark.parametrize("step", SWAP_STEPS)
@pytest.mark.parametrize("then", ["succeeds", "fails"])
def test_a_sigkill_at_any_swap_step_loses_neither_copy(tmp_path, step, then):
    parent = tmp_path / "p"
    parent.mkdir()
    (parent / "thesis.txt").write_text("the user's, beside the output")
    out = parent / "out"
    _build(out, "old")
    env = {**os.environ, KILL_AFTER_ENV: step}
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, str(out), "new"], env=env, timeout=120)
    assert proc.returncode == -signal.SIGKILL  # it died at that step, not before
    # Between the runs: one whole copy exists, in place or aside (the step decides which).
    asides = [p for p in parent.iterdir() if p.name.startswith(".out.old-") and any(p.iterdir())]
    assert _complete(out) in ("old", "new") or (
        not out.exists() and [_complete(p) for p in asides] == ["old"]
    )
    expected = "new" if SWAP_STEPS.index(step) >= SWAP_STEPS.index("moved-in") else "old"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if then == "succeeds":
            _build(out, "next")
        else:
            with pytest.raises(RuntimeError, match="fails"):
                _build(out, "next", fail=True)
    # After the following run: its output if it succeeded, else the whole copy the killed
    # run left (the old one put back in place where the kill came mid-swap); no sibling
    # folder left, and the user's file beside it untouched.
    assert _complete(out) == ("next" if then == "succeeds" else expected)
    assert sorted(p.name for p in parent.iterdir()) == ["out", "thesis.txt"]
    assert (parent / "thesis.txt").read_text() == "the user's, beside the output"
    restored = [w for w in caught if "restored the previous output" in str(w.message)]
    assert len(restored) == (1 if step == "moved-away" else 0)


def test_a_check_alone_puts_back_an_output_left_aside(tmp_path):
    # The state a SIGKILL between the two renames leaves (a dead process's aside copy, no
    # DIR): the CLI's up-front check restores it, so no later step can lose it.
    out = tmp_path / "out"
    _build(out, "old")
    aside = tmp_path / ".out.old-999999999-abcdefgh"  # a process id no system has
    out.rename(aside)
    with pytest.warns(UserWarning, match="restored the previous output"):
        assert check_out_dir(out) == out.resolve()
    assert _complete(out) == "old" and not aside.exists()


def test_an_output_left_aside_by_a_live_process_is_not_touched(tmp_path):
    # A run mid-swap (its process alive: this one) owns its aside copy.
    out = tmp_path / "out"
    _build(out, "old")
    aside = tmp_path / f".out.old-{os.getpid()}-abcdefgh"
    out.rename(aside)
    check_out_dir(out)
    assert not out.exists() and _complete(aside) == "old"
