"""Time the MuJoCo closed loop against a bare mj_step loop on the same model, in one run.

    PYTHONPATH=. python scripts/bench_mujoco.py [--duration 10] [--repeat 7]

Prints per-step times (min and median of --repeat interleaved rounds), the closed-loop/bare
ratios and the real-time factors, plus a breakdown (bare, + an empty Python passive callback,
+ the friction callback, the closed loop stepped from Python, the same loop compiled by
numba: mjtraction.engines.compiled) that shows where the time goes, and whether the two
closed loops' trajectories are bit-identical. The injected cart is contact-free (the
default); each physics and closed-loop row is also timed on the cart with its wheel contacts
(``wheel_contacts=True``), in the same rounds, with the speed-up and how far the two
trajectories are apart (max abs difference, and whether the outcome is the same).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np
from mujoco import rollout

from mjtraction import Case
from mjtraction.analysis.describing import outcome
from mjtraction.engines import callback
from mjtraction.engines.cart import Cart


def interleaved(fns: list, repeat: int) -> list[tuple[float, float]]:
    """(min, median) time of each function over ``repeat`` rounds, the functions taking
    turns in every round, so that load from other processes hits all of them alike."""
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            times[j].append(time.perf_counter() - t0)
    return [(min(t), statistics.median(t)) for t in times]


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
        output_dt=args.dt,
    )
    sim = Cart(case, contact="injected", physics_dt=args.dt, compiled=False)
    fast = Cart(case, contact="injected", physics_dt=args.dt, compiled=True)
    sim_c = Cart(case, physics_dt=args.dt, compiled=False, wheel_contacts=True)
    fast_c = Cart(case, physics_dt=args.dt, compiled=True, wheel_contacts=True)
    t0 = time.perf_counter()
    compiled_run = fast.run()  # compiles once
    t_compile = time.perf_counter() - t0
    fast_c.run()
    m, d = sim.model, sim.data
    n = case.n_samples

    def bare_of(cart: Cart):
        def bare() -> None:
            cart.reset()
            step, m_, d_ = mujoco.mj_step, cart.model, cart.data
            for _ in range(n):
                step(m_, d_)

        return bare

    def rollout_of(cart: Cart):
        """n steps in MuJoCo's own C loop (mujoco.rollout, one thread): the physics alone."""
        cart.reset()
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(cart.model, spec))
        mujoco.mj_getState(cart.model, cart.data, state0, spec)
        ctrl = np.full((n, 1), 0.5 * cart.torque_per_u)  # spins the (traction-free) wheels

        def roll() -> None:
            rollout.rollout(cart.model, cart.data, state0, ctrl, nstep=n)

        return roll

    bare = bare_of(sim)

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
        with callback.shared():
            step = mujoco.mj_step
            for _ in range(n):
                step(m, d)

    def closed_loop() -> None:
        sim.reset()
        sim.run()

    def closed_loop_compiled() -> None:
        fast.reset()
        fast.run()

    def run_of(cart: Cart):
        def run() -> None:
            cart.reset()
            cart.run()

        return run

    names = [
        "bare mj_step loop",
        "+ empty Python passive callback",
        "+ injected LuGre friction callback",
        "closed loop (friction + control + observer + logging)",
        "the same closed loop, compiled (compiled=True)",
    ]
    fns = [bare, empty_callback, friction_callback, closed_loop, closed_loop_compiled]
    # contact-free (as above) against the wheel contacts, in the same rounds
    pairs = [
        ("physics: mujoco.rollout, 1 thread", rollout_of(sim), rollout_of(sim_c)),
        ("physics: bare mj_step loop from Python", bare, bare_of(sim_c)),
        ("closed loop, Python path", closed_loop, run_of(sim_c)),
        ("closed loop, compiled", closed_loop_compiled, run_of(fast_c)),
    ]
    every = list(fns)
    for _, free, held in pairs:
        every += [f for f in (free, held) if f not in every]
    times = interleaved(every, args.repeat)
    rows = list(zip(names, times[: len(fns)], strict=True))
    by_fn = dict(zip([id(f) for f in every], times, strict=True))
    (b_min, b_med), (l_min, l_med), (c_min, c_med) = rows[0][1], rows[-2][1], rows[-1][1]
    print(
        f"model: models/scene.xml, injected LuGre, slip law + observer; {n} steps of {args.dt:g} s;"
        f" min / median of {args.repeat} interleaved rounds; contact-free unless said"
    )
    for name, (t_min, t_med) in rows:
        print(
            f"  {name:55s} {t_min / n * 1e6:6.2f} / {t_med / n * 1e6:6.2f} us/step  "
            f"x{t_min / b_min:4.2f}  real-time factor {case.duration / t_min:7.1f}"
        )
    print(f"closed loop / bare = {l_min / b_min:.2f} (min), {l_med / b_med:.2f} (median)")
    print(
        f"compiled closed loop / bare = {c_min / b_min:.2f} (min), {c_med / b_med:.2f} (median);"
        f" first run incl. compiling {t_compile:.2f} s"
    )
    sim.reset()
    py_run = sim.run()
    same = all(
        np.array_equal(getattr(py_run, f), getattr(compiled_run, f))
        for f in ("x", "v", "v_s", "u", "f", "v_s_hat")
    )
    print(f"compiled and Python trajectories bit-identical: {same}")

    for what, free, held in (("Python", sim, sim_c), ("compiled", fast, fast_c)):
        free.reset()
        held.reset()
        ta, tb = free.run(), held.run()
        diff = ", ".join(
            f"{f} {np.max(np.abs(getattr(ta, f) - getattr(tb, f))):.1e}" for f in ("x", "v_s", "f")
        )
        oa, ob = outcome(ta), outcome(tb)
        print(
            f"contact-free vs wheel contacts, {what} path: max abs difference {diff}; "
            f"outcome {oa} / {ob} ({'same' if oa == ob else 'DIFFERS'})"
        )
    for name, free, held in pairs:
        (f_min, f_med), (h_min, h_med) = by_fn[id(free)], by_fn[id(held)]
        print(
            f"  {name:40s} contacts {h_min / n * 1e6:5.2f} / {h_med / n * 1e6:5.2f}  "
            f"contact-free {f_min / n * 1e6:5.2f} / {f_med / n * 1e6:5.2f} us/step  "
            f"speed-up x{h_min / f_min:4.2f} (min), x{h_med / f_med:4.2f} (median)"
        )


if __name__ == "__main__":
    main()
