"""The visual-feature interface: features of an image and their interaction matrix.

As ViSP separates a feature (``vpFeatureLuminance``: build, error, interaction) from the servo
law (``vpServo``), a feature here knows nothing of gains or schedules; ``DirectServo`` combines
any feature with any law.
"""

from __future__ import annotations

from typing import Protocol

import cv2
import numpy as np

from smm_gym.camera import Camera


class VisualFeature(Protocol):
    """Dense visual feature ``s(I)``; the error is ``e = s(I) - s(I*)``.

    Optional: ``set_desired(image)``, which ``DirectServo`` calls at every reset after
    ``setup`` with the desired image (SMM's ``normaliser="desired"`` takes ``Z(I*)`` there).
    """

    def setup(self, camera: Camera) -> None:
        """Prepare for images of this camera (grids, masks); called at every episode reset."""

    def compute(self, image: np.ndarray) -> np.ndarray:
        """Feature vector ``s`` (n,) of a uint8 image (H, W) or (H, W, C)."""

    def interaction(self, image: np.ndarray, depth: float | np.ndarray) -> np.ndarray:
        """Interaction matrix ``L`` (n, 6) of ``s`` at ``image``, ``ds/dt = L (v, w)``, for a
        scene at constant depth ``depth`` (m) or with a per-pixel depth map (H, W) (m)."""


def interior_mask(camera: Camera, border: int | None) -> np.ndarray:
    """Boolean (H, W) mask of the pixels at least ``border`` px from the image edge (default:
    10 px, at most a tenth of the smaller side, at least 3 px)."""
    if border is not None and (
        isinstance(border, bool) or not isinstance(border, int) or border < 0
    ):
        raise ValueError(f"border must be a non-negative integer (px), got {border!r}")
    b = max(3, min(10, min(camera.shape) // 10)) if border is None else border
    if 2 * b >= min(camera.shape):
        raise ValueError(f"border {b} px leaves no pixel in a {camera.width}x{camera.height} image")
    mask = np.zeros(camera.shape, bool)
    mask[b : camera.height - b, b : camera.width - b] = True
    return mask


def _depth_at(depth: float | np.ndarray, camera: Camera, mask: np.ndarray) -> float | np.ndarray:
    """The depth (m) at the pixels of ``mask``: a positive constant, or a depth map's values
    there (positive and finite)."""
    if np.ndim(depth) == 0:
        if not (np.isfinite(depth) and depth > 0):
            raise ValueError(f"depth must be a positive distance (m), got {depth!r}")
        return float(depth)
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape != camera.shape:
        raise ValueError(
            f"a depth map must have the image's shape {camera.shape}, got {depth.shape}"
        )
    values = depth[mask]
    if not (np.all(np.isfinite(values)) and np.all(values > 0)):
        raise ValueError("a depth map must be positive and finite (m) at every pixel used")
    return values


def to_grey_u8(image: np.ndarray) -> np.ndarray:
    """uint8 grey image (H, W) of a uint8 (H, W), (H, W, 1) or (H, W, 3) RGB image."""
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return image.reshape(image.shape[0], image.shape[1])


def to_grey(image: np.ndarray) -> np.ndarray:
    """float32 grey image (H, W) of a uint8 (H, W), (H, W, 1) or (H, W, 3) RGB image."""
    if image.ndim == 3 and image.shape[2] == 3:
        return np.dot(image, np.array([0.299, 0.587, 0.114], np.float32))
    return image.reshape(image.shape[0], image.shape[1]).astype(np.float32)


_TAPS = np.array([112.0, 913.0, 2047.0]) / 8418.0
#: 7-tap derivative kernel for ``cv2.filter2D`` (a correlation): sum_k c_k (I(u+k) - I(u-k)).
DERIVATIVE_KERNEL = np.concatenate([-_TAPS, [0.0], _TAPS[::-1]]).astype(np.float32)


def image_gradient(grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(dI/du, dI/dv)`` in grey levels per pixel (7-tap filter, replicated borders)."""
    du = cv2.filter2D(grey, cv2.CV_32F, DERIVATIVE_KERNEL[None, :], borderType=cv2.BORDER_REPLICATE)
    dv = cv2.filter2D(grey, cv2.CV_32F, DERIVATIVE_KERNEL[:, None], borderType=cv2.BORDER_REPLICATE)
    return du, dv


def dense_interaction(
    grad_u: np.ndarray,
    grad_v: np.ndarray,
    camera: Camera,
    depth: float | np.ndarray,
    mask: np.ndarray,
) -> np.ndarray:
    """``-grad S^T L_x`` (n, 6) for a dense feature map ``S`` with pixel gradients
    ``(dS/du, dS/dv)``, at the pixels of ``mask``, for a plane at constant ``depth`` (m) or a
    per-pixel depth map ``depth`` (H, W) (m)."""
    x, y = (g[mask] for g in camera.normalized_grid)
    sx = camera.fx * grad_u[mask].astype(np.float64)
    sy = camera.fy * grad_v[mask].astype(np.float64)
    inv_z = 1.0 / _depth_at(depth, camera, mask)
    return np.column_stack(
        [
            sx * inv_z,
            sy * inv_z,
            -(x * sx + y * sy) * inv_z,
            -x * y * sx - (1.0 + y * y) * sy,
            (1.0 + x * x) * sx + x * y * sy,
            x * sy - y * sx,
        ]
    )
