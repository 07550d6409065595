"""What every learned baseline shares: recipes, training envs, metadata, learning curves.

A recipe is a section of ``baselines/hyperparams/<algo>.toml`` per env id (versioned, in the
style of rl-baselines3-zoo). Its suite keys (``SUITE_KEYS``) say how the suite builds the
training envs and the curriculum; the other keys go to the algorithm.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from smm_gym.baselines.scenes import randomization
from smm_gym.evaluation.harness import full_env_id

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
#: ``smm-gym train --algo`` values.
ALGORITHMS = ("ppo", "sac", "dagger", "residual", "posereg", "bc")
#: Keys of a recipe that are the suite's, not the algorithm's.
SUITE_KEYS = (
    "timesteps",
    "policy",
    "image_size",
    "render_size",
    "max_episode_steps",
    "n_envs",
    "vec_env",
    "env_kwargs",
    "randomize",
    "normalize_reward",
    "curriculum",
    "keep_best",
    "eval_freq",
    "eval_episodes",
    "teacher",
    "rounds",
    "epochs",
    "student_learning_rate",
    "finetune_timesteps",
    "finetune_log_std",
    "critic_warmup_timesteps",
    "base",
    "residual_scale",
    "residual_gate",
    "residual_dead_zone",
    "training_dead_zone",
    "scenes",
    "scene_count",
    "dead_leaves_share",
    "version",
)


def load_recipe(algo: str, env_id: str) -> dict[str, Any]:
    """The versioned recipe of ``algo`` for ``env_id`` (baselines/hyperparams/ALGO.toml)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}: expected one of {', '.join(ALGORITHMS)}")
    table = tomllib.loads((HYPERPARAMS / f"{algo}.toml").read_text())
    env_id = full_env_id(env_id)
    if env_id not in table:
        known = [k for k in table if k != "version"]
        raise ValueError(f"no {algo} recipe for {env_id!r}: recipes exist for {known}")
    return {"version": table["version"], **table[env_id]}


def env_kwargs(recipe: dict[str, Any]) -> dict[str, Any]:
    """Arguments of the training envs: the size they render at (the recipe's ``render_size``,
    else its ``image_size``), time limit, the recipe's env_kwargs and its domain
    randomisation (``randomize``: perturbations, ``smm_gym.baselines.scenes``)."""
    kwargs = {
        "image_size": tuple(recipe.get("render_size", recipe["image_size"])),
        "max_episode_steps": recipe["max_episode_steps"],
    }
    for key, value in recipe.get("env_kwargs", {}).items():
        kwargs[key] = tuple(value) if isinstance(value, list) else value
    randomize = randomization(recipe)
    if randomize:  # domain randomisation: the envs' own perturbations of the current view
        kwargs["perturbations"] = (*kwargs.get("perturbations", ()), *randomize)
    return kwargs


def training_env_kwargs(recipe: dict[str, Any]) -> dict[str, Any]:
    """Arguments of ``make_training_env``: the env's (``env_kwargs``) and the learning image
    size ``size`` (the recipe's ``image_size``)."""
    return {**env_kwargs(recipe), "size": tuple(recipe["image_size"])}


def policy_class(name: str):
    """A recipe's ``policy``: an SB3 alias (``CnnPolicy``) as is, a dotted name
    (``smm_gym.baselines.goal_policy.GoalCentredCnnPolicy``, as rl-baselines3-zoo reads it)
    imported."""
    if "." not in name:
        return name
    import importlib

    module, _, attr = name.rpartition(".")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"recipe policy {name!r} cannot be imported: {err}") from err


def algo_kwargs(recipe: dict[str, Any]) -> dict[str, Any]:
    """The recipe's keys that belong to the SB3 algorithm."""
    return {k: v for k, v in recipe.items() if k not in SUITE_KEYS}


def versions() -> dict[str, str]:
    """Library versions and machine, for a model's metadata."""
    import stable_baselines3
    import torch

    from smm_gym.evaluation.runner import metadata

    return {
        **metadata(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Through a temporary sibling, renamed into place: never half-written."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    tmp.replace(path)


def learning_curve(history: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Held-out success (within 1 cm and 1 deg) against environment steps and wall time, with
    the curriculum's start scale; ``history`` rows hold timesteps, wall_s, success, scale."""
    import matplotlib.pyplot as plt

    from smm_gym.evaluation import figures  # noqa: F401  (selects the Agg backend)

    steps = np.array([h["timesteps"] for h in history])
    wall = np.array([h["wall_s"] for h in history]) / 60.0
    success = np.array([h["success"] for h in history])
    scale = np.array([h.get("scale", 1.0) for h in history])
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.6), dpi=110, sharey=True)
    for ax, x, label in ((axes[0], steps, "environment steps"), (axes[1], wall, "wall time (min)")):
        ax.plot(x, success, marker="o", label="held-out success (1 cm, 1 deg)")
        ax.plot(x, scale, ls="--", color="C1", label="start-range scale")
        ax.set(xlabel=label, ylim=(-0.05, 1.05))
        ax.grid(alpha=0.3)
    axes[0].set(ylabel="fraction")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def save_checkpoint(model, out: Path, timesteps: int, metadata: dict[str, Any]) -> Path:
    """An SB3 model saved as ``out/checkpoints/step_<timesteps>.zip`` with its metadata beside
    (``.json``: what ``sb3_policy.load`` reads), for the held-out curve drawn after training."""
    folder = out / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"step_{timesteps}.zip"
    model.save(folder / f"step_{timesteps}.tmp.zip")
    (folder / f"step_{timesteps}.tmp.zip").replace(path)
    write_json(path.with_suffix(".json"), {**metadata, "timesteps": timesteps})
    return path
