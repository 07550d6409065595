"""Control laws on the normal equations of a dense feature error.

With ``H = L^T L`` and ``g = L^T e`` (k x k and k, k the number of controlled twist components):

- Gauss-Newton: ``v = -gain L^+ e = -gain H^+ g`` (seed paper eq:vs_controller);
- Levenberg-Marquardt: ``v = -gain (H + mu diag(H))^-1 g`` (REFERENCES.md s. 2), with ``mu``
  switching from ``mu`` to ``mu_final`` after ``mu_switch_iteration`` iterations (ViSP).

Gains are per second: the env applies ``v`` for ``dt`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class ControlLaw(Protocol):
    """Maps the normal equations ``(H, g)`` of iteration ``k`` to a twist."""

    def velocity(self, H: np.ndarray, g: np.ndarray, iteration: int) -> np.ndarray: ...

    def state(self, iteration: int) -> dict[str, float]:
        """Current gain and damping, for per-step diagnostics."""


LAWS = ("gn", "lm")


def make_law(
    name: str, gain: float, mu: float = 0.01, mu_final: float = 1e-4, mu_switch_iteration: int = 90
) -> ControlLaw:
    """``"gn"`` (Gauss-Newton) or ``"lm"`` (Levenberg-Marquardt with the two-stage mu)."""
    if name == "gn":
        return GaussNewton(gain)
    if name == "lm":
        return LevenbergMarquardt(gain, mu, mu_final, mu_switch_iteration)
    raise ValueError(f"law must be one of {LAWS}, got {name!r}")


def saturate(velocity: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale the whole twist so that no component exceeds its limit (direction kept, as ViSP's
    ``vpRobot::saturateVelocities``); per-axis clipping by the env would bend the direction."""
    ratio = float(np.max(np.abs(velocity) / limits))
    return velocity / ratio if ratio > 1.0 else velocity


def _check_gain(gain: float) -> None:
    if not (isinstance(gain, int | float) and math.isfinite(gain) and gain > 0):
        raise ValueError(f"gain must be a positive number (1/s), got {gain!r}")


@dataclass
class GaussNewton:
    """``v = -gain H^+ g``."""

    gain: float = 1.0

    def __post_init__(self) -> None:
        _check_gain(self.gain)

    def velocity(self, H: np.ndarray, g: np.ndarray, iteration: int) -> np.ndarray:
        return -self.gain * (np.linalg.pinv(H) @ g)

    def state(self, iteration: int) -> dict[str, float]:
        return {"gain": self.gain}


@dataclass
class LevenbergMarquardt:
    """``v = -gain (H + mu diag(H))^-1 g`` with a two-stage ``mu`` schedule."""

    gain: float = 30.0
    mu: float = 0.01
    mu_final: float = 1e-4
    mu_switch_iteration: int = 90

    def __post_init__(self) -> None:
        _check_gain(self.gain)
        for name in ("mu", "mu_final"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative damping, got {value!r}")

    def damping(self, iteration: int) -> float:
        return self.mu if iteration < self.mu_switch_iteration else self.mu_final

    def velocity(self, H: np.ndarray, g: np.ndarray, iteration: int) -> np.ndarray:
        damped = H + self.damping(iteration) * np.diag(np.diag(H))
        return -self.gain * (np.linalg.pinv(damped) @ g)

    def state(self, iteration: int) -> dict[str, float]:
        return {"gain": self.gain, "mu": self.damping(iteration)}
