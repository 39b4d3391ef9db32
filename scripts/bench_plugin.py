"""A plug-in friction model against the built-in it mirrors, interleaved, MuJoCo per case.

docs/examples/tyrelab's Burckhardt3 (a user's kernel, registered by its decorator) and the
built-in ``burckhardt``, law (18), 10 s at physics_dt 0.25 ms (the built-in's stable step is
0.395 ms), on the uniform road (the compiled loop) and on a patch (the Python loop today).
Prints the median of 5 interleaved runs each, the path each ran and max |Δx| [m].

    python scripts/bench_plugin.py
"""

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "examples" / "tyrelab"))
import tyrelab  # noqa: F401  (its decorators register burckhardt3)

from mjtraction import Case, simulate

OPTS = {"physics_dt": 2.5e-4}


def case(friction: str, road: str) -> Case:
    return Case.from_specs(
        friction=friction, g_mu_max=9.81, c=2.0, controller="pd", u_max=8.0, x_r=20.0,
        duration=10.0, output_dt=1e-3, control_dt=1e-3, road=road,
    )  # fmt: skip


for road in ("uniform", "patch:start=5,length=5,scale=0.5"):
    cases = {"built-in": case("burckhardt", road), "plug-in": case("burckhardt3", road)}
    runs = {k: simulate(c, "mujoco", **OPTS) for k, c in cases.items()}  # warm: compiles
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(5):
        for k, c in cases.items():
            t0 = time.perf_counter()
            simulate(c, "mujoco", **OPTS)
            times[k].append(time.perf_counter() - t0)
    a, b = runs["built-in"], runs["plug-in"]
    med = {k: statistics.median(v) for k, v in times.items()}
    print(
        f"{road}: built-in {med['built-in']:.3f} s ({a.path}), plug-in {med['plug-in']:.3f} s "
        f"({b.path}), ratio {med['plug-in'] / med['built-in']:.3f}, "
        f"max|dx| {float(np.max(np.abs(a.x - b.x))):.2e} m"
    )
