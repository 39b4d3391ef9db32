"""Time the Gymnasium environments per physics step against a bare mj_step loop, in one run.

    PYTHONPATH=. python scripts/bench_env.py [--task tracking] [--num-envs 16] [--steps 50]
        [--repeat 5]

Rows (min and median over --repeat interleaved rounds, µs per physics step per lane):

- bare: ``mujoco.mj_step`` on the task's cart model, no callback (the physics alone);
- env: ``TractionTaskEnv.step`` (frame_skip physics steps each, the traction injected);
- sync: ``gymnasium.vector.SyncVectorEnv`` of N envs (``make_vec(..., "sync")``);
- vector: the ids' native :class:`~mjtraction.env.vector.TractionVectorEnv` of N lanes
  (``make_vec(..., "vector_entry_point")``).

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

    env = TractionTaskEnv(args.task)
    env.reset(seed=0)
    fs = env.frame_skip
    assert env.cart is not None
    model, data = env.cart.model, env.cart.data
    sync = gymnasium.make_vec(env_id, num_envs=n_env, vectorization_mode="sync")
    vec = gymnasium.make_vec(env_id, num_envs=n_env, vectorization_mode="vector_entry_point")

    def bare() -> None:
        with callback.exclusive():
            for _ in range(steps * fs):
                mujoco.mj_step(model, data)

    def single() -> None:
        env.reset(seed=0)
        for k in range(steps):
            env.step(actions[k, 0])

    def of(vector):
        def run() -> None:
            vector.reset(seed=0)
            for k in range(steps):
                vector.step(actions[k])

        return run

    rows = ["bare mj_step", "env", f"sync x {n_env}", f"vector x {n_env}"]
    lanes = [1, 1, n_env, n_env]
    got = interleaved([bare, single, of(sync), of(vec)], args.repeat)
    print(f"{args.task}: frame_skip {fs}, {steps} env steps a round, {args.repeat} rounds")
    print(f"{'':14s} {'min':>9s} {'median':>9s}  µs per physics step per lane, ratio to bare")
    base = got[0][0] / (steps * fs)
    for name, k, (lo, med) in zip(rows, lanes, got, strict=True):
        per = 1e6 / (steps * fs * k)
        print(f"{name:14s} {lo * per:9.2f} {med * per:9.2f}  {lo * per / (base * 1e6):6.2f}x")


if __name__ == "__main__":
    main()
