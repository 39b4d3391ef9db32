"""Time the MuJoCo closed loop against a bare mj_step loop on the same model, in one run.

    PYTHONPATH=. python scripts/bench_mujoco.py [--duration 10] [--repeat 7]

Prints per-step times, the closed-loop/bare ratio and the real-time factors, plus a
breakdown (bare, + an empty Python passive callback, + the friction callback, full loop)
that shows where the time goes. Best of --repeat runs, to keep other load out.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from mjtraction import Case
from mjtraction.mjsim import CartSim, passive_callback


def best_interleaved(fns: list, repeat: int) -> list[float]:
    """Best time of each function over ``repeat`` rounds, the functions taking turns in
    every round, so that load from other processes hits all of them alike."""
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[j] = min(best[j], time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    ap.add_argument("--dt", type=float, default=1e-3, help="physics time step [s]")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()

    case = Case.from_specs(
        friction="lugre",
        controller="slip",
        u_max=10.0,
        x_r=50.0,
        observer="soft-coulomb:sharpness=50,scale=0.8",
        duration=args.duration,
        dt=args.dt,
    )
    sim = CartSim(case, contact="injected")
    m, d = sim.model, sim.data
    n = len(case.t)

    def bare() -> None:
        sim.reset()
        step = mujoco.mj_step
        for _ in range(n):
            step(m, d)

    def empty_callback() -> None:
        sim.reset()
        previous = mujoco.get_mjcb_passive()
        mujoco.set_mjcb_passive(lambda m_, d_: None)
        try:
            step = mujoco.mj_step
            for _ in range(n):
                step(m, d)
        finally:
            mujoco.set_mjcb_passive(previous)

    def friction_callback() -> None:
        sim.reset()
        with passive_callback(sim):
            step = mujoco.mj_step
            for _ in range(n):
                step(m, d)

    def closed_loop() -> None:
        sim.reset()
        sim.run()

    names = [
        "bare mj_step loop",
        "+ empty Python passive callback",
        "+ injected LuGre friction callback",
        "closed loop (friction + control + observer + logging)",
    ]
    times = best_interleaved([bare, empty_callback, friction_callback, closed_loop], args.repeat)
    rows = list(zip(names, times, strict=True))
    t_bare, t_loop = rows[0][1], rows[-1][1]
    print(
        f"model: models/scene.xml, injected LuGre, slip law + observer; {n} steps of {args.dt:g} s"
    )
    for name, t in rows:
        print(
            f"  {name:55s} {t / n * 1e6:7.2f} us/step  x{t / t_bare:4.2f}  "
            f"real-time factor {case.duration / t:7.1f}"
        )
    print(f"closed loop / bare = {t_loop / t_bare:.2f}")


if __name__ == "__main__":
    main()
