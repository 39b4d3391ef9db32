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
VIEW_W = VideoSettings(width=W, height=H).view_width  # then the charts, to the right


def _video(tmp_path: Path, name: str, step: float, gl_env: str = "egl", extra=(), size=(W, H)):
    out = tmp_path / name
    env = {**os.environ, "MUJOCO_GL": gl_env, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "mjtraction.cli", "video", "--controller", "slip"]
    cmd += ["--u-max", "10", "--step", str(step), "--duration", str(DURATION)]
    cmd += ["--fps", str(FPS), "--width", str(size[0]), "--height", str(size[1])]
    cmd += ["--out", str(out), *extra]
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

    # The 3-D view's bottom two thirds (below the text line): floor and cart only (the
    # charts beside it change even for a cart at rest: the cursor moves).
    def change(v):
        a, b = v[0, H // 3 :, :VIEW_W].astype(float), v[-1, H // 3 :, :VIEW_W].astype(float)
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


# --------------------------------------------------------------------------- charts, compare
CW, CH = 320, 192  # big enough for the charts' colours to survive H.264


def _cursor_col(frame: np.ndarray, c0: int, c1: int, rows: slice) -> float:
    """The cursor: the darkest column of the charts' band (white background, dark line)."""
    band = frame[rows, c0:c1].astype(float).mean(axis=(0, 2))
    return float(np.argmin(band)) + c0


def test_video_frames_show_the_charts_and_their_cursor_moves(tmp_path):
    out, res = _video(tmp_path, "charts.mp4", 2.0, size=(CW, CH))
    if res.returncode == 1 and "OpenGL backend" in res.stderr:
        pytest.skip(f"no working GL backend on this machine: {res.stderr.strip()[:200]}")
    assert res.returncode == 0, res.stderr
    v = _decode(out)
    view_w = VideoSettings(width=CW, height=CH).view_width
    charts = v[:, :, view_w:].astype(float)
    # Chart area: mostly the white figure (the 3-D view has no white region that large).
    assert np.mean(charts[0] > 235) > 0.5
    assert np.mean(v[0, :, :view_w].astype(float) > 235) < 0.1
    # Coloured traces appear as time goes on: the green of u (saturated at 10 at first).
    green = (charts[..., 1] - charts[..., 0] > 60) & (charts[..., 1] - charts[..., 2] > 60)
    assert green[-1].sum() > green[0].sum() + 20
    # The cursor moves right between frames, in step with time (the axes span the run).
    rows = slice(CH // 3 + 6, CH // 3 + 14)  # near the top of the middle panel
    cols = [_cursor_col(v[k], view_w + 30, CW - 5, rows) for k in (5, 15, 25)]
    assert cols[0] < cols[1] < cols[2]
    assert abs((cols[2] - cols[1]) - (cols[1] - cols[0])) <= 3


def test_compare_puts_two_cases_side_by_side(tmp_path):
    out, res = _video(tmp_path, "cmp.mp4", 3.0, extra=["--compare", "controller=pd"], size=(CW, CH))
    if res.returncode == 1 and "OpenGL backend" in res.stderr:
        pytest.skip(f"no working GL backend on this machine: {res.stderr.strip()[:200]}")
    assert res.returncode == 0, res.stderr
    assert "controller=slip" in res.stdout and "controller=pd" in res.stdout
    v = _decode(out)
    assert v.shape[1:] == (CH, 2 * CW, 3)
    left, right = v[-1, :, :CW].astype(float), v[-1, :, CW:].astype(float)
    # Law (22) and law (18) from the same start: by 3 s their carts and traces differ.
    assert np.mean(np.abs(left - right)) > 3.0
    # Same chart axes on both halves (shared ranges): the cursor at the same column.
    view_w = VideoSettings(width=CW, height=CH).view_width
    rows = slice(CH // 3 + 6, CH // 3 + 14)
    a = _cursor_col(v[15], view_w + 30, CW - 5, rows)
    b = _cursor_col(v[15], CW + view_w + 30, 2 * CW - 5, rows) - CW
    assert abs(a - b) <= 1


def test_compare_bad_input_exits_2_before_any_work(tmp_path):
    # --duration 1e5 would take minutes to simulate: exit 2 within the timeout shows the
    # options were refused before any simulation.
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    base = [sys.executable, "-m", "mjtraction.cli", "video", "--duration", "1e5"]
    for extra, says in (
        (["--out", str(tmp_path / "no" / "x.mp4"), "--compare", "controller=slip"], "--out"),
        (["--out", str(tmp_path / "x.mp4"), "--compare", "colour=red"], "not a case option"),
        (["--out", str(tmp_path / "x.mp4"), "--compare", "step=abc"], "--step"),
        (["--out", str(tmp_path / "x.mp4"), "--compare", "controller=bogus"], "bogus"),
        (["--out", str(tmp_path / "x.mp4"), "--compare", "controller=pd"], "as it was"),
        (["--out", str(tmp_path / "x.mp4"), "--compare", "step=2", "step=3"], "twice"),
    ):
        res = subprocess.run(base + extra, env=env, capture_output=True, text=True, timeout=60)
        assert res.returncode == 2, (extra, res.stderr)
        assert says in res.stderr, (extra, res.stderr)
        assert "Traceback" not in res.stderr
    assert not any(tmp_path.iterdir())  # nothing written


def test_scene_gate_arrow_camera_and_legend(tmp_path):
    import json

    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    res = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "render_probe.py"), "egl"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    if res.returncode != 0 and "OpenGL" in res.stderr:
        pytest.skip(f"no working GL backend on this machine: {res.stderr.strip()[-200:]}")
    assert res.returncode == 0, res.stderr
    p = json.loads(res.stdout.strip().splitlines()[-1])
    # Our pinhole projection of the gate's foot lands on MuJoCo's rendered red stripe,
    # within 1.5 px of its middle (stripe 0.05 m wide: about 14 px at 1 m, 320 × 240).
    g = p["gate"]
    assert g["red_cols"], g
    assert min(g["red_cols"]) <= g["col"] <= max(g["red_cols"])
    assert abs(0.5 * (min(g["red_cols"]) + max(g["red_cols"])) - g["col"]) <= 1.5
    # Off-screen gate: an arrow at the edge on its side, none on the other, none without
    # the overlay.
    a = p["arrow"]
    assert a["ahead_right"] > 3 and a["ahead_left"] == 0
    assert a["behind_left"] > 3 and a["behind_right"] == 0
    assert a["plain_edges"] == 0
    # VideoSettings.distance moves the camera: the chassis covers (1.6/0.6)² ≈ 7× the
    # pixels nearer (perspective: area ∝ 1/depth²); at least 4× allows for the clipping
    # of the near view.
    assert p["distance"]["near"] > 4 * p["distance"]["far"] > 0
    assert p["legend_red_pixels"] > 10  # the slip legend's red end is drawn
    assert p["legend_paste_exact"]
