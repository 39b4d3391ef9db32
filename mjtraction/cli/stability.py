"""The stability commands: proved-map (proved / predicted / simulated boundaries of law 18,
:mod:`mjtraction.studies.provedmap`) and atlas (the critical steps four ways and over MuJoCo's
contact settings, :mod:`mjtraction.studies.atlas`)."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from mjtraction.cli import sizing
from mjtraction.cli.options import UsageError
from mjtraction.files.atomic import atomic_paths, check_output_path

__all__ = ["add_parsers", "cmd_atlas", "cmd_proved_map"]

MAX_MAP_CASES = 20_000  # a proved map larger than this is a sweep's job (mjtraction sweep)


def add_parsers(sub) -> None:
    p = sub.add_parser(
        "proved-map",
        help="law (18) over step × G2: proved, predicted and simulated boundaries",
        description="The outcome map of law (18) (G1 = 1, c = 1) over step × G2 on an engine, "
        "with the steps proved to converge (Lyapunov certificates by LMI) "
        "and the describing function's predicted critical step drawn on it "
        "(docs/stability.md). Writes the figure and, if asked, the table per G2 (CSV, "
        "Markdown), all or none; the paths are checked before any work.",
    )
    p.add_argument("--out", required=True, metavar="FILE.png", help="the figure")
    p.add_argument("--csv", default=None, metavar="FILE.csv", help="the table per G2")
    p.add_argument("--markdown", default=None, metavar="FILE.md", help="the table in Markdown")
    p.add_argument(
        "--friction",
        choices=("coulomb", "soft-coulomb", "hysteresis"),
        default="coulomb",
        help="static friction of the plant (default: %(default)s)",
    )
    p.add_argument(
        "--steps", default="0.25:8:32", metavar="a:b:n", help="step axis [m] (default: %(default)s)"
    )
    p.add_argument(
        "--gains", default="0.5:4:15", metavar="a:b:n", help="G2 axis [1/s] (default: %(default)s)"
    )
    p.add_argument(
        "--criterion",
        choices=("popov", "circle"),
        default=None,
        help="default: popov, circle for hysteresis (friction with memory)",
    )
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.add_argument("--full-search", action="store_true", help="the 25-point slip-range scan")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_proved_map)

    p = sub.add_parser(
        "atlas",
        help="law (18)'s critical step and the observer boundary four ways and over "
        "MuJoCo's contact settings",
        description="The critical step of law (18) and the observer boundary (law 22 on a 2x "
        "overestimating observer) by the describing function, the analytic engine, MuJoCo "
        "with injected friction and MuJoCo's native contact; native contact again with one "
        "setting changed at a time (impratio, solref time constant, cone, noslip iterations, "
        "time step). Each number is a critical-step bisection on runs. Writes DIR/atlas.csv, "
        "DIR/atlas.md and DIR/atlas.png, all or none (docs/atlas.md). About 5 minutes on one "
        "core with the defaults; --quick: one change per setting, law (18) only.",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (made if absent)")
    p.add_argument("--quick", action="store_true", help="a small atlas (tests, a first look)")
    for name, unit in (("impratio", "[-]"), ("solref", "[s]"), ("dt", "[s]")):
        p.add_argument(f"--{name}", default=None, metavar="V1,V2,...", help=f"values {unit}")
    p.add_argument("--cone", default=None, metavar="elliptic,pyramidal")
    p.add_argument("--noslip", default=None, metavar="N1,N2,...", help="noslip iterations")
    p.add_argument("--rtol", type=float, default=None, help="critical steps' relative bracket")
    p.add_argument(
        "--boundaries", default=None, metavar="law18,observer", help="which boundaries (both)"
    )
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default: 1)")
    sizing.add_limit(p, "--max-entries", sizing.MAX_ATLAS_ENTRIES, "entries (bisections)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_atlas)


def _suffix(path: str | None, suffix: str, flag: str) -> None:
    if path is not None and Path(path).suffix.lower() != suffix:
        raise UsageError(f"{flag} must end in {suffix}, got {path!r}")


def _axis(text: str, name: str, flag: str):
    from mjtraction.studies.sweep import Grid

    try:
        ((_, values),) = Grid.parse([f"{name}={text}"]).axes
    except ValueError as e:
        raise UsageError(f"{flag}: {e}") from None
    if len(values) < 2 or min(values) <= 0:
        raise UsageError(f"{flag} needs at least two values, all > 0, got {text!r}")
    return values


def cmd_proved_map(args: argparse.Namespace) -> int:
    _suffix(args.out, ".png", "--out")
    _suffix(args.csv, ".csv", "--csv")
    _suffix(args.markdown, ".md", "--markdown")
    steps = _axis(args.steps, "x_r", "--steps")
    gains = _axis(args.gains, "controller.G2", "--gains")
    if len(steps) * len(gains) > MAX_MAP_CASES:
        raise UsageError(
            f"--steps × --gains is {len(steps) * len(gains)} cases; at most {MAX_MAP_CASES}"
        )
    criterion = args.criterion or ("circle" if args.friction == "hysteresis" else "popov")
    if criterion == "popov" and args.friction == "hysteresis":
        raise UsageError("hysteresis has memory: the Popov criterion does not apply; use circle")
    if importlib.util.find_spec("clarabel") is None:
        raise UsageError("proved regions need clarabel (a dependency): pip install clarabel")
    outs = [args.out] + [p for p in (args.csv, args.markdown) if p is not None]
    for flag, path in (("--out", args.out), ("--csv", args.csv), ("--markdown", args.markdown)):
        if path is not None:
            check_output_path(path, flag)

    from mjtraction.studies.provedmap import proved_map

    m = proved_map(
        steps,
        gains,
        friction=args.friction,
        engine=args.engine,
        criterion=criterion,
        fast=not args.full_search,
        progress=not args.no_progress,
    )
    table = m.markdown()
    fig = m.plot()
    import matplotlib.pyplot as plt

    try:
        with atomic_paths(*outs) as temps:
            fig.savefig(temps[0], dpi=110)
            i = 1
            if args.csv is not None:
                m.frame().to_csv(temps[i], index=False)
                i += 1
            if args.markdown is not None:
                Path(temps[i]).write_text(table, encoding="utf-8")
    finally:
        plt.close(fig)
    print(table, end="")
    if "not_modelled" in m.predicted.attrs:
        print(f"no predicted step: {m.predicted.attrs['not_modelled']}")
    print(f"wrote {', '.join(outs)}")
    return 0


def _list(text: str | None, flag: str, kind):
    if text is None:
        return None
    try:
        vals = tuple(kind(v.strip()) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{flag}: expected comma-separated values, got {text!r}") from None
    if not vals:
        raise UsageError(f"{flag}: no values in {text!r}")
    return vals


def cmd_atlas(args: argparse.Namespace) -> int:
    from mjtraction.paper.outdir import building, check_out_dir
    from mjtraction.studies.atlas import (
        AtlasSettings,
        atlas_frame,
        atlas_size,
        markdown_tables,
        plot_atlas,
        run_atlas,
    )

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r} is a file; give a folder")
    if not out.exists():
        check_output_path(out, "--out")  # its parent exists and takes a new entry
    else:
        check_output_path(out / "atlas.csv", "--out")
    check_out_dir(out, "atlas")  # a folder of a user's, or another command's, is refused
    if not 1 <= args.jobs <= 64:
        raise UsageError(f"--jobs must be in 1..64, got {args.jobs}")
    changes = {
        "impratio": _list(args.impratio, "--impratio", float),
        "solref": _list(args.solref, "--solref", float),
        "dt": _list(args.dt, "--dt", float),
        "cone": _list(args.cone, "--cone", str),
        "noslip": _list(args.noslip, "--noslip", int),
        "boundaries": _list(args.boundaries, "--boundaries", str),
        "rtol": args.rtol,
    }
    changes = {k: v for k, v in changes.items() if v is not None}
    try:
        settings = AtlasSettings.quick(**changes) if args.quick else AtlasSettings(**changes)
    except ValueError as e:
        raise UsageError(str(e)) from None
    entries = atlas_size(settings)
    sizing.check_work(entries, args.max_entries, "entries", "--max-entries", "the atlas settings")
    rows = run_atlas(settings, progress=not args.no_progress, workers=args.jobs)
    table = markdown_tables(rows)
    fig = plot_atlas(rows)
    import matplotlib.pyplot as plt

    names = ("atlas.csv", "atlas.md", "atlas.png")
    try:
        with building(out, "atlas") as tmp:  # the folder whole or not at all, with its marker
            atlas_frame(rows).to_csv(tmp / names[0], index=False)
            (tmp / names[1]).write_text(table, encoding="utf-8")
            fig.savefig(tmp / names[2], dpi=110)
    finally:
        plt.close(fig)
    paths = [out / n for n in names]
    print(table, end="")
    print(f"wrote {', '.join(map(str, paths))}")
    return 0
