"""Control laws on the normal equations of a dense feature error.

With ``H = L^T L`` and ``g = L^T e`` (k x k and k, k the number of controlled twist components):

- Gauss-Newton: ``v = -gain L^+ e = -gain H^+ g`` (seed paper eq:vs_controller);
- Levenberg-Marquardt: ``v = -gain (H + mu diag(H))^-1 g`` (REFERENCES.md s. 2), with ``mu``
  switching from ``mu`` to ``mu_final`` after ``mu_switch_iteration`` iterations (ViSP);
- adaptive Levenberg-Marquardt: the same step with ``mu`` set by Nielsen's rule from the cost
  the last step actually reached against the decrease its linear model predicted, and a step
  that raised the cost rejected (the servo undoes it) as in ViSP's ``vpMbTracker``.

Gains are per second: the env applies ``v`` for ``dt`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class ControlLaw(Protocol):
    """Maps the normal equations ``(H, g)`` of iteration ``k`` to a twist. The servo calls
    ``reset`` at the start of an episode, ``review`` with each iteration's cost ``e^T e``
    before asking for a twist (False: undo the last step instead), and ``taken`` with the twist
    it applied (after saturation; ``H = g = None`` for an undo). ``remembers_steps``: whether
    the twist depends on the steps taken before (the costs they reached), not only on ``(H, g)``
    and the iteration."""

    remembers_steps: bool

    def reset(self, dt: float | None) -> None: ...

    def review(self, cost: float) -> bool: ...

    def velocity(self, H: np.ndarray, g: np.ndarray, iteration: int) -> np.ndarray: ...

    def taken(self, velocity: np.ndarray, H: np.ndarray | None, g: np.ndarray | None) -> None: ...

    def rescaled(self) -> None:
        """The feature changed scale (a schedule): forget what was learned of the old cost."""

    def state(self, iteration: int) -> dict[str, float]:
        """Current gain and damping, for per-step diagnostics."""


LAWS = ("gn", "lm", "adaptive-lm")


def make_law(
    name: str,
    gain: float,
    mu: float = 0.01,
    mu_final: float = 1e-4,
    mu_switch_iteration: int = 90,
    handback: float | None = None,
) -> ControlLaw:
    """``"gn"`` (Gauss-Newton), ``"lm"`` (Levenberg-Marquardt with the two-stage mu) or
    ``"adaptive-lm"`` (Nielsen's rule from ``mu``, optionally handing back to plain LM at the
    damping ``handback``; ``mu_final`` and the switch unused)."""
    if handback is not None and name != "adaptive-lm":
        raise ValueError(f"handback applies to law='adaptive-lm' only, got law={name!r}")
    if name == "gn":
        return GaussNewton(gain)
    if name == "lm":
        return LevenbergMarquardt(gain, mu, mu_final, mu_switch_iteration)
    if name == "adaptive-lm":
        return AdaptiveLevenbergMarquardt(gain, mu, handback=handback)
    raise ValueError(f"law must be one of {LAWS}, got {name!r}")


def saturate(velocity: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale the whole twist so that no component exceeds its limit (direction kept, as ViSP's
    ``vpRobot::saturateVelocities``); per-axis clipping by the env would bend the direction."""
    ratio = float(np.max(np.abs(velocity) / limits))
    return velocity / ratio if ratio > 1.0 else velocity


def _check_gain(gain: float) -> None:
    if not (isinstance(gain, int | float) and math.isfinite(gain) and gain > 0):
        raise ValueError(f"gain must be a positive number (1/s), got {gain!r}")


class _FixedLaw:
    """A law that ignores the costs it reached: it accepts every step."""

    remembers_steps = False

    def reset(self, dt: float | None) -> None:
        pass

    def review(self, cost: float) -> bool:
        return True

    def taken(self, velocity: np.ndarray, H: np.ndarray | None, g: np.ndarray | None) -> None:
        pass

    def rescaled(self) -> None:
        pass


@dataclass
class GaussNewton(_FixedLaw):
    """``v = -gain H^+ g``."""

    gain: float = 1.0

    def __post_init__(self) -> None:
        _check_gain(self.gain)

    def velocity(self, H: np.ndarray, g: np.ndarray, iteration: int) -> np.ndarray:
        return -self.gain * (np.linalg.pinv(H) @ g)

    def state(self, iteration: int) -> dict[str, float]:
        return {"gain": self.gain}


@dataclass
class LevenbergMarquardt(_FixedLaw):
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


@dataclass
class AdaptiveLevenbergMarquardt:
    """``v = -gain (H + mu diag(H))^-1 g`` with ``mu`` adapted by Nielsen's rule (Madsen,
    Nielsen and Tingleff 2004, "Methods for non-linear least squares problems", eq. 3.14-3.16).

    After a step ``d = v dt`` (m, rad) the gain ratio is ``rho = (F_prev - F) / (-(2 g^T d +
    d^T H d))``, actual over predicted decrease of ``F = e^T e``. ``rho > 0``: accepted,
    ``mu *= max(1/3, 1 - (2 rho - 1)^3)``, ``nu = 2``; else rejected: ``mu *= nu``,
    ``nu *= 2`` and the servo undoes the step (the env applies a constant twist for ``dt``, and
    ``exp(-xi) = exp(xi)^-1``), so the next step starts from the pose the rejected one left.
    ``mu`` stays in ``[mu_min, mu_max]``. The rule starts once the cost has fallen to
    ``release_ratio`` of its first value; until then the law is Levenberg-Marquardt at ``mu``,
    every step accepted. Far from the goal ``L^T e`` with ``L`` at the desired image is not the
    cost's gradient, so the step need not descend: Nielsen's rule there rejects every step and
    stalls, and a small damping sends the servo out of its basin (measured, docs/controllers.md);
    near the goal the undamped step crosses the ill-conditioned valleys of smooth features at
    Gauss-Newton speed, and the rejections absorb 8-bit noise. ``release_ratio = 1``: Nielsen's
    rule from the first step.

    ``handback``: a step rejected with the damping at or above it hands the servo back to plain
    LM at ``mu``, the rule re-armed at ``release_ratio`` of that cost: so high a damping means
    the predicted decrease has drowned in the cost's 8-bit noise, where the constant damping
    keeps stepping and ends precise (docs/smm-study.md); ``None``: never. ``arm_handback``
    sets it for the rest of the episode (a schedule's finest scale: ``FinerOnNoise``).
    """

    remembers_steps = True

    gain: float = 30.0
    mu: float = 0.01
    mu_min: float = 1e-6
    mu_max: float = 1e4
    release_ratio: float = 0.01
    handback: float | None = None

    def __post_init__(self) -> None:
        _check_gain(self.gain)
        if not (math.isfinite(self.mu_max) and 0 < self.mu_min <= self.mu <= self.mu_max):
            raise ValueError(
                f"need 0 < mu_min <= mu <= mu_max (finite dampings), got mu_min={self.mu_min!r}, "
                f"mu={self.mu!r}, mu_max={self.mu_max!r}"
            )
        if not 0 < self.release_ratio <= 1:
            raise ValueError(f"release_ratio must be in (0, 1], got {self.release_ratio!r}")
        if self.handback is not None and not self.mu < self.handback <= self.mu_max:
            raise ValueError(
                f"handback must be None or a damping in (mu, mu_max] = ({self.mu:g}, "
                f"{self.mu_max:g}], got {self.handback!r}"
            )
        self.dt: float | None = None  # set by reset
        self._start()

    def reset(self, dt: float | None) -> None:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ValueError(
                f"the adaptive law needs the env's time step dt (s, info['dt'] at reset), "
                f"got {dt!r}"
            )
        self.dt = float(dt)
        self._start()

    def _start(self) -> None:
        """The state of an episode's start."""
        self.damping, self.nu = self.mu, 2.0
        self.rejections = self.handbacks = 0
        self._handback = self.handback  # armed for this episode (arm_handback)
        self._first: float | None = None  # the episode's first cost
        self.released = False  # Nielsen's rule on (the cost has fallen to release_ratio)
        self._cost: float | None = None  # this iteration's cost, awaiting its step
        self._pending: tuple[float, float] | None = None  # (cost before, predicted decrease)

    def review(self, cost: float) -> bool:
        self._cost = cost
        self._first = cost if self._first is None else self._first
        self.released = self.released or cost <= self.release_ratio * self._first
        pending, self._pending = self._pending, None
        if pending is None or not self.released:
            return True
        before, predicted = pending
        rho = (before - cost) / predicted if predicted > 0 else (1.0 if cost < before else -1.0)
        if rho > 0:
            self.damping *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            self.damping, self.nu = max(self.damping, self.mu_min), 2.0
            return True
        self.damping, self.nu = min(self.damping * self.nu, self.mu_max), 2.0 * self.nu
        self.rejections += 1
        if self._handback is not None and self.damping >= self._handback:
            self.damping, self.nu, self.released, self._first = self.mu, 2.0, False, cost
            self.handbacks += 1
        return False

    def arm_handback(self, damping: float) -> None:
        """Hand back to plain LM at ``damping`` from now on, until the episode ends."""
        if not (isinstance(damping, int | float) and self.mu < damping <= self.mu_max):
            raise ValueError(
                f"handback must be a damping in (mu, mu_max] = ({self.mu:g}, {self.mu_max:g}], "
                f"got {damping!r}"
            )
        self._handback = float(damping)

    def velocity(self, H: np.ndarray, g: np.ndarray, iteration: int) -> np.ndarray:
        damped = H + self.damping * np.diag(np.diag(H))
        return -self.gain * (np.linalg.pinv(damped) @ g)

    def taken(self, velocity: np.ndarray, H: np.ndarray | None, g: np.ndarray | None) -> None:
        if self.dt is None:
            raise RuntimeError("call reset(dt) before the first step")
        if H is None or g is None or self._cost is None:  # an undo: no prediction to test
            self._pending = None
            return
        step = np.asarray(velocity, dtype=np.float64) * self.dt
        self._pending = (self._cost, -(2.0 * float(g @ step) + float(step @ H @ step)))

    def rescaled(self) -> None:
        """The damping restarts at ``mu`` (the rule stays released): the damping learned on the
        old scale's cost says nothing of the new one's."""
        self.damping, self.nu, self._pending = self.mu, 2.0, None

    def state(self, iteration: int) -> dict[str, float]:
        return {
            "gain": self.gain,
            "mu": self.damping,
            "rejections": self.rejections,
            "handbacks": self.handbacks,
            "released": float(self.released),
        }
