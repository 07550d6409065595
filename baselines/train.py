"""Train a stable-baselines3 agent (PPO or SAC) on a servo env, with the suite's conventions.

Observations: current and desired images stacked into one image (``StackImages``) for SB3's
``CnnPolicy``; actions rescaled to [-1, 1] (the env keeps SI units). Training runs on CPU over
``n_envs`` envs (``SubprocVecEnv`` workers, each building its own env and renderer, or one
process), logs to TensorBoard,
evaluates on held-out seeds (EvalCallback: mean reward, success rate), keeps the best model,
and writes the model, its metadata (hyperparameters, seed, steps, wall time, library
versions) and a learning-curve PNG into ``out_dir``.
"""

from __future__ import annotations

import json
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from smm_gym.baselines.wrappers import make_training_env
from smm_gym.harness import full_env_id

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
ALGORITHMS = ("ppo", "sac")
#: Seeds of evaluation episodes start here, far from the training seeds.
EVAL_SEED = 1_000_000
#: Keys of a hyperparameter section that are the suite's, not the algorithm's.
SUITE_KEYS = ("policy", "image_size", "max_episode_steps", "n_envs", "eval_freq", "eval_episodes")


def load_hyperparams(algo: str, env_id: str) -> dict[str, Any]:
    """The versioned hyperparameters of ``algo`` for ``env_id`` (baselines/hyperparams)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    table = tomllib.loads((HYPERPARAMS / f"{algo}.toml").read_text())
    env_id = full_env_id(env_id)
    if env_id not in table:
        known = [k for k in table if k != "version"]
        raise ValueError(f"no {algo} hyperparameters for {env_id!r}: known {known}")
    return {"version": table["version"], **table[env_id]}


def _env_kwargs(params: dict[str, Any]) -> dict[str, Any]:
    return {
        "image_size": tuple(params["image_size"]),
        "max_episode_steps": params["max_episode_steps"],
    }


def train(
    algo: str,
    env_id: str,
    timesteps: int,
    seed: int = 0,
    n_envs: int | None = None,
    out_dir: str | Path = "runs",
    progress_bar: bool = True,
    subprocess: bool = False,
    overrides: dict[str, Any] | None = None,
) -> Path:
    """Train and save; returns the path of the saved model (``<out_dir>/model.zip``).

    ``subprocess`` steps the ``n_envs`` envs in SubprocVecEnv workers; on this 2-core machine
    the textured-plane envs are so cheap that one process (DummyVecEnv) is faster
    (benchmarks/training_throughput.py), so it is off by default."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecTransposeImage

    if not (isinstance(timesteps, int) and timesteps > 0):
        raise ValueError(f"timesteps must be a positive integer, got {timesteps!r}")
    env_id = full_env_id(env_id)
    params = {**load_hyperparams(algo, env_id), **(overrides or {})}
    n_envs = int(n_envs or params["n_envs"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env_kwargs = _env_kwargs(params)
    vec_cls = SubprocVecEnv if subprocess and n_envs > 1 else DummyVecEnv
    vec_kwargs = {"start_method": "spawn"} if vec_cls is SubprocVecEnv else None
    venv = make_vec_env(
        make_training_env,
        n_envs=n_envs,
        seed=seed,
        vec_env_cls=vec_cls,
        vec_env_kwargs=vec_kwargs,
        env_kwargs={"env_id": env_id, **env_kwargs},
    )
    eval_env = VecTransposeImage(
        make_vec_env(
            make_training_env, n_envs=1, seed=EVAL_SEED, env_kwargs={"env_id": env_id, **env_kwargs}
        )
    )
    algo_kwargs = {k: v for k, v in params.items() if k not in (*SUITE_KEYS, "version")}
    cls = {"ppo": PPO, "sac": SAC}[algo]
    model = cls(
        params["policy"],
        venv,
        seed=seed,
        verbose=0,
        device="cpu",
        tensorboard_log=str(out / "tensorboard"),
        **algo_kwargs,
    )
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=params["eval_episodes"],
        eval_freq=max(params["eval_freq"] // n_envs, 1),
        best_model_save_path=str(out),
        log_path=str(out),
        deterministic=True,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=callback, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    model.save(out / "model.zip")
    venv.close()
    eval_env.close()
    metadata = {
        "algo": algo,
        "env": env_id,
        "seed": seed,
        "timesteps": timesteps,
        "n_envs": n_envs,
        "wall_time_s": round(wall, 1),
        "env_steps_per_s": round(timesteps / wall, 1),
        "hyperparams": params,
        "versions": _versions(),
        "best_model": "best_model.zip" if (out / "best_model.zip").exists() else None,
    }
    _write_json(out / "model.json", metadata)
    if (out / "evaluations.npz").exists():
        learning_curve(
            out / "evaluations.npz", out / "learning_curve.png", f"{algo.upper()} on {env_id}"
        )
    return out / "model.zip"


def learning_curve(evaluations: Path, path: Path, title: str) -> Path:
    """Mean evaluation reward and success rate against training steps."""
    import matplotlib.pyplot as plt

    from smm_gym import figures  # noqa: F401  (selects the Agg backend)

    data = np.load(evaluations)
    steps, rewards = data["timesteps"], data["results"]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    ax.plot(steps, rewards.mean(axis=1), marker="o", label="mean eval reward")
    ax.fill_between(steps, rewards.min(axis=1), rewards.max(axis=1), alpha=0.2)
    ax.set(xlabel="environment steps", ylabel="episode reward", title=title)
    ax.grid(alpha=0.3)
    if "successes" in data and data["successes"].size:
        twin = ax.twinx()
        twin.plot(
            steps, data["successes"].mean(axis=1), color="C1", marker="s", label="eval success rate"
        )
        twin.set(ylabel="success rate (1 mm, 0.1 deg)", ylim=(-0.05, 1.05))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    from smm_gym.evaluation import metadata

    return {
        **metadata(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    tmp.replace(path)
