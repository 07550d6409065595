"""Gymnasium wrappers that make a servo env trainable by stable-baselines3 image policies."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import RescaleAction


class StackImages(gym.ObservationWrapper):
    """``Dict(image, desired_image)`` -> one uint8 (H, W, 2C) image, current channels first,
    for SB3's ``CnnPolicy`` (channel-last images are transposed by SB3 itself)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        image = env.observation_space["image"]
        h, w, c = image.shape
        self.observation_space = spaces.Box(0, 255, (h, w, 2 * c), np.uint8)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return stack(observation)


def stack(observation: dict[str, np.ndarray]) -> np.ndarray:
    """The stacked image of a servo observation."""
    return np.concatenate([observation["image"], observation["desired_image"]], axis=-1)


def make_training_env(env_id: str, seed: int | None = None, **env_kwargs: Any) -> gym.Env:
    """The env as the RL baselines see it: actions in [-1, 1], images stacked."""
    env = gym.make(env_id, **env_kwargs)
    ones = np.ones(env.action_space.shape, np.float32)
    env = RescaleAction(env, min_action=-ones, max_action=ones)
    env = StackImages(env)
    if seed is not None:
        env.reset(seed=seed)
    return env
