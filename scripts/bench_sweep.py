"""Sweep benchmarks: every ratio is measured in this one run, on this machine.

1. Batched analytic engine vs a loop of per-case solve_ivp (LSODA) on the same cases of
   law (18) (default 1,000: 40 steps × 25 G2, 30 s each); also sweep() on a process pool.
2. Batched MuJoCo vs the single-cart Python step loop (passive callback), per simulated
   step, and vs mujoco.rollout's open-loop rate on the same model and number of carts.
3. The map of law (18) over (step command × G2): 64 × 64 on the analytic engine; on MuJoCo
   16 × 16 by default (``--full``: 64 × 64, about 20 minutes on 2 cores), with the two
   engines' critical-step boundaries compared on the same grid.
4. What the checks before any work cost: the short probe runs of the grid's values
   (``mjtraction.sweep.chunks.check_cases``) on the 64 × 64 map grid, each engine.

    PYTHONPATH=. python scripts/bench_sweep.py [--full] [--json results.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from mjtraction import Case, simulate
from mjtraction.analysis import outcome_arrays
from mjtraction.atomic import write_text
from mjtraction.engines.analytic_batch import simulate_batch
from mjtraction.errors import SimulationError
from mjtraction.sweep import SWEEP_ENGINES, Grid, compare_boundaries, pd_step_map, sweep
from mjtraction.sweep.chunks import check_cases


def _clock(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def bench_analytic(n_steps: int, n_g2: int, duration: float) -> dict:
    base = Case.from_specs(friction="coulomb", controller="pd", duration=duration)
    grid = Grid.of(
        {"controller.G2": np.linspace(0.5, 4.0, n_g2), "x_r": np.linspace(0.5, 8.0, n_steps)}
    )
    cases = grid.cases(base)

    def loop():
        xs = np.full((len(cases), len(base.t)), np.nan)
        for i, c in enumerate(cases):
            try:
                xs[i] = simulate(c).x
            except SimulationError:
                pass  # runaway: NaN row, "diverged"
        return xs

    x_ref, t_loop = _clock(loop)
    res, t_batch = _clock(lambda: simulate_batch(cases))
    _, t_pool = _clock(lambda: sweep(base, grid, progress=False))
    x_r = np.array([c.x_r for c in cases])
    o_ref = outcome_arrays(base.t, x_ref, x_r)
    o_bat = outcome_arrays(res.t, res.x, x_r)
    return {
        "cases": len(cases),
        "duration_s": duration,
        "per_case_loop_s": t_loop,
        "batched_s": t_batch,
        "sweep_process_pool_s": t_pool,
        "speedup_batched": t_loop / t_batch,
        "speedup_sweep_pool": t_loop / t_pool,
        "outcome_mismatches": int((o_ref != o_bat).sum()),
    }


def bench_mujoco_step(n_carts: int, n_steps: int, dt: float) -> dict:
    """Per simulated step: single cart (callback), batched carts, and rollout replaying them.

    The rollout is given, open loop, exactly the controls and injected forces the batched
    closed loop applied (ctrl and qfrc_applied per step), so it retraces the same
    trajectories; its rate is the engine's own limit for this model and number of carts.
    """
    import mujoco
    from mujoco import rollout

    from mjtraction.engines.cart import Cart
    from mjtraction.engines.cart_batch import simulate_batch_mujoco

    duration = n_steps * dt
    base = Case.from_specs(friction="coulomb", controller="pd", duration=duration, output_dt=dt)
    cases = [base.replace(x_r=x) for x in np.linspace(0.5, 2.5, n_carts)]
    sim = Cart(cases[0], physics_dt=dt)
    _, t_single = _clock(sim.run)
    n_single = len(base.t)
    res, t_batch = _clock(lambda: simulate_batch_mujoco(cases, nthread=0, physics_dt=dt))
    n_batch = len(base.t) * n_carts

    model = sim.model
    sim.reset()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, sim.data, state0, spec)
    cspec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
    control = np.zeros((n_carts, len(base.t), model.nu + model.nv))
    force = sim.mass * np.nan_to_num(res.f)
    control[:, :, sim._act] = sim.torque_per_u * np.nan_to_num(res.u)
    control[:, :, model.nu + sim._iv] = force
    control[:, :, model.nu + sim._iw] = -sim.r * force
    nthread = os.cpu_count() or 1
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    init = np.tile(state0, (n_carts, 1))
    (states, _), t_roll = _clock(
        lambda: rollout.rollout(model, datas, init, control, control_spec=int(cspec))
    )
    x_roll = states[:, :-1, 1 + sim._ix]  # state after step k is the batch's sample k + 1
    us = lambda t, n: 1e6 * t / n  # noqa: E731
    return {
        "carts": n_carts,
        "steps": len(base.t),
        "dt_s": dt,
        "threads": nthread,
        "single_cart_us_per_step": us(t_single, n_single),
        "batched_us_per_cart_step": us(t_batch, n_batch),
        "rollout_open_loop_us_per_cart_step": us(t_roll, n_batch),
        "speedup_batched_vs_single": t_single / n_single / (t_batch / n_batch),
        "batched_fraction_of_rollout_rate": (t_roll / n_batch) / (t_batch / n_batch),
        "rollout_replay_max_dx_m": float(np.nanmax(np.abs(x_roll - res.x[:, 1:]))),
    }


def bench_maps(n_analytic: int, n_mujoco: int, duration: float) -> dict:
    steps = np.linspace(0.5, 8.0, n_analytic)
    g2 = np.linspace(0.5, 4.0, n_analytic)
    _, t_a = _clock(
        lambda: pd_step_map("analytic", steps=steps, G2=g2, duration=duration, progress=False)
    )
    steps_m = np.linspace(0.5, 8.0, n_mujoco)
    g2_m = np.linspace(0.5, 4.0, n_mujoco)
    ds_m, t_m = _clock(
        lambda: pd_step_map("mujoco", steps=steps_m, G2=g2_m, duration=duration, progress=True)
    )
    ds_a2 = pd_step_map("analytic", steps=steps_m, G2=g2_m, duration=duration, progress=False)
    cmp = compare_boundaries(ds_a2, ds_m)
    return {
        "analytic_map": f"{n_analytic}x{n_analytic}",
        "analytic_map_s": t_a,
        "mujoco_map": f"{n_mujoco}x{n_mujoco}",
        "mujoco_map_s": t_m,
        "mujoco_64x64_estimate_s": t_m * (64 * 64) / (n_mujoco * n_mujoco),
        "duration_s": duration,
        "boundary_brackets_overlap": f"{int(cmp['overlap'].sum())}/{cmp.sizes['controller.G2']}",
        "boundary_max_abs_difference_m": float(np.nanmax(np.abs(cmp["difference"].values))),
        "grid_step_m": float(steps_m[1] - steps_m[0]),
    }


def bench_checks(n: int = 64) -> dict:
    grid = Grid.of({"controller.G2": np.linspace(0.5, 4.0, n), "x_r": np.linspace(0.5, 8.0, n)})
    out: dict = {"grid": f"{n}x{n}", "probe_cases": len(grid.probe_params())}
    for engine in SWEEP_ENGINES:
        dt = 0.01 if engine.startswith("analytic") else 0.001
        base = Case.from_specs(friction="coulomb", controller="pd", duration=60.0, output_dt=dt)
        _, out[f"{engine}_s"] = _clock(lambda b=base, e=engine: check_cases(b, grid, e, {}))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="the MuJoCo map at 64 x 64 too")
    p.add_argument("--steps", type=int, default=40, help="analytic bench: steps (x G2 axis)")
    p.add_argument("--g2", type=int, default=25, help="analytic bench: G2 values")
    p.add_argument("--carts", type=int, default=256, help="MuJoCo step bench: carts")
    p.add_argument("--mj-steps", type=int, default=5000, help="MuJoCo step bench: steps")
    p.add_argument("--mujoco-map", type=int, default=16, help="MuJoCo map side (default 16)")
    p.add_argument("--map-duration", type=float, default=60.0, help="map run length [s]")
    p.add_argument(
        "--skip", nargs="*", default=(), choices=("analytic", "mujoco", "maps", "checks")
    )
    p.add_argument("--json", default=None, help="also write the results here")
    args = p.parse_args()
    results: dict = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
    }
    if "analytic" not in args.skip:
        results["analytic"] = bench_analytic(args.steps, args.g2, 30.0)
        print(json.dumps(results["analytic"], indent=1), flush=True)
    if "mujoco" not in args.skip:
        results["mujoco_step"] = bench_mujoco_step(args.carts, args.mj_steps, 0.001)
        print(json.dumps(results["mujoco_step"], indent=1), flush=True)
    if "maps" not in args.skip:
        side = 64 if args.full else args.mujoco_map
        results["maps"] = bench_maps(64, side, args.map_duration)
        print(json.dumps(results["maps"], indent=1), flush=True)
    if "checks" not in args.skip:
        results["checks"] = bench_checks()
        print(json.dumps(results["checks"], indent=1), flush=True)
    if args.json:
        write_text(args.json, json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
