"""A direct visual servo: one visual feature, one control law, one interaction-matrix choice."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from smm_gym.controllers.feature import VisualFeature
from smm_gym.controllers.laws import ControlLaw, saturate
from smm_gym.controllers.schedules import ScaleSchedule
from smm_gym.envs.servo_env import TWIST_AXES

INTERACTION_MODES = ("desired", "current", "mean")


class DirectServo:
    """Drives ``e = s(I) - s(I*)`` to zero with ``law`` and ``L`` at the desired image
    (``"desired"``, computed once per episode), the current one (``"current"``) or their mean
    (``"mean"``, ESM-like). Uses only the images, the intrinsics and the desired depth. An
    optional ``schedule`` changes the feature's scale on the way (coarse to fine); ``s*`` and
    ``L*`` are recomputed when it does.
    """

    privileged = False

    def __init__(
        self,
        name: str,
        feature: VisualFeature,
        law: ControlLaw,
        interaction: str = "desired",
        schedule: ScaleSchedule | None = None,
    ) -> None:
        if interaction not in INTERACTION_MODES:
            raise ValueError(f"interaction must be one of {INTERACTION_MODES}, got {interaction!r}")
        self.name, self.feature, self.law, self.interaction = name, feature, law, interaction
        self.schedule = schedule
        self.diagnostics: dict[str, Any] = {}
        self._desired: np.ndarray | None = None

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        for key in ("camera", "desired_depth", "twist_axes"):
            if key not in info:
                raise ValueError(
                    f"{self.name}: the reset info must hold {key!r} "
                    "(use the info returned by env.reset())"
                )
        self.camera, self.depth = info["camera"], float(info["desired_depth"])
        if not (np.isfinite(self.depth) and self.depth > 0):
            raise ValueError(f"{self.name}: desired_depth must be positive (m), got {self.depth!r}")
        self.columns = [TWIST_AXES.index(a) for a in info["twist_axes"]]
        self.limits = np.asarray(info.get("velocity_limits", np.inf), dtype=np.float64)
        self._shape = (self.camera.height, self.camera.width)
        desired = observation.get("desired_image") if isinstance(observation, dict) else None
        if desired is None:
            raise ValueError(f"{self.name}: the observation at reset must hold 'desired_image'")
        self._check_image(desired, "desired_image")
        self.feature.setup(self.camera)
        if self.schedule is not None:
            self.schedule.reset(self.feature)
        self._desired = desired
        self._prepare_desired()
        self.iteration = 0
        self.diagnostics = {}

    def _prepare_desired(self) -> None:
        self._desired_features = self.feature.compute(self._desired)
        self._L_desired = self._interaction(self._desired)
        self._H_desired = self._L_desired.T @ self._L_desired

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any] | None = None):
        if self._desired is None:
            raise RuntimeError(f"{self.name}: call reset() before act()")
        start = time.perf_counter()
        image = observation["image"]
        self._check_image(image, "image")
        error = self.feature.compute(image) - self._desired_features
        if self.interaction == "desired":
            L, H = self._L_desired, self._H_desired
        else:
            L = self._interaction(image)
            if self.interaction == "mean":
                L = 0.5 * (L + self._L_desired)
            H = L.T @ L
        velocity = saturate(self.law.velocity(H, L.T @ error, self.iteration), self.limits)
        cost = float(error @ error)
        self.diagnostics = {
            "iteration": self.iteration,
            "feature_error_norm": cost**0.5,
            **self.law.state(self.iteration),
        }
        if self.schedule is not None:
            self.diagnostics.update(self.schedule.state())
            if self.schedule.update(self.feature, cost):
                self._prepare_desired()
        self.diagnostics["compute_ms"] = 1e3 * (time.perf_counter() - start)
        self.iteration += 1
        return velocity

    def _interaction(self, image: np.ndarray) -> np.ndarray:
        return self.feature.interaction(image, self.depth)[:, self.columns]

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
