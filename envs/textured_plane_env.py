"""Shared base of the textured-plane environments: a camera above one textured rectangle.

The scene: a rectangle in the world plane ``z = 0``, centred on the origin, front face towards
``-z`` (rendering conventions in ``smm_gym.rendering``). The default desired camera looks
straight at the rectangle's centre from ``desired_depth`` metres: ``wTd = translation(0, 0, -Z*)``,
identity rotation (camera x along world x, y along world y, optical axis along world +z).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from smm_gym.camera import Camera
from smm_gym.envs.perturbations import LightingChange, Perturbation, PlanarOccluder, SensorNoise
from smm_gym.envs.servo_env import ServoEnv, half_widths, parse_image_size
from smm_gym.geometry import Pose, make_pose
from smm_gym.pixel_models import DEFAULT_PIXEL_MODEL
from smm_gym.rendering import PlaneRenderer, TexturedPlane, ViewOverlap
from smm_gym.textures import load_texture

#: Perturbation names accepted by ``perturbations=`` (the registered variants use them).
PERTURBATIONS = ("occluded", "lighting", "noisy")

#: Shorter side (m) of the default rectangle; the longer side follows the texture's aspect.
DEFAULT_PLANE_SIDE = 3.2


class TexturedPlaneEnv(ServoEnv):
    """Camera servoing over one textured rectangle (base of Planar3DoF and FreeCamera6DoF)."""

    def __init__(
        self,
        *,
        image_size: tuple[int, int] = (100, 100),
        channels: int = 1,
        texture: str | Path | np.ndarray = "camera",
        plane_size: tuple[float, float] | None = None,
        horizontal_fov_deg: float = 46.0,
        intrinsics: tuple[float, float, float, float] | None = None,
        desired_depth: float = 2.0,
        background: int = 0,
        pixel_model: str = DEFAULT_PIXEL_MODEL,
        start_translation_range: Sequence[float] = (0.3, 0.3, 0.3),
        start_rotation_range_deg: Sequence[float] = (10.0, 10.0, 20.0),
        min_start_visible_fraction: float = 0.5,
        workspace_depth: tuple[float, float] | None = None,
        perturbations: Sequence[str | Perturbation] = (),
        occluder_coverage: float = 0.25,
        lighting_gain: float = 0.2,
        lighting_bias: float = 20.0,
        lighting_spot_amplitude: float = 60.0,
        noise_std: float = 4.0,
        **kwargs,
    ) -> None:
        camera = _make_camera(image_size, horizontal_fov_deg, intrinsics)
        if not (
            isinstance(desired_depth, int | float)
            and math.isfinite(desired_depth)
            and desired_depth > 0
        ):
            raise ValueError(
                f"desired_depth must be a positive distance (m), got {desired_depth!r}"
            )
        if not 0 <= background <= 255:
            raise ValueError(f"background must be a grey level in [0, 255], got {background!r}")
        tex = load_texture(texture, channels)
        if plane_size is None:
            th, tw = tex.shape[:2]
            plane_size = (
                DEFAULT_PLANE_SIDE * max(tw / th, 1.0),
                DEFAULT_PLANE_SIDE * max(th / tw, 1.0),
            )
        self.plane = TexturedPlane(tex, tuple(float(s) for s in plane_size))
        self.renderer = PlaneRenderer(self.plane, camera, background, pixel_model)
        self.desired_depth_default = float(desired_depth)
        self.start_translation_range = half_widths(
            start_translation_range, "start_translation_range"
        )
        self.start_rotation_range = np.radians(
            half_widths(start_rotation_range_deg, "start_rotation_range_deg")
        )
        if not 0.0 <= min_start_visible_fraction <= 1.0:
            raise ValueError(
                f"min_start_visible_fraction must be in [0, 1], got {min_start_visible_fraction!r}"
            )
        self.min_start_visible_fraction = float(min_start_visible_fraction)
        lo, hi = workspace_depth or (0.2 * desired_depth, 3.0 * desired_depth)
        if not 0 < lo < hi:
            raise ValueError(
                f"workspace_depth must be (min, max) with 0 < min < max, got {workspace_depth!r}"
            )
        self.workspace_depth = (float(lo), float(hi))
        strengths = {
            "occluded": lambda: PlanarOccluder(coverage=occluder_coverage),
            "lighting": lambda: LightingChange(
                lighting_gain, lighting_bias, spot_amplitude=lighting_spot_amplitude
            ),
            "noisy": lambda: SensorNoise(noise_std),
        }
        built = []
        for p in perturbations:
            if isinstance(p, str):
                if p not in strengths:
                    raise ValueError(
                        f"unknown perturbation {p!r}: expected one of "
                        f"{', '.join(PERTURBATIONS)} or a Perturbation object"
                    )
                p = strengths[p]()
            built.append(p)
        self._overlap: ViewOverlap | None = None
        self._overlap_pose: Pose | None = None
        super().__init__(camera=camera, channels=channels, perturbations=built, **kwargs)

    # ------------------------------------------------------------------------------ hooks
    @property
    def default_desired_pose(self) -> Pose:
        return make_pose((0.0, 0.0, -self.desired_depth_default))

    def desired_depth(self, wTd: Pose) -> float:
        """Distance (m) along the desired optical axis to the target plane."""
        axis_z = wTd[2, 2]
        if axis_z <= 1e-9:
            raise ValueError("the desired camera's optical axis does not point at the plane")
        return float(-wTd[2, 3] / axis_z)

    def desired_depth_map(self, wTd: Pose) -> np.ndarray:
        """Depth (m) of each pixel's ray to the rectangle, 0 where the ray misses it."""
        x, y = self.camera.normalized_grid
        rays = np.stack([x, y, np.ones_like(x)], -1) @ wTd[:3, :3].T
        origin, normal = self.plane.pose[:3, 3], self.plane.pose[:3, 2]
        along = rays @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = ((origin - wTd[:3, 3]) @ normal) / along
        local = (wTd[:3, 3] + depth[..., None] * rays - origin) @ self.plane.pose[:3, :2]
        half = np.asarray(self.plane.size) / 2
        hit = np.isfinite(depth) & (depth > 0) & np.all(np.abs(local) <= half, axis=-1)
        return np.where(hit, depth, 0.0).astype(np.float32)

    def _set_desired(self, wTd: Pose) -> None:
        if self._overlap is None or not np.array_equal(self._overlap_pose, wTd):
            self._overlap = ViewOverlap(self.plane, self.camera, wTd)
            self._overlap_pose = wTd.copy()

    def _landmarks(self, wTd: Pose) -> np.ndarray:
        """The plane points under the desired image's centre and its four quarter points."""
        w, h = self.camera.width, self.camera.height
        pixels = np.array(
            [
                [w / 2, h / 2],
                [w / 4, h / 4],
                [3 * w / 4, h / 4],
                [3 * w / 4, 3 * h / 4],
                [w / 4, 3 * h / 4],
            ]
        )
        rays = np.column_stack([pixels, np.ones(len(pixels))]) @ np.linalg.inv(self.camera.K).T
        rays_world = rays @ wTd[:3, :3].T
        scale = -wTd[2, 3] / rays_world[:, 2]  # intersection with the plane z = 0
        return wTd[:3, 3] + scale[:, None] * rays_world

    def _render_view(self, wTc: Pose) -> np.ndarray:
        return self.renderer.render(wTc)

    def _visible_fraction(self, wTc: Pose) -> float:
        return self._overlap(wTc)

    def _workspace_failure(self, wTc: Pose) -> str | None:
        if not self.workspace_depth[0] <= -wTc[2, 3] <= self.workspace_depth[1]:
            return "out_of_workspace"
        return None

    def _check_poses(self, wTc: Pose, wTd: Pose) -> None:
        self.desired_depth(wTd)
        reason = self._workspace_failure(wTc)
        if reason is not None:
            raise ValueError(
                f"start_pose puts the camera outside its workspace: depth "
                f"{-wTc[2, 3]:.3f} m from the plane, allowed {self.workspace_depth}"
            )

    def _sample_start(self, wTd: Pose) -> Pose:
        for _ in range(1000):
            wTc = wTd @ self._sample_offset()
            if (
                self._workspace_failure(wTc) is None
                and self._overlap(wTc) >= self.min_start_visible_fraction
            ):
                return wTc
        raise RuntimeError(
            "could not sample a start pose that keeps "
            f"{self.min_start_visible_fraction:.0%} of the desired view visible; "
            "reduce the start ranges or min_start_visible_fraction"
        )

    def _sample_offset(self) -> Pose:
        raise NotImplementedError


def _make_camera(image_size, horizontal_fov_deg, intrinsics) -> Camera:
    height, width = parse_image_size(image_size)
    if intrinsics is None:
        return Camera.from_fov(int(width), int(height), horizontal_fov_deg)
    fx, fy, cx, cy = intrinsics
    return Camera(
        fx=float(fx), fy=float(fy), cx=float(cx), cy=float(cy), width=int(width), height=int(height)
    )
