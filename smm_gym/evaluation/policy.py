"""The one interface every controller and learned agent follows, so one harness runs them all."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """A servo policy: ``reset`` at the start of an episode, then ``act`` once per step.

    ``info`` is the env's info dict of the same step. Vision-based controllers read from it only
    what a real set-up provides (``camera`` intrinsics, ``desired_depth`` and ``twist_axes`` at
    reset); policies that read privileged state (poses, true points) set ``privileged = True``,
    and the leaderboard marks them as oracles. ``diagnostics`` holds per-step figures of the last
    ``act`` (feature error norm, gains, compute time) for the harness to record.
    """

    name: str
    privileged: bool
    diagnostics: dict[str, Any]

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None: ...

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray: ...
