"""Outputs written whole or not at all (mjtraction.files.atomic), on the failure side."""

from __future__ import annotations

import os

import pytest

from mjtraction.files import atomic


def test_a_failed_write_leaves_the_previous_file_and_no_temp(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic.atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_a_finished_write_has_ordinary_permissions(tmp_path):
    target = atomic.write_text(tmp_path / "out.txt", "new")
    umask = os.umask(0)
    os.umask(umask)
    assert target.read_text() == "new"
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask


def test_several_outputs_are_replaced_all_or_none(tmp_path, monkeypatch):
    a, b = tmp_path / "a.csv", tmp_path / "b.png"
    a.write_text("old a")
    real_replace = os.replace
    calls = []

    def failing_second(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", failing_second)
    with pytest.raises(OSError), atomic.atomic_paths(a, b) as (ta, tb):
        ta.write_text("new a")
        tb.write_text("new b")
    # a had been replaced when b's rename failed: it is put back; b never appeared.
    assert a.read_text() == "old a" and not b.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda d: d / "missing" / "x.csv", "does not exist"),
        (lambda d: d, "is a folder"),
        (lambda d: ((d / "f").write_text("") and None) or d / "f" / "x.csv", "not a folder"),
        (lambda d: d / ("x" * 252 + ".csv"), "256 bytes long"),
    ],
)
def test_unusable_paths_are_found_before_any_work(tmp_path, make, match):
    with pytest.raises(ValueError, match=match):
        atomic.check_output_path(make(tmp_path), "--out")
