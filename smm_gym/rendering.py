"""Exact rendering of textured planar rectangles seen by a pinhole camera, and visibility.

A ``TexturedPlane`` is a rectangle of ``size = (width, height)`` metres lying in the ``z = 0``
plane of its own frame ``wTp``, centred on the frame origin, its front face towards ``-z``.
Texture pixel centres span the rectangle corner to corner: pixel ``(0, 0)`` sits at
``(-width/2, -height/2)`` and pixel ``(W-1, H-1)`` at ``(+width/2, +height/2)``, texture columns
along ``+x`` and rows along ``+y`` (ViSP's ``vpImageSimulator`` convention, REFERENCES.md s. 4).

``PlaneRenderer`` maps every image pixel through the plane-to-image homography
(``cv2.warpPerspective``, bilinear) and anti-aliases minification with trilinear mip-mapping:
the level of detail of each pixel is the log2 of texels per pixel (plus ``LOD_BIAS``), computed
in closed form from the homography (``|det J| = |det M| / w^3``), and the two nearest levels of
a Gaussian pyramid (``cv2.pyrDown``) are blended. The image is therefore a continuous function
of the pose.
Pixels whose ray misses the front of the rectangle show the ``background`` value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smm_gym.camera import Camera
from smm_gym.geometry import Pose, check_pose, invert_pose

_FRONTO_PARALLEL_LOD_SPREAD = 1e-3  # below this spread of LOD over the image, one LOD is used
#: Level-of-detail bias: each pixel averages the texture over about 1.4 times its footprint, which
#: removes the aliasing that plain trilinear filtering (bias 0) leaves near 1-2 texels per pixel.
LOD_BIAS = 0.5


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


def _pyramid(texture: np.ndarray) -> list[np.ndarray]:
    levels = [texture.astype(np.float32)]
    while min(levels[-1].shape[:2]) >= 4:
        levels.append(cv2.pyrDown(levels[-1]))
    return levels


class PlaneRenderer:
    """Renders one ``TexturedPlane`` for one ``Camera`` at any camera pose ``wTc``."""

    def __init__(self, plane: TexturedPlane, camera: Camera, background: float = 0.0) -> None:
        self.plane = plane
        self.camera = camera
        self.background = float(background)
        self.channels = 1 if plane.texture.ndim == 2 else plane.texture.shape[2]
        self._pyramid: list[np.ndarray] | None = None
        self._K_inv = np.linalg.inv(camera.K)
        self._texture_from_plane = plane.texture_from_plane
        w, h = camera.width, camera.height
        u, v = camera.pixel_grid
        self._grid32 = (u.astype(np.float32), v.astype(np.float32))
        self._corners = np.array(
            [[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], dtype=np.float64
        ).T

    def pyramid(self) -> list[np.ndarray]:
        """float32 Gaussian pyramid of the texture (level L is 2^L times coarser)."""
        if self._pyramid is None:
            self._pyramid = _pyramid(self.plane.texture)
        return self._pyramid

    def texture_from_image(self, wTc: Pose) -> NDArray[np.float64] | None:
        """Homography from image pixels to level-0 texture pixels, or None if the camera is
        behind or in the plane of the rectangle."""
        cTp = invert_pose(wTc) @ self.plane.pose
        if cTp[:3, 2] @ cTp[:3, 3] <= 0.0:  # camera on the back side of, or in, the plane
            return None
        # inv(K [r1 r2 t]) = inv([r1 r2 t]) K^-1, the first inverse by its adjugate (rows are
        # cross products of the columns)
        (a, b, _, c), (d, e, _, f), (g, h, _, i) = cTp[:3].tolist()  # columns r1, r2, t
        adjugate = np.array(
            [
                [e * i - f * h, c * h - b * i, b * f - c * e],
                [f * g - d * i, a * i - c * g, c * d - a * f],
                [d * h - e * g, b * g - a * h, a * e - b * d],
            ]
        )
        det = a * (e * i - f * h) + d * (c * h - b * i) + g * (b * f - c * e)
        return self._texture_from_plane @ (adjugate / det) @ self._K_inv

    def render(self, wTc: Pose, dtype: type = np.uint8) -> np.ndarray:
        """Image (H, W) or (H, W, C) of the plane seen from camera pose ``wTc``.

        ``dtype`` is ``np.uint8`` (observations, rounded once at the end) or ``np.float32``
        (unquantized, for analysis).
        """
        image = self._render_float(wTc)
        if dtype == np.uint8:
            return cv2.convertScaleAbs(image)  # rounds to nearest and saturates
        return image.astype(dtype, copy=False)

    def _render_float(self, wTc: Pose) -> np.ndarray:
        cam = self.camera
        shape = cam.shape if self.channels == 1 else (*cam.shape, self.channels)
        M = self.texture_from_image(wTc)
        if M is None:
            return np.full(shape, self.background, dtype=np.float32)
        w_corners = M[2] @ self._corners
        if not (w_corners > 0).any():
            # every pixel's ray meets the plane behind the camera
            return np.full(shape, self.background, dtype=np.float32)
        pyramid = self.pyramid()
        log_det = 0.5 * math.log2(abs(np.linalg.det(M))) + LOD_BIAS
        if (w_corners > 0).all():
            lods = log_det - 1.5 * np.log2(w_corners)
            if lods.max() - lods.min() < _FRONTO_PARALLEL_LOD_SPREAD:
                return self._blend_uniform(M, float(lods.mean()), pyramid)
            return self._blend_per_pixel(M, log_det, lods, pyramid)
        image = self._blend_per_pixel(M, log_det, None, pyramid)
        u, v = self._grid32
        image[(M[2, 0] * u + M[2, 1] * v + M[2, 2]) <= 0] = self.background
        return image

    def _warp(self, level: np.ndarray, M: np.ndarray, level_index: int) -> np.ndarray:
        scale = np.array([[0.5**level_index], [0.5**level_index], [1.0]])
        return cv2.warpPerspective(
            level,
            scale * M,
            (self.camera.width, self.camera.height),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(self.background,) * 4,
        )

    def _blend_uniform(self, M: np.ndarray, lod: float, pyramid: list[np.ndarray]) -> np.ndarray:
        top = len(pyramid) - 1
        lod = min(max(lod, 0.0), float(top))
        low = min(int(lod), max(top - 1, 0))
        frac = lod - low
        first = self._warp(pyramid[low], M, low)
        if frac <= 0.0:
            return first
        second = self._warp(pyramid[low + 1], M, low + 1)
        return cv2.addWeighted(first, 1.0 - frac, second, frac, 0.0)

    def _blend_per_pixel(
        self,
        M: np.ndarray,
        log_det: float,
        corner_lods: np.ndarray | None,
        pyramid: list[np.ndarray],
    ) -> np.ndarray:
        """Per-pixel trilinear filtering: each pixel blends levels floor(lod) and floor(lod)+1."""
        top = len(pyramid) - 1
        if top == 0:
            return self._warp(pyramid[0], M, 0)
        u, v = self._grid32
        a, b, c = (float(x) for x in M[2])
        lod = cv2.log(cv2.max(cv2.addWeighted(u, a, v, b, c), 1e-12))
        np.multiply(lod, np.float32(-1.5 / math.log(2.0)), out=lod)
        np.add(lod, np.float32(log_det), out=lod)
        np.clip(lod, 0.0, np.float32(top) - np.float32(1e-6), out=lod)
        lower_level = np.floor(lod)
        frac = np.subtract(lod, lower_level, out=lod)
        if corner_lods is None:
            first, last = 0, top
        else:
            clipped = np.clip(corner_lods, 0.0, top - 1e-6)
            first, last = int(clipped.min()), int(clipped.max()) + 1
        levels = [self._warp(pyramid[i], M, i) for i in range(first, last + 1)]
        lower, upper = levels[0], levels[1]
        for offset in range(1, len(levels) - 1):  # views crossing more than one level
            above = lower_level >= first + offset
            if self.channels > 1:
                above = above[..., None]
            lower = np.where(above, levels[offset], lower)
            upper = np.where(above, levels[offset + 1], upper)
        if self.channels > 1:
            frac = frac[..., None]
        return lower + frac * (upper - lower)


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
        R, t = wTc[:3, :3], wTc[:3, 3]
        normals = self._bounds @ R.T  # 5 x 3: camera-frame R^T (P - t) folded into the bounds
        offsets = normals @ t
        margins = (self._points @ normals.T - offsets).min(axis=1)
        return np.count_nonzero(margins >= 0.0) / len(margins)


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
