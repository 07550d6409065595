"""The visual-feature interface: features of an image and their interaction matrix.

As ViSP separates a feature (``vpFeatureLuminance``: build, error, interaction) from the servo
law (``vpServo``), a feature here knows nothing of gains or schedules; ``DirectServo`` combines
any feature with any law.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from smm_gym.camera import Camera


class VisualFeature(Protocol):
    """Dense visual feature ``s(I)``; the error is ``e = s(I) - s(I*)``."""

    def setup(self, camera: Camera) -> None:
        """Prepare for images of this camera (grids, masks); called at every episode reset."""

    def compute(self, image: np.ndarray) -> np.ndarray:
        """Feature vector ``s`` (n,) of a uint8 image (H, W) or (H, W, C)."""

    def interaction(self, image: np.ndarray, depth: float) -> np.ndarray:
        """Interaction matrix ``L`` (n, 6) of ``s`` at ``image``, ``ds/dt = L (v, w)``, for a
        scene at constant depth ``depth`` (m)."""


def to_grey(image: np.ndarray) -> np.ndarray:
    """float32 grey image (H, W) of a uint8 (H, W), (H, W, 1) or (H, W, 3) RGB image."""
    if image.ndim == 3 and image.shape[2] == 3:
        return np.dot(image, np.array([0.299, 0.587, 0.114], np.float32))
    return image.reshape(image.shape[0], image.shape[1]).astype(np.float32)
