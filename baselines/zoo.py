"""The suite's RL recipes as rl-baselines3-zoo hyperparameters, so the zoo trains the same agent.

``python -m smm_gym.baselines.zoo ppo --out ppo.yml`` writes the zoo's hyperparameter file
(JSON, which is YAML) from ``baselines/hyperparams/ppo.toml``: the same env arguments (image
size, time limit, start ranges), wrappers (``RescaleAction`` to [-1, 1], ``ServoImages``),
reward normalisation, PPO arguments and the start-range curriculum (``ZooCurriculum``); then

    python -m rl_zoo3.train --gym-packages smm_gym --algo ppo --env smm_gym/Planar3DoF-v0 \\
        --conf-file ppo.yml
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path
from typing import Any

from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecTransposeImage

from smm_gym.baselines.common import HYPERPARAMS, algo_kwargs, env_kwargs, load_recipe
from smm_gym.baselines.curriculum import StartCurriculum
from smm_gym.baselines.scenes import EVAL_SEED
from smm_gym.baselines.wrappers import make_training_env


class ZooCurriculum(StartCurriculum):
    """``StartCurriculum`` that builds its own evaluation env (the zoo passes callbacks only
    keyword arguments from the YAML file)."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], **kwargs: Any) -> None:
        eval_env = VecTransposeImage(
            make_vec_env(
                make_training_env,
                n_envs=1,
                seed=EVAL_SEED,
                env_kwargs={"env_id": env_id, **env_kwargs},
            )
        )
        super().__init__(eval_env, **kwargs)


def zoo_hyperparams(algo: str) -> dict[str, dict[str, Any]]:
    """Every env's recipe of ``algo`` in the zoo's format."""
    table = tomllib.loads((HYPERPARAMS / f"{algo}.toml").read_text())
    out = {}
    for env_id in (k for k in table if k != "version"):
        recipe = load_recipe(algo, env_id)
        kwargs = algo_kwargs(recipe)
        policy_kwargs = kwargs.pop("policy_kwargs", None)
        make_kwargs = {
            k: list(v) if isinstance(v, tuple) else v for k, v in env_kwargs(recipe).items()
        }
        size = list(recipe["image_size"])
        entry: dict[str, Any] = {
            "n_envs": recipe["n_envs"],
            "n_timesteps": recipe["timesteps"],
            "policy": recipe["policy"],
            "env_kwargs": make_kwargs,
            "env_wrapper": [
                {"gymnasium.wrappers.RescaleAction": {"min_action": -1.0, "max_action": 1.0}},
                {"smm_gym.baselines.wrappers.ServoImages": {"size": size}},
            ],
            "callback": [
                {
                    "smm_gym.baselines.zoo.ZooCurriculum": {
                        "env_id": env_id,
                        "env_kwargs": {**make_kwargs, "size": size},
                        "eval_freq": recipe["eval_freq"],
                        "n_eval_episodes": recipe["eval_episodes"],
                        **recipe.get("curriculum", {}),
                    }
                }
            ],
            **kwargs,
        }
        if recipe.get("normalize_reward"):
            entry["normalize"] = "dict(norm_obs=False, norm_reward=True)"
        if policy_kwargs:
            entry["policy_kwargs"] = (
                f"dict({', '.join(f'{k}={v!r}' for k, v in policy_kwargs.items())})"
            )
        out[env_id] = entry
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("algo", choices=("ppo", "sac"))
    parser.add_argument("--out", type=Path, help="write here instead of standard output")
    args = parser.parse_args()
    text = json.dumps(zoo_hyperparams(args.algo), indent=2) + "\n"
    if args.out is None:
        print(text, end="")
    else:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
