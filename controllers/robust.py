"""Robust weighting of a dense servo (iteratively reweighted least squares) and photometric
normalisation: parts that ``DirectServo`` composes with any feature and any law.

**M-estimators** (weights of a residual ``r`` scaled by ``sigma``, ``u = r / (c sigma)``), with
ViSP's ``vpRobust`` tuning constants (95 % efficiency on Gaussian noise):

- Tukey (c = 4.6851): ``w = (1 - u^2)^2`` for ``|u| < 1``, else 0 (rejects outliers);
- Huber (c = 1.2107): ``w = 1`` for ``|u| <= 1``, else ``1 / |u|`` (bounds their influence);
- Cauchy (c = 2.3849): ``w = 1 / (1 + u^2)``.

The scale is the median absolute deviation, ``sigma = 1.4826 median |r - median r|``, floored at
``scale_floor`` (the feature's units: grey levels for the photometric feature). The law then
solves the weighted normal equations ``L^T W L``, ``L^T W e`` with the weights recomputed every
iteration. While the misregistration is large every pixel's residual is large and a
redescending estimator would reject inliers, so ``RobustWeights`` starts with ``early``
(Huber by default) and switches to ``estimator`` once the weighted cost has fallen below
``switch_ratio`` of its first value.

**Photometric normalisation** (``AffineNormalization``): the current image is mapped by the gain
and bias ``I' = a I + b`` that give it the desired image's mean and standard deviation over the
pixels the weights keep (``a = sigma* / sigma``, ``b = mu* - a mu``, every iteration, the
desired image untouched), so a global change of gain and bias vanishes from the error of any
feature computed from the image. Moments rather than a least-squares fit of ``I`` to ``I*``:
while the images are misregistered that fit's gain is their correlation, near zero, and it
would flatten the image.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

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


#: name -> (weight function of u = r / (c sigma), tuning constant c)
ESTIMATORS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], float]] = {
    "tukey": (tukey, TUKEY),
    "huber": (huber, HUBER),
    "cauchy": (cauchy, CAUCHY),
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


@dataclass
class RobustWeights:
    """IRLS weights of the feature residual, with a guard against rejecting inliers early:
    ``early`` until the weighted cost falls below ``switch_ratio`` of its first value, then
    ``estimator``. ``scale_floor`` is in the feature's units."""

    estimator: str = "tukey"
    early: str = "huber"
    switch_ratio: float = 0.1
    scale_floor: float = 2.0
    _first_cost: float | None = field(default=None, init=False, repr=False)
    _switched: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        _estimator(self.estimator, "M-estimator")
        _estimator(self.early, "early M-estimator")
        for name in ("switch_ratio", "scale_floor"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")

    def reset(self) -> None:
        self._first_cost, self._switched = None, False

    @property
    def active(self) -> str:
        """The estimator in use."""
        return self.estimator if self._switched else self.early

    def __call__(self, residual: np.ndarray, update: bool = True) -> np.ndarray:
        """Weights of ``residual``; ``update`` lets this call count towards the switch."""
        sigma = robust_scale(residual, self.scale_floor)
        weights = m_weights(residual, self.active, sigma)
        if not update:
            return weights
        cost = float(weights @ (residual * residual))
        if self._first_cost is None:
            self._first_cost = cost
        elif not self._switched and cost < self.switch_ratio * self._first_cost:
            self._switched = True
        self.sigma = sigma
        return weights

    def state(self) -> dict[str, float | str]:
        return {"estimator": self.active, "robust_sigma": getattr(self, "sigma", math.nan)}


@dataclass
class AffineNormalization:
    """``I' = a I + b`` matching the (weighted) mean and standard deviation of the desired
    image; ``a`` is kept within ``[1 / max_gain, max_gain]``."""

    max_gain: float = 4.0

    def __post_init__(self) -> None:
        if not (isinstance(self.max_gain, int | float) and self.max_gain > 1):
            raise ValueError(f"max_gain must be a number above 1, got {self.max_gain!r}")

    def fit(
        self, current: np.ndarray, desired: np.ndarray, weights: np.ndarray | None = None
    ) -> tuple[float, float]:
        """Gain and bias mapping ``current`` onto ``desired`` (1-D arrays of the same pixels)."""
        w = np.ones_like(current, dtype=np.float64) if weights is None else weights
        total = float(w.sum())
        if total <= 0:
            return 1.0, 0.0
        mc, md = float(w @ current) / total, float(w @ desired) / total
        var_c = float(w @ (current - mc) ** 2) / total
        var_d = float(w @ (desired - md) ** 2) / total
        if var_c <= 1e-12:
            return 1.0, md - mc
        gain = min(max((var_d / var_c) ** 0.5, 1.0 / self.max_gain), self.max_gain)
        return gain, md - gain * mc


#: Accepted ``normalization`` names of the robust controllers.
NORMALIZATIONS = ("none", "affine")


def make_normalization(name: str) -> AffineNormalization | None:
    if name == "none":
        return None
    if name == "affine":
        return AffineNormalization()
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
    normalization: str = "affine",
):
    """``servo`` (a DirectServo) with robust weights and photometric normalisation attached,
    renamed ``name``."""
    from smm_gym.controllers.direct_servo import ROBUST_TARGETS

    if robust_on not in ROBUST_TARGETS:
        raise ValueError(f"robust_on must be one of {ROBUST_TARGETS}, got {robust_on!r}")
    servo.name = name
    servo.robust = RobustWeights(estimator, early, switch_ratio, scale_floor)
    servo.robust_on = robust_on
    servo.normalization = make_normalization(normalization)
    return servo
