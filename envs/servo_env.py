"""The shared base of every smm-gym environment: spaces, actions, integration, episode end, info.

A subclass supplies the scene through hooks: ``_render_view`` (clean image at a pose),
``_visible_fraction`` (share of the desired view still in sight), ``_sample_start`` (a start pose
from ``self.np_random``), ``_check_poses`` (validate a scenario's poses),
``_workspace_failure`` (a reason string when the camera left its workspace), ``_landmarks``,
``default_desired_pose`` and ``desired_depth``, and optionally ``desired_depth_map``. Arm envs
also override ``_advance`` (how an action moves the camera) and ``_render_desired`` /
``_render_current``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from smm_gym import pose_kernels
from smm_gym.camera import Camera
from smm_gym.envs.perturbations import Perturbation
from smm_gym.envs.registration import MAX_EPISODE_STEPS
from smm_gym.envs.rewards import Reward, make_reward
from smm_gym.geometry import Pose, check_pose

#: Names of the 6 twist components, in order (camera frame, m/s and rad/s).
TWIST_AXES = ("vx", "vy", "vz", "wx", "wy", "wz")

#: Seed offset of the perturbations' own generator (kept apart from ``np_random``).
_PERTURBATION_STREAM = 0x5EED


class ServoEnv(gym.Env[dict, np.ndarray]):
    """Base servo environment; see the subclasses' docstrings for the full documentation."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 25}

    #: Reset options beyond start_pose / desired_pose that a subclass accepts.
    extra_reset_options: tuple[str, ...] = ()

    #: Indices into ``TWIST_AXES`` of the components the action controls.
    twist_axes: tuple[int, ...] = (0, 1, 2, 3, 4, 5)

    def __init__(
        self,
        *,
        camera: Camera,
        channels: int = 1,
        dt: float = 0.04,
        max_linear_velocity: float = 1.0,
        max_angular_velocity: float = math.pi / 2,
        success_translation: float = 1e-3,
        success_rotation_deg: float = 0.1,
        terminate_on_success: bool = True,
        min_visible_fraction: float = 0.2,
        reward: str | Reward = "progress",
        reward_translation_scale: float = 0.1,
        reward_rotation_scale_deg: float = 10.0,
        failure_penalty: float = 100.0,
        reward_horizon: int | None = None,
        perturbations: Sequence[Perturbation] = (),
        render_mode: str | None = None,
    ) -> None:
        _positive(
            dt=dt,
            max_linear_velocity=max_linear_velocity,
            max_angular_velocity=max_angular_velocity,
            success_translation=success_translation,
            success_rotation_deg=success_rotation_deg,
            reward_translation_scale=reward_translation_scale,
            reward_rotation_scale_deg=reward_rotation_scale_deg,
        )
        if channels not in (1, 3):
            raise ValueError(f"channels must be 1 (grey) or 3 (RGB), got {channels!r}")
        if not 0.0 <= min_visible_fraction < 1.0:
            raise ValueError(
                f"min_visible_fraction must be in [0, 1), got {min_visible_fraction!r}"
            )
        if failure_penalty < 0:
            raise ValueError(f"failure_penalty must be >= 0, got {failure_penalty!r}")
        if reward_horizon is not None and not (
            isinstance(reward_horizon, int) and reward_horizon > 0
        ):
            raise ValueError(
                f"reward_horizon must be a positive step count, got {reward_horizon!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.camera = camera
        self.channels = channels
        self.dt = float(dt)
        self.success_translation = float(success_translation)
        self.success_rotation_deg = float(success_rotation_deg)
        self.terminate_on_success = bool(terminate_on_success)
        self.min_visible_fraction = float(min_visible_fraction)
        scales = {
            "translation_scale": float(reward_translation_scale),
            "rotation_scale_deg": float(reward_rotation_scale_deg),
        }
        if isinstance(reward, str):
            if reward == "pose_error":
                scales["failure_penalty"] = float(failure_penalty)
            reward = make_reward(reward, self.terminate_on_success, **scales)
        self.reward = reward
        self.reward_horizon = reward_horizon
        self.perturbations = tuple(perturbations)
        self.render_mode = render_mode

        limits = np.array([max_linear_velocity] * 3 + [max_angular_velocity] * 3)[
            list(self.twist_axes)
        ]
        limits = limits.astype(np.float32)
        self.action_names = tuple(TWIST_AXES[i] for i in self.twist_axes)
        self.action_space = spaces.Box(-limits, limits, dtype=np.float32)
        self._low = self.action_space.low.astype(np.float64)
        self._high = self.action_space.high.astype(np.float64)
        image_space = spaces.Box(0, 255, (camera.height, camera.width, channels), np.uint8)
        self.observation_space = spaces.Dict({"image": image_space, "desired_image": image_space})

        self._pose: Pose = np.eye(4)
        self._desired_pose: Pose = np.eye(4)
        self._desired_image: np.ndarray | None = None
        self._image: np.ndarray | None = None
        self._perturbation_rng = np.random.default_rng()
        self._steps = 0
        self.start_scale = 1.0

    def set_start_scale(self, scale: float) -> None:
        """Shrink the sampled start offsets to ``scale`` (0, 1] of the env's start ranges (a
        curriculum calls it through a vector env's ``env_method``); scenario starts ignore it."""
        if not (isinstance(scale, int | float) and 0.0 < scale <= 1.0):
            raise ValueError(f"start scale must be in (0, 1], got {scale!r}")
        self.start_scale = float(scale)

    # ----------------------------------------------------------------- hooks for subclasses
    def _render_view(self, wTc: Pose) -> np.ndarray:
        raise NotImplementedError

    def _visible_fraction(self, wTc: Pose) -> float:
        raise NotImplementedError

    def _sample_start(self, wTd: Pose) -> Pose:
        raise NotImplementedError

    def _check_poses(self, wTc: Pose, wTd: Pose) -> None:
        raise NotImplementedError

    def _workspace_failure(self, wTc: Pose) -> str | None:
        raise NotImplementedError

    def _landmarks(self, wTd: Pose) -> np.ndarray:
        """World coordinates (N, 3) of target points seen in the desired view (for oracles)."""
        raise NotImplementedError

    def _start_from_joints(self, joints: Any) -> Pose:
        raise NotImplementedError

    def _reset_scene_perturbations(self, rng: np.random.Generator) -> None:
        """Draw the episode's scene perturbations (objects entering the view) from ``rng``."""

    def _advance(self, action: np.ndarray) -> np.ndarray:
        """Move the camera by one control period under the (clipped) action: here the twist
        of ``twist_axes`` through the SE(3) exponential. Returns the twist the camera executed
        (6-vector, camera frame, m/s and rad/s): here the action's."""
        twist = np.zeros(6)
        twist[list(self.twist_axes)] = action
        pose = np.empty((1, 4, 4))
        pose_kernels.integrate(self._pose[None], (twist * self.dt)[None], pose)
        self._pose = pose[0]
        return twist

    def _render_desired(self, wTd: Pose) -> np.ndarray:
        """The desired image (clean)."""
        return self._render_view(wTd)

    def _render_current(self) -> np.ndarray:
        """The current clean image, before perturbations."""
        return self._render_view(self._pose)

    def _set_desired(self, wTd: Pose) -> None:
        """Prepare anything that depends on the desired pose (called before sampling)."""

    @property
    def default_desired_pose(self) -> Pose:
        raise NotImplementedError

    def desired_depth(self, wTd: Pose) -> float:
        raise NotImplementedError

    def desired_depth_map(self, wTd: Pose) -> np.ndarray | None:
        """The desired view's depth map (H, W) float32: each pixel's depth along the optical
        axis (m), 0 where it sees no surface (the reset info's ``desired_depth_map``); None for
        an env that has none (the key is then left out)."""
        return None

    # ------------------------------------------------------------------------- Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._perturbation_rng = np.random.default_rng([seed, _PERTURBATION_STREAM])
        options = dict(options or {})
        unknown = set(options) - {"start_pose", "desired_pose", *self.extra_reset_options}
        if unknown:
            extra = "".join(f", '{o}'" for o in self.extra_reset_options)
            raise ValueError(
                f"unknown reset options {sorted(unknown)}: expected 'start_pose' "
                f"and/or 'desired_pose' (4x4 camera poses wTc in the world){extra}"
            )
        desired = options.get("desired_pose")
        wTd = self.default_desired_pose if desired is None else check_pose(desired, "desired_pose")
        self._set_desired(wTd)
        start = options.get("start_pose")
        if options.get("start_joints") is not None:
            wTc = self._start_from_joints(options["start_joints"])
        elif start is None:
            wTc = self._sample_start(wTd)
        else:
            wTc = check_pose(start, "start_pose")
        self._check_poses(wTc, wTd)
        self._desired_pose, self._pose, self._steps = wTd.copy(), wTc.copy(), 0
        self._desired_image = self._as_observation(self._render_desired(wTd))
        self._reset_scene_perturbations(self._perturbation_rng)
        for perturbation in self.perturbations:
            perturbation.reset(self._perturbation_rng, self)
        observation = self._observe()
        info = self._info(action_clipped=False)
        info["executed_twist"] = np.zeros(6)
        self.reward.reset(info)
        info.update(
            camera=self.camera,
            desired_depth=self.desired_depth(wTd),
            twist_axes=tuple(TWIST_AXES[i] for i in self.twist_axes),
            velocity_limits=self._high.copy(),
            dt=self.dt,
            landmarks=self._landmarks(wTd),
        )
        depth_map = self.desired_depth_map(wTd)
        if depth_map is not None:
            info["desired_depth_map"] = depth_map
        return observation, info

    def step(self, action):
        if self._desired_image is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape} "
                f"({', '.join(self.action_names)}), got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        clipped = np.clip(a, self._low, self._high)
        executed = self._advance(clipped)
        self._steps += 1
        observation = self._observe()
        info = self._info(action_clipped=bool(np.any(clipped != a)))
        info["executed_twist"] = executed
        terminated, reward = self._outcome(info)
        return observation, reward, terminated, False, info

    def _outcome(self, info: dict[str, Any]) -> tuple[bool, float]:
        """Whether the step whose info is ``info`` ends the episode, and its reward."""
        failed = info["failure"] is not None
        terminated = failed or (self.terminate_on_success and info["is_success"])
        return terminated, float(self.reward(info, self._steps, self._horizon()))

    def _horizon(self) -> int:
        """Steps an episode may last: ``reward_horizon``, else the registered time limit."""
        if self.reward_horizon is not None:
            return self.reward_horizon
        limit = self.spec.max_episode_steps if self.spec is not None else None
        return limit or MAX_EPISODE_STEPS

    def render(self) -> np.ndarray | None:
        """RGB image: current view | desired view | (I - I*) / 2 + 128."""
        if self.render_mode != "rgb_array" or self._image is None:
            return None
        current = self._image.astype(np.int16)
        desired = self._desired_image.astype(np.int16)
        difference = np.clip((current - desired) // 2 + 128, 0, 255)
        panel = np.concatenate([current, desired, difference], axis=1).astype(np.uint8)
        return cv2.cvtColor(panel, cv2.COLOR_GRAY2RGB) if self.channels == 1 else panel

    # ------------------------------------------------------------------------------ helpers
    def render_view(self, wTc: Pose) -> np.ndarray:
        """The clean (unperturbed) observation image (H, W, C) at any camera pose."""
        return self._as_observation(self._render_view(check_pose(wTc, "wTc")))

    @property
    def camera_pose(self) -> Pose:
        """Current camera pose ``wTc`` (a copy)."""
        return self._pose.copy()

    @property
    def desired_pose(self) -> Pose:
        """Desired camera pose ``wTd`` of the episode (a copy)."""
        return self._desired_pose.copy()

    def _as_observation(self, image: np.ndarray) -> np.ndarray:
        return image.reshape(self.camera.height, self.camera.width, self.channels)

    def _observe(self) -> dict[str, np.ndarray]:
        return self._observe_image(self._render_current())

    def _observe_image(self, rendered: np.ndarray) -> dict[str, np.ndarray]:
        """The observation of the current, clean rendered image: perturbed, then kept for
        ``render``."""
        image = self._as_observation(rendered)
        for perturbation in self.perturbations:
            image = self._as_observation(perturbation.apply(image, self._pose, self._steps))
        self._image = image
        return {"image": image, "desired_image": self._desired_image.copy()}

    def _info(self, action_clipped: bool) -> dict[str, Any]:
        errors = np.empty((1, 8))
        pose_kernels.pose_errors(self._pose[None], self._desired_pose[None], errors)
        return self._info_from(errors[0], self._visible_fraction(self._pose), action_clipped)

    def _info_from(
        self, errors: np.ndarray, visible: float, action_clipped: bool
    ) -> dict[str, Any]:
        """The step's info from the pose error row (``pose_kernels.pose_errors``: t, theta-u,
        |t|, |theta-u| in deg) and the visible fraction of the current pose."""
        error, t_err, r_err = errors[:6], float(errors[6]), float(errors[7])
        failure = self._workspace_failure(self._pose)
        if failure is None and visible < self.min_visible_fraction:
            failure = "target_lost"
        return {
            "camera_pose": self._pose.copy(),
            "desired_camera_pose": self._desired_pose.copy(),
            "pose_error": error,
            "translation_error": t_err,
            "rotation_error": r_err,
            "visible_fraction": visible,
            "is_success": bool(
                t_err <= self.success_translation and r_err <= self.success_rotation_deg
            ),
            "failure": failure,
            "action_clipped": action_clipped,
        }


#: The largest image side (px) an env renders: 4096 x 4096 grey images take 16 MiB each and
#: a direct servo's interaction matrix 800 MiB; larger ones end in a MemoryError deep in numpy.
MAX_IMAGE_SIDE = 4096


def parse_image_size(image_size: Any) -> tuple[int, int]:
    """``(height, width)`` as ints in ``[1, MAX_IMAGE_SIDE]``, or a ValueError naming the bad
    value."""
    try:
        height, width = image_size
    except (TypeError, ValueError):
        raise ValueError(f"image_size must be (height, width), got {image_size!r}") from None
    for name, value in (("height", height), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
            raise ValueError(f"image_size {name} must be a positive integer, got {value!r}")
        if value > MAX_IMAGE_SIDE:
            raise ValueError(
                f"image_size {name} {value} px is beyond the suite's bound of {MAX_IMAGE_SIDE} px"
            )
    return int(height), int(width)


def half_widths(values: Sequence[float], name: str) -> np.ndarray:
    """Three non-negative, finite half-widths of a start range as an array, or a ValueError
    naming ``name`` and the bad value."""
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f"{name} must be 3 non-negative half-widths, got {values!r}")
    return array


def _positive(**values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")
