"""Robust weighting of a dense servo (iteratively reweighted least squares) and photometric
normalisation: parts that ``DirectServo`` composes with any feature and any law.

**M-estimators** (weights of a residual ``r`` scaled by ``sigma``, ``u = r / (c sigma)``), with
ViSP's ``vpRobust`` tuning constants (95 % efficiency on Gaussian noise):

- Tukey (c = 4.6851): ``w = (1 - u^2)^2`` for ``|u| < 1``, else 0 (rejects outliers);
- Huber (c = 1.2107): ``w = 1`` for ``|u| <= 1``, else ``1 / |u|`` (bounds their influence);
- Cauchy (c = 2.3849): ``w = 1 / (1 + u^2)``;
- ``"l2"``: ``w = 1`` (plain least squares: as ``early``, weights frozen until the switch).

The scale is the median absolute deviation, ``sigma = 1.4826 median |r - median r|``, floored at
``scale_floor`` (the feature's units: grey levels for the photometric feature). The law then
solves the weighted normal equations ``L^T W L``, ``L^T W e`` with the weights recomputed every
iteration. While the misregistration is large every pixel's residual is large and a
redescending estimator would reject inliers, so ``RobustWeights`` starts with ``early``
(Huber by default) and switches to ``estimator`` once the weighted cost has fallen below
``switch_ratio`` of its first value.

**Photometric normalisation** (``make_normalization``): ``"affine"``, a global gain and bias
(``robustness.normalization``), or ``"field"``, a smooth gain and bias estimated
jointly with the motion once the images are aligned (``robustness.illumination``),
after the global gain and bias (``"affine+field"``) or after nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from smm_gym.controllers.robustness.illumination import IlluminationField
from smm_gym.controllers.robustness.normalization import AffineNormalization
from smm_gym.controllers.robustness.offset_tracker import OffsetTracker

#: The tuning constants of ViSP's vpRobust.
TUKEY, HUBER, CAUCHY = 4.6851, 1.2107, 2.3849
#: Normal-consistency factor of the median absolute deviation.
MAD_TO_SIGMA = 1.4826


def tukey(u: np.ndarray) -> np.ndarray:
    return np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)


def huber(u: np.ndarray) -> np.ndarray:
    a = np.abs(u)
    return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-300))


def cauchy(u: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + u * u)


def least_squares(u: np.ndarray) -> np.ndarray:
    return np.ones_like(u)


#: name -> (weight function of u = r / (c sigma), tuning constant c)
ESTIMATORS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], float]] = {
    "tukey": (tukey, TUKEY),
    "huber": (huber, HUBER),
    "cauchy": (cauchy, CAUCHY),
    "l2": (least_squares, 1.0),
}


def _estimator(name: str, what: str) -> str:
    if name not in ESTIMATORS:
        raise ValueError(
            f"unknown {what} {name!r}: expected one of {', '.join(map(repr, ESTIMATORS))}"
        )
    return name


def robust_scale(residual: np.ndarray, floor: float) -> float:
    """``max(floor, 1.4826 median |r - median r|)``."""
    r = np.asarray(residual, dtype=np.float64)
    mad = float(np.median(np.abs(r - np.median(r))))
    return max(floor, MAD_TO_SIGMA * mad)


def m_weights(residual: np.ndarray, estimator: str, sigma: float) -> np.ndarray:
    """Weights in [0, 1] of the residuals under ``estimator`` at scale ``sigma``."""
    function, c = ESTIMATORS[estimator]
    return function(np.asarray(residual, dtype=np.float64) / (c * sigma))


def erode_weights(weights: np.ndarray, mask: np.ndarray, radius: int) -> np.ndarray:
    """The least weight over each pixel's (2 radius + 1)-pixel square within ``mask`` (pixels
    outside it count as 1); ``weights`` (n,) sit on ``mask``'s pixels in row-major order."""
    if weights.shape != (int(mask.sum()),):
        raise ValueError(f"{weights.shape[0]} weights for a mask of {int(mask.sum())} pixels")
    image = np.ones(mask.shape, np.float32)
    image[mask] = weights
    kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    return cv2.erode(image, kernel, borderValue=1.0)[mask].astype(weights.dtype)


@dataclass
class RobustWeights:
    """IRLS weights of the feature residual, with a guard against rejecting inliers early:
    ``early`` until the weighted cost falls below ``switch_ratio`` of its first value, then
    ``estimator``. ``scale_floor`` is in the feature's units. ``erosion`` r > 0 takes, for
    weights given with the pixel ``mask`` they sit on, the least weight over each pixel's
    (2r + 1)-pixel square (a grey erosion): an occluder is spatially coherent, and the pixels
    along its blurred edge, which mix it with the scene, leave residuals an M-estimator keeps.
    The switch is counted on the weights before erosion."""

    estimator: str = "tukey"
    early: str = "huber"
    switch_ratio: float = 0.1
    scale_floor: float = 2.0
    erosion: int = 0
    _first_cost: float | None = field(default=None, init=False, repr=False)
    _switched: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        _estimator(self.estimator, "M-estimator")
        _estimator(self.early, "early M-estimator")
        for name in ("switch_ratio", "scale_floor"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if isinstance(self.erosion, bool) or not isinstance(self.erosion, int) or self.erosion < 0:
            raise ValueError(
                f"erosion must be a non-negative integer (pixels), got {self.erosion!r}"
            )

    def reset(self) -> None:
        self._first_cost, self._switched = None, False

    @property
    def switched(self) -> bool:
        """Whether the cost has fallen below ``switch_ratio`` of its first value (the guard)."""
        return self._switched

    @property
    def active(self) -> str:
        """The estimator in use."""
        return self.estimator if self._switched else self.early

    def __call__(
        self,
        residual: np.ndarray,
        update: bool = True,
        estimator: str | None = None,
        mask: np.ndarray | None = None,
    ) -> np.ndarray:
        """Weights of ``residual`` (under ``estimator`` instead of the active one if given);
        ``update`` lets this call count towards the switch; ``mask``: the image pixels the
        residual's components are, in row-major order (for ``erosion``)."""
        sigma = robust_scale(residual, self.scale_floor)
        weights = m_weights(residual, estimator or self.active, sigma)
        if update:
            cost = float(weights @ (residual * residual))
            if self._first_cost is None:
                self._first_cost = cost
            elif not self._switched and cost < self.switch_ratio * self._first_cost:
                self._switched = True
            self.sigma = sigma
        if self.erosion and mask is not None:
            weights = erode_weights(weights, mask, self.erosion)
        return weights

    def state(self) -> dict[str, float | str]:
        return {"estimator": self.active, "robust_sigma": getattr(self, "sigma", math.nan)}


#: Accepted ``normalization`` names of the robust controllers.
NORMALIZATIONS = ("none", "affine", "track", "field", "affine+field", "track+field")


def make_normalization(
    name: str,
) -> AffineNormalization | OffsetTracker | IlluminationField | None:
    """``"none"``, ``"affine"`` (global gain and bias by moment matching), ``"track"`` (the
    global offset since the episode's first frame, tracked from frame to frame,
    ``OffsetTracker``), ``"field"`` (a smooth gain and bias estimated jointly with the motion
    once the images are aligned, ``IlluminationField``, the image untouched before), or
    ``"affine+field"`` and ``"track+field"`` (the field after the global gain and bias, or
    after the tracked offset)."""
    if name == "none":
        return None
    if name == "affine":
        return AffineNormalization()
    if name == "track":
        return OffsetTracker()
    if name in ("field", "affine+field", "track+field"):
        return IlluminationField(far=name.removesuffix("field").removesuffix("+") or "none")
    raise ValueError(
        f"unknown normalization {name!r}: expected one of {', '.join(map(repr, NORMALIZATIONS))}"
    )


def make_robust(
    servo,
    name: str,
    estimator: str = "tukey",
    early: str = "huber",
    switch_ratio: float = 0.1,
    scale_floor: float = 2.0,
    robust_on: str = "feature",
    normalization: str = "none",
    erosion: int = 0,
):
    """``servo`` (a DirectServo) with robust weights and photometric normalisation attached,
    renamed ``name``."""
    from smm_gym.controllers.direct_servo import Robustness

    weights = RobustWeights(estimator, early, switch_ratio, scale_floor, erosion)
    servo.set_robustness(Robustness(weights, robust_on, make_normalization(normalization)))
    servo.name = name
    return servo
