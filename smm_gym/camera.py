"""Pinhole camera intrinsics, pixel grids and the point interaction matrix ``L_x``.

Pixel convention (as ViSP's): pixel centres sit at integer coordinates ``(u, v)``, ``u`` to the
right, ``v`` down; normalized coordinates are ``x = (u - cx) / fx``, ``y = (v - cy) / fy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics: focal lengths and principal point in pixels, image size in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
                raise ValueError(f"camera {name} must be a positive integer, got {value!r}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"camera {name} must be a positive focal length in px, got {value!r}"
                )
        for name in ("cx", "cy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"camera {name} must be finite, got {getattr(self, name)!r}")

    @classmethod
    def from_fov(cls, width: int, height: int, horizontal_fov_deg: float) -> Camera:
        """Square pixels, principal point at ``(width/2, height/2)`` (ViSP's choice)."""
        if not 0.0 < horizontal_fov_deg < 180.0:
            raise ValueError(
                f"horizontal_fov_deg must be in (0, 180) degrees, got {horizontal_fov_deg!r}"
            )
        f = width / (2.0 * math.tan(math.radians(horizontal_fov_deg) / 2.0))
        return cls(fx=f, fy=f, cx=width / 2.0, cy=height / 2.0, width=width, height=height)

    @property
    def K(self) -> NDArray[np.float64]:
        """3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape ``(height, width)``."""
        return (self.height, self.width)

    @cached_property
    def pixel_grid(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(u, v)``, each of shape (height, width): the pixel coordinates of every pixel."""
        return np.meshgrid(
            np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64)
        )

    @cached_property
    def normalized_grid(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(x, y)``, each of shape (height, width): normalized coordinates of every pixel."""
        u, v = self.pixel_grid
        return (u - self.cx) / self.fx, (v - self.cy) / self.fy

    def project(self, points_camera: ArrayLike) -> NDArray[np.float64]:
        """Pixel coordinates (..., 2) of camera-frame points (..., 3) with positive depth."""
        p = np.asarray(points_camera, dtype=np.float64)
        z = p[..., 2]
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], -1)

    def spheres_outside_view(
        self, centres_camera: ArrayLike, radii: ArrayLike
    ) -> NDArray[np.bool_]:
        """True for each sphere (centres (N, 3) in the camera frame, radii (N,), m) that lies
        wholly behind the camera or beyond a side plane of the view frustum (the image's outer
        pixel edges at ``u = -0.5, W - 0.5`` and ``v = -0.5, H - 0.5``): such a sphere has no
        pixel in the image. Conservative: a sphere across the near plane counts as inside."""
        p = np.asarray(centres_camera, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        outside = z < -r
        for slope, coordinate, sign in (
            ((self.width - 0.5 - self.cx) / self.fx, x, 1.0),
            ((self.cx + 0.5) / self.fx, x, -1.0),
            ((self.height - 0.5 - self.cy) / self.fy, y, 1.0),
            ((self.cy + 0.5) / self.fy, y, -1.0),
        ):
            # signed distance to the plane through the centre of projection, x = slope z
            outside |= (sign * coordinate - slope * z) / math.hypot(1.0, slope) > r
        return outside

    def interaction_matrices(self, depth: float | ArrayLike) -> NDArray[np.float64]:
        """``L_x`` of every pixel, shape (height, width, 2, 6), for the given depth(s) (m)."""
        x, y = self.normalized_grid
        return point_interaction_matrix(x, y, depth)


def point_interaction_matrix(
    x: ArrayLike, y: ArrayLike, depth: float | ArrayLike
) -> NDArray[np.float64]:
    """Interaction matrix of image points, shape (..., 2, 6), vectorized over all points.

    ``d(x, y)/dt = L_x @ (v, w)`` for a camera moving with twist ``(v, w)`` in its own frame::

        L_x = [[-1/Z,    0, x/Z,     x*y, -(1+x^2),  y],
               [   0, -1/Z, y/Z,  1+y^2,     -x*y,  -x]]

    with ``(x, y)`` normalized coordinates and ``Z`` > 0 the point depth in metres.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    Z = np.asarray(depth, dtype=np.float64)
    if np.any(~np.isfinite(Z)) or np.any(Z <= 0):
        raise ValueError(f"depth must be positive and finite (m), got {depth!r}")
    x, y, Z = np.broadcast_arrays(x, y, Z)
    inv_z = 1.0 / Z
    zero = np.zeros_like(x)
    row_x = [-inv_z, zero, x * inv_z, x * y, -(1.0 + x * x), y]
    row_y = [zero, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x]
    return np.stack([np.stack(row_x, -1), np.stack(row_y, -1)], -2)
