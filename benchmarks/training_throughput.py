"""RL training throughput: environment steps per second of PPO with and without SubprocVecEnv.

Usage: python benchmarks/training_throughput.py [--timesteps N] [--n-envs K]

Runs ``smm_gym.baselines.train.train`` on Planar3DoF-v0 (48x48, the shipped model's settings)
for the same number of steps with DummyVecEnv (one process) and SubprocVecEnv (K worker
processes), plus the bare env stepping rate of the training wrapper for reference.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import _common
import numpy as np

from smm_gym.baselines.train import _env_kwargs, load_hyperparams, train
from smm_gym.baselines.wrappers import make_training_env

ENV = "smm_gym/Planar3DoF-v0"


def bare_steps_per_second(steps: int) -> float:
    env = make_training_env(ENV, seed=0, **_env_kwargs(load_hyperparams("ppo", ENV)))
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-0.2, 0.2, 3))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--timesteps", type=int, default=8192)
    parser.add_argument("--n-envs", type=int, default=4)
    args = parser.parse_args()
    rows = {"bare_env_steps_per_s": round(bare_steps_per_second(3000), 1)}
    for label, subprocess in (("DummyVecEnv", False), ("SubprocVecEnv", True)):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            train(
                "ppo",
                ENV,
                args.timesteps,
                n_envs=args.n_envs,
                out_dir=out,
                progress_bar=False,
                subprocess=subprocess,
            )
            rows[label] = round(args.timesteps / (time.perf_counter() - start), 1)
    print(f"{'setting':<24} {'env steps/s':>12}")
    print(f"{'bare env (wrapped)':<24} {rows['bare_env_steps_per_s']:>12.0f}")
    for label in ("DummyVecEnv", "SubprocVecEnv"):
        print(f"{'PPO ' + label + f' x{args.n_envs}':<24} {rows[label]:>12.0f}")
    print(f"SubprocVecEnv / DummyVecEnv: {rows['SubprocVecEnv'] / rows['DummyVecEnv']:.2f}")
    print(
        json.dumps(
            {
                "benchmark": "training_throughput",
                "versions": _common.versions(),
                "env": ENV,
                "timesteps": args.timesteps,
                "n_envs": args.n_envs,
                "results": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
