"""Point-feature image-based visual servoing: the textbook reference, on privileged points.

The features are the normalized image coordinates ``s = (x_j, y_j)`` of the target's landmark
points (``info["landmarks"]``, world coordinates, given at reset) and the law
``v = -gain L^+ (s - s*)`` with the stacked point interaction matrices ``L_x`` at the current
points and their true depths (``interaction="current"``), at the desired points with the desired
depths (``"desired"``), or their mean (``"mean"``). It reads the true camera pose to project the
points, so it is an oracle (``privileged = True``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from smm_gym.camera import point_interaction_matrix
from smm_gym.controllers.laws.control_laws import GaussNewton, saturate
from smm_gym.envs.servo_env import TWIST_AXES
from smm_gym.geometry import invert_pose

MODES = ("current", "desired", "mean")


class IBVS:
    """Classical IBVS on landmark points."""

    privileged = True

    def __init__(self, gain: float = 2.0, interaction: str = "current") -> None:
        if interaction not in MODES:
            raise ValueError(f"interaction must be one of {MODES}, got {interaction!r}")
        self.name, self.law, self.interaction = "ibvs", GaussNewton(gain), interaction
        self.diagnostics: dict[str, Any] = {}

    def _project(self, wTc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = (invert_pose(wTc) @ self._points.T)[:3]
        if np.any(p[2] <= 0):
            raise ValueError("a landmark is behind the camera")
        return np.stack([p[0] / p[2], p[1] / p[2]], -1), p[2]

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        if "landmarks" not in info:
            raise ValueError("ibvs needs info['landmarks'] (world points) at reset")
        points = np.asarray(info["landmarks"], dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
            raise ValueError(f"landmarks must be (N >= 3, 3) world points, got {points.shape}")
        self._points = np.column_stack([points, np.ones(len(points))])
        self.columns = [TWIST_AXES.index(a) for a in info["twist_axes"]]
        self.limits = np.asarray(info.get("velocity_limits", np.inf), dtype=np.float64)
        self._desired, self._desired_depth = self._project(info["desired_camera_pose"])
        self._L_desired = self._stack(self._desired, self._desired_depth)
        self.diagnostics = {}

    def _stack(self, s: np.ndarray, depth: np.ndarray) -> np.ndarray:
        return point_interaction_matrix(s[:, 0], s[:, 1], depth).reshape(-1, 6)[:, self.columns]

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        start = time.perf_counter()
        s, depth = self._project(info["camera_pose"])
        error = (s - self._desired).ravel()
        if self.interaction == "desired":
            L = self._L_desired
        else:
            L = self._stack(s, depth)
            if self.interaction == "mean":
                L = 0.5 * (L + self._L_desired)
        velocity = saturate(self.law.velocity(L.T @ L, L.T @ error, 0), self.limits)
        self.diagnostics = {
            "feature_error_norm": float(np.linalg.norm(error)),
            "gain": self.law.gain,
            "compute_ms": 1e3 * (time.perf_counter() - start),
        }
        return velocity
