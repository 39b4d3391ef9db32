"""The video path stays lean, and the lean path draws what the full one drew.

What a process imports for a video (no numba, SciPy or matplotlib where it renders), numba's
registration of the models' helpers deferred to the first compilation, the scene's model,
the ffmpeg pipe against mediapy's writer, charts drawn in one process and used in another,
the reproduction's spawned worker and the CLI's forked children. Behaviour only: the memory
and the time these buy are measured by scripts/bench_video.py --memory, not asserted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.studies.pools import in_child

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numba", "llvmlite", "scipy", "matplotlib", "mujoco", "mediapy")


def _python(code: str, gl: str | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if gl is not None:
        env["MUJOCO_GL"] = gl
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout
    )


def _no_gl(res: subprocess.CompletedProcess) -> bool:
    return res.returncode != 0 and "OpenGL" in res.stderr


def test_importing_the_package_cli_and_render_loads_nothing_heavy():
    res = _python(
        "import sys, json\n"
        "import mjtraction, mjtraction.cli, mjtraction.render, mjtraction.studies.pools\n"
        f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))\n"
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout) == []


def test_model_helpers_are_registered_with_numba_when_it_is_asked_for():
    # In a fresh process: decorating does not import numba; jitable.numba() does, and
    # compiled code can then call a helper decorated before (exp_step, the friction
    # models') and one decorated after. The compiled value equals the interpreted one
    # (the same IEEE operations; exp from LLVM's and C's libm may differ by an ulp).
    res = _python(
        "import sys, json, math\n"
        "from mjtraction.friction.base import exp_step\n"
        "from mjtraction.scalar import jit as jitable\n"
        "before = 'numba' in sys.modules\n"
        "nb = jitable.numba()\n"
        "@jitable.register_jitable\n"
        "def twice(x):\n"
        "    return 2.0 * x\n"
        "@nb.njit\n"
        "def f(z):\n"
        "    return twice(exp_step(z, 1.0, 2.0, 0.1))\n"
        "print(json.dumps([before, f(0.3), 2.0 * exp_step(0.3, 1.0, 2.0, 0.1)]))\n"
    )
    assert res.returncode == 0, res.stderr
    before, compiled, interpreted = json.loads(res.stdout)
    assert before is False
    assert compiled == pytest.approx(interpreted, rel=4e-16)


@pytest.mark.parametrize(
    "specs", [{}, {"u_max": 10.0, "controller": "slip"}, {"grade": 5.0, "c": 1.5}]
)
def test_scene_model_is_the_model_the_engine_simulates(specs):
    import mujoco

    from mjtraction.engines.cart import Cart
    from mjtraction.render.scene import _scene_model

    case = Case.from_specs(duration=0.1, **specs)
    cart = Cart(case, contact="injected")
    model, data, r = _scene_model(simulate(case))
    assert r == cart.physical.r
    a, b = cart.model, model
    for name in ("nq", "nv", "nbody", "ngeom", "nmat", "ncam", "nlight", "ntex"):
        assert getattr(a, name) == getattr(b, name), name
    for name in (
        "qpos0", "body_mass", "body_inertia", "body_pos", "geom_size", "geom_pos",
        "geom_rgba", "geom_matid", "mat_rgba", "cam_poscom0", "cam_fovy", "light_dir",
        "actuator_ctrlrange", "opt.gravity",
    ):  # fmt: skip
        x, y = a, b
        for part in name.split("."):
            x, y = getattr(x, part), getattr(y, part)
        np.testing.assert_array_equal(x, y, err_msg=name)
    # The pose the view starts from: the engine's home keyframe, at rest.
    np.testing.assert_array_equal(data.qpos, cart.home)
    mujoco.mj_forward(cart.model, cart.data)
    np.testing.assert_array_equal(data.geom_xpos, cart.data.geom_xpos)


def _frames(seed: int, n: int, shape=(48, 64)) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    return [np.roll(base, 3 * k, axis=1) for k in range(n)]


def test_the_ffmpeg_pipe_writes_the_bytes_mediapys_writer_writes(tmp_path):
    # The reference is mediapy.VideoWriter with the same encoder arguments (what this
    # package used before it piped to ffmpeg itself): the same MP4, byte for byte.
    import imageio_ffmpeg
    import mediapy

    from mjtraction.render.video import ENCODER_ARGS, _encode

    frames = _frames(0, 12)
    ours = _encode(iter(frames), tmp_path / "ours.mp4", (48, 64), 10)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    with mediapy.VideoWriter(
        tmp_path / "mediapy.mp4", (48, 64), fps=10, ffmpeg_args=ENCODER_ARGS
    ) as w:
        for f in frames:
            w.add_image(f)
    assert ours.read_bytes() == (tmp_path / "mediapy.mp4").read_bytes()
    decoded = np.asarray(mediapy.read_video(str(ours)))
    assert decoded.shape == (12, 48, 64, 3)


def test_the_ffmpeg_pipe_refuses_a_wrong_frame_and_leaves_no_file(tmp_path):
    from mjtraction.render import RenderError
    from mjtraction.render.video import _encode

    frames = [*_frames(1, 3), np.zeros((48, 66, 3), np.uint8)]
    with pytest.raises(RenderError, match=r"frame of shape \(48, 66, 3\)"):
        _encode(iter(frames), tmp_path / "x.mp4", (48, 64), 10)
    assert list(tmp_path.iterdir()) == []


def test_charts_drawn_for_other_settings_or_another_run_are_refused():
    from mjtraction.render import VideoSettings, draw_charts, write_video

    a = simulate(Case.from_specs(duration=1.0))
    b = simulate(Case.from_specs(duration=1.0, x_r=2.0))
    small, big = VideoSettings(width=160, height=96), VideoSettings(width=320, height=192)
    (charts,) = draw_charts(a, small)
    with pytest.raises(ValueError, match=r"charts\[0\] is 64 x 96 px; these settings draw 128 x"):
        write_video(a, "never.mp4", big, charts)
    with pytest.raises(ValueError, match="another trajectory"):
        write_video(b, "never.mp4", small, charts)
    with pytest.raises(ValueError, match=r"settings\.charts is False"):
        write_video(a, "never.mp4", VideoSettings(width=160, height=96, charts=False), charts)
    assert draw_charts(a, VideoSettings(charts=False)) is None
    assert not Path("never.mp4").exists()


def _pid() -> int:
    return os.getpid()


def _fail() -> None:
    raise ValueError("in the child")


def test_in_child_runs_elsewhere_returns_and_raises():
    assert in_child(_pid) != os.getpid()
    assert in_child(sorted, [3, 1, 2]) == [1, 2, 3]
    with pytest.raises(ValueError, match="in the child"):
        in_child(_fail)


@pytest.mark.slow
def test_charts_drawn_elsewhere_make_the_same_frames_and_the_cli_renders_lean(tmp_path):
    # In a fresh process with GL: the CLI's video (simulation and charts in forked
    # children) leaves its own process without SciPy, numba or matplotlib; then frames
    # with charts drawn by a forked child (pickled back) equal frames drawn here, and the
    # lean renderer's view equals mujoco's default renderer's.
    out = tmp_path / "v.mp4"
    res = _python(
        "import sys, json, numpy as np\n"
        "from mjtraction.cli import main\n"
        f"code = main(['video', '--duration', '1', '--fps', '10', '--width', '160',"
        f" '--height', '96', '--out', {str(out)!r}])\n"
        f"lean = sorted(m for m in {HEAVY!r} if m in sys.modules)\n"
        "from mjtraction import Case, simulate\n"
        "from mjtraction.studies.pools import in_child\n"
        "from mjtraction.render import VideoSettings, draw_charts, iter_frames\n"
        "s = VideoSettings(width=160, height=96, fps=10)\n"
        "traj = simulate(Case.from_specs(duration=1.0, x_r=2.0))\n"
        "charts = in_child(draw_charts, traj, s)\n"
        "a = np.stack(list(iter_frames(traj, s)))\n"
        "b = np.stack(list(iter_frames(traj, s, charts=charts)))\n"
        # The 3-D view as rendered (no shadow map, a buffer of the view's size, 1,000 more
        # geoms than the model's) and with mujoco's defaults (the MJCF's 1280 x 720 buffer,
        # a 4096² shadow map, 10,000 geoms): shadows are off, so the same pixels.
        "import mujoco\n"
        "from mjtraction.render.scene import CartScene\n"
        "with CartScene(traj, 96, 96, s) as scene:\n"
        "    lean_view = scene.at(0.5)\n"
        "    m = scene.model\n"
        "    m.vis.quality.shadowsize = 4096\n"
        "    m.vis.global_.offwidth, m.vis.global_.offheight = 1280, 720\n"
        "    scene.renderer.close()\n"
        "    scene.renderer = mujoco.Renderer(m, 96, 96)\n"
        "    full_view = scene.at(0.5)\n"
        "same_view = bool((lean_view == full_view).all())\n"
        "print(json.dumps([code, lean, a.shape, bool((a == b).all()), float(a.std()),"
        " same_view, float(lean_view.std())]))\n",
        gl="egl",
    )
    if _no_gl(res):
        pytest.skip(f"no working GL backend on this machine: {res.stderr.strip()[-200:]}")
    assert res.returncode == 0, res.stderr
    code, lean, shape, equal, std, same_view, view_std = json.loads(
        res.stdout.strip().splitlines()[-1]
    )
    assert code == 0 and out.stat().st_size > 0
    assert lean == ["mujoco"]  # the renderer's; nothing of the simulation or the charts
    assert shape == [11, 96, 160, 3] and equal and std > 5
    assert same_view and view_std > 5


@pytest.mark.slow
def test_reproduction_worker_is_spawned_lean_and_writes_what_rendering_here_writes(
    tmp_path, monkeypatch
):
    # The pipeline's videos: a spawned interpreter per video, given charts drawn in this
    # process. The task they run (timed write_videos of video_jobs) leaves a spawned
    # worker with mujoco and nothing of SciPy, numba or matplotlib, and their files equal,
    # byte for byte, those of write_video drawing its own charts. (Rendering is in spawned
    # processes only: this one may hold mujoco under another GL backend.)
    from mjtraction.paper.figures import VIDEO_CASES, video_jobs, video_trajectories
    from mjtraction.paper.pipeline import _Videos
    from mjtraction.paper.records import Settings
    from mjtraction.render import write_video, write_videos
    from mjtraction.studies.pools import new_pool, timed

    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    settings = Settings.quick_settings(videos=True)
    runs = {key: {"analytic": simulate(Case.from_specs(duration=3.0))} for key, _ in VIDEO_CASES}
    with _Videos(settings, tmp_path / "pipeline", True) as videos:
        videos.start(runs)
        files, error, seconds = videos.result()
        assert videos.pool._max_tasks_per_child == 1  # a fresh interpreter for each video
    if error is not None and "OpenGL" in error:
        pytest.skip(f"no working GL backend on this machine: {error[:200]}")
    assert error is None and seconds > 0
    assert sorted(files) == sorted(f"video_{key}" for key, _ in VIDEO_CASES)

    key = f"video_{VIDEO_CASES[0][0]}"
    jobs, video = video_jobs(video_trajectories(runs, settings), settings, tmp_path / "lean")
    check = new_pool(1, "spawn")
    loaded = f"sorted(m for m in {HEAVY!r} if m in __import__('sys').modules)"
    try:
        lean, _ = check.submit(timed, write_videos, {key: jobs[key]}, video).result()
        assert check.submit(eval, loaded).result() == ["mujoco"]
        traj = jobs[key][0]
        own = check.submit(write_video, traj, tmp_path / "own.mp4", video).result()
        assert check.submit(eval, loaded).result() == ["matplotlib", "mujoco"]
    finally:
        check.shutdown()
    reference = own.read_bytes()
    assert files[key].read_bytes() == reference
    assert lean[key].read_bytes() == reference
