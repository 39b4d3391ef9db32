"""Time the Gymnasium environments per physics step against a bare mj_step loop, in one run.

    PYTHONPATH=. python scripts/bench_env.py [--task tracking] [--num-envs 16] [--steps 50]
        [--repeat 5]

Rows (min and median over --repeat interleaved rounds, µs per physics step per lane):

- bare: ``mujoco.mj_step`` on the task's cart model, no callback (the physics alone);
- env python: ``TractionTaskEnv.step`` (frame_skip physics steps each, the traction
  injected) on the Python path (``compiled=False``: the friction callback every step);
- env compiled: the same with ``compiled=True`` (the held torque's steps in the compiled
  loop); the last observation of both is compared and printed (bit-identical expected);
- sync: ``gymnasium.vector.SyncVectorEnv`` of N compiled envs (``make_vec(..., "sync")``);
- vector: the ids' native :class:`~mjtraction.env.vector.TractionVectorEnv` of N compiled
  lanes (``make_vec(..., "vector_entry_point")``).

Each round steps --steps env steps of a fixed action sequence from a reset with seed 0.
"""

from __future__ import annotations

import argparse

import gymnasium
import mujoco
import numpy as np
from bench_mujoco import interleaved  # scripts/: the one interleaved timer

import mjtraction.env  # registers the ids
from mjtraction.engines import callback
from mjtraction.env.suite import TractionTaskEnv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="tracking", choices=sorted(mjtraction.env.TASKS))
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=50, help="env steps per round")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    env_id = next(k for k, v in mjtraction.env.SUITE.items() if v == args.task)
    n_env, steps = args.num_envs, args.steps
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, size=(steps, n_env, 1))

    env = TractionTaskEnv(args.task, compiled=False)
    fast = TractionTaskEnv(args.task, compiled=True)
    env.reset(seed=0)
    fs = env.frame_skip
    assert env.cart is not None
    model, data = env.cart.model, env.cart.data
    kw = {"num_envs": n_env, "compiled": True}
    sync = gymnasium.make_vec(env_id, vectorization_mode="sync", **kw)
    vec = gymnasium.make_vec(env_id, vectorization_mode="vector_entry_point", **kw)

    def bare() -> None:
        with callback.exclusive():
            for _ in range(steps * fs):
                mujoco.mj_step(model, data)

    last = {}

    def single_of(e):
        def run() -> None:
            e.reset(seed=0)
            for k in range(steps):
                last[id(e)] = e.step(actions[k, 0])[0]

        return run

    def of(vector):
        def run() -> None:
            vector.reset(seed=0)
            for k in range(steps):
                vector.step(actions[k])

        return run

    rows = ["bare mj_step", "env python", "env compiled", f"sync x {n_env}", f"vector x {n_env}"]
    lanes = [1, 1, 1, n_env, n_env]
    runs = [bare, single_of(env), single_of(fast), of(sync), of(vec)]
    got = interleaved(runs, args.repeat)
    same = np.array_equal(last[id(env)], last[id(fast)])
    print(f"{args.task}: frame_skip {fs}, {steps} env steps a round, {args.repeat} rounds")
    print(f"last observation, python vs compiled: {'bit-identical' if same else 'DIFFERENT'}")
    print(f"{'':14s} {'min':>9s} {'median':>9s}  µs per physics step per lane, ratio to bare")
    base = got[0][0] / (steps * fs)
    for name, k, (lo, med) in zip(rows, lanes, got, strict=True):
        per = 1e6 / (steps * fs * k)
        print(f"{name:14s} {lo * per:9.2f} {med * per:9.2f}  {lo * per / (base * 1e6):6.2f}x")


if __name__ == "__main__":
    main()
