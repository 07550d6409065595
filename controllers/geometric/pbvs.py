"""Pose-based visual servoing oracle: reads the true pose error, an upper reference."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from smm_gym.controllers.laws.control_laws import _check_gain, saturate
from smm_gym.envs.servo_env import TWIST_AXES
from smm_gym.geometry import so3_exp


class PBVS:
    """Classical PBVS on ``(t, theta-u)`` of the current camera in the desired frame:
    ``v = -gain R^T t`` (the camera centre moves straight to the goal) and
    ``w = -gain theta-u``, with ``R`` the current-to-desired rotation. Privileged: it reads
    ``info["pose_error"]``."""

    privileged = True

    def __init__(self, gain: float = 2.0) -> None:
        _check_gain(gain)
        self.name, self.gain = "pbvs", float(gain)
        self.diagnostics: dict[str, Any] = {}

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.columns = [TWIST_AXES.index(a) for a in info["twist_axes"]]
        self.limits = np.asarray(info.get("velocity_limits", np.inf), dtype=np.float64)
        self.diagnostics = {}

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        start = time.perf_counter()
        error = np.asarray(info["pose_error"], dtype=np.float64)
        t, thetau = error[:3], error[3:]
        twist = -self.gain * np.concatenate([so3_exp(thetau).T @ t, thetau])
        self.diagnostics = {
            "feature_error_norm": float(np.linalg.norm(error)),
            "gain": self.gain,
            "compute_ms": 1e3 * (time.perf_counter() - start),
        }
        return saturate(twist[self.columns], self.limits)
