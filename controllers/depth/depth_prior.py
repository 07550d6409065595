"""The depth prior: far from the goal, the estimated plane's depth joins the image as a feature.

Image-based servoing retreats: from a rotation about the optical axis the feature's descent
can carry the camera away from the scene (Chaumette 1998, "Potential problems of stability and
convergence in image-based and position-based visual servoing"), into a minimum of the image
cost (on `coffee`, Table 2 #1, a saucer's rim that lies on the desired view's cup rim at twice
the distance). Partitioned servoing controls the depth apart for that reason (Corke and
Hutchinson 2001), 2 1/2 D servoing with the feature ``r = log(Z / Z*)`` (Malis, Chaumette and
Boudet 1999). ``DepthPrior`` adds that feature to the normal equations, with ``Z`` the depth on
the optical axis of the plane estimated online (``PlaneDepth``, from the images and the
camera's own motion):

    H + k l l^T,   g + k r l,   k = (Z* |L*_vz|)^2 * min(1, F / F_0),

``l`` the rate of ``r`` per unit twist (``PlaneDepth.log_depth_rate``), ``Z* |L*_vz|`` the
feature's change per unit of log depth at the desired image (a depth error weighs as the image
error the same change of depth makes there), faded by the cost ``F = e^T e`` against the first
one: it steers while the image error is large and leaves the goal to the image alone. It ends
for good, a stage as in PGM's coarse-to-fine schedule, when the adaptive law's rule is released
(the cost at 1 % of its first value), when the feature changes scale, or when the best cost has
not dropped by ``stall`` in ``patience`` iterations (where the scene is not a plane the
estimate's depth at the goal is not ``Z*``, and the pull would hold the camera off it).
"""

from __future__ import annotations

import math

import numpy as np

from smm_gym.controllers.depth.plane_depth import PlaneDepth


class DepthPrior:
    """The depth feature's terms, for one episode at a time (``reset``)."""

    def __init__(self, stall: float = 0.01, patience: int = 10) -> None:
        if not 0 < stall < 1 or not (isinstance(patience, int) and patience >= 1):
            raise ValueError(
                f"need stall in (0, 1) and an integer patience >= 1, got stall={stall!r}, "
                f"patience={patience!r}"
            )
        self.stall, self.patience = stall, patience
        self.reset(0.0)

    def reset(self, weight: float) -> None:
        """Start an episode with the weight ``Z* |L*_vz|`` (the feature's units per unit of
        log depth)."""
        if not (math.isfinite(weight) and weight >= 0):
            raise ValueError(f"weight must be a finite number >= 0, got {weight!r}")
        self.weight, self.active, self.fade = float(weight), True, 1.0
        self._first: float | None = None
        self._best, self._since_best = math.inf, 0

    def end(self) -> None:
        """The stage is over (the feature changed scale): the image alone from now on."""
        self.active = False

    def augment(
        self,
        H: np.ndarray,
        g: np.ndarray,
        cost: float,
        plane: PlaneDepth,
        columns: list[int],
        released: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The normal equations ``(H, g)`` of this iteration's cost, with the depth feature
        while the stage lasts (new arrays; the inputs unchanged)."""
        if not self.active:
            return H, g
        if cost < self._best * (1.0 - self.stall):
            self._best, self._since_best = cost, 0
        else:
            self._since_best += 1
        self.active = not released and self._since_best < self.patience
        if not self.active:
            return H, g
        self._first = cost if self._first is None else self._first
        self.fade = min(1.0, cost / self._first) if self._first > 0 else 0.0
        row = plane.log_depth_rate()[columns]
        k = self.weight**2 * self.fade
        return H + k * np.outer(row, row), g + k * plane.log_depth_ratio() * row

    def state(self) -> dict[str, float]:
        """The fade while the stage lasts (nothing after)."""
        return {"depth_prior_weight": self.fade} if self.active else {}
