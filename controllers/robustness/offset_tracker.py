"""A global lighting offset tracked from frame to frame, for a servo still far from its goal.

Far from the goal the current and desired images are misregistered, and no fit of one to the
other tells a lighting change from a change of view (the moments of a far view are no
lighting: matching them amplified the photometric error past the loop's stability). Two
consecutive frames, though, are registered to within one step's motion, where the linear model

    I_t(x + d(x) / 2) = P(x - d(x) / 2) + b

holds over the whole view: ``P`` the previous frame relit to the episode's first frame's
lighting, ``d`` the image motion of the plane between the two frames (a homography to first
order, 8 parameters) and ``b`` the offset the lighting added since the first frame.
``OffsetTracker`` solves for ``(d, b)`` each frame by Gauss-Newton (three iterations, each image
warped half-way, bicubic, so that both are interpolated alike, and the mean of their gradients:
ESM's; both images smoothed by a Gaussian of ``blur`` px first, which widens the linear model's
range; IRLS with Tukey's weights on its own residual when the servo has robust weights; clipped
pixels left out) and subtracts ``b`` from the current image: until the illumination field
engages, the servo sees its first image's lighting, a constant offset from the desired one's,
instead of a drifting one.

An offset, not a gain: a view's contrast changes as the camera moves while its mean stays
(likely the renderer's area filter averaging more texture into a pixel as the camera recedes),
so a gain tracked this way reads the motion as lighting (on ``camera`` without any lighting
change it drifted to 1.04-1.08 in 150 steps; docs/controllers.md). Under a gain
drift the offset follows the mean's change and leaves the contrast's. The estimate drifts as a
random walk of the per-frame errors, and a change that is not global (a light spot moving in)
is only partly followed; both are the field's to correct once the images are aligned.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from smm_gym.controllers.features.base import image_gradient
from smm_gym.controllers.robustness.normalization import unclipped

if TYPE_CHECKING:
    from smm_gym.controllers.robustness.robust_weights import RobustWeights

#: Gauss-Newton iterations per frame (the first is least squares, then Tukey's weights).
ITERATIONS = 3
#: Pixels of the mask's edge left out of the fit: the gradient's 7 taps, the blur and a step's
#: motion would read beyond it.
EDGE = 8


class OffsetTracker:
    """The global offset ``B`` of each frame's lighting from the episode's first frame's,
    ``I = I_first + B`` (module docstring). The interface of ``AffineNormalization``:
    ``setup``, ``estimate``, ``correct``, ``correct_image``."""

    def __init__(self, blur: float = 1.5) -> None:
        if isinstance(blur, bool) or not (
            isinstance(blur, int | float) and math.isfinite(blur) and blur >= 0
        ):
            raise ValueError(f"blur must be a non-negative number (px), got {blur!r}")
        self.blur = float(blur)

    def setup(self, mask: np.ndarray, desired: np.ndarray, interaction: np.ndarray) -> None:
        """The pixel grid of ``mask`` (the feature's interior, a rectangle); a new episode
        starts from its first frame's lighting. ``desired`` and ``interaction`` are not used
        (the interface of ``IlluminationField``'s far normalisations)."""
        rows, cols = np.nonzero(mask)
        self._shape = (rows.max() + 1 - rows.min(), cols.max() + 1 - cols.min())
        if rows.size != self._shape[0] * self._shape[1] or min(self._shape) <= 2 * EDGE:
            raise ValueError(
                f"OffsetTracker needs a rectangular mask wider than {2 * EDGE} px, got "
                f"{rows.size} pixels in a {self._shape[0]} x {self._shape[1]} box"
            )
        # the mask's pixels in row-major order are its box's: vectors reshape to box images
        self._rows, self._cols = np.indices(self._shape, np.float32)
        half_v, half_u = (np.float32(n / 2) for n in self._shape)
        self._v, self._u = (self._rows - half_v) / half_v, (self._cols - half_u) / half_u
        self._inner = (slice(EDGE, -EDGE), slice(EDGE, -EDGE))
        self._inner_u = self._u[self._inner].ravel().astype(np.float64)
        self._inner_v = self._v[self._inner].ravel().astype(np.float64)
        #: the previous frame, smoothed and relit, and its unclipped inner pixels
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._bias = 0.0

    def _image(self, values: np.ndarray) -> np.ndarray:
        """The mask's grey levels (n,) as a box image, smoothed by ``blur``."""
        image = values.reshape(self._shape).astype(np.float32)
        if self.blur:
            image = cv2.GaussianBlur(image, (0, 0), self.blur, borderType=cv2.BORDER_REPLICATE)
        return image

    def design(self, grad_u: np.ndarray, grad_v: np.ndarray) -> np.ndarray:
        """(n, 9) columns of the model over the mask's inner pixels (``EDGE`` px from its
        edge): the 8 of a first-order homography's image motion ``grad . d`` (the gradient
        ``(grad_u, grad_v)`` per pixel) and the offset."""
        u, v = self._inner_u, self._inner_v
        radial = u * grad_u + v * grad_v
        motion = [grad_u * u, grad_u * v, grad_u, grad_v * u, grad_v * v, grad_v]
        return np.column_stack([*motion, radial * u, radial * v, np.ones_like(u)])

    def warp(self, image: np.ndarray, motion: np.ndarray, fraction: float) -> np.ndarray:
        """``image(x + fraction d(x))`` (box image, bicubic) for the homography ``motion``
        (8,), ``d`` in pixels."""
        if not motion.any():
            return image
        m = (fraction * motion).astype(np.float32)
        u, v = self._u, self._v
        radial = m[6] * u + m[7] * v
        map_u = self._cols + m[0] * u + m[1] * v + m[2] + radial * u
        map_v = self._rows + m[3] * u + m[4] * v + m[5] + radial * v
        return cv2.remap(image, map_u, map_v, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)

    def estimate(
        self, current: np.ndarray, desired: np.ndarray, robust: RobustWeights | None
    ) -> dict[str, float]:
        """Fit the offset from the previous frame to the current grey levels (n, over the
        mask), relative to the first frame's lighting; returns it."""
        now = self._image(current)
        clear = unclipped(current.reshape(self._shape)[self._inner]).ravel()
        if self._previous is not None:
            self._fit(now, clear, robust)
        self._previous = now - np.float32(self._bias), clear  # a constant commutes with blur
        return {"photometric_bias": self._bias}

    def _fit(self, now: np.ndarray, clear: np.ndarray, robust: RobustWeights | None) -> None:
        """The offset of ``now`` (the current frame smoothed, a box image) from the previous
        frame relit; ``clear`` marks the current frame's unclipped inner pixels."""
        previous, previous_clear = self._previous
        inner = self._inner
        valid = clear * previous_clear  # clipped in either raw frame: no lighting information
        weights, motion = valid, np.zeros(8)
        for _ in range(ITERATIONS):
            p, c = self.warp(previous, motion, 0.5), self.warp(now, motion, -0.5)
            (pu, pv), (cu, cv) = image_gradient(p), image_gradient(c)
            design = self.design(
                0.5 * (pu[inner] + cu[inner]).ravel().astype(np.float64),
                0.5 * (pv[inner] + cv[inner]).ravel().astype(np.float64),
            )
            norms = np.maximum(np.linalg.norm(design, axis=0), 1e-12)
            design /= norms
            difference = (c[inner] - p[inner]).ravel().astype(np.float64)
            weighted = design * weights[:, None]
            step = np.linalg.lstsq(weighted.T @ design, weighted.T @ difference, rcond=None)[0]
            residual = difference - design @ step
            step /= norms
            motion = motion + step[:8]
            if robust is not None:
                weights = valid * robust(residual, update=False, estimator="tukey")
        # the previous frame is relit already: the offset is the whole one since the first
        self._bias = float(step[8])

    def correct(self, values: np.ndarray) -> np.ndarray:
        """``I - B``: grey levels of any shape relit to the first frame's lighting."""
        return values - self._bias

    def correct_image(self, grey: np.ndarray) -> np.ndarray:
        """The last estimate applied to every pixel of a grey image (H, W)."""
        return self.correct(grey)
