"""The ``mjtraction`` command line. Exit status: 0 ok, 1 simulation failure, 2 bad input,
130 interrupted (Ctrl-C), 143 terminated (SIGTERM).

SIGTERM is turned into :class:`Terminated` (a KeyboardInterrupt) in the main thread, so it
takes the path Ctrl-C takes: every ``finally`` runs, temp files are removed, targets stay as
they were (or absent), a sweep saves its finished chunks.

Each subcommand is a ``cmd_<name>(args)`` function in :mod:`.commands` plus a parser block in
:func:`build_parser`; :mod:`.options` holds the options every case command shares.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import re
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from mjtraction.cli import bench, commands, sizing, stability
from mjtraction.cli.options import UsageError, add_case_options, add_scheduler_options
from mjtraction.errors import SchedulerError, SimulationError

__all__ = ["Terminated", "UsageError", "build_parser", "main"]


QUIET_HELP = "no progress output (accepted by every long command; this one shows none yet)"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is so that cleanup runs (exit status 143)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjtraction",
        description="Traction control of a friction-driven cart (Friedland, Aspects of "
        "Traction Control) on an analytic model and in MuJoCo.",
    )
    from mjtraction import __version__

    parser.add_argument("--version", action="version", version=f"mjtraction {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "simulate",
        help="run one step response and write its signals",
        description="Run one step response; write columns t, x, v, v_s, u, f "
        "(and v_s_hat with an observer).",
    )
    add_case_options(p, duration=30.0)
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="output file: .csv (header row), .npz, .nc (NetCDF, with units) or .parquet",
    )
    p.add_argument("--plot", default=None, metavar="FILE.png", help="also plot the run")
    p.add_argument("--no-progress", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=commands.cmd_simulate)

    p = sub.add_parser(
        "critical-step",
        help="largest step command that still converges",
        description="Bisect on simulations for the largest step x_r that converges, as "
        "mjtraction.analysis.describing.outcome decides it (a certificate of convergence on the "
        "analytic "
        "engine where one exists, runs lengthened while undecided; otherwise the final 20%% "
        "of the run within 1%% of the step). The number is printed alone on the last line. "
        "--step (it is searched for), --vehicle and open-loop laws are refused.",
    )
    add_case_options(p, duration=60.0)
    p.add_argument(
        "--rtol",
        type=float,
        default=1e-4,
        help="relative width of the bracket (default: %(default)s)",
    )
    p.add_argument("--start", type=float, default=1.0, help="first step tried [m]")
    sizing.add_limit(p, "--max-runs", sizing.MAX_BISECTION_RUNS, "bisection runs (--rtol)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=commands.cmd_critical_step)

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
    add_case_options(p, duration=60.0)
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
    add_scheduler_options(p, "local processes")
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
    sizing.add_limit(p, "--max-cases", sizing.MAX_SWEEP_CASES, "cases (the grid's size)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=commands.cmd_sweep)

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
    p.set_defaults(func=commands.cmd_reproduce)

    p = sub.add_parser(
        "video",
        help="render an MP4 of one step response off-screen",
        description="Simulate a case (same options as simulate) and replay it in MuJoCo's "
        "off-screen renderer: the camera follows the cart, a red gate marks x_r (an arrow "
        "at the frame's edge points to it while it is out of the picture), tick marks on "
        "the floor every 0.1 m show the wheel's spin against the ground, the wheels turn "
        "red with slip; beside the view, strip charts of x and x_r, v_s (and the "
        "observer's estimate), u up to the current time. With --compare, a second case "
        "plays beside the first: the same options with KEY=VALUE replacing some, e.g. "
        "'--controller pd --u-max 10 --step 50 --compare controller=slip' shows law (18) "
        "left and law (22) right, their charts on the same scales.",
    )
    add_case_options(p, duration=30.0)
    p.add_argument("--out", required=True, metavar="FILE.mp4", help="output video")
    p.add_argument(
        "--compare",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="render a second case beside the first: the case options above with these "
        "replaced (KEY is an option's name without the dashes: controller=slip, "
        "step=3.5, engine=mujoco, observer=soft-coulomb:scale=0.8,K2=1, ...); the video "
        "is then twice --width",
    )
    p.add_argument("--fps", type=int, default=30, help="frames per second (default: 30)")
    p.add_argument(
        "--width",
        type=int,
        default=960,
        help="one case's frame width [px], even: the 3-D view, then 40%% for the charts "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--height", type=int, default=432, help="frame height [px], even (default: %(default)s)"
    )
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per video second")
    p.add_argument("--no-charts", action="store_true", help="the 3-D view alone, no charts")
    p.add_argument(
        "--gl",
        choices=("egl", "osmesa"),
        default=None,
        help="MuJoCo GL backend (default: $MUJOCO_GL, else egl); set before mujoco loads",
    )
    p.add_argument("--no-progress", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=commands.cmd_video)

    bench.add_parsers(sub)

    p = sub.add_parser(
        "prove",
        help="the largest step proved to converge (absolute stability, Popov or circle)",
        description="Absolute stability of the reduced slip loop with the case's friction as a "
        "sector nonlinearity: a Lur'e-Postnikov Lyapunov function by LMI (Clarabel), "
        "re-checked in NumPy; prints the largest step from rest it proves and the certificate "
        "(docs/stability.md). Static friction models only; a case option the certificate does "
        "not model (--grade, --road, --sensors, ...) is refused (exit 2); --v0 is covered.",
    )
    add_case_options(p, duration=30.0)
    p.add_argument("--criterion", choices=("popov", "circle"), default="popov")
    p.add_argument("--no-progress", action="store_true", help=QUIET_HELP)
    p.set_defaults(func=commands.cmd_prove)
    stability.add_parsers(sub)

    p = sub.add_parser(
        "view",
        help="run a case live in MuJoCo's interactive viewer",
        description="Run a case (same options as simulate, on the MuJoCo cart) in real time "
        "in mujoco.viewer, from the MJCF's track camera, the wheels red with slip. Needs a "
        "display (on a server: xvfb-run mjtraction view ...).",
    )
    add_case_options(p, duration=30.0)
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second")
    p.set_defaults(func=commands.cmd_view, engine="mujoco")

    return parser


_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.IGNORECASE)


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--step -1e3`` as ``--step=-1e3``: argparse takes '-1e3' for an option otherwise."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NUMBER.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


@contextlib.contextmanager
def _sigterm_raises(seen: list[int]) -> Iterator[None]:
    """While inside: SIGTERM raises Terminated (once; a second one kills at once) and is
    noted in ``seen``. Only in the main thread (elsewhere signals cannot be set). A forked
    child (a pool worker) that inherited the handler dies of SIGTERM as it would have."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pid = os.getpid()

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if os.getpid() != pid:
            os.kill(os.getpid(), signal.SIGTERM)
            return
        seen.append(signum)
        raise Terminated("terminated (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    seen: list[int] = []
    try:
        with _sigterm_raises(seen):
            code = args.func(args)
        return 143 if seen else code  # a sweep reports its SIGTERM as an interruption
    except KeyboardInterrupt:
        what = "terminated (SIGTERM)" if seen else "interrupted"
        print(f"mjtraction {args.command}: {what}; outputs left as they were", file=sys.stderr)
        return 143 if seen else 130
    except (UsageError, ValueError) as e:
        print(f"mjtraction {args.command}: error: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"mjtraction {args.command}: simulation failed: {e}", file=sys.stderr)
        return 1
    except SchedulerError as e:  # a cluster that cannot run the work (no worker, gone)
        print(f"mjtraction {args.command}: {e}", file=sys.stderr)
        return 1
    except ImportError as e:  # an optional package missing: one line naming it, never a trace
        print(f"mjtraction {args.command}: a package is missing: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # a full disk, a name too long, ...: one line naming the path
        bad_name = e.errno == errno.ENAMETOOLONG  # the user's path: bad input (exit 2)
        what = "error: " if bad_name else ""
        where = f": {_target(e.filename)}" if e.filename else ""
        print(f"mjtraction {args.command}: {what}{e.strerror or e}{where}", file=sys.stderr)
        return 2 if bad_name else 1


_TEMP_NAME = re.compile(r"\.([^/]+?)(?:\.mjtraction-tmp-[^/]*|\.tmp-\d+-[^/]*)(?=/|$)")


def _target(filename: object) -> str:
    """The path a user gave for a temporary one written on its way (files/atomic.py's
    ``.NAME.mjtraction-tmp-...`` and paper/outdir.py's ``.DIR.tmp-PID-...``)."""
    return _TEMP_NAME.sub(r"\1", os.fsdecode(filename))  # type: ignore[arg-type]
