"""Schedules that change a feature's scale during the servo (coarse to fine)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol


class ScaleSchedule(Protocol):
    """Owns one scale parameter of a feature; tells the servo when it changed it."""

    def reset(self, feature: Any) -> None:
        """Set the starting scale at the start of an episode."""

    def update(self, feature: Any, cost: float, law_state: Mapping[str, float]) -> bool:
        """Record this iteration's cost ``e^T e`` and the law's ``state()``; return True if the
        scale was changed (the servo then recomputes ``s*`` and ``L*`` and restarts the law's
        damping)."""

    def state(self) -> dict[str, float]:
        """The current scale, for per-step diagnostics."""


class CoarseToFine:
    """Start ``attribute`` at ``start`` and halve it, down to ``final``, when the cost stalls:
    at least ``min_iterations`` iterations ran at the current scale and the best cost seen at
    this scale has not dropped by more than a fraction ``stall`` in the last ``patience``
    iterations.

    The PGM authors' robot code halves on a small one-step relative change of the cost
    (REFERENCES.md s. 3); with 8-bit images the cost of a converged servo jitters around its
    floor and a one-step test never fires, hence the best-so-far test.
    """

    def __init__(
        self,
        attribute: str,
        start: float,
        final: float,
        min_iterations: int = 60,
        stall: float = 0.01,
        patience: int = 10,
    ) -> None:
        if not (math.isfinite(start) and math.isfinite(final) and 0 < final <= start):
            raise ValueError(f"need 0 < final <= start, got start={start!r}, final={final!r}")
        if min_iterations < 1 or patience < 1 or not 0 < stall < 1:
            raise ValueError("min_iterations and patience must be >= 1 and stall in (0, 1)")
        self.attribute, self.start, self.final = attribute, float(start), float(final)
        self.min_iterations, self.stall, self.patience = int(min_iterations), stall, patience

    def reset(self, feature: Any) -> None:
        self.scale = self.start
        self._new_level()
        feature.set_scale(self.scale)

    def _new_level(self) -> None:
        self._count, self._best, self._since_best = 0, math.inf, 0

    def update(self, feature: Any, cost: float, law_state: Mapping[str, float]) -> bool:
        self._count += 1
        if cost < self._best * (1.0 - self.stall):
            self._best, self._since_best = cost, 0
        else:
            self._since_best += 1
        if (
            self.scale <= self.final
            or self._count < self.min_iterations
            or self._since_best < self.patience
        ):
            return False
        self.scale = max(self.scale / 2, self.final)
        self._new_level()
        feature.set_scale(self.scale)
        return True

    def state(self) -> dict[str, float]:
        return {self.attribute: self.scale}


class FinerOnNoise:
    """Start ``attribute`` at ``start`` and halve it, down to ``final``, each time the adaptive
    Levenberg-Marquardt law, released near the goal, has raised its damping to ``damping``.

    So high a damping means the decrease a step predicts has drowned in the 8-bit noise of the
    cost at this scale (the law rejects step after step and the servo stops short of the goal,
    1.0-1.2 mm off on the smooth ``moon`` texture at 2 px, docs/smm-study.md); a sharper feature
    carries more of the pose per grey level, while the coarse scale kept the wide basin on the
    way in. The law's damping restarts at each change. Needs a law whose ``state()`` reports
    ``released`` and ``mu`` (``AdaptiveLevenbergMarquardt``).

    ``handback``: at ``final``, where no finer scale is left, the same stall hands the servo
    back to plain LM (``handback_damping``, armed by the servo with the law's
    ``arm_handback``): its constant damping keeps stepping through the noise, as ViSP's
    photometric servo does, instead of stopping (traced on ``moon``: 1.02 mm at 0.5 px).
    """

    def __init__(
        self,
        attribute: str,
        start: float,
        final: float,
        damping: float = 1.0,
        handback: bool = False,
    ) -> None:
        if not (math.isfinite(start) and math.isfinite(final) and 0 < final < start):
            raise ValueError(f"need 0 < final < start, got start={start!r}, final={final!r}")
        if not (math.isfinite(damping) and damping > 0):
            raise ValueError(f"damping must be a positive number, got {damping!r}")
        self.attribute, self.start, self.final = attribute, float(start), float(final)
        self.damping, self.handback = float(damping), bool(handback)

    def handback_damping(self) -> float | None:
        """The damping at which the law hands back to plain LM, once at ``final`` (else None)."""
        return self.damping if self.handback and self.scale <= self.final else None

    def reset(self, feature: Any) -> None:
        self.scale = self.start
        feature.set_scale(self.scale)

    def update(self, feature: Any, cost: float, law_state: Mapping[str, float]) -> bool:
        if "released" not in law_state or "mu" not in law_state:
            raise ValueError(
                "FinerOnNoise needs the adaptive law's state (released, mu), got keys "
                f"{sorted(law_state)}"
            )
        stalled = bool(law_state["released"]) and law_state["mu"] >= self.damping
        if self.scale <= self.final or not stalled:
            return False
        self.scale = max(self.scale / 2, self.final)
        feature.set_scale(self.scale)
        return True

    def state(self) -> dict[str, float]:
        return {self.attribute: self.scale}
