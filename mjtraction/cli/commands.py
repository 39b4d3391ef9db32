"""The subcommands: one ``cmd_<name>(args) -> exit status`` each."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

from mjtraction.case import SUFFIXES
from mjtraction.cli import sizing
from mjtraction.cli.options import (
    UsageError,
    case_and_options,
    check_scheduler_options,
    given_options,
    vehicle_options,
)
from mjtraction.engines import simulate
from mjtraction.files.atomic import atomic_paths, check_output_path


def cmd_simulate(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.suffix.lower() not in SUFFIXES:
        raise UsageError(f"--out must end in {', '.join(SUFFIXES)}, got {args.out!r}")
    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    if out.suffix.lower() == ".parquet":
        import importlib.util

        if importlib.util.find_spec("pyarrow") is None:
            raise UsageError("--out .parquet needs pyarrow: pip install 'mjtraction[parquet]'")
    check_output_path(out, "--out")  # before the work, not after it
    if args.plot is not None:
        check_output_path(args.plot, "--plot")
    vehicle, vehicle_opts = vehicle_options(args)
    case, options = case_and_options(args)
    if vehicle is not None:
        return _simulate_cart4(args, out, case, options, vehicle, vehicle_opts)
    traj = simulate(case, args.engine, **options)
    from mjtraction.analysis.describing import outcome

    if args.plot is None:
        traj.save(out)
    else:
        import matplotlib.pyplot as plt

        from mjtraction.render.plots import plot_trajectory

        fig = plot_trajectory(traj, title=f"{args.engine}: step {case.x_r:g}")
        try:
            with atomic_paths(out, args.plot) as (tmp_out, tmp_plot):  # both or neither
                traj.write(tmp_out, out.suffix)
                fig.savefig(tmp_plot, dpi=110)
        finally:
            plt.close(fig)
    if case.controller.tracks:
        verdict = (
            f"{outcome(traj)}: x({traj.t[-1]:g} s) = {traj.x[-1]:.6g} m for step {case.x_r:g} m"
        )
    else:  # open loop: nothing to converge to
        verdict = f"ran: x({traj.t[-1]:g} s) = {traj.x[-1]:.6g} m, v = {traj.v[-1]:.6g} m/s"
    print(f"{verdict}; wrote {out}")
    return 0


def _simulate_cart4(args, out: Path, case, options: dict, vehicle, vehicle_opts: dict) -> int:
    """simulate --vehicle cart4: the four-wheel cart (MuJoCo) or its reduced model
    (analytic); the file adds n_front, n_rear [N], per-wheel slip [m/s] and yaw [rad]."""
    import numpy as np

    from mjtraction.files.atomic import atomic_path

    if out.suffix.lower() not in (".csv", ".npz"):
        raise UsageError("--vehicle cart4 writes .csv or .npz")
    if args.plot is not None:
        raise UsageError("--plot is not available for --vehicle cart4 yet")
    from mjtraction.vehicles import simulate_cart4, simulate_reduced4

    if args.engine == "mujoco":
        res = simulate_cart4(case, vehicle, v0=case.v0, **vehicle_opts, **options)
    else:
        if "split" in vehicle_opts:
            raise UsageError("the split road needs the MuJoCo engine (--engine mujoco)")
        res = simulate_reduced4(case, vehicle, v0=case.v0, **vehicle_opts)
    cols = res.columns()
    meta = {
        **res.trajectory.metadata(),
        "vehicle": repr(vehicle),
        "vehicle_options": repr(vehicle_opts),
    }
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            arrays: dict[str, Any] = cols  # savez's **kwds: no column is named allow_pickle
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        else:
            data = np.column_stack(list(cols.values()))
            with open(tmp, "w", encoding="utf-8") as fh:  # the case after the rows, as simulate's
                np.savetxt(fh, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
                fh.writelines(f"# {k}: {v}\n" for k, v in meta.items())
    traj = res.trajectory
    print(
        f"ran cart4 ({vehicle_opts['drive']} drive): x({traj.t[-1]:g} s) = {traj.x[-1]:.6g} m, "
        f"yaw {cols['yaw'][-1]:.3g} rad; wrote {out}"
    )
    return 0


def cmd_critical_step(args: argparse.Namespace) -> int:
    from mjtraction.analysis.describing import critical_step
    from mjtraction.analysis.scope import CRITICAL_STEP

    case, options = case_and_options(args)
    CRITICAL_STEP.check(case, given_options(args))  # ValueError (exit 2): what it drops
    if not 1e-12 <= args.rtol < 1:
        raise UsageError(f"--rtol must be in [1e-12, 1), got {args.rtol}")
    if not (math.isfinite(args.start) and 0 < abs(args.start) <= 1e6):
        raise UsageError(f"--start must be a step in (0, 1e6] m, got {args.start}")
    runs = sizing.bisection_runs(args.rtol)
    sizing.check_work(runs, args.max_runs, "bisection runs", "--max-runs", f"--rtol {args.rtol:g}")
    value = critical_step(
        case,
        args.engine,
        rtol=args.rtol,
        start=args.start,
        progress=not args.no_progress,
        **options,
    )
    print(f"largest converging step for {args.engine} (relative width {args.rtol:g}):")
    print(f"{value:.6g}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    try:
        return _sweep(args)
    except KeyboardInterrupt as e:  # SweepInterrupted says what the store kept
        print(f"mjtraction sweep: {e or 'interrupted'}", file=sys.stderr)
        return 130


def _sweep(args: argparse.Namespace) -> int:
    from mjtraction.studies.sweep import (
        Grid,
        SweepError,
        check_output_path,
        plot_stability_map,
        save_outputs,
        sweep,
    )

    out = Path(args.out)
    if out.suffix.lower() not in (".nc", ".parquet", ".csv"):
        raise UsageError(f"--out must end in .nc, .parquet or .csv, got {args.out!r}")
    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    for name in ("chunk_size", "workers"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    if args.retries < 0:
        raise UsageError(f"--retries must be >= 0, got {args.retries}")
    check_scheduler_options(args)
    if args.engine == "mujoco" and args.contact == "native":
        raise UsageError("--contact native is not batched: sweeps inject --friction")
    args.contact = None if args.engine == "analytic" else args.contact
    case, _ = case_and_options(args)
    grid = Grid.parse(args.grid)
    sizing.check_work(grid.size, args.max_cases, "cases", "--max-cases", "--grid")
    if args.plot is not None:
        varying = [n for n, v in grid.axes if len(v) > 1]
        if len(varying) != 2:
            raise UsageError(
                f"--plot needs exactly two grid axes with several values, got {varying}"
            )
        x = "x_r" if "x_r" in varying else varying[-1]
        y = next(n for n in varying if n != x)
    check_output_path(out, "--out")
    if args.plot is not None:
        check_output_path(args.plot, "--plot")
    try:
        ds = sweep(
            case,
            grid,
            engine=args.engine,
            scheduler=args.scheduler,
            workers=args.workers,
            chunk_size=args.chunk_size,
            store=args.store,
            retries=args.retries,
            progress=not args.no_progress,
            connect_timeout=args.connect_timeout,
            worker_timeout=args.worker_timeout,
        )
    except SweepError as e:
        print(f"mjtraction sweep: {e}", file=sys.stderr)
        return 1
    fig = None
    if args.plot is not None:  # the figure is made before anything is written
        fig = plot_stability_map(ds, x=x, y=y, title=f"{args.engine}: outcome over {y} × {x}")
    try:
        save_outputs(ds, out, fig, args.plot)
    except OSError as e:
        written = "nothing written" if not out.exists() else f"{out} left as it was"
        print(f"mjtraction sweep: cannot write the outputs ({e}); {written}", file=sys.stderr)
        return 1
    from mjtraction.studies.sweep import OUTCOMES

    counts = {k: int((ds["outcome"].values == k).sum()) for k in OUTCOMES}
    if not counts["failed"]:
        del counts["failed"]
    wrote = f"{out} and {args.plot}" if args.plot is not None else f"{out}"
    print(
        ", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {grid.size} cases; wrote {wrote}"
    )
    if "failed" in counts:  # one line: the first failure's reason (every one is in the file)
        first = str(ds["reason"].values[ds["outcome"].values == "failed"].ravel()[0])
        print(f"mjtraction sweep: {counts['failed']} cases failed, e.g. {first}", file=sys.stderr)
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    import dataclasses
    import time

    from mjtraction.paper import Settings, check_out_dir, reproduce

    check_out_dir(args.out)  # ValueError (exit 2) before any work
    if args.fps < 1:
        raise UsageError(f"--fps must be >= 1, got {args.fps}")
    base = Settings.quick_settings() if args.quick else Settings()
    settings = dataclasses.replace(
        base,
        engines=("analytic",) if args.analytic_only else ("analytic", "mujoco"),
        videos=not args.no_videos,
        gl=args.gl,
        fps=args.fps if args.fps != 30 or not args.quick else base.fps,
    )
    t0 = time.perf_counter()
    rep = reproduce(args.out, settings, progress=not args.no_progress)
    agree = {k: sum(c.agree == k for c in rep.claims) for k in ("yes", "approximately", "no")}
    for note in rep.notes:
        print(f"note: {note}", file=sys.stderr)
    print(
        f"{len(rep.claims)} claims: {agree['yes']} agree, {agree['approximately']} "
        f"approximately, {agree['no']} do not; {len(rep.files)} files in {args.out} "
        f"({time.perf_counter() - t0:.0f} s); open {rep.files['report_html']}"
    )
    return 0


def cmd_view(args: argparse.Namespace) -> int:

    os.environ.setdefault("MUJOCO_GL", "glfw")  # the viewer is GLFW's, before mujoco loads
    from mjtraction.render.viewer import view

    if not (args.speed > 0):
        raise UsageError(f"--speed must be > 0, got {args.speed}")
    if args.engine != "mujoco":
        raise UsageError("view runs the MuJoCo cart: --engine must be mujoco")
    case, options = case_and_options(args)
    try:
        res = view(case, speed=args.speed, **options)
    except RuntimeError as e:
        print(f"mjtraction view: {e}", file=sys.stderr)
        return 1
    print(f"viewed {res.t:g} s, x = {res.x:.6g} m for step {case.x_r:g} m ({res.stopped})")
    # GLFW's terminate, run by an atexit hook at interpreter exit, crashes under Xvfb and
    # Mesa (glfw/glfw#2299, #1146): the session is over and reported, so leave without it.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def cmd_video(args: argparse.Namespace) -> int:
    from mjtraction.render import RenderError, VideoSettings, use_gl, write_comparison, write_video

    out = Path(args.out)
    if out.suffix.lower() != ".mp4":
        raise UsageError(f"--out must end in .mp4, got {args.out!r}")
    check_output_path(out, "--out")
    settings = VideoSettings(
        width=args.width,
        height=args.height,
        fps=args.fps,
        speed=args.speed,
        charts=not args.no_charts,
    )
    case, options = case_and_options(args)
    second = _compare_case(args, case, options) if args.compare is not None else None
    for c in (case,) if second is None else (case, second[0]):
        _check_frames(c.duration, settings.fps, settings.speed)
    try:
        use_gl(args.gl)  # before anything imports mujoco: it reads MUJOCO_GL at import
    except RenderError as e:
        print(f"mjtraction video: {e}", file=sys.stderr)
        return 1
    # Memory: the simulations (SciPy, numba: about 150 MB) and the strip charts (matplotlib)
    # run in forked children that exit before rendering starts, so this process holds the
    # renderer alone: peak RSS about 190 MB instead of 370 (scripts/bench_video.py --memory).
    from mjtraction.render import draw_charts
    from mjtraction.studies.pools import in_child

    runs = [(case, args.engine, options)]
    if second is not None:
        runs.append((second[0], second[2], second[1]))
    simulated = in_child(_simulate_all, runs)
    trajs = [traj for traj, _ in simulated]
    charts = in_child(draw_charts, trajs, settings)
    size = f"{settings.width}×{settings.height}, {settings.fps} fps"
    try:
        if second is None:
            write_video(trajs[0], out, settings, None if charts is None else charts[0])
            said = f"{simulated[0][1]}: wrote {out} ({size}"
        else:
            labels = second[3]
            write_comparison(trajs, out, settings, labels, charts)
            said = (
                f"{labels[0]}: {simulated[0][1]}; {labels[1]}: {simulated[1][1]}; wrote {out} "
                f"(two cases side by side, each {size}"
            )
    except RenderError as e:
        print(f"mjtraction video: {e}", file=sys.stderr)
        return 1
    print(f"{said}, {trajs[0].t[-1]:g} s at {settings.speed:g}× speed)")
    return 0


def _simulate_all(runs: list[tuple[Any, str, dict]]) -> list[tuple[Any, str]]:
    """(trajectory, outcome) of each (case, engine, options): for ``video``'s child process."""
    from mjtraction.analysis.describing import outcome

    trajs = [simulate(case, engine, **options) for case, engine, options in runs]
    return [(traj, outcome(traj)) for traj in trajs]


MAX_FRAMES = 36_000  # 20 minutes at 30 fps: minutes of rendering at 960×432


def _check_frames(duration: float, fps: int, speed: float) -> None:
    """Refuse before any work a video of more than MAX_FRAMES frames (duration·fps/speed + 1:
    a tiny --speed would render for hours, or overflow)."""
    frames = duration * fps / speed  # finite > 0 inputs; may overflow to inf
    if not frames + 1 <= MAX_FRAMES:
        raise UsageError(
            f"--duration {duration:g} s at --fps {fps} and --speed {speed:g} makes "
            f"{frames + 1:.3g} frames; at most {MAX_FRAMES} (raise --speed or lower --fps)"
        )


class _CompareParser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse would exit; report it as bad input instead
        raise UsageError(f"--compare: {message}")


def _compare_case(args: argparse.Namespace, case, options: dict):
    """The second case of ``video --compare KEY=VALUE ...``: the first one's options with
    those replaced. Returns (case, engine options, engine, (label 1, label 2))."""
    import copy

    from mjtraction.cli.options import add_case_options

    parser = _CompareParser(prog="mjtraction video --compare", add_help=False)
    add_case_options(parser, duration=args.duration)
    actions = {s[2:]: a for a in parser._actions for s in a.option_strings if s.startswith("--")}
    tokens, keys = [], []
    for item in args.compare:
        key, eq, value = item.partition("=")
        key = key.strip().lstrip("-").replace("_", "-")
        if key not in actions:
            raise UsageError(
                f"--compare: {key!r} is not a case option; KEY=VALUE takes one of "
                f"{', '.join(sorted(actions))}"
            )
        if key in keys:
            raise UsageError(f"--compare: {key} is given twice")
        keys.append(key)
        tokens.append(f"--{key}={value}" if eq else f"--{key}")
    args2 = parser.parse_args(tokens, namespace=copy.copy(args))
    case2, options2 = case_and_options(args2)
    if case2 == case and options2 == options and args2.engine == args.engine:
        raise UsageError(f"--compare {' '.join(args.compare)} leaves the case as it was")

    def label(ns: argparse.Namespace) -> str:
        return "  ".join(f"{k}={getattr(ns, actions[k].dest)}" for k in keys)

    return case2, options2, args2.engine, (label(args), label(args2))


# --------------------------------------------------------------------------- parser


def cmd_prove(args: argparse.Namespace) -> int:
    """prove: the largest step from rest proved to converge (mjtraction.analysis.regions)."""
    from mjtraction.analysis.scope import PROVE

    case, _ = case_and_options(args)
    PROVE.check(case, given_options(args))  # ValueError (exit 2) naming what it drops
    from mjtraction.analysis.regions import prove_case

    try:
        cert = prove_case(case, criterion=args.criterion)
    except ImportError as e:
        raise UsageError(str(e)) from None
    if cert is None:
        print(f"nothing proved ({args.criterion}): no certificate found for this loop")
        return 0
    sec = cert.sector
    print(
        f"proved ({cert.criterion}): every step |x_r| <= {cert.x_r_max:.6g} m from rest "
        f"converges; certificate: q = {cert.q:.4g} s, friction sector [{sec.lower:.4g}, "
        f"{sec.upper:.4g}] 1/s over |v_s| <= {sec.v_max:.4g} m/s, drive range {cert.u_range:.4g} "
        f"m/s², LMI margin {cert.margin:.3g} (docs/stability.md)"
    )
    if case.x_r or case.v0:
        verdict = "inside" if cert.proves_start(case.x_r, case.v0) else "outside"
        start = f" from --v0 {case.v0:g} m/s" if case.v0 else ""
        print(f"--step {case.x_r:g}{start} is {verdict} the proved region")
    return 0
