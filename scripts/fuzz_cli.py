"""Fuzz every ``mjtraction`` command in-process, with full-disk and too-long-name targets.

    python scripts/fuzz_cli.py --runs 1000 --seed 0      # the issue's >= 1,000-run check

Each example is one command line drawn by :func:`example` from a seeded RNG: every command
(simulate, critical-step, sweep, video, scenario list/run, bench-control, prove,
proved-map, atlas, reproduce, view) with the newer options (roads, vehicles, sensors,
actuator, every controller, estimator), mostly valid and small (so that they run and write),
sometimes with a bad value, and each output path one of :data:`TARGETS`: a fine name, a
255-byte name (the longest a file system takes: the temporary name beside it is longer), a
256-byte one, a missing folder, a file where a folder is wanted, or a *full disk* (every
write to a regular file raises ENOSPC: :func:`full_disk`, in-process, since a small tmpfs
needs root). :func:`check` then asks: exit status 0, 1 or 2; no exception out of ``main``
and no "Traceback" on stderr; a failure says why; no temporary file left; all the
outputs on exit 0 and none of them otherwise; no example past ``LIMIT_S``.

Stand-ins, so that a run takes seconds: the video renderer writes its file through the same
atomic path without rendering (tests/test_fuzz_commands.py renders for real), the atlas's
bisections return fixed rows (its table, Markdown, figure and folder are written for real),
and reproduce is fuzzed on its checks only (a valid reproduce runs for a minute).
tests/test_fuzz_every_command.py runs 50 examples of this in the suite.
"""

from __future__ import annotations

import argparse
import builtins
import contextlib
import errno
import io
import os
import random
import signal
import stat
import sys
import tempfile
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

LIMIT_S = 120  # one example, wall clock [s] (the largest valid draws take ~10 s, loaded)
TARGETS = ("ok", "ok", "ok", "ok", "255", "256", "missing", "parent-file", "full")
FULL_TARGETS = ("full",)  # targets that fake the full disk for the whole example

CONTROLLERS = ["pd", "pd:G1=1,G2=2", "slip", "slip:G3=10", "torque:u=0.5", "tcs", "abs",
               "smc", "es", "mpc", "brake", "torque:times=1", "bogus", "pd:G1=nan"]  # fmt: skip
SAMPLED = {"tcs", "abs", "smc", "es", "mpc"}
FRICTIONS = ["coulomb", "soft-coulomb", "lugre", "adhesion", "hysteresis", "friedland",
             "coulomb:scale=0.8", "soft-coulomb:sharpness=1e300", "lugre:sigma0=1e300",
             "coulomb:stick_rate=1e300", "nope"]  # fmt: skip
ROADS = ["uniform", "patch:start=1,length=2,scale=0.3", "bogus:x=1", "patch:start=nan"]
SENSORS = ["ideal", "noise_x=0.001", "delay=0.01", "delay=1e300", "quant_x=0.001", "x=1"]
ACTUATORS = ["ideal", "lag=0.01", "rate=100", "lag=-1"]
VEHICLES = ["cart", "cart4", "cart4:mass=nan", "boat"]
SCENARIOS = ["brake-dry", "brake-wet", "hill-start", "mu-jump", "split-mu-brake", "nope"]


class Hang(BaseException):
    """An example ran past LIMIT_S (a BaseException: no command may swallow it)."""


@contextlib.contextmanager
def time_limit(seconds: float):
    def ring(signum, frame):
        raise Hang(f"no exit within {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# ------------------------------------------------------------------ the full disk
class _FullFile:
    """A file open for writing on a full disk: created, but every write raises ENOSPC."""

    def __init__(self, f):
        self._f = f

    def write(self, *a):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self._f.name)

    writelines = write

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()

    def __iter__(self):
        return iter(self._f)


@contextlib.contextmanager
def full_disk():
    """While inside: writes to regular files through open() or os.write raise ENOSPC (the
    file is still created, as on a real full disk); pipes, ttys and fds 0-2 work."""
    real_open, real_write = builtins.open, os.write

    def fake_open(file, mode="r", *a, **k):
        f = real_open(file, mode, *a, **k)
        if isinstance(file, int) or not any(c in mode for c in "wax+"):
            return f
        return _FullFile(f)

    def fake_write(fd, data):
        if fd > 2 and stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    builtins.open = io.open = fake_open
    os.write = fake_write
    try:
        yield
    finally:
        builtins.open = io.open = real_open
        os.write = real_write


# ------------------------------------------------------------------ examples
@dataclass
class Example:
    argv: list[str]  # with {name} placeholders for the outputs
    outputs: dict[str, str] = field(default_factory=dict)  # name: suffix ('/' a folder)
    target: str = "ok"  # how the outputs' paths are broken (TARGETS)


def _case_opts(rng: random.Random, *, step: bool = True, sampled_ok: bool = True) -> list[str]:
    args = ["--duration", rng.choice(["0.5", "1", "2", "1", "-1", "nan"])]
    if step and rng.random() < 0.3:
        args += ["--step", rng.choice(["0.5", "2", "1e300", "0"])]
    ctrl = rng.choice(CONTROLLERS) if rng.random() < 0.5 else None
    if ctrl:
        args += ["--controller", ctrl]
        if ctrl.split(":")[0] in SAMPLED and rng.random() < 0.9:
            args += ["--control-dt", "0.01"]
    for opt, values, p in (("--friction", FRICTIONS, 0.3), ("--road", ROADS, 0.15),
                           ("--sensors", SENSORS, 0.15), ("--actuator", ACTUATORS, 0.15),
                           ("--vehicle", VEHICLES, 0.1),
                           ("--grade", ["5", "-3", "1e9"], 0.1),
                           ("--v0", ["1", "-2", "1e9"], 0.05)):  # fmt: skip
        if rng.random() < p:
            args += [opt, rng.choice(values)]
    if sampled_ok and "--sensors" in args and "--control-dt" not in args and rng.random() < 0.8:
        args += ["--control-dt", "0.01"]
    if rng.random() < 0.2:
        args += ["--engine", "mujoco"]
    return args


def example(rng: random.Random) -> Example:
    """One command line of any command, with its outputs."""
    cmd = rng.choice(["simulate", "simulate", "critical-step", "sweep", "video", "scenario-list",
                      "scenario-run", "scenario-run", "bench-control", "prove", "proved-map",
                      "atlas", "reproduce", "view"])  # fmt: skip
    target = rng.choice(TARGETS)
    if cmd == "simulate":
        argv = ["simulate", *_case_opts(rng), "--no-progress", "--out", "{out}"]
        outputs = {"out": rng.choice([".csv", ".nc", ".parquet", ".npz", ".txt"])}
        if rng.random() < 0.3:
            argv += ["--plot", "{plot}"]
            outputs["plot"] = ".png"
    elif cmd == "critical-step":
        argv = ["critical-step", *_case_opts(rng, step=False), "--no-progress",
                "--rtol", rng.choice(["0.3", "0.3", "1e-12", "0"])]  # fmt: skip
        outputs = {}
    elif cmd == "sweep":
        argv = ["sweep", "--duration", rng.choice(["0.5", "1"]), "--workers", "1",
                "--no-progress", "--grid", rng.choice(["x_r=1,2", "x_r=1:2:3", "x_r=1:2:1e6",
                                                       "controller.G2=1,2"]),
                "--out", "{out}"]  # fmt: skip
        outputs = {"out": rng.choice([".csv", ".nc", ".parquet"])}
        if rng.random() < 0.3:
            argv += ["--store", "{store}"]
            outputs["store"] = "/"
    elif cmd == "video":
        argv = ["video", "--duration", "0.5", "--fps", rng.choice(["2", "0"]), "--width", "64",
                "--height", "48", "--no-charts", "--out", "{out}"]  # fmt: skip
        outputs = {"out": ".mp4"}
    elif cmd == "scenario-list":
        argv = ["scenario", "list", *rng.choice([[], ["--json"], ["--bogus"]])]
        outputs = {}
    elif cmd == "scenario-run":
        # MuJoCo: the analytic engine takes 7-18 s of CPU a scenario (LSODA through the
        # road's and the law's switching), MuJoCo 1-2 s
        name = rng.choice(SCENARIOS)
        engine = "analytic" if name == "brake-dry" and rng.random() < 0.2 else "mujoco"
        argv = ["scenario", "run", name, "--engine", engine, "--no-progress", "--out", "{out}"]
        outputs = {"out": rng.choice([".json", ".json", ".txt"])}
        if rng.random() < 0.3:
            argv += ["--controller", rng.choice(CONTROLLERS)]
        if rng.random() < 0.4:
            argv += ["--trajectory", "{traj}"]
            outputs["traj"] = rng.choice([".csv", ".npz"])
    elif cmd == "bench-control":
        argv = ["bench-control", "--engines", rng.choice(["mujoco", "mujoco", "bogus"]),
                "--scenarios", rng.choice(["brake-dry", "mu-jump", "nope"]),
                "--controllers", rng.choice(["pd", "slip", "tcs", "nope"]), "--jobs", "1",
                "--no-progress", "--out", "{out}"]  # fmt: skip
        outputs = {"out": rng.choice([".csv", ".parquet"])}
        if rng.random() < 0.5:
            argv += ["--markdown", "{md}"]
            outputs["md"] = ".md"
    elif cmd == "prove":
        argv = [
            "prove",
            "--criterion",
            rng.choice(["popov", "circle"]),
            "--no-progress",
            *rng.choice([[], ["--step", "0.5"], ["--controller", "slip"], ["--c", "nan"]]),
        ]
        outputs = {}
    elif cmd == "proved-map":
        argv = ["proved-map", "--steps", rng.choice(["1:2:2", "1:2:100000", "a"]),
                "--gains", "1:2:2", "--no-progress", "--out", "{out}"]  # fmt: skip
        outputs = {"out": ".png"}
        if rng.random() < 0.5:
            argv += ["--csv", "{csv}", "--markdown", "{md}"]
            outputs |= {"csv": ".csv", "md": ".md"}
    elif cmd == "atlas":
        argv = [
            "atlas",
            "--quick",
            "--no-progress",
            "--out",
            "{out}",
            *rng.choice([[], [], ["--impratio", "1,a"], ["--max-entries", "3"]]),
        ]
        outputs = {"out": "/"}
    elif cmd == "reproduce":  # its checks only: a valid reproduce runs for a minute
        argv = [
            "reproduce",
            "--quick",
            "--analytic-only",
            "--no-videos",
            "--no-progress",
            "--out",
            "{out}",
            *rng.choice([["--fps", "0"], ["--fps", "-3"], ["--gl", "x"]]),
        ]
        outputs = {"out": "/"}
    else:
        argv = ["view", *_case_opts(rng), "--speed", rng.choice(["1", "0", "nan"])]
        outputs = {}
    return Example(argv, outputs, target if outputs else "ok")


def _path(root: Path, target: str, name: str, suffix: str) -> Path:
    folder = suffix == "/"
    suffix = "" if folder else suffix
    if target in ("ok", "full"):
        return root / f"{name}{suffix}"
    if target == "missing":
        return root / "missing" / f"{name}{suffix}"
    if target == "parent-file":
        (root / "afile").write_text("")
        return root / "afile" / f"{name}{suffix}"
    return root / (name[0] * (int(target) - len(suffix)) + suffix)


# ------------------------------------------------------------------ running and checking
@contextlib.contextmanager
def stand_ins():
    """The video renderer and the atlas's bisections replaced (see the module doc)."""
    import mjtraction.render as render
    import mjtraction.studies.atlas as atlas
    from mjtraction.files.atomic import atomic_path

    def fake_video(trajs, path, settings, *labels):
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"stand-in video")

    def fake_atlas(settings=None, progress=True, workers=1):
        rows = [atlas.AtlasRow("law18", "df", "", None, 2.205),
                atlas.AtlasRow("law18", "analytic", "", None, 3.281),
                atlas.AtlasRow("law18", "injected", "", None, 3.281),
                atlas.AtlasRow("law18", "native", "", None, 3.281)]  # fmt: skip
        return rows

    saved = (render.use_gl, render.write_video, render.write_comparison, atlas.run_atlas)
    render.use_gl = lambda backend=None: "egl"
    render.write_video = render.write_comparison = fake_video
    atlas.run_atlas = fake_atlas
    try:
        yield
    finally:
        render.use_gl, render.write_video, render.write_comparison, atlas.run_atlas = saved


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


def run_example(ex: Example, root: Path) -> tuple[int | None, str, list[str]]:
    """Run ``ex`` under the empty folder ``root``: (exit status or None, stderr, problems)."""
    from mjtraction.cli import main
    from mjtraction.files.atomic import TEMP_MARK

    paths = {k: _path(root, ex.target, k, s) for k, s in ex.outputs.items()}
    argv = [a.format(**{k: str(p) for k, p in paths.items()}) for a in ex.argv]
    before = _files(root)
    err_buf = io.StringIO()
    problems: list[str] = []
    code: int | None = None
    disk = full_disk() if ex.target in FULL_TARGETS else contextlib.nullcontext()
    with contextlib.redirect_stderr(err_buf), contextlib.redirect_stdout(io.StringIO()):
        try:
            with time_limit(LIMIT_S), disk:
                code = main(argv)
        except SystemExit as e:  # argparse's usage errors
            code = e.code if isinstance(e.code, int) else 2
        except Hang as e:
            problems.append(f"hang: {e}")
        except BaseException as e:  # an exception out of main is a traceback for a user
            problems.append("traceback: " + "".join(traceback.format_exception_only(e)).strip())
    err = err_buf.getvalue()
    if code is not None and code not in (0, 1, 2):
        problems.append(f"exit {code}")
    if "Traceback" in err:
        problems.append("Traceback on stderr")
    if code not in (0, None) and not err.strip():
        problems.append("failed silently")
    left = _files(root) - before
    if [p for p in left if TEMP_MARK in p.name]:
        problems.append(f"temp files left: {sorted(p.name[:40] for p in left)}")
    made = [k for k, p in paths.items() if p in left]
    if code == 0 and len(made) != len(paths):
        problems.append(f"exit 0 without outputs {sorted(set(paths) - set(made))}")
    made = [k for k in made if k != "store"]  # a failed sweep keeps its finished chunks
    if code not in (0, None) and made:
        problems.append(f"a failed command left outputs {made}")
    return code, err, [f"{p} | {' '.join(argv)[:300]} | {err.strip()[-300:]}" for p in problems]


def fuzz(runs: int, seed: int, verbose: bool = False) -> tuple[Counter, list[str]]:
    """``runs`` examples from ``seed``: (counts of exit statuses and targets, problems)."""
    import warnings

    warnings.simplefilter("ignore")  # the engines' slow-path notes: not what is fuzzed
    rng = random.Random(seed)
    counts: Counter = Counter()
    problems: list[str] = []
    with stand_ins(), tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            ex = example(rng)
            root = Path(tmp) / f"e{i}"
            root.mkdir()
            code, _, found = run_example(ex, root)
            counts[f"exit {code}"] += 1
            counts[f"target {ex.target}"] += 1
            counts[f"command {ex.argv[0]}"] += 1
            problems += found
            if verbose:
                print(f"{i:5d} exit {code} {ex.target:11s} {' '.join(ex.argv)[:100]}", flush=True)
                for p in found:
                    print("      PROBLEM", p, flush=True)
    return counts, problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    counts, problems = fuzz(args.runs, args.seed, args.verbose)
    for k in sorted(counts):
        print(f"{k}: {counts[k]}")
    print(f"{len(problems)} problems in {args.runs} runs (seed {args.seed})")
    for p in problems:
        print("PROBLEM", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
