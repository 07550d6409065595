"""Gymnasium wrappers that make a servo env trainable by stable-baselines3 image policies."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import RescaleAction

from smm_gym.baselines.scenes import training_seed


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


#: Stream of the generator that draws a ``SceneSampler``'s scenes (apart from the env's own).
SCENE_STREAM = 104_729


class SceneSampler(gym.Wrapper):
    """An env over several scenes: each reset draws the episode's scene (uniform over
    ``scenes``) and resets that scene's env, built by ``make(scene)`` when drawn (the
    ``cache`` most recent kept). The draws come from a generator seeded by the reset seed; a
    reset without one seeds the drawn env from that generator (a tune-split seed,
    ``training_seed``), so a seeded first reset fixes every later episode."""

    def __init__(
        self, make: Callable[[str], gym.Env], scenes: Sequence[str], cache: int = 64
    ) -> None:
        if not scenes:
            raise ValueError("a SceneSampler needs at least one scene")
        if not (isinstance(cache, int) and cache >= 1):
            raise ValueError(f"cache must be a positive number of envs, got {cache!r}")
        self._make, self.scenes, self._cache = make, tuple(scenes), cache
        self._envs: OrderedDict[str, gym.Env] = OrderedDict()
        self.scene = self.scenes[0]
        super().__init__(self._env(self.scene))
        self._draws = np.random.default_rng(SCENE_STREAM)

    def _env(self, scene: str) -> gym.Env:
        """The scene's env; the ``cache`` most recently drawn are kept, older ones closed."""
        if scene in self._envs:
            self._envs.move_to_end(scene)
        else:
            self._envs[scene] = self._make(scene)
            if len(self._envs) > self._cache:
                self._envs.popitem(last=False)[1].close()
        return self._envs[scene]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._draws = np.random.default_rng([seed, SCENE_STREAM])
        else:
            seed = training_seed(self._draws)
        self.scene = self.scenes[int(self._draws.integers(len(self.scenes)))]
        self.env = self._env(self.scene)
        observation, info = self.env.reset(seed=seed, options=options)
        return observation, {**info, "scene": self.scene}

    def close(self) -> None:
        for env in self._envs.values():
            env.close()


def scene_env(env_id: str, scenes: Sequence[str | None] = (None,), **env_kwargs: Any) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)``, on ``scenes`` (textures; ``None``: the env's own)
    through a ``SceneSampler`` when they are more than its own scene."""
    scenes = tuple(dict.fromkeys(scenes))  # distinct, in order
    if scenes == (None,):
        return gym.make(env_id, **env_kwargs)
    return SceneSampler(lambda scene: gym.make(env_id, **{**env_kwargs, "texture": scene}), scenes)


def make_training_env(
    env_id: str,
    seed: int | None = None,
    size: tuple[int, int] | None = None,
    scenes: Sequence[str | None] = (None,),
    **env_kwargs: Any,
) -> gym.Env:
    """The env as the RL baselines see it: actions in [-1, 1], ``ServoImages`` observations
    resized to ``size = (H, W)`` if given (a model then trains on the pipeline it is evaluated
    on: the env's renders, area-resized); on ``scenes`` (``scene_env``)."""
    env = scene_env(env_id, scenes, **env_kwargs)
    ones = np.ones(env.action_space.shape, np.float32)
    env = RescaleAction(env, min_action=-ones, max_action=ones)
    env = ServoImages(env, size)
    if seed is not None:
        env.reset(seed=seed)
    return env
