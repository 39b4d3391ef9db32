"""Time ``mjtraction reproduce`` phase by phase: wall and CPU time, trees interleaved.

    python scripts/bench_reproduce.py [--tree NAME=PATH ...] [--repeats 2] [--videos]

Each --tree is a checkout of mjtraction (default: this one, as 'here'); e.g. compare a
commit with ``git worktree add /tmp/old COMMIT --detach`` and ``--tree old=/tmp/old
--tree new=.``. Every repeat runs each tree once, in turn (A B A B ...: a machine that
slows down slows both), each in a fresh interpreter with that tree first on PYTHONPATH and
its own XDG_CACHE_HOME (``--cache-root``/NAME, kept between repeats: run once before
measuring so numba's disk cache is warm for every tree).

Per phase (the report's *Timings* rows) it prints min / median of the wall time [s] and of
the CPU time [s] of the process and its reaped children (the pools' workers; those a pool
kills are joined here; the controller benchmark's still read about 0 s: measure it apart).
CPU time is the robust figure on a shared
machine: other users' load stretches the wall time, not the CPU time. Videos are off
unless --videos (they render in background processes whose CPU this does not count; the
report's 'videos (background)' row is their rendering wall time).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# Runs in the child: the study and pipeline modules read a clock whose differences carry
# both the CPU time (the float) and the wall time (.wall), so the report's own timing
# points give both figures for every phase.
DRIVER = r"""
import json, os, sys, time, types

class T(float):
    def __new__(cls, cpu, wall):
        o = float.__new__(cls, cpu)
        o.wall = wall
        return o

    def __sub__(self, other):
        if isinstance(other, T):
            return T(float(self) - float(other), self.wall - other.wall)
        return float(self) - other

def clock():
    t = os.times()
    return T(t.user + t.system + t.children_user + t.children_system, time.perf_counter())

try:  # the layer layout (mjtraction.studies), else the flat one of older checkouts
    import mjtraction.studies.pools as pools
except ImportError:
    import mjtraction.pools as pools
_kill = pools.kill_pool

def kill_and_reap(pool):
    procs = list((getattr(pool, "_processes", None) or {}).values())
    _kill(pool)
    for p in procs:
        p.join()  # reaped: its CPU time joins this process's children's

pools.kill_pool = kill_and_reap
import mjtraction.paper.pipeline as pipeline
import mjtraction.paper.study as study
from mjtraction.paper import Settings, reproduce

shim = types.SimpleNamespace(**{k: getattr(time, k) for k in dir(time) if not k.startswith("_")})
shim.perf_counter = clock
study.time = pipeline.time = shim
start = clock()
rep = reproduce(sys.argv[1], Settings(videos=sys.argv[2] == "1"), progress=False)
res = {k: [getattr(v, "wall", float(v)), float(v)] for k, v in rep.timings.items()}
total = clock() - start
res["total"] = [total.wall, float(total)]
print(json.dumps(res))
"""


def run_tree(path: Path, cache: Path, videos: bool) -> dict[str, list[float]]:
    env = dict(os.environ, PYTHONPATH=str(path), XDG_CACHE_HOME=str(cache))
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(
            [sys.executable, "-c", DRIVER, str(Path(tmp) / "out"), "1" if videos else "0"],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tree", action="append", default=[], help="NAME=PATH (repeatable)")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--videos", action="store_true", help="render the videos too")
    p.add_argument("--cache-root", default=str(Path(tempfile.gettempdir()) / "bench-reproduce"))
    a = p.parse_args()
    if a.repeats < 1:
        p.error("--repeats must be >= 1")
    trees = {}
    for spec in a.tree or [f"here={Path(__file__).resolve().parents[1]}"]:
        name, sep, path = spec.partition("=")
        if not sep or not (Path(path) / "mjtraction").is_dir():
            p.error(f"--tree wants NAME=PATH to a checkout of mjtraction, got {spec!r}")
        trees[name] = Path(path).resolve()
    got: dict[str, list[dict[str, list[float]]]] = {n: [] for n in trees}
    for r in range(a.repeats):
        for name, path in trees.items():
            res = run_tree(path, Path(a.cache_root) / name, a.videos)
            got[name].append(res)
            print(f"repeat {r + 1} {name}: total {res['total'][0]:.1f} s wall, "
                  f"{res['total'][1]:.1f} s CPU", file=sys.stderr)  # fmt: skip
    phases = list(dict.fromkeys(k for runs in got.values() for res in runs for k in res))
    head = "".join(f" | {n} wall min/med | {n} CPU min/med" for n in trees)
    print(f"| phase{head} |")
    print("|---" * (1 + 2 * len(trees)) + "|")
    for ph in phases:
        cells = []
        for n in trees:
            for i in (0, 1):
                xs = [res[ph][i] for res in got[n] if ph in res]
                cells.append(f"{min(xs):.1f} / {statistics.median(xs):.1f}" if xs else "-")
        print(f"| {ph} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
