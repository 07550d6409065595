"""A direct visual servo: one visual feature, one control law, one interaction-matrix choice."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.depth.depth_prior import DepthPrior
from smm_gym.controllers.depth.plane_depth import PlaneDepth
from smm_gym.controllers.features.base import (
    VisualFeature,
    dense_interaction,
    image_gradient,
    interior_mask,
    to_grey,
)
from smm_gym.controllers.laws.control_laws import ControlLaw, saturate
from smm_gym.controllers.laws.schedules import ScaleSchedule
from smm_gym.controllers.robustness.illumination import IlluminationField
from smm_gym.controllers.robustness.normalization import AffineNormalization, censor
from smm_gym.controllers.robustness.offset_tracker import OffsetTracker
from smm_gym.controllers.robustness.robust_weights import RobustWeights
from smm_gym.envs.servo_env import TWIST_AXES

INTERACTION_MODES = ("desired", "current", "mean", "mean-then-desired", "current-if-planar")
#: Twist axes that keep a fronto-parallel plane's depth: with only these, Z* holds at every
#: image and L at the current image is exact.
DEPTH_KEEPING_AXES = ("vx", "vy", "wz")
#: The depth of L at the current image: the desired one, or the plane estimated online.
CURRENT_DEPTHS = ("desired", "estimated")
#: The depth of L's pixels: the constant Z*, or the desired view's depth map (reset info
#: ``desired_depth_map``, from an RGB-D sensor or the simulator; Z* where it has no surface).
DEPTH_SOURCES = ("constant", "map")
#: Where robust weights act: on the feature residual (IRLS) or on the pixels before the feature.
ROBUST_TARGETS = ("feature", "pixels")


def read_reset_info(name: str, info: dict[str, Any]) -> tuple[Camera, float, list[int], np.ndarray]:
    """What a vision-based servo reads from the env's reset info: the camera, the desired
    depth Z* (m), the twist columns of the env's axes and the velocity limits; a ValueError
    naming the controller and the missing or bad value otherwise."""
    for key in ("camera", "desired_depth", "twist_axes"):
        if key not in info:
            raise ValueError(
                f"{name}: the reset info must hold {key!r} (use the info returned by env.reset())"
            )
    depth = float(info["desired_depth"])
    if not (np.isfinite(depth) and depth > 0):
        raise ValueError(f"{name}: desired_depth must be positive (m), got {depth!r}")
    columns = [TWIST_AXES.index(a) for a in info["twist_axes"]]
    limits = np.asarray(info.get("velocity_limits", np.inf), dtype=np.float64)
    return info["camera"], depth, columns, limits


@dataclass(frozen=True)
class Interaction:
    """Which interaction matrix L a direct servo uses.

    ``mode`` (``INTERACTION_MODES``): L at the desired image, the current one, their mean,
    the mean until the adaptive law is released and then the desired one, or the current one
    where the env's axes keep the plane's depth (``DEPTH_KEEPING_AXES``) and
    ``"mean-then-desired"`` elsewhere. ``current_depth`` (``CURRENT_DEPTHS``): the depth of L
    at the current image, Z* or the plane estimated online (``depth.plane_depth``). ``depth``
    (``DEPTH_SOURCES``): each pixel's depth, the constant Z* or the desired view's depth map.
    ``depth_prior``: far from the goal, ``log(Z / Z*)`` joins the feature (``depth.depth_prior``).
    docs/controllers.md says when each one helps."""

    mode: str = "desired"
    current_depth: str = "desired"
    depth: str = "constant"
    depth_prior: bool = False

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("interaction", self.mode, INTERACTION_MODES),
            ("current_depth", self.current_depth, CURRENT_DEPTHS),
            ("depth", self.depth, DEPTH_SOURCES),
        ):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
        if not isinstance(self.depth_prior, bool):
            raise ValueError(f"depth_prior must be True or False, got {self.depth_prior!r}")
        if self.depth == "map" and self.current_depth == "estimated":
            raise ValueError(
                "depth='map' gives L the desired view's per-pixel depths; "
                "current_depth='estimated' replaces them by one plane's: choose one"
            )
        if self.current_depth == "estimated" and self.mode == "desired":
            raise ValueError(
                "current_depth='estimated' sets the depth of L at the current image, which "
                "interaction='desired' never uses"
            )
        if self.depth_prior and self.mode == "desired":
            raise ValueError(
                "depth_prior estimates the plane from L at the current image, which "
                "interaction='desired' never computes"
            )


@dataclass(frozen=True)
class Robustness:
    """Robust least squares and photometric correction of a direct servo.

    ``weights`` (``robustness.robust_weights.RobustWeights``) reweight the residual ``on``
    the feature (IRLS: ``L^T W L``, ``L^T W e``) or on the pixels before the feature (outlying
    pixels of I replaced by I*'s: ``I' = w I + (1 - w) I*``). ``normalization`` maps the
    current image to the desired image's lighting before the feature: a global gain and bias
    (``AffineNormalization``), a tracked offset (``OffsetTracker``) or a smooth field
    (``IlluminationField``)."""

    weights: RobustWeights | None = None
    on: str = "feature"
    normalization: AffineNormalization | OffsetTracker | IlluminationField | None = None

    def __post_init__(self) -> None:
        if self.on not in ROBUST_TARGETS:
            raise ValueError(f"robust_on must be one of {ROBUST_TARGETS}, got {self.on!r}")


class DirectServo:
    """Drives ``e = s(I) - s(I*)`` to zero: a visual ``feature`` (``features/``), a control
    ``law`` (``laws/``) on the ``interaction`` matrix L it chooses, an optional scale
    ``schedule`` (s* and L* recomputed when the scale changes) and ``robustness``.

    It reads the images, the intrinsics, Z* and the camera's own motion (the step info's
    ``executed_twist``, else the twist commanded); with ``Interaction(depth="map")`` also
    the desired view's depth map. When the law rejects a step (adaptive LM), the servo
    commands that step's twist reversed.
    """

    privileged = False
    #: Set on the instance only when not "desired": the configurations stored before the
    #: option existed keep their digests (``smm_gym.evaluation.fingerprint``).
    current_depth = "desired"
    depth_prior = False  # likewise
    depth_source = "constant"  # likewise (the ``depth`` option)

    def __init__(
        self,
        name: str,
        feature: VisualFeature,
        law: ControlLaw,
        interaction: Interaction = Interaction(),
        schedule: ScaleSchedule | None = None,
        robustness: Robustness = Robustness(),
    ) -> None:
        if interaction.mode in ("mean-then-desired", "current-if-planar") and not hasattr(
            law, "released"
        ):
            raise ValueError(
                f"interaction={interaction.mode!r} switches when the adaptive law is released: "
                f"it needs law='adaptive-lm', got {type(law).__name__}"
            )
        # flat attributes: the digests of stored configurations stay as they were
        self.name, self.feature, self.law, self.interaction = name, feature, law, interaction.mode
        self.schedule = schedule
        self.set_robustness(robustness)
        if interaction.current_depth != DirectServo.current_depth:
            self.current_depth = interaction.current_depth
        if interaction.depth_prior:
            self.depth_prior = True
            self._prior = DepthPrior()
        if interaction.depth != DirectServo.depth_source:
            self.depth_source = interaction.depth
        self.diagnostics: dict[str, Any] = {}
        self._desired: np.ndarray | None = None

    def set_robustness(self, robustness: Robustness) -> None:
        """Reweighting and photometric correction from now on (before ``reset``)."""
        self.robust, self.robust_on = robustness.weights, robustness.on
        self.normalization = robustness.normalization

    @property
    def memoryless(self) -> bool:
        """Whether ``act`` depends on the images and the iteration alone, not on the steps
        taken before (the adaptive law's accept / reject, a schedule's stalls): what a teacher
        labelling states another policy drove to (DAgger) needs."""
        return not self.law.remembers_steps and self.schedule is None

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.camera, self.depth, self.columns, self.limits = read_reset_info(self.name, info)
        self._L_depth = self.depth if self.depth_source == "constant" else self._depth_map(info)
        self._mode = self.interaction
        planar = set(info["twist_axes"]) <= set(DEPTH_KEEPING_AXES)
        if self._mode == "current-if-planar":
            self._mode = "current" if planar else "mean-then-desired"
        self.law.reset(info.get("dt"))
        self._shape = (self.camera.height, self.camera.width)
        desired = observation.get("desired_image") if isinstance(observation, dict) else None
        if desired is None:
            raise ValueError(f"{self.name}: the observation at reset must hold 'desired_image'")
        self._check_image(desired, "desired_image")
        self.feature.setup(self.camera)
        set_desired = getattr(self.feature, "set_desired", None)  # optional: SMM's normaliser
        if set_desired is not None:
            set_desired(desired)
        if self.schedule is not None:
            self.schedule.reset(self.feature)
        self._desired = desired
        self._mask = interior_mask(self.camera, None)
        self._desired_image_grey = to_grey(desired).astype(np.float64)
        self._desired_grey = self._desired_image_grey[self._mask]
        if self.robust is not None:
            self.robust.reset()
        if self.normalization is not None:
            du, dv = image_gradient(to_grey(desired))
            interaction = dense_interaction(du, dv, self.camera, self.depth, self._mask)
            self.normalization.setup(self._mask, self._desired_grey, interaction[:, self.columns])
        self._prepare_desired()
        # per-pixel features (photometric): their components sit on the feature's mask
        pixels = getattr(self.feature, "mask", None)
        size = self._desired_features.shape[0]
        self._feature_pixels = pixels if pixels is not None and pixels.sum() == size else None
        self._plane = None
        if (self.current_depth == "estimated" or self.depth_prior) and not planar:
            self._plane = self._plane_depth(info)
        if self.depth_prior:
            self._prior.reset(self._depth_weight if 2 in self.columns else 0.0)
            if self._plane is None or 2 not in self.columns:  # the depth is Z* throughout
                self._prior.end()
        self._comparable = self._observed = False
        self._moved = np.zeros(len(TWIST_AXES))
        self.iteration = 0
        self._applied = np.zeros(len(self.columns))
        self.diagnostics = {}

    def _prepare_desired(self) -> None:
        self._desired_features = self.feature.compute(self._desired)
        self._L_desired = self._interaction(self._desired)
        self._H_desired = self._L_desired.T @ self._L_desired
        if self.depth_prior and 2 in self.columns:  # feature change per unit log depth
            self._depth_weight = self.depth * float(
                np.linalg.norm(self._L_desired[:, self.columns.index(2)])
            )

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any] | None = None):
        if self._desired is None:
            raise RuntimeError(f"{self.name}: call reset() before act()")
        start = time.perf_counter()
        image = observation["image"]
        self._check_image(image, "image")
        image, extra = self._prepare_current(image)
        if self._plane is not None and self.iteration > 0:
            self._moved = self._executed_twist(info)
            self._plane.moved(self._moved)
        features = self.feature.compute(image)
        error = features - self._desired_features
        mode = self._mode
        if mode == "mean-then-desired":
            mode = "desired" if self.law.released else "mean"
        if mode == "desired":
            L, H = self._L_desired, self._H_desired
        else:
            L = self._current_interaction(image, features)
            if mode == "mean":
                L = 0.5 * (L + self._L_desired)
            H = L.T @ L
        g = L.T @ error
        if self.robust is not None and self.robust_on == "feature":
            weights = self.robust(error, mask=self._feature_pixels)
            weighted = L * weights[:, None]
            H, g = L.T @ weighted, weighted.T @ error
            extra.update(self.robust.state(), inlier_fraction=float(np.mean(weights > 0.5)))
        cost = float(error @ error)
        if self.depth_prior:
            released = bool(getattr(self.law, "released", False))
            H, g = self._prior.augment(H, g, cost, self._plane, self.columns, released)
            extra.update(self._prior.state())
        if self.law.review(cost):
            velocity = saturate(self.law.velocity(H, g, self.iteration), self.limits)
        else:  # the law rejected the last step: undo it (a constant twist, reversed)
            velocity, H, g = -self._applied, None, None
        law_state = self.law.state(self.iteration)
        self.diagnostics = {
            "iteration": self.iteration,
            "feature_error_norm": cost**0.5,
            **law_state,
            **extra,
        }
        if self.schedule is not None:
            self.diagnostics.update(self.schedule.state())
            if self.schedule.update(self.feature, cost, law_state):
                self._prepare_desired()
                self._observed = False  # the next features are of another scale
                self.law.rescaled()
                if self.depth_prior:
                    self._prior.end()
                H = g = None  # the next cost is of another scale: nothing to compare it with
                handback = getattr(self.schedule, "handback_damping", lambda: None)()
                if handback is not None:  # the finest scale: FinerOnNoise's handback
                    self.law.arm_handback(handback)
        self.law.taken(velocity, H, g)
        self._applied = velocity
        if self._plane is not None:
            self.diagnostics.update(self._plane.state())
        # the next image's features compare with this one's if the estimate took them
        self._comparable, self._observed = self._observed, False
        self.diagnostics["compute_ms"] = 1e3 * (time.perf_counter() - start)
        self.iteration += 1
        return velocity

    def _prepare_current(self, image: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """The current image after photometric normalisation and pixel-space robust repair
        (unchanged without them), and their diagnostics."""
        if self.normalization is None and not (self.robust and self.robust_on == "pixels"):
            return image, {}
        grey = to_grey(image).astype(np.float64)
        desired = self._desired_image_grey
        extra: dict[str, Any] = {}
        if self.normalization is not None:  # estimated on the interior, applied to every pixel
            extra = self.normalization.estimate(grey[self._mask], self._desired_grey, self.robust)
            grey = censor(self.normalization.correct_image(grey), grey, desired)
        if self.robust is not None and self.robust_on == "pixels":
            whole = np.ones(grey.shape, bool)
            weights = self.robust((grey - desired).ravel(), mask=whole).reshape(grey.shape)
            grey = weights * grey + (1.0 - weights) * desired
            extra.update(self.robust.state(), inlier_fraction=float(np.mean(weights > 0.5)))
        repaired = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
        return repaired.reshape(*repaired.shape, 1) if image.ndim == 3 else repaired, extra

    def _interaction(self, image: np.ndarray) -> np.ndarray:
        return self.feature.interaction(image, self._L_depth)[:, self.columns]

    @property
    def reads_depth_map(self) -> bool:
        """Whether the servo reads the desired view's depth map (labelled so on boards)."""
        return self.depth_source == "map"

    def _depth_map(self, info: dict[str, Any]) -> np.ndarray:
        """The desired view's depth map (H, W) (m) from the reset info, Z* where it has no
        surface; a ValueError naming the env's lack of one."""
        depth_map = info.get("desired_depth_map")
        if depth_map is None:
            raise ValueError(
                f"{self.name}: depth='map' needs 'desired_depth_map' in the reset info; this "
                "env gives none (the FreeCamera6DoF-Scene and textured-plane envs do)"
            )
        depth_map = np.asarray(depth_map, dtype=np.float64)
        if depth_map.shape != self.camera.shape:
            raise ValueError(
                f"{self.name}: desired_depth_map has shape {depth_map.shape}, the image "
                f"{self.camera.shape}"
            )
        return np.where(depth_map > 0, depth_map, self.depth)

    def _current_interaction(self, image: np.ndarray, features: np.ndarray) -> np.ndarray:
        """L at the current image, at the depth Z* or at the estimated plane's (after taking
        this image's features and the twist since the last into the estimate)."""
        if self._plane is None:
            return self._interaction(image)
        L = self.feature.interaction(image, self.depth)
        unit_translation = L[:, :3] * self.depth
        twist = self._moved if self._comparable else None
        self._plane.observe(features, unit_translation, L[:, 3:], twist)
        self._observed = True
        if self.current_depth == "desired" and self.depth_source == "map":
            # the prior's plane, and L at the desired depth map (per-pixel rows)
            depths = self._L_depth[self._feature_pixels]
            return np.column_stack([unit_translation / depths[:, None], L[:, 3:]])[:, self.columns]
        if self.current_depth == "desired":  # the estimate serves the depth prior only
            return L[:, self.columns]
        translation = unit_translation * self._plane.inverse_depth()[:, None]
        return np.column_stack([translation, L[:, 3:]])[:, self.columns]

    def _plane_depth(self, info: dict[str, Any]) -> PlaneDepth:
        if self._feature_pixels is None:
            raise ValueError(
                f"{self.name}: current_depth='estimated' needs a feature with one row per "
                f"pixel (photometric, PGM, SMM), got {type(self.feature).__name__}"
            )
        if "dt" not in info:
            raise ValueError(f"{self.name}: current_depth='estimated' needs 'dt' in the reset info")
        plane = PlaneDepth()
        x, y = (g[self._feature_pixels] for g in self.camera.normalized_grid)
        plane.reset(x, y, self.depth, float(info["dt"]))
        return plane

    def _executed_twist(self, info: dict[str, Any] | None) -> np.ndarray:
        """The 6-vector twist the camera executed since the last image: the env's
        ``executed_twist`` (a robot's odometry: on an arm the joint limits change it), else the
        twist last commanded."""
        executed = None if info is None else info.get("executed_twist")
        if executed is None:
            twist = np.zeros(len(TWIST_AXES))
            twist[self.columns] = self._applied
            return twist
        executed = np.asarray(executed, dtype=np.float64)
        if executed.shape != (len(TWIST_AXES),) or not np.all(np.isfinite(executed)):
            raise ValueError(
                f"{self.name}: info['executed_twist'] must be 6 finite numbers (m/s, rad/s), "
                f"got {executed.tolist()}"
            )
        return executed

    def _check_image(self, image: np.ndarray, name: str) -> None:
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
            raise ValueError(
                f"{self.name}: {name} must be a uint8 array, got "
                f"{getattr(image, 'dtype', type(image).__name__)}"
            )
        if image.shape[:2] != self._shape or image.ndim not in (2, 3):
            raise ValueError(
                f"{self.name}: {name} must have shape {self._shape} (+ channels) "
                f"to match the camera, got {image.shape}"
            )
