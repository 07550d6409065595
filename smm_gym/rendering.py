"""Exact rendering of textured planar rectangles seen by a pinhole camera, and visibility.

A ``TexturedPlane`` is a rectangle of ``size = (width, height)`` metres lying in the ``z = 0``
plane of its own frame ``wTp``, centred on the frame origin, its front face towards ``-z``.
Texture pixel centres span the rectangle corner to corner: pixel ``(0, 0)`` sits at
``(-width/2, -height/2)`` and pixel ``(W-1, H-1)`` at ``(+width/2, +height/2)``, texture columns
along ``+x`` and rows along ``+y`` (ViSP's ``vpImageSimulator`` convention, REFERENCES.md s. 4).

``PlaneRenderer`` maps every image pixel through the plane-to-image homography and samples the
texture with a pixel model of ``smm_gym.pixel_models``: ``"area"`` (default: each pixel averages
the texture over its own footprint, as a sensor pixel does), ``"bilinear"`` (point sampling,
identical to ViSP's ``vpImageSimulator``) or ``"mipmap"`` (smm-gym 0.1's softer rendering).
The image is a continuous function of the pose.
Pixels whose ray misses the front of the rectangle show the ``background`` value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smm_gym import pose_kernels
from smm_gym.camera import Camera
from smm_gym.geometry import Pose, check_pose
from smm_gym.pixel_models import DEFAULT_PIXEL_MODEL, check_pixel_model, make_pixel_model


@dataclass(frozen=True)
class TexturedPlane:
    """A textured rectangle: texture (uint8 HxW or HxWx3), size (m) and pose in the world."""

    texture: NDArray[np.uint8]
    size: tuple[float, float]
    pose: Pose = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        w, h = self.size
        if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
            raise ValueError(f"plane size must be two positive lengths (m), got {self.size!r}")
        if self.texture.dtype != np.uint8 or self.texture.ndim not in (2, 3):
            raise ValueError("plane texture must be a uint8 (H, W) or (H, W, C) array")
        object.__setattr__(self, "pose", check_pose(self.pose, "plane pose"))

    @property
    def texture_from_plane(self) -> NDArray[np.float64]:
        """3x3 affine map from plane coordinates ``(X, Y, 1)`` (m) to texture pixels."""
        th, tw = self.texture.shape[:2]
        sx, sy = (tw - 1) / self.size[0], (th - 1) / self.size[1]
        return np.array(
            [[sx, 0.0, sx * self.size[0] / 2], [0.0, sy, sy * self.size[1] / 2], [0.0, 0.0, 1.0]]
        )

    def plane_points(self, texture_uv: ArrayLike) -> NDArray[np.float64]:
        """World coordinates (N, 3) of texture pixel positions (N, 2)."""
        uv = np.asarray(texture_uv, dtype=np.float64).reshape(-1, 2)
        A_inv = np.linalg.inv(self.texture_from_plane)
        xy = uv @ A_inv[:2, :2].T + A_inv[:2, 2]
        local = np.column_stack([xy, np.zeros(len(xy)), np.ones(len(xy))])
        return (local @ self.pose.T)[:, :3]


class PlaneRenderer:
    """Renders one ``TexturedPlane`` for one ``Camera`` at any camera pose ``wTc``.

    ``pixel_model`` is one of ``smm_gym.pixel_models.PIXEL_MODELS`` (default ``"area"``).
    """

    def __init__(
        self,
        plane: TexturedPlane,
        camera: Camera,
        background: float = 0.0,
        pixel_model: str = DEFAULT_PIXEL_MODEL,
    ) -> None:
        self.plane = plane
        self.camera = camera
        self.background = float(background)
        self.pixel_model = check_pixel_model(pixel_model)
        self.channels = 1 if plane.texture.ndim == 2 else plane.texture.shape[2]
        self._scratch: np.ndarray | None = None
        self._sampler = make_pixel_model(
            pixel_model, plane.texture, (camera.width, camera.height), self.background
        )
        self._K_inv = np.linalg.inv(camera.K)
        self._texture_from_plane = plane.texture_from_plane
        w, h = camera.width, camera.height
        u, v = camera.pixel_grid
        self._grid32 = (u.astype(np.float32), v.astype(np.float32))
        self._corners = np.array(
            [[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], dtype=np.float64
        ).T

    def texture_from_image(self, wTc: Pose) -> NDArray[np.float64] | None:
        """Homography from image pixels to level-0 texture pixels, or None if the camera is
        behind or in the plane of the rectangle."""
        M, front = self.texture_from_images(np.asarray(wTc, np.float64)[None])
        return M[0] if front[0] else None

    def texture_from_images(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Homographies (N, 3, 3) of a batch of camera poses (N, 4, 4), and (N,) whether each
        camera sees the front of the plane (where it does not, its homography is unset)."""
        M = np.empty((len(poses), 3, 3))
        front = np.empty(len(poses), bool)
        pose_kernels.plane_homographies(
            poses, self.plane.pose, self._texture_from_plane, self._K_inv, M, front
        )
        return M, front

    def render(self, wTc: Pose, dtype: type = np.uint8) -> np.ndarray:
        """Image (H, W) or (H, W, C) of the plane seen from camera pose ``wTc``.

        ``dtype`` is ``np.uint8`` (observations, rounded once at the end) or ``np.float32``
        (unquantized, for analysis).
        """
        image = self._render_float(wTc)
        if dtype == np.uint8:
            return cv2.convertScaleAbs(image)  # rounds to nearest and saturates
        return image.astype(dtype, copy=False)

    def render_batch(self, poses: np.ndarray) -> np.ndarray:
        """uint8 images (N, H, W) or (N, H, W, C) of a batch of camera poses (N, 4, 4), each
        equal to ``render`` of its pose; the pixel model samples them as one batch."""
        shape = (len(poses), *self.camera.shape) + ((self.channels,) if self.channels > 1 else ())
        if self._scratch is None or self._scratch.shape != shape:
            self._scratch = np.empty(shape, np.float32)  # reused: fresh pages cost faults
        images = self._images(poses, self._scratch)
        return cv2.convertScaleAbs(images.reshape(-1, images.shape[2])).reshape(images.shape)

    def _images(self, poses: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """float32 images (N, H, W[, C]) of a batch of camera poses, in ``out`` if given."""
        Ms, front = self.texture_from_images(np.ascontiguousarray(poses, np.float64))
        w_corners = Ms[:, 2] @ self._corners
        ahead = w_corners > 0
        if front.all() and ahead.all():  # every ray of every view meets the plane ahead
            return self._sampler.sample_batch(Ms, out)
        ahead &= front[:, None]
        seen = np.flatnonzero(ahead.any(axis=1))  # a ray meets the plane ahead
        images = self._sampler.batch_array(len(Ms), out)
        images[:] = self.background
        if len(seen):
            images[seen] = self._sampler.sample_batch(Ms[seen])
        u, v = self._grid32
        for n in seen[~ahead[seen].all(axis=1)]:  # some rays point away from it
            M = Ms[n]
            images[n][(M[2, 0] * u + M[2, 1] * v + M[2, 2]) <= 0] = self.background
        return images

    def _render_float(self, wTc: Pose) -> np.ndarray:
        return self._images(np.asarray(wTc, np.float64)[None])[0]


class PointsInView:
    """Fraction of a set of world points (N, 3) that a camera pose sees: in front of it and
    inside its image (geometric; occlusions are ignored)."""

    def __init__(self, points: ArrayLike, camera: Camera) -> None:
        self._points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(self._points) == 0:
            raise ValueError("PointsInView needs at least one target point")
        self.camera = camera
        # a point is in view when its camera-frame (X, Y, Z) has Z > 0 and
        # -0.5 <= fx X / Z + cx <= W - 0.5 (same for v): five half-spaces, as dot products
        c = camera
        self._bounds = np.array(
            [
                [c.fx, 0.0, c.cx + 0.5],
                [-c.fx, 0.0, c.width - 0.5 - c.cx],
                [0.0, c.fy, c.cy + 0.5],
                [0.0, -c.fy, c.height - 0.5 - c.cy],
                [0.0, 0.0, 1.0],
            ]
        )

    @property
    def points(self) -> NDArray[np.float64]:
        return self._points

    def __call__(self, wTc: Pose) -> float:
        return float(self.fractions(np.asarray(wTc, np.float64)[None])[0])

    def fractions(self, poses: np.ndarray) -> NDArray[np.float64]:
        """Visible fraction (N,) for each camera pose of a batch (N, 4, 4)."""
        counts = np.empty(len(poses), np.int64)
        pose_kernels.visible_counts(self._points, self._bounds, poses, counts)
        return counts / len(self._points)


class ViewOverlap(PointsInView):
    """Fraction of a reference (desired) view of a plane that another camera pose still sees.

    The desired view is sampled on a ``grid x grid`` lattice of pixels; the lattice points whose
    ray meets the rectangle define the target. The visible fraction of a pose is the share of
    those target points in front of its camera and inside its image (geometric; occluders and
    photometric perturbations are ignored).
    """

    def __init__(self, plane: TexturedPlane, camera: Camera, wTd: Pose, grid: int = 16) -> None:
        u = np.linspace(0.0, camera.width - 1.0, grid)
        v = np.linspace(0.0, camera.height - 1.0, grid)
        uu, vv = np.meshgrid(u, v)
        pixels = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)])
        M = PlaneRenderer(plane, camera).texture_from_image(wTd)
        if M is None:
            raise ValueError("the desired camera does not see the front of the target plane")
        tex = M @ pixels
        ahead = tex[2] > 0
        uv = (tex[:2] / np.where(ahead, tex[2], 1.0)).T
        th, tw = plane.texture.shape[:2]
        on_plane = ahead & (uv[:, 0] >= 0) & (uv[:, 0] <= tw - 1) & (uv[:, 1] >= 0)
        on_plane &= uv[:, 1] <= th - 1
        if not on_plane.any():
            raise ValueError("the desired camera does not see the target plane")
        super().__init__(plane.plane_points(uv[on_plane]), camera)
