"""Time a sampled analytic run against the same run on MuJoCo, interleaved, in one process.

    PYTHONPATH=. python scripts/bench_analytic_sampled.py [--duration 10] [--repeat 5]
        [--reference]

The case: law (18) sampled at control_dt = 1 ms, output every 10 ms, for --duration s, on
Coulomb friction (the default case: the wheel rolls) and on LuGre friction with G1 = 40
(the wheel slips, then sticks). Each round runs, in turn: the analytic engine (its compiled
sampled path, a ROS2 batch of one: engines/analytic.py), MuJoCo's Python step loop
(``compiled=False``: what ``simulate`` runs for one short run, before compiling pays) and
MuJoCo compiled (``compiled=True``). Printed per case: min and median wall time and min
CPU time [s] of each, the analytic/MuJoCo ratios, the paths the results record, and how
far the trajectories are apart (max |Δx| [m], max |Δv_s| [m/s]; the two engines are
different discretisations of one model). ``--reference`` also runs the solve_ivp path
(``compiled=False``; about 1 ms per sample) once per case and prints its time and its
distance from the compiled path. Compilation happens in an untimed warm-up round.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from mjtraction import Case
from mjtraction.control.laws import PDController
from mjtraction.engines import simulate
from mjtraction.friction import LuGre


def interleaved(fns: list, repeat: int) -> tuple[list[tuple[float, float, float]], list]:
    """(min, median wall time, min CPU time) [s] of each function over ``repeat`` rounds, the
    functions taking turns in every round (load from other processes hits all alike; the
    process's CPU time is what this process spent: steadier on a loaded machine); their
    last results."""
    wall: list[list[float]] = [[] for _ in fns]
    cpu: list[list[float]] = [[] for _ in fns]
    last: list = [None] * len(fns)
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0, c0 = time.perf_counter(), time.process_time()
            last[j] = fn()
            wall[j].append(time.perf_counter() - t0)
            cpu[j].append(time.process_time() - c0)
    return [(min(w), statistics.median(w), min(c)) for w, c in zip(wall, cpu, strict=True)], last


def cases(duration: float) -> dict[str, Case]:
    base = Case(duration=duration, output_dt=0.01, control_dt=0.001)
    return {
        "coulomb, rolling": base,
        "lugre, G1=40 (slips)": base.replace(
            friction=LuGre(level=base.plant.g_mu_max), controller=PDController(G1=40.0, G2=4.0)
        ),
    }


def gap(a, b) -> str:
    dx, dvs = np.max(np.abs(a.x - b.x)), np.max(np.abs(a.v_s - b.v_s))
    return f"max|dx| {dx:.2e} m, max|dv_s| {dvs:.2e} m/s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--reference", action="store_true")
    args = ap.parse_args()
    for name, case in cases(args.duration).items():
        fns = [
            lambda c=case: simulate(c, "analytic"),
            lambda c=case: simulate(c, "mujoco", compiled=False),
            lambda c=case: simulate(c, "mujoco", compiled=True),
        ]
        for fn in fns:  # warm-up: compile (or load from the disk cache)
            fn()
        times, results = interleaved(fns, args.repeat)
        ta = results[0]
        print(f"{name}: {args.duration:g} s at 1 ms control, {args.repeat} interleaved rounds")
        for label, (lo, med, cpu), r in zip(
            ("analytic", "mujoco compiled=False", "mujoco compiled=True"),
            times,
            results,
            strict=True,
        ):
            print(
                f"  {label:22s} ({r.path:8s}) wall min {lo:.3f} s, median {med:.3f} s; "
                f"CPU min {cpu:.3f} s"
            )
        ana = times[0]
        for label, other in (("python", times[1]), ("compiled", times[2])):
            print(
                f"  analytic / mujoco {label}: wall {ana[0] / other[0]:.2f}x (min), "
                f"{ana[1] / other[1]:.2f}x (median); CPU {ana[2] / other[2]:.2f}x (min)"
            )
        print(f"  analytic vs mujoco (python path): {gap(ta, results[1])}")
        if args.reference:
            t0 = time.perf_counter()
            ref = simulate(case, "analytic", compiled=False)
            t_ref = time.perf_counter() - t0
            print(
                f"  solve_ivp per sample ({ref.path}): {t_ref:.2f} s once, {t_ref / ana[1]:.0f}x "
                f"the compiled path's median; compiled vs solve_ivp: {gap(ta, ref)}"
            )


if __name__ == "__main__":
    main()
