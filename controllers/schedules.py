"""Schedules that change a feature's scale during the servo (coarse to fine)."""

from __future__ import annotations

import math
from typing import Any, Protocol


class ScaleSchedule(Protocol):
    """Owns one scale parameter of a feature; tells the servo when it changed it."""

    def reset(self, feature: Any) -> None:
        """Set the starting scale at the start of an episode."""

    def update(self, feature: Any, cost: float) -> bool:
        """Record this iteration's cost ``e^T e``; return True if the scale was changed."""

    def state(self) -> dict[str, float]:
        """The current scale, for per-step diagnostics."""


class CoarseToFine:
    """Start ``attribute`` at ``start``; once at least ``min_iterations`` iterations ran at the
    current scale and the cost's relative change in one iteration fell below ``stall``, halve
    it, down to ``final`` (REFERENCES.md s. 3: PGM's robot schedule)."""

    def __init__(
        self,
        attribute: str,
        start: float,
        final: float,
        min_iterations: int = 60,
        stall: float = 1e-4,
    ) -> None:
        if not (math.isfinite(start) and math.isfinite(final) and 0 < final <= start):
            raise ValueError(f"need 0 < final <= start, got start={start!r}, final={final!r}")
        if min_iterations < 1 or not stall > 0:
            raise ValueError("min_iterations must be >= 1 and stall > 0")
        self.attribute, self.start, self.final = attribute, float(start), float(final)
        self.min_iterations, self.stall = int(min_iterations), float(stall)

    def reset(self, feature: Any) -> None:
        self.scale, self._count, self._previous = self.start, 0, None
        feature.set_scale(self.scale)

    def update(self, feature: Any, cost: float) -> bool:
        previous, self._previous = self._previous, cost
        self._count += 1
        if self.scale <= self.final or previous is None or self._count < self.min_iterations:
            return False
        if abs(previous - cost) > self.stall * max(previous, 1e-300):
            return False
        self.scale, self._count, self._previous = max(self.scale / 2, self.final), 0, None
        feature.set_scale(self.scale)
        return True

    def state(self) -> dict[str, float]:
        return {self.attribute: self.scale}
