"""A classical controller plus a learned residual: ``a = base(o) + s g(o) r(o)``.

``base`` is a suite controller (``smm`` by default) acting on the env's full observation; ``r``
is a PPO policy on ``ServoImages`` in [-1, 1]; ``s`` (``residual_scale``) is the residual's
share of the velocity limits; the gate ``g`` (``ResidualGate``) fades the residual out as the
current image approaches the desired one and is exactly 0 once they match to within a dead zone
of grey levels, so near the goal the controller is the base controller alone and keeps its
precision. The action network starts at zero, so the
untrained (deterministic) agent behaves exactly as ``base``. Trained with PPO on the env's
default progress reward, from starts where the base controller fails (the recipe's wide start
range and, optionally, perturbations).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from smm_gym.baselines.common import (
    env_kwargs,
    load_recipe,
)
from smm_gym.baselines.rl import learn_and_save, new_model, normalize_rewards, vec_over_scenes
from smm_gym.baselines.scenes import EVAL_SEED, eval_scenes, scene_metadata, training_scenes
from smm_gym.baselines.wrappers import ServoImages, scene_env
from smm_gym.evaluation.harness import full_env_id


@dataclass(frozen=True)
class ResidualGate:
    """``g = clip((d - dead_zone) / (full_scale - dead_zone), 0, 1)`` with ``d = mean |I - I*|``
    (grey levels): 1 far from the goal, 0 once the images match to within ``dead_zone``.

    A gate linear in ``d`` down to 0 (version 2 of the recipe, ``dead_zone = 0``) leaves a
    residual proportional to the misalignment, which can balance the base controller's own
    pull short of the goal: on FreeCamera6DoF-v0, ``d`` is 0.6 to 1.3 grey levels at 1 mm
    from the goal (camera, astronaut, brick, grass), so a full-scale gate of 8 still passed
    8 to 16 % of the residual there.
    """

    full_scale: float
    dead_zone: float = 0.0

    def __post_init__(self) -> None:
        if not self.full_scale > 0:
            raise ValueError(
                f"residual_gate must be a positive grey level, got {self.full_scale!r}"
            )
        if not 0 <= self.dead_zone < self.full_scale:
            raise ValueError(
                f"residual_dead_zone must be in [0, residual_gate = {self.full_scale}) grey "
                f"levels, got {self.dead_zone!r}"
            )

    def __call__(self, observation: dict[str, np.ndarray]) -> float:
        difference = np.abs(
            observation["image"].astype(np.int16) - observation["desired_image"].astype(np.int16)
        )
        ramp = (float(difference.mean()) - self.dead_zone) / (self.full_scale - self.dead_zone)
        return min(1.0, max(0.0, ramp))


class ResidualAction(gym.Wrapper):
    """The agent's action in [-1, 1] is a residual added to the ``base`` controller's twist."""

    def __init__(self, env: gym.Env, base: str, scale: float, gate: ResidualGate) -> None:
        from smm_gym.controllers.registry import make_controller

        super().__init__(env)
        if not 0 < scale <= 1:
            raise ValueError(f"residual_scale must be in (0, 1], got {scale!r}")
        self.base_name, self.scale, self.gate = base, float(scale), gate
        self.base = make_controller(base)
        ones = np.ones(env.action_space.shape, np.float32)
        self.action_space = spaces.Box(-ones, ones, dtype=np.float32)

    def reset(self, **kwargs: Any):
        observation, info = self.env.reset(**kwargs)
        self.base.reset(observation, info)
        self._limits = np.asarray(info["velocity_limits"], dtype=np.float64)
        self._last = (observation, info)
        return observation, info

    def step(self, action):
        observation, info = self._last
        twist = combine(
            self.base.act(observation, info),
            action,
            observation,
            self._limits,
            self.scale,
            self.gate,
        )
        observation, reward, terminated, truncated, info = self.env.step(twist)
        self._last = (observation, info)
        return observation, reward, terminated, truncated, info


def combine(
    base_twist, residual, observation, limits, scale: float, gate: ResidualGate
) -> np.ndarray:
    """``base + scale * g(o) * residual * limits``, clipped to the limits."""
    residual = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
    twist = np.asarray(base_twist, dtype=np.float64) + (
        scale * gate(observation) * residual * limits
    )
    return np.clip(twist, -limits, limits)


def make_residual_env(
    env_id: str,
    base: str,
    scale: float,
    gate: ResidualGate,
    size: tuple[int, int],
    seed: int | None = None,
    scenes: tuple[str | None, ...] = (None,),
    **kwargs: Any,
) -> gym.Env:
    """The env as the residual agent sees it: residual actions, ``ServoImages`` of ``size``
    (the base controller sees the env's own images); on ``scenes`` (``scene_env``)."""
    env = ServoImages(ResidualAction(scene_env(env_id, scenes, **kwargs), base, scale, gate), size)
    if seed is not None:
        env.reset(seed=seed)
    return env


def zero_residual(model) -> None:
    """Zero the action network: the deterministic residual is 0, the agent is its base."""
    import torch

    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()


def train_residual(
    env_id: str,
    timesteps: int,
    seed: int = 0,
    n_envs: int | None = None,
    out_dir: str | Path = "runs",
    progress_bar: bool = True,
    base: str | None = None,
    overrides: dict[str, Any] | None = None,
    **_: Any,
) -> Path:
    """Train the residual with PPO; returns the path of ``model.zip``."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecTransposeImage

    env_id = full_env_id(env_id)
    recipe = {**load_recipe("residual", env_id), **(overrides or {})}
    base = base or recipe["base"]
    settings = {
        "env_id": env_id,
        "base": base,
        "scale": recipe["residual_scale"],
        # the gate in training; the deployed gate (metadata) may add a dead zone
        "gate": ResidualGate(recipe["residual_gate"], recipe.get("training_dead_zone", 0.0)),
        **env_kwargs(recipe),
    }
    settings["size"] = settings.pop("image_size")
    n_envs = int(n_envs or recipe["n_envs"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenes = training_scenes(recipe, seed)
    curve = eval_scenes(recipe, seed, int(recipe["eval_episodes"]))
    venv = normalize_rewards(
        vec_over_scenes(make_residual_env, n_envs, seed, scenes, False, **settings), recipe
    )
    eval_env = VecTransposeImage(
        vec_over_scenes(make_residual_env, 1, EVAL_SEED + seed, curve, False, **settings)
    )
    model = new_model(PPO, recipe, venv, seed, out)
    zero_residual(model)
    metadata = {
        "algo": "residual",
        "base": base,
        "residual_scale": recipe["residual_scale"],
        "residual_gate": recipe["residual_gate"],
        "residual_dead_zone": recipe.get("residual_dead_zone", 0.0),
        "training_dead_zone": recipe.get("training_dead_zone", 0.0),
        "env": env_id,
        "seed": seed,
        "n_envs": n_envs,
        **scene_metadata(scenes, curve),
    }
    return learn_and_save(
        model,
        venv,
        eval_env,
        recipe,
        timesteps,
        out,
        metadata,
        f"{base} + residual on {env_id}",
        progress_bar,
    )
