"""Signals during writes, on the failure side, in subprocesses: SIGTERM leaves no temp file and
the target as it was (absent or the previous complete version); the temp file of a SIGKILLed
writer is removed by the next write into its folder, a live writer's is not."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mjtraction.files import atomic

ROOT = Path(__file__).resolve().parent.parent
posix_only = pytest.mark.skipif(os.name != "posix", reason="signals and pid probes are POSIX")

# The CLI writes the trajectory into its temp file, says so, then stalls (a long write),
# until a signal arrives.
SLOW_SIMULATE = """
import sys, time, pathlib
import mjtraction.case as case
from mjtraction.cli import main
real = case.Trajectory.write
def slow(self, path, suffix=None):
    real(self, path, suffix)
    pathlib.Path(sys.argv[2]).write_text(str(path))
    time.sleep(120)
case.Trajectory.write = slow
sys.exit(main(["simulate", "--duration", "1", "--out", sys.argv[1]]))
"""

# A plain atomic write that stalls halfway.
SLOW_WRITE = """
import sys, time, pathlib
from mjtraction.files import atomic
with atomic.atomic_path(sys.argv[1]) as tmp:
    tmp.write_text("half")
    pathlib.Path(sys.argv[2]).write_text(str(tmp))
    time.sleep(120)
"""


def _start(script: str, target: Path, flag: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-c", script, str(target), str(flag)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(flag: Path, proc: subprocess.Popen, limit: float = 60.0) -> Path:
    """The temp path the child is writing, once it says it is mid-write."""
    t0 = time.monotonic()
    while not flag.exists() or not flag.read_text():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < limit, "the child never started writing"
        time.sleep(0.05)
    return Path(flag.read_text())


def _temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if atomic.TEMP_MARK in p.name)


@posix_only
@pytest.mark.parametrize("previous", [None, "t,x\n0,0\n"])
def test_sigterm_mid_write_removes_the_temp_and_keeps_the_target(tmp_path, previous):
    out_dir, flag = tmp_path / "out", tmp_path / "flag"
    out_dir.mkdir()
    target = out_dir / "run.csv"
    if previous is not None:
        target.write_text(previous)
    proc = _start(SLOW_SIMULATE, target, flag)
    tmp = _wait_for(flag, proc)
    # mid-write: the temp file is there, hidden beside the target, under the recognisable name
    assert tmp.parent == out_dir and tmp.name.startswith(".run.csv" + atomic.TEMP_MARK)
    assert tmp.stat().st_size > 100  # the CSV is written into it
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "terminated (SIGTERM)" in err
    assert _temps(out_dir) == []
    if previous is None:
        assert sorted(p.name for p in out_dir.iterdir()) == []
    else:
        assert target.read_text() == previous


@posix_only
def test_a_sigkilled_writers_temp_is_removed_by_the_next_write(tmp_path):
    folder, flag = tmp_path / "out", tmp_path / "flag"
    folder.mkdir()
    proc = _start(SLOW_WRITE, folder / "big.npz", flag)
    tmp = _wait_for(flag, proc)
    proc.kill()
    proc.communicate(timeout=60)
    assert tmp.exists()  # SIGKILL runs no cleanup: the temp stays behind, hidden
    assert str(proc.pid) in tmp.name
    atomic.write_text(folder / "other.txt", "next run")
    assert not tmp.exists()
    assert sorted(p.name for p in folder.iterdir()) == ["other.txt"]


@posix_only
def test_a_live_writers_temp_is_left_alone(tmp_path):
    folder, flag = tmp_path / "out", tmp_path / "flag"
    folder.mkdir()
    proc = _start(SLOW_WRITE, folder / "big.npz", flag)
    try:
        tmp = _wait_for(flag, proc)
        atomic.write_text(folder / "other.txt", "meanwhile")
        assert atomic.remove_stale_temps(folder) == []
        assert tmp.read_text() == "half"
    finally:
        proc.kill()
        proc.communicate(timeout=60)
    assert atomic.remove_stale_temps(folder) == [tmp]  # once it is gone, it is stale


@posix_only
def test_temps_of_another_host_or_not_ours_are_left_alone(tmp_path):
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], text=True,
                          capture_output=True, check=True)  # fmt: skip
    dead = int(proc.stdout)  # exited and reaped
    ours = f".a.csv{atomic.TEMP_MARK}{atomic._HOST}-{dead}-0123abcd.csv"
    other_host = "000000" if atomic._HOST != "000000" else "111111"
    keep = [
        f".a.csv{atomic.TEMP_MARK}{other_host}-{dead}-0123abcd.csv",  # a shared file system
        f".a.csv.{dead}.tmp",  # not this module's pattern
        f"a.csv{atomic.TEMP_MARK}{atomic._HOST}-{dead}-0123abcd.csv",  # not hidden
    ]
    for name in (ours, *keep):
        (tmp_path / name).write_text("x")
    assert atomic.remove_stale_temps(tmp_path) == [tmp_path / ours]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(keep)


def test_a_255_byte_name_is_written(tmp_path):
    # the temp name shortens the name part, so a legal name takes its temp file
    target = tmp_path / ("x" * 251 + ".csv")
    atomic.check_output_path(target, "--out")
    atomic.write_text(target, "ok")
    assert target.read_text() == "ok" and _temps(tmp_path) == []


def _children(pid: int) -> list[int]:
    kids = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in kids.read_text().split()] if kids.exists() else []


def _gone(pid: int) -> bool:
    try:
        return "\nState:\tZ" in Path(f"/proc/{pid}/status").read_text()  # a zombie exited
    except FileNotFoundError:
        return True


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")
@pytest.mark.parametrize("group", [False, True], ids=["parent", "process-group"])
def test_sigterm_stops_a_sweep_cleanly(tmp_path, group):
    store = tmp_path / "store"
    cmd = [
        sys.executable, "-m", "mjtraction.cli", "sweep", "--grid", "controller.G2=1:3:2",
        "--grid", "x_r=1:3:10", "--duration", "60", "--workers", "2", "--chunk-size", "2",
        "--store", str(store), "--out", str(tmp_path / "m.csv"), "--no-progress",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    t0 = time.monotonic()
    while not list(store.glob("chunk-*.npz")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 120, "no chunk finished"
        time.sleep(0.05)
    workers = _children(proc.pid)
    # kill PID (the parent alone), or a service manager's stop (the whole group)
    (os.killpg if group else os.kill)(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "interrupted after" in err, err
    assert sorted(store.glob("chunk-*.npz")) and not (tmp_path / "m.csv").exists()
    assert _temps(store) == [] and _temps(tmp_path) == []
    t0 = time.monotonic()
    while not all(_gone(p) for p in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert all(_gone(p) for p in workers), "pool workers outlived the terminated sweep"


@posix_only
@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "code", "group"),
    [(signal.SIGTERM, 143, False), (signal.SIGTERM, 143, True), (signal.SIGINT, 130, True)],
    ids=["sigterm-parent", "sigterm-group", "ctrl-c-group"],
)
def test_a_signal_mid_encode_stops_video_cleanly(tmp_path, sig, code, group):
    # mid-encode: the temp .mp4 is there and ffmpeg is writing it; kill(PID), a service
    # manager's stop, or Ctrl-C at a terminal (the whole foreground group). The encoder
    # dying of the same signal is not a "could not write" failure: one line, the signal's
    # exit status, no temp file, no video.
    out = tmp_path / "out"
    out.mkdir()
    cmd = [sys.executable, "-m", "mjtraction.cli", "video", "--duration", "30",
           "--out", str(out / "v.mp4")]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    t0 = time.monotonic()
    while not any(p.stat().st_size > 0 for p in out.iterdir() if atomic.TEMP_MARK in p.name):
        if proc.poll() is not None:
            _, err = proc.communicate()
            if "OpenGL" in err or "EGL" in err:
                pytest.skip("no off-screen GL here")
            pytest.fail(err)
        assert time.monotonic() - t0 < 120, "the encoder never started"
        time.sleep(0.05)
    (os.killpg if group else os.kill)(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "could not write" not in err, err
    assert sorted(p.name for p in out.iterdir()) == []
