"""Rewards of the servo envs: potential-based progress (default) and 0.1's pose-error reward.

``"progress"`` (Ng, Harada and Russell 1999, potential-based shaping with gamma = 1):
``r_t = k (Phi(s_{t-1}) - Phi(s_t)) + b [t <= 1 cm and r <= 1 deg]``, with the potential
``Phi = t / t_s + r / r_s`` (translation error t in m, rotation error r in deg; scales
``t_s = 0.1 m``, ``r_s = 10 deg``), ``k = 10`` and a hold bonus ``b = 1`` per step near the goal.
Whatever a policy does, its shaped return is ``k (Phi(s_0) - Phi(s_T))`` plus its bonuses, so
the return ranks policies by where they bring the camera. Two terminal steps close the loop
holes that ended 0.1's agents early:

- **success** (the env's precise tolerance, with ``terminate_on_success``) pays, besides the
  step's progress, ``b`` for every step left to the horizon plus ``success_bonus`` (10): ending
  the episode by succeeding is worth more than hovering near the goal until the time limit;
- **failure** (target lost, workspace, collision) pays ``-(k Phi(s_{t-1}) + b (H - t + 1) +
  success_bonus)`` instead of the step's progress: at least what the episode could still have
  collected from the last state, so no policy gains by ending an episode.

``H`` is the horizon: the registered ``max_episode_steps`` (400) unless given.

``"pose_error"`` (smm-gym 0.1): ``r_t = -(t / t_s + r / r_s)`` every step, minus
``failure_penalty`` (100) on failure. Losing the target within ~10 steps (about -140) beats
servoing for 400 steps from a 0.3 m start (about -1600): agents trained on it learn to fail.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

#: Accepted values of the envs' ``reward`` argument, the default first.
REWARDS: tuple[str, ...] = ("progress", "pose_error")


class Reward(Protocol):
    """Reward of one step from the step's info; ``reset`` sees the reset info."""

    def reset(self, info: dict[str, Any]) -> None: ...

    def __call__(self, info: dict[str, Any], steps: int, horizon: int) -> float: ...


@dataclass
class PoseErrorReward:
    """0.1's reward: minus the scaled pose error every step, minus a penalty on failure."""

    translation_scale: float = 0.1
    rotation_scale_deg: float = 10.0
    failure_penalty: float = 100.0

    def reset(self, info: dict[str, Any]) -> None:
        pass

    def __call__(self, info: dict[str, Any], steps: int, horizon: int) -> float:
        reward = -(
            info["translation_error"] / self.translation_scale
            + info["rotation_error"] / self.rotation_scale_deg
        )
        if info["failure"] is not None:
            reward -= self.failure_penalty
        return reward


@dataclass
class ProgressReward:
    """Potential-based progress, a hold bonus near the goal, terminal success and failure
    terms (module docstring)."""

    translation_scale: float = 0.1
    rotation_scale_deg: float = 10.0
    progress_scale: float = 10.0
    hold_bonus: float = 1.0
    hold_translation: float = 0.01
    hold_rotation_deg: float = 1.0
    success_bonus: float = 10.0
    terminate_on_success: bool = True

    def potential(self, info: dict[str, Any]) -> float:
        return (
            info["translation_error"] / self.translation_scale
            + info["rotation_error"] / self.rotation_scale_deg
        )

    def reset(self, info: dict[str, Any]) -> None:
        self._previous = self.potential(info)

    def __call__(self, info: dict[str, Any], steps: int, horizon: int) -> float:
        previous, self._previous = self._previous, self.potential(info)
        left = max(horizon - steps, 0)
        if info["failure"] is not None:
            collectable = self.progress_scale * previous + self.hold_bonus * (left + 1)
            return -(collectable + self.success_bonus)
        reward = self.progress_scale * (previous - self._previous)
        if (
            info["translation_error"] <= self.hold_translation
            and info["rotation_error"] <= self.hold_rotation_deg
        ):
            reward += self.hold_bonus
        if self.terminate_on_success and info["is_success"]:
            reward += self.hold_bonus * left + self.success_bonus
        return reward


def make_reward(name: str, terminate_on_success: bool, **scales: float) -> Reward:
    """The reward ``name`` of ``REWARDS``; a ValueError naming the accepted ones otherwise."""
    if name == "progress":
        return ProgressReward(terminate_on_success=terminate_on_success, **scales)
    if name == "pose_error":
        return PoseErrorReward(**scales)
    raise ValueError(f"unknown reward {name!r}: expected one of {', '.join(map(repr, REWARDS))}")
