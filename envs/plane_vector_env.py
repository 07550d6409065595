"""Native vector envs of the textured-plane ids: N envs stepped as one batch.

``gym.make_vec("smm_gym/<id>", num_envs=N, vectorization_mode="vector_entry_point")`` for every
Planar3DoF and FreeCamera6DoF id (and their Occluded / Lighting / Noisy variants). A step moves
all N cameras with one batched pose update (``smm_gym.pose_kernels.integrate``), renders the N
views with one call (``PlaneRenderer.render_batch``) and computes the N pose errors and visible
fractions in batched kernels; the rest (perturbations, rewards, resets) runs the single env's
own code per env. The single envs use the same kernels one pose at a time, so for the same seeds
observations, rewards, terminations, truncations and infos equal those of N envs made with
``gym.make`` in a ``SyncVectorEnv``, bit for bit (tests/test_vector_envs.py).

Conventions as Gymnasium's ``SyncVectorEnv``: ``reset(seed=s)`` seeds env ``i`` with ``s + i``
(or takes a list of N seeds); ``options`` is one dict for every env, a list of N dicts (one per
env) or a dict with ``"reset_mask"`` (reset those envs only); autoreset ``NEXT_STEP`` by default,
``SAME_STEP`` (``final_obs`` / ``final_info`` in the step's info) or ``DISABLED``
(``autoreset_mode=``); truncation after ``max_episode_steps`` (the registered 400).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from smm_gym import pose_kernels
from smm_gym.envs.free_camera_6dof import FreeCamera6DoFEnv
from smm_gym.envs.planar_3dof import Planar3DoFEnv
from smm_gym.envs.registration import MAX_EPISODE_STEPS
from smm_gym.envs.textured_plane_env import TexturedPlaneEnv


class TexturedPlaneVectorEnv(VectorEnv):
    """``num_envs`` copies of ``env_class`` (built with ``**kwargs``) stepped as one batch."""

    def __init__(
        self,
        env_class: type[TexturedPlaneEnv],
        num_envs: int,
        *,
        max_episode_steps: int | None = MAX_EPISODE_STEPS,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if max_episode_steps is not None and not (
            isinstance(max_episode_steps, int) and max_episode_steps > 0
        ):
            raise ValueError(
                f"max_episode_steps must be a positive step count or None, "
                f"got {max_episode_steps!r}"
            )
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = ", ".join(repr(m.value) for m in AutoresetMode)
            raise ValueError(
                f"unknown autoreset_mode {autoreset_mode!r}: expected {modes}"
            ) from None
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.envs = [env_class(render_mode=render_mode, **kwargs) for _ in range(self.num_envs)]
        spec = EnvSpec(f"smm_gym/{env_class.__name__}", max_episode_steps=max_episode_steps)
        for env in self.envs:
            env.spec = spec  # the reward's horizon, as gym.make gives a single env
        first = self.envs[0]
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self._axes = list(first.twist_axes)
        self._elapsed = np.zeros(self.num_envs, np.int64)
        self._autoreset = np.zeros(self.num_envs, bool)
        self._images: list[dict[str, np.ndarray] | None] = [None] * self.num_envs  # last obs

    # ------------------------------------------------------------------------------- reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | Sequence[dict[str, Any] | None] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        seeds = self._seeds(seed)
        mask = np.ones(self.num_envs, bool)
        if isinstance(options, dict) and "reset_mask" in options:
            options = dict(options)
            mask = _check_mask(options.pop("reset_mask"), self.num_envs)
        per_env = self._options(options)
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            self._images[i], info = self.envs[i].reset(seed=seeds[i], options=per_env[i])
            self._elapsed[i], self._autoreset[i] = 0, False
            infos = self._add_info(infos, info, int(i))
        return self._observations(), infos

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(
                f"seed must be an int or {self.num_envs} seeds (one per env), got {len(seeds)}"
            )
        return seeds

    def _options(self, options: Any) -> list[dict[str, Any] | None]:
        if options is None or isinstance(options, dict):
            return [options] * self.num_envs
        if not isinstance(options, list | tuple) or len(options) != self.num_envs:
            count = len(options) if isinstance(options, list | tuple) else type(options).__name__
            raise ValueError(
                f"options must be one dict for every env or a list of {self.num_envs} dicts "
                f"(one per env), got {count}"
            )
        for i, entry in enumerate(options):
            if entry is not None and not isinstance(entry, dict):
                raise ValueError(f"options[{i}] must be a dict or None, got {entry!r}")
        return list(options)

    # -------------------------------------------------------------------------------- step
    def step(self, actions: np.ndarray):
        a = np.asarray(actions, dtype=np.float64)
        expected = self.action_space.shape
        if a.shape != expected:
            raise ValueError(
                f"actions must have shape {expected} (num_envs, action), got {a.shape}"
            )
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, bool)
        truncated = np.zeros(self.num_envs, bool)
        resetting = self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        active = np.flatnonzero(~resetting) if resetting is not None else np.arange(self.num_envs)
        if len(active):
            bad = ~np.isfinite(a[active]).all(axis=1)
            if bad.any():
                i = int(active[np.argmax(bad)])
                raise ValueError(f"actions[{i}] must be finite, got {a[i].tolist()}")
        step_infos = self._step_batch(a, active, rewards, terminated, truncated)
        infos: dict[str, Any] = {}
        if resetting is None or not resetting.any():
            infos = _merge(step_infos)  # every env stepped
        else:
            for i in range(self.num_envs):
                if resetting[i]:
                    self._images[i], info = self.envs[i].reset()
                    self._elapsed[i] = 0
                else:
                    info = step_infos[int(np.searchsorted(active, i))]
                infos = self._add_info(infos, info, i)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = np.flatnonzero(terminated | truncated)
            if len(done):
                infos = self._same_step_resets(done, step_infos, active)
        self._autoreset = terminated | truncated
        return self._observations(), rewards, terminated, truncated, infos

    def _step_batch(self, actions, active, rewards, terminated, truncated) -> list[dict[str, Any]]:
        """Step the envs ``active`` with their actions; fill their rewards and flags; return
        their infos (in ``active``'s order)."""
        if not len(active):
            return []
        envs = [self.envs[i] for i in active]
        first = envs[0]
        requested = actions[active]
        clipped = np.clip(requested, first._low, first._high)
        twists = np.zeros((len(active), 6))
        twists[:, self._axes] = clipped
        poses = np.stack([env._pose for env in envs])
        moved = np.empty_like(poses)
        pose_kernels.integrate(poses, twists * first.dt, moved)
        images = first.renderer.render_batch(moved)
        desired = np.stack([env._desired_pose for env in envs])
        errors = np.empty((len(active), 8))
        pose_kernels.pose_errors(moved, desired, errors)
        visible = self._visible_fractions(envs, moved)
        infos = []
        for k, (i, env) in enumerate(zip(active, envs, strict=True)):
            env._pose = moved[k]
            env._steps += 1
            self._elapsed[i] += 1
            self._images[i] = env._observe_image(images[k])
            clipped_k = bool(np.any(clipped[k] != requested[k]))
            info = env._info_from(errors[k], float(visible[k]), clipped_k)
            info["executed_twist"] = twists[k]
            terminated[i], rewards[i] = env._outcome(info)
            limit = self.max_episode_steps
            truncated[i] = limit is not None and self._elapsed[i] >= limit
            infos.append(info)
        return infos

    def _visible_fractions(self, envs: list[TexturedPlaneEnv], poses: np.ndarray) -> np.ndarray:
        """Visible fraction of each env's desired view; envs with the same desired pose share one
        batched call."""
        groups: dict[bytes, list[int]] = {}
        for k, env in enumerate(envs):
            groups.setdefault(env._overlap_pose.tobytes(), []).append(k)
        visible = np.empty(len(envs))
        for members in groups.values():
            visible[members] = envs[members[0]]._overlap.fractions(poses[members])
        return visible

    def _same_step_resets(self, done, step_infos, active) -> dict[str, Any]:
        """SAME_STEP autoreset: finished envs restart now; the step's info carries their
        ``final_obs`` and ``final_info``, then their reset info (as ``SyncVectorEnv``)."""
        infos: dict[str, Any] = {}
        for i in range(self.num_envs):
            info = step_infos[i]
            if i in done:
                final = {"final_obs": self._images[i], "final_info": info}
                infos = self._add_info(infos, final, i)
                self._images[i], info = self.envs[i].reset()
                self._elapsed[i] = 0
            infos = self._add_info(infos, info, i)
        return infos

    # ------------------------------------------------------------------------ observations
    def _observations(self) -> dict[str, np.ndarray]:
        return {key: np.stack([o[key] for o in self._images]) for key in ("image", "desired_image")}

    def render(self) -> tuple[np.ndarray | None, ...]:
        return tuple(env.render() for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name`` of every env: called with the arguments if callable, else read."""
        results = []
        for env in self.envs:
            attribute = getattr(env, name)
            results.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
        return tuple(results)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values: Any) -> None:
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs 1 or {self.num_envs} values, got {len(values)}")
        for env, value in zip(self.envs, values, strict=True):
            setattr(env, name, value)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()


def _check_mask(mask: Any, num_envs: int) -> np.ndarray:
    if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (num_envs,)):
        raise ValueError(
            f"options['reset_mask'] must be a bool array of shape ({num_envs},), got {mask!r}"
        )
    if not mask.any():
        raise ValueError("options['reset_mask'] must select at least one env")
    return mask


def _merge(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Vector infos of one step of every env (``VectorEnv._add_info``'s layout: one array per
    key, its type taken from the first env's value, and its ``_key`` mask)."""
    merged: dict[str, Any] = {}
    count = len(infos)
    for key, value in infos[0].items():
        if type(value) in (int, float, bool) or isinstance(value, np.number):
            array = np.array([info[key] for info in infos], dtype=type(value))
        elif isinstance(value, np.ndarray):
            array = np.stack([info[key] for info in infos]).astype(value.dtype, copy=False)
        else:
            array = np.full(count, None, dtype=object)
            for i, info in enumerate(infos):
                array[i] = info[key]
        merged[key], merged[f"_{key}"] = array, np.ones(count, bool)
    return merged


class Planar3DoFVectorEnv(TexturedPlaneVectorEnv):
    """``num_envs`` Planar3DoF envs as one batch (module docstring)."""

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        super().__init__(Planar3DoFEnv, num_envs, **kwargs)


class FreeCamera6DoFVectorEnv(TexturedPlaneVectorEnv):
    """``num_envs`` FreeCamera6DoF envs as one batch (module docstring)."""

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        super().__init__(FreeCamera6DoFEnv, num_envs, **kwargs)
