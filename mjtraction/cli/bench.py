"""The scenario and bench-control commands (the scenario library and the controller
benchmark: :mod:`mjtraction.studies.scenarios`, :mod:`mjtraction.studies.benchmark`)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from mjtraction.cli.options import UsageError, add_scheduler_options, check_scheduler_options
from mjtraction.files.atomic import atomic_paths, check_output_path

__all__ = ["add_parsers", "cmd_bench_control", "cmd_scenario"]


def add_parsers(sub) -> None:
    p = sub.add_parser(
        "scenario",
        help="list or run the named scenarios (hill start, ice patch, braking, ...)",
        description="The scenario library: 'list' names them, 'run NAME' runs one and prints "
        "its metrics (time to distance or stopping distance vs the ideal, peak slip, "
        "adhesion utilisation, peak jerk, effort).",
    )
    p.add_argument("action", choices=("list", "run"))
    p.add_argument("name", nargs="?", default=None, help="the scenario (for run)")
    p.add_argument("--controller", default=None, metavar="SPEC", help="default: the scenario's")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.add_argument("--out", default=None, metavar="FILE.json", help="write the metrics")
    p.add_argument(
        "--trajectory", default=None, metavar="FILE", help="also write the run (.csv .npz ...)"
    )
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress output (accepted by every long command; this one shows none yet)",
    )
    p.set_defaults(func=cmd_scenario)

    p = sub.add_parser(
        "bench-control",
        help="every controller on every scenario, both engines: a table and a figure",
        description="The controller benchmark (mjtraction.studies.benchmark): drive controllers on "
        "the "
        "accelerate scenarios, brake controllers on the braking ones, the paper's laws as "
        "baselines; writes every metric per run (CSV), a Markdown table per engine and a "
        "heat map, all or none.",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="one row per run: .csv or .parquet")
    p.add_argument("--markdown", default=None, metavar="FILE.md", help="the table per engine")
    p.add_argument("--figure", default=None, metavar="FILE.png", help="the heat map (mujoco)")
    p.add_argument(
        "--engines",
        default="analytic,mujoco",
        help="comma-separated registered engines (default: %(default)s)",
    )
    p.add_argument("--scenarios", default=None, help="comma-separated names (default: all)")
    p.add_argument(
        "--controllers", default=None, help="comma-separated labels of the default set (all)"
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="[LABEL=]SPEC",
        help="add a controller to those of --controllers: any controller SPEC, a plug-in's "
        "name or module:Name[:k=v,...] (docs/extending.md); repeatable; LABEL defaults to "
        "the SPEC",
    )
    p.add_argument(
        "--samples", type=int, default=5, help="Monte-Carlo runs per cell (default: %(default)s)"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="every run's duration [s] (default: each "
        "scenario's; shorter: a quick look whose stops and distances may be 'never')",
    )
    p.add_argument(
        "--summary", default=None, metavar="FILE", help="mean and 95 %% CI per cell and metric"
    )
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    add_scheduler_options(p, "--jobs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_bench_control)


def cmd_scenario(args: argparse.Namespace) -> int:
    from mjtraction.studies import scenarios

    if args.action == "list":
        if args.name is not None:
            raise UsageError("scenario list takes no name")
        for name in scenarios.names():
            sc = scenarios.load(name)
            print(f"{name:20s} {sc.kind:10s} {sc.description}")
        return 0
    if args.name is None:
        raise UsageError(f"scenario run needs a NAME: one of {', '.join(scenarios.names())}")
    sc = scenarios.load(args.name)
    outs = [Path(p) for p in (args.out, args.trajectory) if p is not None]
    if args.out is not None and Path(args.out).suffix.lower() != ".json":
        raise UsageError(f"--out must end in .json, got {args.out!r}")
    for p in outs:
        check_output_path(p, "--out" if str(p) == args.out else "--trajectory")
    sc.make_case(args.controller)  # a bad --controller fails here, before the run
    if sc.four_wheel and args.engine != "mujoco":
        raise UsageError(f"scenario {sc.name} runs the four-wheel cart: add --engine mujoco")
    traj, m = scenarios.run(sc, args.controller, args.engine)
    for key, val in m.items():
        print(f"{key:15s} {val:.6g}")
    if outs:
        with atomic_paths(*outs) as temps:
            i = 0
            if args.out is not None:
                Path(temps[0]).write_text(json.dumps(_jsonable(m), indent=1) + "\n")
                i = 1
            if args.trajectory is not None:
                traj.write(temps[i], Path(args.trajectory).suffix)
    return 0


def _jsonable(m: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in m.items()}


def cmd_bench_control(args: argparse.Namespace) -> int:
    from mjtraction.studies import benchmark, scenarios

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".parquet"):
        raise UsageError(f"--out must end in .csv or .parquet, got {args.out!r}")
    if out.suffix.lower() == ".parquet" or str(args.summary).lower().endswith(".parquet"):
        import importlib.util

        if importlib.util.find_spec("pyarrow") is None:
            raise UsageError("--out .parquet needs pyarrow: pip install 'mjtraction[parquet]'")
    check_scheduler_options(args)
    if args.markdown is not None and Path(args.markdown).suffix.lower() != ".md":
        raise UsageError(f"--markdown must end in .md, got {args.markdown!r}")
    if args.figure is not None and Path(args.figure).suffix.lower() != ".png":
        raise UsageError(f"--figure must end in .png, got {args.figure!r}")
    if not 1 <= args.samples <= 1000:
        raise UsageError(f"--samples must be in 1..1000, got {args.samples}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration must be a number > 0 [s], got {args.duration:g}")
    summary = None if args.summary is None else Path(args.summary)
    if summary is not None and summary.suffix.lower() not in (".csv", ".parquet"):
        raise UsageError(f"--summary must end in .csv or .parquet, got {args.summary!r}")
    if args.jobs is not None and not 1 <= args.jobs <= 256:
        raise UsageError(f"--jobs must be in 1..256, got {args.jobs}")
    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    from mjtraction.engines import ENGINES

    bad = [e for e in engines if e not in ENGINES]
    if bad or not engines:
        raise UsageError(
            f"--engines must name registered engines ({', '.join(ENGINES)}), got {args.engines!r}"
        )
    names = None
    if args.scenarios is not None:
        names = [n.strip() for n in args.scenarios.split(",") if n.strip()]
        if not names:
            raise UsageError(
                f"--scenarios names no scenario in {args.scenarios!r}; one of "
                + ", ".join(scenarios.names())
                + " (leave it out for all)"
            )
        for n in names:
            scenarios.load(n)  # names the allowed ones
    controllers = benchmark.CONTROLLERS
    if args.controllers is not None:
        want = [c.strip() for c in args.controllers.split(",") if c.strip()]
        if not want:
            raise UsageError(
                f"--controllers names no controller in {args.controllers!r}; labels: "
                + ", ".join(controllers)
                + " (leave it out for all)"
            )
        unknown = [c for c in want if c not in controllers]
        if unknown:
            raise UsageError(
                f"unknown controller label(s) {', '.join(unknown)}; allowed: "
                + ", ".join(controllers)
            )
        controllers = {c: controllers[c] for c in want}
    controllers = {**controllers, **_added(args.controller, controllers)}
    controllers = _solvable(controllers)
    paths = [out] + [Path(p) for p in (args.summary, args.markdown, args.figure) if p is not None]
    for p in paths:
        check_output_path(p, str(p))
    rows = benchmark.bench(
        controllers,
        names,
        engines,
        jobs=args.jobs,
        scheduler=args.scheduler,
        connect_timeout=args.connect_timeout,
        worker_timeout=args.worker_timeout,
        samples=args.samples,
        duration=args.duration,
        progress=not args.no_progress,
    )
    import numpy as np

    cols = benchmark.rows_to_columns(rows)
    summ = benchmark.rows_to_columns(benchmark.summarise(rows)) if summary is not None else None
    meta = _metadata(rows)
    fig = None
    if args.figure is not None:
        fig = benchmark.plot_benchmark(rows, engines[-1])
    try:
        with atomic_paths(*paths) as temps:
            _write_table(temps[0], out.suffix.lower(), cols, meta, np)
            i = 1
            if summ is not None and summary is not None:
                _write_table(temps[1], summary.suffix.lower(), summ, meta, np)
                i += 1
            if args.markdown is not None:
                text = "".join(
                    f"### {e}\n\nHeadline mean ± 95 % CI half-width (t-interval over "
                    f"{args.samples} runs) [rank where CIs separate]\n\n"
                    + benchmark.markdown_table(rows, e)
                    + "\n### What wins where\n\n"
                    + benchmark.what_wins_where(rows, e)
                    + "\n"
                    for e in engines
                )
                Path(temps[i]).write_text(text)
                i += 1
            if fig is not None:
                fig.savefig(temps[i], dpi=110)
    finally:
        if fig is not None:
            import matplotlib.pyplot as plt

            plt.close(fig)
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"bench-control: {len(rows)} runs ({failed} failed); wrote {', '.join(map(str, paths))}")
    for e in engines:
        print(f"\n{e}:\n" + benchmark.markdown_table(rows, e))
    return 0


def _added(specs: list[str], taken: dict[str, str]) -> dict[str, str]:
    """--controller's [LABEL=]SPEC each checked (made once) before any run: label -> SPEC."""
    from mjtraction.specstrings import make_controller

    out: dict[str, str] = {}
    for text in specs:
        head, eq, tail = text.partition("=")
        label, spec = (head.strip(), tail.strip()) if eq and ":" not in head else (text, text)
        if not label or not spec:
            raise UsageError(f"--controller must be [LABEL=]SPEC, got {text!r}")
        if label in taken or label in out:
            raise UsageError(f"--controller label {label!r} is taken: give LABEL=SPEC")
        make_controller(spec)  # an unknown name or a broken plug-in: one line, exit 2
        out[label] = spec
    return out


def _solvable(controllers: dict[str, str]) -> dict[str, str]:
    """The controllers whose solver is installed; each one left out is named on one line
    (mpc's QP needs clarabel, a base dependency: only a broken install lacks it)."""
    import importlib.util
    import sys

    if importlib.util.find_spec("clarabel") is not None:
        return controllers
    out = {k: v for k, v in controllers.items() if v.split(":")[0] != "mpc"}
    if not out:
        raise UsageError("no controller left to run: mpc needs clarabel (pip install clarabel)")
    for label in controllers.keys() - out.keys():
        print(
            f"bench-control: leaving out {label}: it needs clarabel (pip install clarabel)",
            file=sys.stderr,
        )
    return out


def _metadata(rows: list) -> dict[str, str]:
    """What the table files carry besides the rows: each metric's unit and each scenario's
    definition (its TOML data and vehicle), as JSON."""
    import dataclasses

    from mjtraction.studies import scenarios
    from mjtraction.studies.benchmark.metrics import UNITS

    defs = {}
    for name in dict.fromkeys(r["scenario"] for r in rows):
        sc = scenarios.load(name)
        d = dataclasses.asdict(sc)
        if not sc.four_wheel:
            d["vehicle_data"] = dataclasses.asdict(scenarios.vehicle(sc.vehicle))
        defs[name] = d
    return {"units": json.dumps(UNITS), "scenarios": json.dumps(defs, default=str)}


def _write_table(path, suffix: str, cols: dict, meta: dict[str, str], np) -> None:
    """Parquet with ``meta`` in its schema's metadata (units, scenario definitions), or a
    plain CSV (one header row: the units are the summary's ``unit`` column and the
    Parquet's metadata)."""
    if suffix == ".parquet":
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(pd.DataFrame(cols), preserve_index=False)
        merged = {
            **(table.schema.metadata or {}),
            **{k.encode(): v.encode() for k, v in meta.items()},
        }
        pq.write_table(table.replace_schema_metadata(merged), path)
    else:
        _write_csv(path, cols, np)


def _write_csv(path, cols: dict, np) -> None:
    import csv

    keys = list(cols)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for i in range(len(cols[keys[0]])):
            w.writerow([_cell(cols[k][i]) for k in keys])


def _cell(v):
    if isinstance(v, float):
        return repr(v)
    return v
