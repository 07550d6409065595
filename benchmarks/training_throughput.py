"""Training throughput of every kind of learned baseline, side by side: environment steps per
second on one core.

Usage: python benchmarks/training_throughput.py [--timesteps N]

Rows: the bare training env (``make_training_env``, random actions); PPO on Planar3DoF-v0
(48x48: DummyVecEnv x4, the native vector env x4 and SubprocVecEnv x4; x8 as its recipe
trains, native beside DummyVecEnv); PPO on FreeCamera6DoF-v0 x8, native (its recipe's) beside
DummyVecEnv (the two train the same model: tests/test_native_vec_env.py); SAC on
Planar3DoF-v0; DAgger with the ``smm`` teacher on FreeCamera6DoF-v0 (labelled states per
second, fits included); the ``smm`` residual with PPO on FreeCamera6DoF-v0 (the base
controller runs in every env step).
Evaluations are cut to one episode so the figures are the training loop's. Where a row is a
shipped recipe's setting, the last column is that recipe's training length at this rate,
against the 30-minute budget.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import _common
import numpy as np

from smm_gym.baselines.common import env_kwargs, load_recipe
from smm_gym.baselines.train import train
from smm_gym.baselines.wrappers import make_training_env

PLANAR, FREE = "smm_gym/Planar3DoF-v0", "smm_gym/FreeCamera6DoF-v0"


def bare_steps_per_second(steps: int) -> float:
    env = make_training_env(PLANAR, seed=0, **env_kwargs(load_recipe("ppo", PLANAR)))
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-0.2, 0.2, 3))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def steps_per_second(algo: str, env_id: str, timesteps: int, **kwargs) -> float:
    overrides = {"eval_episodes": 1, "eval_freq": 10 * timesteps, **kwargs.pop("overrides", {})}
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        train(
            algo, env_id, timesteps, out_dir=out, progress_bar=False, overrides=overrides, **kwargs
        )
        return timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--timesteps", type=int, default=4096)
    args = parser.parse_args()
    _common.one_core()
    n = args.timesteps
    recipe_steps = {
        "ppo": load_recipe("ppo", PLANAR)["timesteps"],
        "ppo-6dof": load_recipe("ppo", FREE)["timesteps"],
        "dagger": load_recipe("dagger", FREE)["timesteps"],
        "residual": load_recipe("residual", FREE)["timesteps"],
    }
    rows = {  # label: (env steps/s, the recipe whose setting it is)
        "bare wrapped env": (bare_steps_per_second(3000), None),
        "PPO DummyVecEnv x4": (
            steps_per_second("ppo", PLANAR, n, n_envs=4, overrides={"vec_env": "dummy"}),
            None,
        ),
        "PPO native vector env x4": (steps_per_second("ppo", PLANAR, n, n_envs=4), None),
        "PPO SubprocVecEnv x4": (
            steps_per_second("ppo", PLANAR, n, n_envs=4, subprocess=True),
            None,
        ),
        "PPO Planar3DoF x8 DummyVecEnv": (
            steps_per_second("ppo", PLANAR, n, overrides={"vec_env": "dummy"}),
            None,
        ),
        "PPO Planar3DoF x8 native (recipe)": (steps_per_second("ppo", PLANAR, n), "ppo"),
        "PPO FreeCamera6DoF x8 DummyVecEnv": (
            steps_per_second("ppo", FREE, n, overrides={"vec_env": "dummy"}),
            None,
        ),
        "PPO FreeCamera6DoF x8 native (recipe)": (
            steps_per_second("ppo", FREE, n),
            "ppo-6dof",
        ),
        # learning_starts cut to 64 so that (nearly) every step trains, as in a long run
        "SAC": (steps_per_second("sac", PLANAR, n // 4, overrides={"learning_starts": 64}), None),
        "DAgger, smm teacher": (
            steps_per_second(
                "dagger",
                FREE,
                n // 4,
                overrides={"rounds": 2, "epochs": 2, "finetune_timesteps": 0},
            ),
            "dagger",
        ),
        "residual PPO on smm x4": (
            steps_per_second("residual", FREE, n // 4, n_envs=4),
            "residual",
        ),
    }
    print(f"{'setting':<32} {'env steps/s':>12} {'recipe min':>11}")
    minutes = {}
    for label, (value, recipe) in rows.items():
        if recipe is not None:
            minutes[label] = recipe_steps[recipe] / value / 60
        column = f"{minutes[label]:>11.1f}" if label in minutes else f"{'-':>11}"
        print(f"{label:<32} {value:>12.0f} {column}")
    print(
        json.dumps(
            {
                "benchmark": "training_throughput",
                "versions": _common.versions(),
                "timesteps": n,
                "results": {k: round(v, 1) for k, (v, _) in rows.items()},
                "recipe_minutes": {k: round(v, 1) for k, v in minutes.items()},
                "budget_minutes": 30,
            }
        )
    )


if __name__ == "__main__":
    main()
