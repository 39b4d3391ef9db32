"""Tune every built-in traction/braking controller by one procedure (issue 22 item 5).

    PYTHONPATH=. python scripts/tune_controllers.py [--out scripts/tuned_controllers.json]

The procedure, the same for each: a small grid over the controller's gains (``GRIDS``), each
point run once on the MuJoCo cart on the *nominal tuning scenario* of its kind, behind the
production sensors (:func:`mjtraction.control.devices.encoders`: the wheel's encoder, and
for a launch an undriven wheel's, the two-wheel-drive car's ground-speed reference),
scored by one metric, the best point kept (a flat grid, every point within 1e-9 of the
others, tunes nothing: the defaults stay, reported as flat). The tuning scenarios
are no test or benchmark scenario: the default adhesion curve, c = 2, 1 ms sample;

- launch: μ = 0.3, from 1 m/s, the driver's request 8 m/s² (beyond c·g μ = 5.9 m/s², so
  the wheel spins unless the controller acts), 3 s: score = −distance [m];
- brake: μ = 0.6 (between the packaged dry and wet roads), from 15 m/s, brake capacity
  30 m/s², 4 s: score = stopping distance [m] (inf: not stopped).

The paper's laws (18) and (22) keep the paper's gains; the open-loop torque and brake have
none. The tuned values are written (whole or not at all) to ``--out`` and copied by hand
into the dataclass defaults of :mod:`mjtraction.control.slipcontrol` and
:mod:`mjtraction.control.mpc`, which cite this script.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time

import numpy as np

from mjtraction import Case, simulate
from mjtraction.control.devices import encoders
from mjtraction.files.atomic import write_text

MU = {"launch": 0.3, "brake": 0.6}
GRIDS: dict[str, tuple[str, str, dict[str, tuple[float, ...]]]] = {
    # name: (kind, the fixed part of its SPEC, the grid)
    "tcs": ("launch", "tcs:request=8", {"Kp": (10.0, 30.0, 100.0), "Ki": (100.0, 300.0, 1000.0)}),
    "smc": ("launch", "smc:request=8", {"K": (1.0, 3.0, 10.0), "phi": (0.02, 0.05, 0.2)}),
    "es": ("launch", "es:request=8", {"gain": (0.5, 1.5, 5.0), "amplitude": (0.01, 0.02, 0.04)}),
    "mpc": ("launch", "mpc:request=8", {"r": (1e-5, 1e-4, 1e-3)}),
    "abs": ("brake", "abs:capacity=30", {"Kp": (10.0, 40.0, 100.0), "Ki": (500.0, 2000.0)}),
    "abs-rules": (
        "brake",
        "abs-rules:capacity=30",
        {
            "dump_rate": (300.0, 600.0),
            "decel": (12.0, 16.0),
            "accel_high": (1.5, 4.0),
            "step_rate": (150.0, 400.0),
        },
    ),
}


def tuning_case(kind: str, spec: str) -> Case:
    """The nominal tuning scenario of ``kind`` ('launch' or 'brake') for ``spec``."""
    launch = kind == "launch"
    return Case.from_specs(
        friction="adhesion",
        c=2.0,
        g_mu_max=MU[kind] * 9.81,
        controller=spec,
        x_r=0.0,
        v0=1.0 if launch else 15.0,
        duration=3.0 if launch else 4.0,
        output_dt=0.001,
        control_dt=0.001,
        sensors=encoders(undriven=launch),
    )


def score(kind: str, spec: str) -> float:
    """The one metric (lower is better): −distance of a launch, a brake's stop distance."""
    t = simulate(tuning_case(kind, spec), "mujoco")
    if kind == "launch":
        return -float(t.x[-1] - t.x[0])
    stopped = np.flatnonzero(np.abs(t.v) < 0.05)
    return float(t.x[stopped[0]] - t.x[0]) if stopped.size else math.inf


def tune(name: str) -> tuple[dict[str, float] | None, float, int]:
    """(the best gains, None for a flat grid; their score; the grid's size)."""
    kind, base, grid = GRIDS[name]
    best: tuple[float, dict[str, float]] = (math.inf, {})
    points = list(itertools.product(*grid.values()))
    scores = []
    for values in points:
        gains = dict(zip(grid, values, strict=True))
        spec = base + "," + ",".join(f"{k}={v:g}" for k, v in gains.items())
        s = score(kind, spec)
        scores.append(s)
        print(f"  {spec:60s} {s:.4f}", flush=True)
        if s < best[0]:
            best = (s, gains)
    flat = max(scores) - min(scores) <= 1e-9
    return (None if flat else best[1]), best[0], len(points)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="scripts/tuned_controllers.json")
    p.add_argument("--only", default="", help="comma-separated controller names (default all)")
    args = p.parse_args()
    names = [n for n in args.only.split(",") if n] or list(GRIDS)
    unknown = sorted(set(names) - set(GRIDS))
    if unknown:
        p.error(f"unknown controller(s) {', '.join(unknown)}; allowed: {', '.join(GRIDS)}")
    out: dict[str, dict] = {}
    for name in names:
        t0 = time.perf_counter()
        gains, s, n = tune(name)
        out[name] = {"gains": gains, "score": s, "grid": n, "wall_s": time.perf_counter() - t0}
        print(f"{name}: {gains} score {s:.4f} ({n} points)", flush=True)
    write_text(args.out, json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
