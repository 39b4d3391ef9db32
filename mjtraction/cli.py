"""The ``mjtraction`` command line. Exit status: 0 ok, 1 simulation failure, 2 bad input.

Each subcommand is a ``_cmd_<name>(args)`` function plus a parser block in ``build_parser``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .atomic import save_figure
from .case import Case
from .engines import ENGINES, simulate
from .errors import SimulationError
from .friction import FRICTION_MODELS


class UsageError(Exception):
    """Bad input found after parsing; reported with exit status 2."""


# --------------------------------------------------------------------------- shared options
def _add_case_options(p: argparse.ArgumentParser, *, duration: float) -> None:
    g = p.add_argument_group("plant and engine")
    g.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        default="analytic",
        help="analytic: eqs. (15)-(17) with SciPy; mujoco: the MJCF cart (default: %(default)s)",
    )
    g.add_argument(
        "--contact",
        choices=("injected", "native"),
        default=None,
        help="mujoco only: 'injected' (default) applies --friction through a passive "
        "callback; 'native' uses MuJoCo's contact friction (mu from --g-mu-max) "
        "and refuses --friction",
    )
    g.add_argument(
        "--c",
        type=float,
        default=1.0,
        metavar="C",
        help="inertia ratio c = 1 + m r²/J, >= 1 (default: %(default)s)",
    )
    g.add_argument(
        "--g-mu-max",
        type=float,
        default=1.0,
        metavar="A",
        help="friction-limited acceleration g·μmax [m/s²] (default: %(default)s)",
    )
    g.add_argument(
        "--u-max",
        type=float,
        default=None,
        metavar="U",
        help="saturation |u| <= U of the drive u = rτ/J [m/s²] (default: none)",
    )
    g = p.add_argument_group("models (SPEC = name or name:key=value,...)")
    g.add_argument(
        "--friction",
        default=None,
        metavar="SPEC",
        help=f"plant friction: {', '.join(FRICTION_MODELS)}; every SPEC takes scale "
        "(× g·μmax); soft-coulomb takes sharpness (default: coulomb)",
    )
    g.add_argument(
        "--controller",
        default="pd",
        metavar="SPEC",
        help="pd (G1, G2; eq. 18), slip (G1, G2, G3; eq. 22) or torque (u: an open-loop "
        "drive [m/s²]) (default: pd with G1=1, G2=1.414; slip defaults G1=1, G2=4, G3=25)",
    )
    g.add_argument(
        "--observer",
        default=None,
        metavar="SPEC",
        help="slip observer (24)-(25): a static friction SPEC plus K1, K2, e.g. "
        "soft-coulomb:scale=0.8,K2=1; the controller then uses the estimate",
    )
    g = p.add_argument_group("run")
    g.add_argument(
        "--step",
        type=float,
        default=1.0,
        metavar="XR",
        help="step command x_r [m] (default: %(default)s)",
    )
    g.add_argument(
        "--duration",
        type=float,
        default=duration,
        metavar="T",
        help="simulated time [s] (default: %(default)s)",
    )
    g.add_argument(
        "--output-dt",
        type=float,
        default=None,
        metavar="DT",
        help="output sampling interval [s] (default: "
        + ", ".join(f"{e.name} {e.output_dt:g}" for e in ENGINES.values())
        + ")",
    )
    g.add_argument(
        "--physics-dt",
        type=float,
        default=None,
        metavar="DT",
        help="mujoco only: physics time step [s], dividing --output-dt and --control-dt "
        "(default: 0.001)",
    )
    g.add_argument(
        "--control-dt",
        type=float,
        default=None,
        metavar="DT",
        help="the controller's sample period [s] with zero-order hold (default: continuous "
        "on the analytic engine, every physics step on mujoco)",
    )
    g.add_argument(
        "--dt",
        type=float,
        default=None,
        metavar="DT",
        help="deprecated: --output-dt, and on mujoco --physics-dt too (the old meaning)",
    )


def _case_and_options(args: argparse.Namespace) -> tuple[Case, dict]:
    options: dict = {}
    friction = args.friction
    if args.engine == "mujoco":
        options["contact"] = args.contact or "injected"
        if options["contact"] == "native" and friction is not None:
            raise UsageError(
                "--friction cannot be used with --contact native: MuJoCo's own contact "
                "friction applies (set its level with --g-mu-max); use --contact injected "
                "to apply a friction model"
            )
    elif args.contact is not None:
        raise UsageError("--contact applies only to --engine mujoco")
    engine = ENGINES[args.engine]
    output_dt = args.output_dt
    if args.dt is not None:
        if args.output_dt is not None or args.physics_dt is not None:
            raise UsageError("--dt is the old name of --output-dt: give one of them")
        print("mjtraction: --dt is deprecated; use --output-dt (and --physics-dt)", file=sys.stderr)
        output_dt = args.dt
        if args.engine == "mujoco":
            options["physics_dt"] = args.dt
    if args.physics_dt is not None:
        if args.engine != "mujoco":
            raise UsageError("--physics-dt applies only to --engine mujoco")
        options["physics_dt"] = args.physics_dt
    case = Case.from_specs(
        c=args.c,
        g_mu_max=args.g_mu_max,
        friction=friction or "coulomb",
        controller=args.controller,
        observer=args.observer,
        u_max=args.u_max,
        x_r=args.step,
        duration=args.duration,
        output_dt=engine.output_dt if output_dt is None else output_dt,
        control_dt=args.control_dt,
    )
    return case, options


# --------------------------------------------------------------------------- subcommands
def _cmd_simulate(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".npz"):
        raise UsageError(f"--out must end in .csv or .npz, got {args.out!r}")
    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    case, options = _case_and_options(args)
    traj = simulate(case, args.engine, **options)
    from .analysis import outcome

    traj.save(out)
    if args.plot is not None:
        from .plots import plot_trajectory

        fig = plot_trajectory(traj, title=f"{args.engine}: step {case.x_r:g}")
        save_figure(fig, args.plot)
    print(
        f"{outcome(traj)}: x({traj.t[-1]:g} s) = {traj.x[-1]:.6g} m for step {case.x_r:g} m; "
        f"wrote {out}"
    )
    return 0


def _cmd_critical_step(args: argparse.Namespace) -> int:
    from .analysis import critical_step

    case, options = _case_and_options(args)
    if args.rtol <= 0 or args.rtol >= 1:
        raise UsageError(f"--rtol must be in (0, 1), got {args.rtol}")
    value = critical_step(case, args.engine, rtol=args.rtol, start=args.start, **options)
    print(f"largest converging step for {args.engine} (relative width {args.rtol:g}):")
    print(f"{value:.6g}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    try:
        return _sweep(args)
    except KeyboardInterrupt as e:  # SweepInterrupted says what the store kept
        print(f"mjtraction sweep: {e or 'interrupted'}", file=sys.stderr)
        return 130


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import (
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
    if not args.connect_timeout > 0:
        raise UsageError(f"--connect-timeout must be > 0 [s], got {args.connect_timeout}")
    if args.engine == "mujoco" and args.contact == "native":
        raise UsageError("--contact native is not batched: sweeps inject --friction")
    args.contact = None if args.engine == "analytic" else args.contact
    case, _ = _case_and_options(args)
    grid = Grid.parse(args.grid)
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
    counts = {
        k: int((ds["outcome"].values == k).sum()) for k in ("converged", "diverged", "undecided")
    }
    wrote = f"{out} and {args.plot}" if args.plot is not None else f"{out}"
    print(
        ", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {grid.size} cases; wrote {wrote}"
    )
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import dataclasses
    import time

    from .paper import Settings, check_out_dir, reproduce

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


def _cmd_view(args: argparse.Namespace) -> int:
    import os

    os.environ.setdefault("MUJOCO_GL", "glfw")  # the viewer is GLFW's, before mujoco loads
    from .viewer import view

    if not (args.speed > 0):
        raise UsageError(f"--speed must be > 0, got {args.speed}")
    if args.engine != "mujoco":
        raise UsageError("view runs the MuJoCo cart: --engine must be mujoco")
    case, options = _case_and_options(args)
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


def _cmd_video(args: argparse.Namespace) -> int:
    from .render import RenderError, VideoSettings, use_gl, write_video

    out = Path(args.out)
    if out.suffix.lower() != ".mp4":
        raise UsageError(f"--out must end in .mp4, got {args.out!r}")
    settings = VideoSettings(width=args.width, height=args.height, fps=args.fps, speed=args.speed)
    try:
        use_gl(args.gl)  # before anything imports mujoco: it reads MUJOCO_GL at import
    except RenderError as e:
        print(f"mjtraction video: {e}", file=sys.stderr)
        return 1
    case, options = _case_and_options(args)
    traj = simulate(case, args.engine, **options)
    try:
        write_video(traj, out, settings)
    except RenderError as e:
        print(f"mjtraction video: {e}", file=sys.stderr)
        return 1
    from .analysis import outcome

    print(
        f"{outcome(traj)}: wrote {out} ({settings.width}×{settings.height}, {settings.fps} fps, "
        f"{traj.t[-1]:g} s at {settings.speed:g}× speed)"
    )
    return 0


# --------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjtraction",
        description="Traction control of a friction-driven cart (Friedland, Aspects of "
        "Traction Control) on an analytic model and in MuJoCo.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "simulate",
        help="run one step response and write its signals",
        description="Run one step response; write columns t, x, v, v_s, u, f "
        "(and v_s_hat with an observer).",
    )
    _add_case_options(p, duration=30.0)
    p.add_argument(
        "--out", required=True, metavar="FILE", help="output file, .csv (header row) or .npz"
    )
    p.add_argument("--plot", default=None, metavar="FILE.png", help="also plot the run")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "critical-step",
        help="largest step command that still converges",
        description="Bisect on simulations for the largest step x_r that converges, as "
        "mjtraction.analysis.outcome decides it (a certificate of convergence on the analytic "
        "engine where one exists, runs lengthened while undecided; otherwise the final 20%% "
        "of the run within 1%% of the step). The number is printed alone on the last line.",
    )
    _add_case_options(p, duration=60.0)
    p.add_argument(
        "--rtol",
        type=float,
        default=1e-4,
        help="relative width of the bracket (default: %(default)s)",
    )
    p.add_argument("--start", type=float, default=1.0, help="first step tried [m]")
    p.set_defaults(func=_cmd_critical_step)

    p = sub.add_parser(
        "sweep",
        help="outcome and metrics over a grid of parameters (stability maps)",
        description="Run every case of a parameter grid around the case given by the "
        "other options; write one row per case: outcome (converged/diverged/undecided, "
        "as critical-step judges it) and settling_time [s], overshoot [-], peak_slip "
        "[m/s], peak_u [m/s²], final_error [m]. Chunks run on a local process pool, or on "
        "a Dask cluster with --scheduler; with --store an interrupted sweep resumes. "
        "Everything (options, grid values, output paths, store) is checked before any "
        "work; at most 1,000,000 cases. Exit status: 0 ok, 1 chunks failed or could not be "
        "stored, 2 bad input, 130 interrupted (finished chunks stay in --store).",
    )
    _add_case_options(p, duration=60.0)
    p.add_argument(
        "--grid",
        action="append",
        required=True,
        metavar="NAME=VALUES",
        help="one grid axis (repeat for more): NAME is x_r or part.field with part "
        "plant, friction, controller or observer (e.g. controller.G2, friction.scale, "
        "observer.scale, observer.K2, controller.u_max); VALUES is a:b:n (n points), "
        "log:a:b:n (log-spaced) or v1,v2,...",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="results: .nc, .parquet or .csv")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="also draw the map")
    p.add_argument("--chunk-size", type=int, default=256, help="cases per task (default: 256)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: CPUs)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address (tcp://host:8786) instead of local processes",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="how long to try to reach --scheduler [s] (default: %(default)s)",
    )
    p.add_argument(
        "--store",
        default=None,
        metavar="DIR",
        help="save finished chunks here (each checked against its own cases when "
        "reused); rerun the same command to resume",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=2,
        help="resubmissions of a failing chunk (default: %(default)s; bad input is not retried)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser(
        "reproduce",
        help="the paper's Figures 5-9, describing function vs simulation, videos, report",
        description="Run the paper's case study on both engines and write the figures, "
        "the Fig. 6/7 videos and report.md/report.html (each claim of the paper beside "
        "what this run measured) into DIR.",
    )
    p.add_argument(
        "--out",
        default="out",
        metavar="DIR",
        help="output folder (default: out), replaced whole when the run completes",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="fast check: small map, coarse critical steps, 2 s tiny videos",
    )
    p.add_argument("--analytic-only", action="store_true", help="skip the MuJoCo engine")
    p.add_argument("--no-videos", action="store_true", help="figures and report only")
    p.add_argument(
        "--gl",
        choices=("egl", "osmesa"),
        default=None,
        help="MuJoCo GL backend for the videos (default: $MUJOCO_GL, else egl)",
    )
    p.add_argument("--fps", type=int, default=30, help="video frame rate (default: 30)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser(
        "video",
        help="render an MP4 of one step response off-screen",
        description="Simulate a case (same options as simulate) and replay it in MuJoCo's "
        "off-screen renderer: the camera follows the cart, a red gate marks x_r, the "
        "wheels turn red with slip, and a text line shows t, x and v_s.",
    )
    _add_case_options(p, duration=30.0)
    p.add_argument("--out", required=True, metavar="FILE.mp4", help="output video")
    p.add_argument("--fps", type=int, default=30, help="frames per second (default: 30)")
    p.add_argument("--width", type=int, default=640, help="frame width [px], even")
    p.add_argument("--height", type=int, default=360, help="frame height [px], even")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per video second")
    p.add_argument(
        "--gl",
        choices=("egl", "osmesa"),
        default=None,
        help="MuJoCo GL backend (default: $MUJOCO_GL, else egl); set before mujoco loads",
    )
    p.set_defaults(func=_cmd_video)

    p = sub.add_parser(
        "view",
        help="run a case live in MuJoCo's interactive viewer",
        description="Run a case (same options as simulate, on the MuJoCo cart) in real time "
        "in mujoco.viewer, from the MJCF's track camera, the wheels red with slip. Needs a "
        "display (on a server: xvfb-run mjtraction view ...).",
    )
    _add_case_options(p, duration=30.0)
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second")
    p.set_defaults(func=_cmd_view, engine="mujoco")

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (UsageError, ValueError) as e:
        print(f"mjtraction {args.command}: error: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"mjtraction {args.command}: simulation failed: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
