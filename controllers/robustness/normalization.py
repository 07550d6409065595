"""A global photometric normalisation: the current image mapped by the gain and bias
``I' = a I + b`` that give it the desired image's mean and standard deviation over the pixels
the robust weights keep (``a = sigma* / sigma``, ``b = mu* - a mu``, every iteration, the
desired image untouched). Moments rather than a least-squares fit of ``I`` to ``I*``: while the
images are misregistered that fit's gain is their correlation, near zero, and it would flatten
the image."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from smm_gym.controllers.robustness.robust_weights import RobustWeights


@dataclass
class AffineNormalization:
    """``I' = a I + b`` matching the (weighted) mean and standard deviation of the desired
    image; ``a`` is kept within ``[1 / max_gain, max_gain]``."""

    max_gain: float = 4.0
    _last: tuple[float, float] = field(default=(1.0, 0.0), init=False, repr=False)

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

    def setup(self, mask: np.ndarray, desired: np.ndarray, interaction: np.ndarray) -> None:
        """Forget the last episode's gain and bias (the interface of ``IlluminationField``)."""
        self._last = 1.0, 0.0

    def estimate(
        self, current: np.ndarray, desired: np.ndarray, robust: RobustWeights | None
    ) -> dict[str, float]:
        """Fit the gain and bias mapping the current grey levels (n,) onto the desired ones, on
        the pixels that are not clipped (the same pixels of both images); returns them."""
        weights = unclipped(current)
        if robust is not None:
            weights = weights * robust(current - desired, update=False)
        self._last = self.fit(current, desired, weights)
        return {"photometric_gain": self._last[0], "photometric_bias": self._last[1]}

    def correct(self, values: np.ndarray) -> np.ndarray:
        """``a I + b`` with the last gain and bias, for grey levels of any shape."""
        gain, bias = self._last
        return gain * values + bias

    def correct_image(self, grey: np.ndarray) -> np.ndarray:
        """The last gain and bias applied to every pixel of a grey image (H, W)."""
        return self.correct(grey)


def unclipped(current: np.ndarray) -> np.ndarray:
    """1.0 where an 8-bit grey level (float array) is inside (0, 255), 0.0 where it is clipped."""
    return ((current > 0.0) & (current < 255.0)).astype(np.float64)


def censor(corrected: np.ndarray, current: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """Clipped pixels as censored data: a pixel read 0 (255) was at most (at least) its
    corrected value, so it takes the desired value where that is consistent with the bound,
    ``min(corrected, desired)`` (``max``), and keeps the bound otherwise."""
    out = corrected.copy()
    low, high = current <= 0.0, current >= 255.0
    out[low] = np.minimum(corrected[low], desired[low])
    out[high] = np.maximum(corrected[high], desired[high])
    return out
