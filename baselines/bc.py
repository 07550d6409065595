"""Behaviour cloning from a Minari dataset of demonstrations (``smm-gym demos``).

``smm-gym train --algo bc --env ID --dataset NAME`` fits the DAgger student's network
(``dagger.Student``: an SB3 PPO policy on ``ServoImages``) to the demonstrated actions by
mean-squared error on the mean action, the actions scaled to [-1, 1] by the env's velocity
limits. The dataset must be of the same env id and action space. The saved ``model.zip``
loads like any SB3 model (``sb3:PATH``) and DAgger's rounds can start from it
(``smm-gym train --algo dagger --init-student RUN``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from smm_gym.baselines.common import load_recipe, versions, write_json
from smm_gym.baselines.dagger import Student, held_out_success
from smm_gym.evaluation.harness import full_env_id


def load_demonstrations(name: str, env_id: str, size: tuple[int, int], limit: int):
    """The first ``limit`` steps of the Minari dataset ``name`` as student inputs (N, 3C, H, W)
    and labels in [-1, 1] (N, A), the velocity limits that scaled them, and the dataset's
    metadata. Refuses a dataset of another env id
    or action space, naming both."""
    from smm_gym.baselines.demos import import_minari
    from smm_gym.baselines.wrappers import servo_images

    dataset = import_minari().load_dataset(name)
    recorded = dataset.spec.env_spec.id if dataset.spec.env_spec is not None else None
    if recorded != env_id:
        raise ValueError(f"dataset {name!r} was recorded on {recorded!r}, not on {env_id!r}")
    space = gym.spec(env_id).make().action_space
    if dataset.action_space != space:
        raise ValueError(
            f"dataset {name!r} has actions in {dataset.action_space}, the env {env_id!r} in {space}"
        )
    images, labels = [], []
    for episode in dataset.iterate_episodes():
        observations = episode.observations
        for t in range(len(episode.actions)):
            if len(labels) == limit:
                break
            observation = {k: observations[k][t] for k in ("image", "desired_image")}
            images.append(servo_images(observation, size).transpose(2, 0, 1))
            labels.append(np.clip(episode.actions[t] / space.high, -1.0, 1.0))
    return (
        np.ascontiguousarray(np.stack(images)),
        np.stack(labels).astype(np.float32),
        space.high,
        dataset.storage.metadata,
    )


def train_bc(
    env_id: str,
    timesteps: int,
    seed: int = 0,
    out_dir: str | Path = "runs",
    dataset: str | None = None,
    overrides: dict[str, Any] | None = None,
    **_: Any,
) -> Path:
    """Fit the student to at most ``timesteps`` demonstrated steps of ``dataset``; save
    ``model.zip`` and ``model.json``; the path of ``model.zip``."""
    if not dataset:
        raise ValueError("bc trains from a Minari dataset: give its name (--dataset)")
    env_id = full_env_id(env_id)
    recipe = {**load_recipe("bc", env_id), **(overrides or {})}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    student = Student(env_id, recipe, seed, recipe["student_learning_rate"])
    start = time.perf_counter()
    images, labels, limits, metadata = load_demonstrations(dataset, env_id, student.size, timesteps)
    loss = student.fit(images, labels, int(recipe["epochs"]), rng)
    wall = time.perf_counter() - start
    success = held_out_success(env_id, recipe, None, student, int(recipe["eval_episodes"]), seed)
    student.model.save(out / "model.zip")
    write_json(
        out / "model.json",
        {
            "algo": "bc",
            "env": env_id,
            "seed": seed,
            "dataset": {"name": dataset, "steps": len(labels), **metadata.get("smm_gym", {})},
            "velocity_limits": limits.tolist(),
            "timesteps": len(labels),
            "loss": loss,
            "held_out_success": success,
            "wall_time_s": round(wall, 1),
            "recipe": recipe,
            "versions": versions(),
        },
    )
    return out / "model.zip"
