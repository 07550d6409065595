"""``smm_gym/FreeCamera6DoF-Scene-v0`` and ``-Occluded``: a free 6-DOF camera in a 3-D scene."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from gymnasium import spaces

from smm_gym.camera import Camera
from smm_gym.envs.mujoco_backend import RendererOwner, mujoco
from smm_gym.envs.rgbd_renderer import RgbdRenderer
from smm_gym.envs.scene_builder import (
    LENS_GROUP,
    SCENE_GROUP,
    Scene,
    build_scene,
    textured_material,
)
from smm_gym.envs.servo_env import ServoEnv, half_widths, parse_image_size
from smm_gym.geometry import Pose, make_pose_euler
from smm_gym.rendering import PointsInView

#: Observation kinds: the images, or the images and the current depth map.
OBSERVATIONS = ("image", "rgbd")
#: Share of the desired view that must show geometry (not the far plane).
MIN_SCENE_FRACTION = 0.5
#: Target points (back-projected desired-view pixels) of the visible fraction.
TARGET_POINTS = 400
#: The occluder, a cube (half-size m): it slides in between these steps.
OCCLUDER_STEPS = (10, 60)
OCCLUDER_HALF_SIZE = 0.08


class FreeCamera6DoFSceneEnv(RendererOwner, ServoEnv):
    """
    ## Description
    A free-flying camera with six degrees of freedom servos to the desired view of a 3-D scene
    rendered by MuJoCo: a textured relief (height field) or a tabletop clutter of boxes,
    cylinders, spheres and a mesh (`smm_gym.envs.scene_builder`, built from a seed), or a
    user's MJCF file. Depth varies across the view (at least 30 % of the mean depth on the
    default scenes), objects hide and reveal each other as the camera moves, and a single
    depth `Z*` is no longer exact. With `occluded=True` (`FreeCamera6DoF-Scene-Occluded-v0`) a
    textured box slides into the view between steps 10 and 60, between the camera and the
    scene, from a side drawn from the perturbation generator; it is absent from the desired
    image.

    ## Action Space
    As `FreeCamera6DoF-v0`: `Box(-limits, limits, (6,), float32)`, the camera twist
    `(vx, vy, vz, wx, wy, wz)` in the camera frame (m/s, rad/s; limits 1 m/s and pi/2 rad/s),
    applied for `dt` seconds through the SE(3) exponential.

    ## Observation Space
    `Dict(image, desired_image)`, uint8 (H, W, C), 100 x 100 grey by default. With
    `observation="rgbd"` also `depth`: `Box(0, inf, (H, W, 1), float32)`, the current view's
    depth along the optical axis (m), 0 where no surface lies within the far plane.

    ## Rewards
    As `FreeCamera6DoF-v0` (`reward="progress"` by default).

    ## Starting State
    `reset(options={"start_pose": wTc, "desired_pose": wTd})` sets both poses exactly; a
    desired pose inside an object or whose view shows under half geometry raises a ValueError.
    Without options the desired pose is the scene's and the start offset, in the desired camera
    frame, is drawn from `np_random`: translations `U(+-0.15 m)`, rotations `Rx Ry Rz` with
    `U(+-5, +-5, +-15 deg)` (`start_translation_range`, `start_rotation_range_deg`), redrawn
    until `min_start_visible_fraction` (0.5) of the desired view's surface points are in sight
    and the camera touches nothing.

    ## Episode End
    Success (1 mm, 0.1 deg) if `terminate_on_success`; failure `collision` (the camera's lens
    sphere, `lens_radius` 3 cm, touches the scene), `out_of_workspace` (farther than
    `workspace_radius`, 3 m, from the desired view's centre), `target_lost` (under 20 % of the
    desired view's surface points in the image, occlusions ignored); truncation at 400 steps
    when registered.

    ## Info
    As `FreeCamera6DoF-v0`. At reset also `desired_depth_map` (H, W) float32, the desired
    view's depth (m, 0 for no surface), and `desired_depth` its median (m); `landmarks`, a
    5 x 5 grid of the desired view's surface points (world, m).

    ## Arguments
    `scene` (`"clutter-0"`; `relief-SEED`, `clutter-SEED`, seeds from 1 000 000 test scenes,
    or an MJCF file with a camera named `desired`), `image_size` (100, 100), `channels`,
    `fovy_deg` (60), `observation`, start ranges, `min_start_visible_fraction`, `lens_radius`,
    `workspace_radius`, `occluded`, and the ServoEnv arguments (dt, limits, tolerances, reward
    scales, `render_mode`).

    ## Version History
    - v0 (unreleased, on 0.3.1): initial release.
    """

    renderer_class = RgbdRenderer

    def __init__(
        self,
        *,
        scene: str | Path = "clutter-0",
        image_size: tuple[int, int] = (100, 100),
        channels: int = 1,
        fovy_deg: float = 60.0,
        observation: str = "image",
        start_translation_range: Sequence[float] = (0.15, 0.15, 0.15),
        start_rotation_range_deg: Sequence[float] = (5.0, 5.0, 15.0),
        min_start_visible_fraction: float = 0.5,
        lens_radius: float = 0.03,
        workspace_radius: float = 3.0,
        occluded: bool = False,
        **kwargs: Any,
    ) -> None:
        height, width = parse_image_size(image_size)
        if not (isinstance(fovy_deg, int | float) and 1.0 < fovy_deg < 170.0):
            raise ValueError(f"fovy_deg must be in (1, 170) degrees, got {fovy_deg!r}")
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        for name, value in (("lens_radius", lens_radius), ("workspace_radius", workspace_radius)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive distance (m), got {value!r}")
        if not 0.0 <= min_start_visible_fraction <= 1.0:
            raise ValueError(
                f"min_start_visible_fraction must be in [0, 1], got {min_start_visible_fraction!r}"
            )
        built = build_scene(scene)
        self.scene_name = built.name
        self.occluded = bool(occluded)
        self.observation = observation
        self.lens_radius, self.workspace_radius = float(lens_radius), float(workspace_radius)
        self.start_translation_range = half_widths(
            start_translation_range, "start_translation_range"
        )
        self.start_rotation_range_deg = half_widths(
            start_rotation_range_deg, "start_rotation_range_deg"
        )
        self.min_start_visible_fraction = float(min_start_visible_fraction)
        self._scene_desired_pose = built.desired_pose
        self.model = self._compile(built, fovy_deg, (height, width))
        self.data = mujoco.MjData(self.model)
        self._eye = self.model.jnt_qposadr[self.model.joint("eye").id]
        self._camera_id = self.model.camera("eye").id
        self._occluder = self.model.body("occluder").mocapid[0] if self.occluded else None
        self._target: PointsInView | None = None
        self._desired_key: bytes | None = None
        f = height / (2.0 * math.tan(math.radians(fovy_deg) / 2.0))
        # MuJoCo's image plane spans the full frame: pixel centres sit at (i + 0.5) of it
        camera = Camera(
            fx=f, fy=f, cx=width / 2 - 0.5, cy=height / 2 - 0.5, width=width, height=height
        )
        super().__init__(camera=camera, channels=channels, **kwargs)
        if observation == "rgbd":
            depth = spaces.Box(0.0, np.inf, (height, width, 1), np.float32)
            self.observation_space = spaces.Dict({**self.observation_space.spaces, "depth": depth})

    def _compile(self, scene: Scene, fovy_deg: float, size: tuple[int, int]) -> mujoco.MjModel:
        """The scene plus the camera's body (a free body with the camera and its lens sphere)
        and, when occluded, the occluder's; the offscreen buffer of the image's ``size``
        (llvmpipe clears all of it on every render)."""
        spec = scene.spec
        spec.visual.global_.offheight, spec.visual.global_.offwidth = size
        # a free body (not mocap: MuJoCo skips contacts between static bodies and the world)
        eye = spec.worldbody.add_body(name="eye")
        eye.add_freejoint(name="eye")
        eye.add_camera(name="eye", quat=[0.0, 1.0, 0.0, 0.0], fovy=float(fovy_deg))
        eye.add_geom(
            name="lens",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[self.lens_radius, 0.0, 0.0],
            contype=LENS_GROUP,
            conaffinity=SCENE_GROUP,
            group=3,  # not drawn
        )
        if self.occluded:
            box = spec.worldbody.add_body(name="occluder", mocap=True, pos=[0.0, 0.0, -50.0])
            box.add_geom(
                name="occluder",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[OCCLUDER_HALF_SIZE] * 3,
                material=textured_material(spec, "occluder", "gravel"),
                contype=0,
                conaffinity=0,
            )
        return spec.compile()

    # ------------------------------------------------------------------ placing and drawing
    def _place(self, wTc: Pose) -> None:
        self.data.qpos[self._eye : self._eye + 3] = wTc[:3, 3]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(wTc[:3, :3]).ravel())
        self.data.qpos[self._eye + 3 : self._eye + 7] = quat
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def _draw(self, wTc: Pose, clean: bool, depth: bool = True):
        """``(image (H, W) or (H, W, 3) uint8, depth (H, W) m or None if not ``depth``)`` at
        ``wTc``; without the occluder if ``clean``."""
        if self._occluder is not None:
            self.data.mocap_pos[self._occluder] = (
                (0.0, 0.0, -50.0) if clean else self._occluder_position()
            )
        self._place(wTc)
        renderer = self._renderer_for()
        renderer.update_scene(self.data, camera=self._camera_id)
        rgb, depth_map = renderer.render_rgbd(depth)
        image = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if self.channels == 1 else rgb
        return image, depth_map

    def render_depth(self, wTc: Pose) -> np.ndarray:
        """The clean scene's depth map (H, W) float32 (m, 0 for no surface) at any pose."""
        return self._draw(np.asarray(wTc, np.float64), clean=True)[1]

    def _occluder_position(self) -> np.ndarray:
        if not hasattr(self, "_occluder_path"):
            return np.array((0.0, 0.0, -50.0))
        start, end = self._occluder_path
        first, last = OCCLUDER_STEPS
        s = float(np.clip((self._steps - first) / (last - first), 0.0, 1.0))
        return start + s * (end - start)

    def _reset_scene_perturbations(self, rng: np.random.Generator) -> None:
        if not self.occluded:
            return
        # at the depth where its face spans half the desired image's width (a quarter of the
        # view once in), nearer than 60 % of the desired depth
        width_over_f = self.camera.width / self.camera.fx
        depth = min(4.0 * OCCLUDER_HALF_SIZE / width_over_f, 0.6 * self._target_depth)
        half_view = depth * width_over_f / 2
        side = rng.choice((-1.0, 1.0))
        along = rng.uniform(-0.3, 0.3) * half_view
        wTd = self._desired_pose
        # in the desired camera frame: from beyond the image's side to its side's half
        start = (side * (half_view + 3.0 * OCCLUDER_HALF_SIZE), along, depth)
        end = (side * (half_view - OCCLUDER_HALF_SIZE), along, depth)
        self._occluder_path = tuple(wTd[:3, :3] @ np.asarray(p) + wTd[:3, 3] for p in (start, end))

    # ------------------------------------------------------------------ ServoEnv hooks
    @property
    def default_desired_pose(self) -> Pose:
        return self._scene_desired_pose.copy()

    def desired_depth(self, wTd: Pose) -> float:
        """Median depth (m) of the desired view's surface."""
        return self._target_depth

    def desired_depth_map(self, wTd: Pose) -> np.ndarray:
        """The desired view's rendered depth (m, 0 where no surface is within the far plane)."""
        return self._desired_depth_map.copy()

    def _set_desired(self, wTd: Pose) -> None:
        key = wTd.tobytes()
        if key == self._desired_key:
            return
        if self._collides(wTd):
            raise ValueError(
                f"the desired camera pose {np.round(wTd[:3, 3], 4).tolist()} (m, world) is "
                f"inside or within {self.lens_radius} m of an object of scene "
                f"{self.scene_name!r}"
            )
        image, depth = self._draw(wTd, clean=True)
        surface = depth > 0
        if surface.mean() < MIN_SCENE_FRACTION:
            raise ValueError(
                f"the desired view of scene {self.scene_name!r} from "
                f"{np.round(wTd[:3, 3], 4).tolist()} shows geometry on {surface.mean():.0%} of "
                f"its pixels, under the {MIN_SCENE_FRACTION:.0%} needed"
            )
        v, u = np.nonzero(surface)
        keep = np.linspace(0, len(u) - 1, min(len(u), TARGET_POINTS)).astype(int)
        self._target = PointsInView(self._back_project(u[keep], v[keep], depth, wTd), self.camera)
        self._target_depth = float(np.median(depth[surface]))
        self._view_centre = wTd[:3, 3] + self._target_depth * wTd[:3, 2]
        self._desired_render, self._desired_depth_map = image, depth
        self._desired_key = key

    def _back_project(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray, wTc: Pose):
        """World points (N, 3) of pixels ``(u, v)`` of a view at ``wTc`` with depth map
        ``depth``."""
        c = self.camera
        z = depth[v, u].astype(np.float64)
        points = np.column_stack([(u - c.cx) / c.fx * z, (v - c.cy) / c.fy * z, z])
        return points @ wTc[:3, :3].T + wTc[:3, 3]

    def hidden_fraction(self, wTc: Pose) -> float:
        """Share of the desired view's surface pixels that a camera at ``wTc`` has in its image
        but behind nearer geometry (parallax occlusion; the clean scene, depth tolerance 1 %)."""
        depth = self._desired_depth_map
        v, u = np.nonzero(depth > 0)
        points = self._back_project(u, v, depth, self._desired_pose) - wTc[:3, 3]
        camera_frame = points @ wTc[:3, :3]
        z = camera_frame[:, 2]
        ahead = z > 1e-6
        pixels = self.camera.project(camera_frame[ahead])
        columns, rows = np.rint(pixels[:, 0]).astype(int), np.rint(pixels[:, 1]).astype(int)
        inside = (columns >= 0) & (columns < self.camera.width)
        inside &= (rows >= 0) & (rows < self.camera.height)
        seen = self.render_depth(wTc)[rows[inside], columns[inside]]
        hidden = (seen > 0) & (seen < z[ahead][inside] * 0.99)
        return float(hidden.sum() / len(u))

    def _landmarks(self, wTd: Pose) -> np.ndarray:
        """A 5 x 5 grid of the desired view's surface points (world, m), skipping pixels that
        see no surface."""
        c = self.camera
        grid = np.linspace(0.15, 0.85, 5)
        u = np.round(grid * (c.width - 1)).astype(int)
        v = np.round(grid * (c.height - 1)).astype(int)
        uu, vv = (a.ravel() for a in np.meshgrid(u, v))
        seen = self._desired_depth_map[vv, uu] > 0
        return self._back_project(uu[seen], vv[seen], self._desired_depth_map, wTd)

    def _collides(self, wTc: Pose) -> bool:
        self._place(wTc)
        mujoco.mj_collision(self.model, self.data)
        return self.data.ncon > 0

    def _workspace_failure(self, wTc: Pose) -> str | None:
        if np.linalg.norm(wTc[:3, 3] - self._view_centre) > self.workspace_radius:
            return "out_of_workspace"
        return "collision" if self._collides(wTc) else None

    def _check_poses(self, wTc: Pose, wTd: Pose) -> None:
        reason = self._workspace_failure(wTc)
        if reason is not None:
            raise ValueError(
                f"the start camera pose {np.round(wTc[:3, 3], 4).tolist()} (m, world) is "
                f"invalid: {reason}"
            )

    def _sample_start(self, wTd: Pose) -> Pose:
        for _ in range(500):
            t_range = self.start_scale * self.start_translation_range
            r_range = self.start_scale * self.start_rotation_range_deg
            wTc = wTd @ make_pose_euler(
                self.np_random.uniform(-t_range, t_range), self.np_random.uniform(-r_range, r_range)
            )
            if (
                self._target(wTc) >= self.min_start_visible_fraction
                and self._workspace_failure(wTc) is None
            ):
                return wTc
        raise RuntimeError(
            f"could not sample a start pose in scene {self.scene_name!r} that keeps "
            f"{self.min_start_visible_fraction:.0%} of the desired view in sight and touches "
            "nothing; reduce the start ranges"
        )

    def _visible_fraction(self, wTc: Pose) -> float:
        return self._target(wTc)

    def _render_view(self, wTc: Pose) -> np.ndarray:
        return self._draw(wTc, clean=True, depth=False)[0]

    def _render_desired(self, wTd: Pose) -> np.ndarray:
        return self._desired_render

    def _observe(self) -> dict[str, np.ndarray]:
        rgbd = self.observation == "rgbd"
        image, depth = self._draw(self._pose, clean=False, depth=rgbd)
        observation = self._observe_image(image)
        if rgbd:
            observation["depth"] = depth[..., None]
        return observation
