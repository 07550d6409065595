"""Hand-over: a far-field policy until its own estimate says the goal is near, then a direct servo.

A learned pose regressor converges from far but stops at its regression error (centimetres);
a direct servo is precise to the sub-millimetre but only inside its basin. ``HandOver`` runs
``far`` until the pose error it predicts (``far.predict(observation)``: the estimate it servos
on, never the true pose) is within ``translation`` m and ``rotation_deg`` deg, then resets
``near`` on the current image and lets it finish the episode: one hand-over an episode. The
far policy acts on that same estimate (``far.act_on_estimate(error, start)``): one prediction
a step.

The rule is fixed, not learned: by default twice the 1 cm / 1 deg radius that the far policy
is trained and judged to reach, so it hands over once the far policy has done what it can.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from smm_gym.evaluation.policy import Policy


class HandOver:
    """``far`` (a policy with ``predict(observation) -> (6,)`` pose error, t m and theta-u
    rad) until its prediction is within ``translation`` m and ``rotation_deg`` deg, then
    ``near``."""

    privileged = False

    def __init__(
        self,
        far: Policy,
        near: Policy,
        translation: float = 0.02,
        rotation_deg: float = 2.0,
        name: str | None = None,
    ) -> None:
        if not all(callable(getattr(far, m, None)) for m in ("predict", "act_on_estimate")):
            raise ValueError(
                f"the far policy {getattr(far, 'name', far)!r} has no predict(observation) "
                "pose estimate and act_on_estimate(error) to hand over on: expected a pose "
                "regressor such as posereg"
            )
        for value, what in ((translation, "translation (m)"), (rotation_deg, "rotation_deg")):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"hand-over {what} must be a positive number, got {value!r}")
        if far.privileged or near.privileged:
            raise ValueError("a hand-over of images-only policies: neither may be privileged")
        self.far, self.near = far, near
        self.translation, self.rotation = float(translation), math.radians(rotation_deg)
        self.name = name or f"{far.name}+{near.name}"
        self.diagnostics: dict[str, Any] = {}
        self.handed_over_at: int | None = None

    def fits(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """The far policy's refusal of an env it was not trained on, if any."""
        if hasattr(self.far, "fits"):
            self.far.fits(observation, info)

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """Reset both (the near one now too, so that an env it cannot run fails at once)."""
        self.far.reset(observation, info)
        self.near.reset(observation, info)
        self._reset_info = dict(info)  # camera, depth, axes: what near's reset reads
        self._steps, self.handed_over_at = 0, None
        self.diagnostics = {}

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        self._steps += 1
        if self.handed_over_at is None:
            start = time.perf_counter()  # the far policy's compute time includes its prediction
            error = np.asarray(self.far.predict(observation), dtype=np.float64)
            if (
                np.linalg.norm(error[:3]) > self.translation
                or np.linalg.norm(error[3:]) > self.rotation
            ):
                action = self.far.act_on_estimate(error, start)
                self.diagnostics = {**self.far.diagnostics, "handed_over": False}
                return action
            self.near.reset(observation, {**self._reset_info, **info})
            self.handed_over_at = self._steps - 1
        action = self.near.act(observation, info)
        self.diagnostics = {**self.near.diagnostics, "handed_over": True}
        return action


def hand_over(
    far: str,
    near: str,
    translation: float = 0.02,
    rotation_deg: float = 2.0,
    name: str | None = None,
):
    """The hand-over of the controllers named ``far`` and ``near`` (``name``: the registered
    one's)."""
    from smm_gym.controllers.registry import make_controller

    return HandOver(make_controller(far), make_controller(near), translation, rotation_deg, name)
