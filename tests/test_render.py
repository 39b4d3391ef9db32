"""Videos: a rendered MP4 decodes to the expected frames, which change as the cart moves.

Rendering runs in a subprocess through the CLI: MuJoCo reads MUJOCO_GL only when it is first
imported, and this test process may have imported it already for other tests.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from mjtraction import Case, Trajectory
from mjtraction.render import RenderError, VideoSettings, frame_times, qpos_track, use_gl

pytestmark = pytest.mark.slow  # long simulations or subprocesses: not in -m 'not slow'

ROOT = Path(__file__).resolve().parent.parent
W, H, FPS, DURATION = 160, 96, 10, 3.0


def _video(tmp_path: Path, name: str, step: float, gl_env: str = "egl"):
    out = tmp_path / name
    env = {**os.environ, "MUJOCO_GL": gl_env, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "mjtraction.cli", "video", "--controller", "slip"]
    cmd += ["--u-max", "10", "--step", str(step), "--duration", str(DURATION)]
    cmd += ["--fps", str(FPS), "--width", str(W), "--height", str(H), "--out", str(out)]
    return out, subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("video")
    moving, res = _video(tmp, "moving.mp4", 2.0)
    if res.returncode == 1 and "OpenGL backend" in res.stderr:
        pytest.skip(f"no working GL backend on this machine: {res.stderr.strip()[:200]}")
    assert res.returncode == 0, res.stderr
    still, res = _video(tmp, "still.mp4", 0.0)
    assert res.returncode == 0, res.stderr
    return _decode(moving), _decode(still)


def _decode(path: Path) -> np.ndarray:
    """All frames, (n, H, W, 3) uint8, read back with mediapy (the library users read with).

    mediapy 1.2.7 passes ffmpeg '-vsync', which ffmpeg 9 removed (google/mediapy#88); the
    package pins imageio-ffmpeg < 0.8, whose ffmpeg 7 still reads it.
    """
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return np.asarray(mediapy.read_video(str(path)))


def test_video_decodes_to_the_expected_frames(videos):
    moving, still = videos
    n = len(frame_times(DURATION, FPS))  # one frame every 1/fps s, both ends included
    assert n == DURATION * FPS + 1
    for v in (moving, still):
        assert v.shape == (n, H, W, 3)


def test_frames_change_as_the_cart_moves(videos):
    moving, still = videos

    # Bottom two thirds (below the text line): floor and cart only.
    def change(v):
        a, b = v[0, H // 3 :].astype(float), v[-1, H // 3 :].astype(float)
        return float(np.mean(np.abs(a - b)))

    # A cart at rest (step 0) gives codec noise only; the moving one shifts the floor
    # pattern under the tracking camera and turns the wheel.
    assert change(still) < 2.0
    assert change(moving) > 5.0 * max(change(still), 1.0)


def test_no_gl_backend_fails_with_a_clear_message(tmp_path):
    out, res = _video(tmp_path, "none.mp4", 1.0, gl_env="bogus")
    assert res.returncode == 1
    assert "MUJOCO_GL" in res.stderr
    assert "libegl1" in res.stderr and "libosmesa6" in res.stderr
    assert not out.exists()


def test_bad_video_options_exit_2(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for extra in (
        ["--out", str(tmp_path / "x.avi")],
        ["--out", str(tmp_path / "x.mp4"), "--width", "161"],
    ):
        res = subprocess.run(
            [sys.executable, "-m", "mjtraction.cli", "video", *extra],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert res.returncode == 2, res.stderr


def test_qpos_track_integrates_the_rim_speed():
    # Constant v and v_s: the axle angle is (v + v_s) t / r exactly (trapezoid on a line).
    t = np.linspace(0, 2, 201)
    v, vs, r = 0.5, 0.2, 0.1
    traj = Trajectory(t, v * t, t * 0 + v, t * 0 + vs, t * 0, t * 0, None, Case(duration=2.0))
    x, theta = qpos_track(traj, r)
    np.testing.assert_allclose(theta, (v + vs) * t / r, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(x, v * t)


def test_settings_and_backend_validation():
    with pytest.raises(ValueError, match="width"):
        VideoSettings(width=161)
    with pytest.raises(ValueError, match="fps"):
        VideoSettings(fps=0)
    with pytest.raises(RenderError, match="MUJOCO_GL"):
        use_gl("directx")


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_each_gl_backend_renders_for_real(backend, tmp_path):
    # Each back end in its own process (MuJoCo fixes its GL at import): the video must
    # decode to frames that show the moving cart, i.e. differ from each other. OSMesa is
    # Debian's libosmesa6 (README, Development); without the library the test says so.
    import ctypes.util

    if backend == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        pytest.skip("libOSMesa is not installed (Debian: apt-get install libosmesa6)")
    out, res = _video(tmp_path, f"{backend}.mp4", 2.0, gl_env=backend)
    if backend == "egl" and res.returncode == 1 and "OpenGL backend" in res.stderr:
        pytest.skip(f"EGL does not work on this machine: {res.stderr.strip()[:200]}")
    assert res.returncode == 0, res.stderr
    frames = _decode(out)
    assert frames.shape[1:] == (H, W, 3)
    assert len({f.tobytes() for f in frames}) > len(frames) // 2  # the scene changes
    assert frames.std() > 5  # not a blank image
