"""Train PPO on a native vector env, then put it on a leaderboard beside built-in controllers.

Usage: python examples/train_ppo_on_a_vector_env.py [--timesteps N] [--episodes N] [--out DIR]

The 16 envs of ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` render and step
as one batch; ``NativeVecEnv`` shows them to stable-baselines3 with actions in [-1, 1] and
observations stacked as current, desired and difference images (``ServoImages``). The saved
model is evaluated by name, ``sb3:PATH``, as any controller is. At the default 100k steps
(minutes on two cores) expect a weak policy: the shipped ``ppo`` trained 600k steps under a
curriculum (``smm-gym train --algo ppo --env Planar3DoF-v0``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from smm_gym.baselines.native_vec_env import NativeVecEnv
from smm_gym.evaluation.leaderboard import headline
from smm_gym.evaluation.runner import evaluate

ENV_ID = "smm_gym/Planar3DoF-v0"
SIZE = (48, 48)  # the learning images (SB3's NatureCNN needs at least 36 x 36)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--episodes", type=int, default=48, help="test starts per controller")
    parser.add_argument("--out", type=Path, default=Path("runs/example_ppo"))
    args = parser.parse_args()

    native = NativeVecEnv(ENV_ID, args.n_envs, size=SIZE, max_episode_steps=100)
    native.seed(0)
    venv = VecMonitor(native)  # episode returns in SB3's logs
    n_steps = max(8, min(128, args.timesteps // args.n_envs))
    model = PPO(
        "CnnPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(256, n_steps * args.n_envs),
        learning_rate=3e-4,
        gamma=0.98,
        policy_kwargs={"log_std_init": -1.0},  # exploration std 0.37 of the velocity range
        seed=0,
        device="cpu",
    )
    model.learn(args.timesteps)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "model.zip"
    model.save(path)
    limits = native.venv.single_action_space.high.tolist()  # what an action of 1 meant
    (args.out / "model.json").write_text(json.dumps({"algo": "ppo", "velocity_limits": limits}))

    options = {"episodes": args.episodes, "max_steps": 200, "trajectories": False}
    cell = ("Planar3DoF-v0", "test-shells-motorcycle")  # a test-split scene and its starts
    records = []
    for name in (f"sb3:{path}", "ppo", "photometric@tuned", "smm@tuned"):
        records += evaluate(name, *cell, **options)
    print(headline(records)[0])


if __name__ == "__main__":
    main()
