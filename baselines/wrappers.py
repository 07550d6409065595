"""Gymnasium wrappers that make a servo env trainable by stable-baselines3 image policies."""

from __future__ import annotations

from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import RescaleAction


class ServoImages(gym.ObservationWrapper):
    """``Dict(image, desired_image)`` -> one uint8 (H, W, 3C) image for SB3's ``CnnPolicy``:
    the current image, the desired image and their difference ``(I - I*) / 2 + 128`` (the error
    a direct servo minimises, given to the network rather than left for it to learn), resized to
    ``size = (H, W)`` if given. Channel-last; SB3 transposes image spaces itself."""

    def __init__(self, env: gym.Env, size: tuple[int, int] | None = None) -> None:
        super().__init__(env)
        h, w, c = env.observation_space["image"].shape
        self.size = None if size is None else (int(size[0]), int(size[1]))
        h, w = self.size or (h, w)
        self.observation_space = spaces.Box(0, 255, (h, w, 3 * c), np.uint8)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return servo_images(observation, self.size)


def servo_images(observation: dict[str, np.ndarray], size: tuple[int, int] | None = None):
    """The learning image of a servo observation, resized to ``size = (H, W)`` if given (area
    interpolation, as the env's own pixels)."""
    current, desired = observation["image"], observation["desired_image"]
    if size is not None and current.shape[:2] != tuple(size):
        h, w = size
        channels = current.shape[2]
        current, desired = (
            cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA).reshape(h, w, channels)
            for im in (current, desired)
        )
    difference = (current.astype(np.int16) - desired) // 2 + 128
    return np.concatenate([current, desired, difference.astype(np.uint8)], axis=-1)


def make_training_env(
    env_id: str,
    seed: int | None = None,
    size: tuple[int, int] | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """The env as the RL baselines see it: actions in [-1, 1], ``ServoImages`` observations
    resized to ``size = (H, W)`` if given (a model then trains on the pipeline it is evaluated
    on: the env's renders, area-resized)."""
    env = gym.make(env_id, **env_kwargs)
    ones = np.ones(env.action_space.shape, np.float32)
    env = RescaleAction(env, min_action=-ones, max_action=ones)
    env = ServoImages(env, size)
    if seed is not None:
        env.reset(seed=seed)
    return env
