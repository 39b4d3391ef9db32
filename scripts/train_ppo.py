"""Train PPO (Stable-Baselines3) on mjtraction/Tracking-v0 and compare it with law (22).

    pip install ".[rl]"
    PYTHONPATH=. python scripts/train_ppo.py [--timesteps 40000] [--seeds 0 1 2]
        [--episodes 10] [--save DIR]

For each training seed: PPO with SB3's default MlpPolicy and hyper-parameters (n_steps 2048,
4 envs of its DummyVecEnv), --timesteps environment steps in all, then the deterministic
policy's return on --episodes evaluation episodes (reset seeds 1000, 1001, ...: the same
drawn targets for every policy). Law (22) (the paper's Figure 7 gains G1 = 1, G2 = 4,
G3 = 25, saturated at u_max) runs through the same env on the same episodes, from the
full observation and the episode's scales. Prints mean ± standard deviation of each.
--save DIR writes each trained policy as DIR/ppo_tracking_seed<k>.zip (kept out of the
repository).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium
import numpy as np

import mjtraction.env  # noqa: F401  (registers the ids)
from mjtraction.control.laws import SlipController

ENV_ID = "mjtraction/Tracking-v0"


def law22(env: gymnasium.Env, obs: np.ndarray, law: SlipController) -> np.ndarray:
    """Law (22) on the full observation, as a normalised action a = u/u_max."""
    u = env.unwrapped
    s = u.scales  # type: ignore[attr-defined]
    x_err, v, v_s = obs[0] * s.L, obs[1] * s.V, obs[3] * s.V
    u_max = u.task.u_max_ratio * s.A  # type: ignore[attr-defined]
    cmd = -law.G1 * x_err - law.G2 * v - law.G3 * v_s
    return np.array([np.clip(cmd / u_max, -1.0, 1.0)])


def evaluate(policy, episodes: int) -> list[float]:
    """Returns of ``policy(env, obs)`` on the evaluation episodes."""
    env = gymnasium.make(ENV_ID)
    out = []
    for k in range(episodes):
        obs, _ = env.reset(seed=1000 + k)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(policy(env, obs))
            total += float(r)
            done = term or trunc
        out.append(total)
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=40_000, help="env steps per seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
    ap.add_argument("--save", type=Path, default=None)
    args = ap.parse_args()
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        raise SystemExit("train_ppo.py needs Stable-Baselines3: pip install '.[rl]'") from None

    torch.set_num_threads(1)  # a small MLP: threads only contend (measured: 1042 s for 8192
    # steps with torch's default threads on the loaded 2-core machine)
    law = SlipController()
    ref = evaluate(lambda env, obs: law22(env, obs, law), args.episodes)
    print(f"law (22): {statistics.mean(ref):.4f} ± {statistics.stdev(ref):.4f}")
    means = []
    for seed in args.seeds:
        t0 = time.perf_counter()
        venv = make_vec_env(ENV_ID, n_envs=4, seed=seed)
        model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu")
        model.learn(total_timesteps=args.timesteps)
        if args.save is not None:
            args.save.mkdir(parents=True, exist_ok=True)
            model.save(args.save / f"ppo_tracking_seed{seed}")
        got = evaluate(
            lambda env, obs, m=model: m.predict(obs, deterministic=True)[0], args.episodes
        )
        means.append(statistics.mean(got))
        print(
            f"PPO seed {seed}: {statistics.mean(got):.4f} ± {statistics.stdev(got):.4f} "
            f"({args.timesteps} steps, {time.perf_counter() - t0:.0f} s)"
        )
    if len(means) > 1:
        print(f"PPO over seeds: {statistics.mean(means):.4f} ± {statistics.stdev(means):.4f}")


if __name__ == "__main__":
    main()
