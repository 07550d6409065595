"""An SB3 ``VecEnv`` over the suite's native vector envs: the training view of
``make_training_env`` (actions in [-1, 1], ``ServoImages`` observations) for N envs stepped as
one batch, so ``smm-gym train`` and rl-baselines3-zoo skip the per-env Python loop of
``DummyVecEnv`` and the pipes of ``SubprocVecEnv``.

Seeds, options and episode ends follow SB3's ``DummyVecEnv``: ``seed(s)`` gives env ``i`` the
seed ``s + i``; a finished env restarts in the same step, its last observation in
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` set for time limits. The
actions are rescaled and the observations built with the single-env wrappers' own formulas
(``gymnasium.wrappers.utils.rescale_box``, ``servo_images``), so both paths see the same data
(tests/test_native_vec_env.py).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers.utils import rescale_box
from stable_baselines3.common.vec_env import VecEnv

from smm_gym.baselines.wrappers import servo_images


class NativeVecEnv(VecEnv):
    """``n_envs`` envs of ``env_id`` (built with ``**env_kwargs``) in one native vector env,
    as SB3 sees ``make_vec_env(make_training_env, ...)``; ``size = (H, W)`` resizes the
    learning images as ``make_training_env`` does."""

    def __init__(
        self, env_id: str, n_envs: int, size: tuple[int, int] | None = None, **env_kwargs: Any
    ) -> None:
        self.venv = gym.make_vec(
            env_id,
            n_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.SAME_STEP,
            **env_kwargs,
        )
        single = self.venv.single_action_space
        ones = np.ones(single.shape, np.float32)
        action_space, _, self._to_env = rescale_box(single, -ones, ones)
        self.size = None if size is None else (int(size[0]), int(size[1]))
        h, w, c = self.venv.single_observation_space["image"].shape
        h, w = self.size or (h, w)
        observation_space = spaces.Box(0, 255, (h, w, 3 * c), np.uint8)
        super().__init__(n_envs, observation_space, action_space)
        self._actions: np.ndarray | None = None

    def _learning_images(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        return np.stack(
            [
                servo_images({k: v[i] for k, v in observations.items()}, self.size)
                for i in range(self.num_envs)
            ]
        )

    def reset(self):
        options = [o or None for o in self._options]
        observations, infos = self.venv.reset(seed=list(self._seeds), options=options)
        self.reset_infos = _split(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return self._learning_images(observations)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._to_env(np.asarray(actions))

    def step_wait(self):
        observations, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        latest = {k: v for k, v in infos.items() if not k.startswith(("final", "_final"))}
        step_infos = _split(latest, self.num_envs)  # a finished env's reset info, see below
        finals = _split(infos.get("final_info", {}), self.num_envs)
        for i in range(self.num_envs):
            if dones[i]:
                self.reset_infos[i] = step_infos[i]
                step_infos[i] = finals[i]
                step_infos[i]["terminal_observation"] = servo_images(
                    infos["final_obs"][i], self.size
                )
            step_infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return self._learning_images(observations), rewards.astype(np.float32), dones, step_infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return [
            getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def _split(infos: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """Per-env info dicts of a vector info dict (keys whose ``_key`` mask is set)."""
    out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, values in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        for i in range(num_envs):
            if mask is None or mask[i]:
                out[i][key] = values[i]
    return out
