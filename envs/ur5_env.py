"""Shared base of the UR5 tabletop envs: an eye-in-hand camera on a MuJoCo UR5 arm.

The action (a camera twist in the camera frame, as for FreeCamera6DoF, or joint velocities
with ``action_mode="joint_velocity"``) becomes joint velocities through damped least squares
on the camera Jacobian (``mj_jac`` at the camera), ``qdot = J^T (J J^T + lambda^2 I)^-1 v``,
scaled as a whole to the joint speed limit (pi rad/s), and the joints are integrated over
``dt`` (kinematic). Start and desired camera poses are reached by inverse kinematics (damped
Gauss-Newton on the same Jacobian from several seeds); a pose the arm cannot reach raises a
ValueError naming it. The episode fails on a joint limit, a collision of the arm with the table
or its objects, or the target leaving the view.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
from gymnasium import spaces

from smm_gym.camera import Camera
from smm_gym.envs.mujoco_backend import RendererOwner, mujoco
from smm_gym.envs.servo_env import ServoEnv, parse_image_size
from smm_gym.envs.ur5_model import (
    BASE_HEIGHT,
    JOINT_LIMIT,
    JOINT_SPEED_LIMIT,
    OBJECT_SETS,
    TABLE_CENTRE,
    VISION_FROM_MUJOCO,
    SceneObject,
    build_spec,
)
from smm_gym.geometry import Pose, invert_pose, make_pose_euler, se3_log
from smm_gym.rendering import PointsInView

#: Seeds of the inverse kinematics (rad): elbow up, wrist down, towards +x, then a fixed
#: seeded spread around them.
IK_SEEDS = (
    (0.0, -2.0, 1.8, -1.4, -1.5708, 0.0),
    (0.0, -1.2, 1.5, -1.9, -1.5708, 0.0),
    (0.4, -1.6, 2.0, -2.0, -1.5708, 0.0),
    (-0.4, -1.6, 2.0, -2.0, -1.5708, 0.0),
    *(
        tuple(np.add((0.0, -1.6, 1.8, -1.7, -1.5708, 0.0), d))
        for d in np.random.default_rng(5).uniform(-0.8, 0.8, (8, 6))
    ),
)
ARM_GROUP, SCENE_GROUP = 1, 2  # contype / conaffinity bits: the arm collides with the scene


def look_down_at(target: Sequence[float], offset: Sequence[float]) -> Pose:
    """Camera pose at ``target + offset`` looking at ``target``; image x along world -y, so the
    far side of the table is at the top of the image."""
    position = np.asarray(target, dtype=np.float64) + np.asarray(offset, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - position
    z /= np.linalg.norm(z)
    x = np.cross(z, (1.0, 0.0, 0.0))
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pose[:3, 3] = position
    return pose


class UR5Env(RendererOwner, ServoEnv):
    """Base of UR5Tabletop and UR5Pursuit; see their docstrings."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}  # noqa: RUF012

    def __init__(
        self,
        *,
        image_size: tuple[int, int] = (100, 100),
        channels: int = 1,
        fovy_deg: float = 60.0,
        action_mode: str = "camera_twist",
        shadows: bool = False,
        multisampling: bool = False,
        objects: str | tuple[SceneObject, ...] = "default",
        table_texture: str = "grass",
        layout_seed: int = 0,
        layout_jitter: float = 0.02,
        base_height: float = BASE_HEIGHT,
        dls_damping: float = 0.02,
        start_translation_range: Sequence[float] = (0.1, 0.1, 0.1),
        start_rotation_range_deg: Sequence[float] = (5.0, 5.0, 10.0),
        min_start_visible_fraction: float = 0.6,
        **kwargs: Any,
    ) -> None:
        height, width = parse_image_size(image_size)
        if not 1.0 < fovy_deg < 170.0:
            raise ValueError(f"fovy_deg must be in (1, 170) degrees, got {fovy_deg!r}")
        if action_mode not in ("camera_twist", "joint_velocity"):
            raise ValueError(
                f"action_mode must be 'camera_twist' or 'joint_velocity', got {action_mode!r}"
            )
        if not (isinstance(base_height, int | float) and 0.3 <= base_height <= 1.5):
            raise ValueError(
                f"base_height must be in [0.3, 1.5] m (the stand under the arm's base; the "
                f"table top is at {TABLE_CENTRE[2]} m), got {base_height!r}"
            )
        self.base_height = float(base_height)
        if isinstance(objects, str):
            if objects not in OBJECT_SETS:
                raise ValueError(
                    f"objects must be one of {tuple(OBJECT_SETS)} or a tuple of SceneObject, "
                    f"got {objects!r}"
                )
            objects = OBJECT_SETS[objects]

        if not dls_damping > 0:
            raise ValueError(f"dls_damping must be positive, got {dls_damping!r}")
        fy = height / (2.0 * math.tan(math.radians(fovy_deg) / 2.0))
        # MuJoCo's image plane spans the full frame: pixel centres sit at (i + 0.5) of it
        camera = Camera(
            fx=fy, fy=fy, cx=width / 2 - 0.5, cy=height / 2 - 0.5, width=width, height=height
        )
        jitter = np.random.default_rng(layout_seed).uniform(
            -layout_jitter, layout_jitter, (len(objects), 2)
        )
        spec = self._build_spec(
            objects,
            jitter,
            fovy_deg=fovy_deg,
            shadows=shadows,
            multisampling=multisampling,
            base_height=self.base_height,
            table_texture=table_texture,
        )
        for geom in spec.geoms:
            is_arm = geom.name.startswith(("housing", "link", "base_housing"))
            is_scene = geom.name == "table" or geom.name in {o.name for o in objects}
            geom.contype = ARM_GROUP if is_arm else (SCENE_GROUP if is_scene else 0)
            geom.conaffinity = SCENE_GROUP if is_arm else (ARM_GROUP if is_scene else 0)
        # the offscreen buffer of the image's size: llvmpipe clears all of it on every render
        spec.visual.global_.offheight, spec.visual.global_.offwidth = height, width
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.object_names = tuple(o.name for o in objects)
        self.dls_damping = float(dls_damping)
        self.action_mode = action_mode
        self.start_translation_range = np.asarray(start_translation_range, dtype=np.float64)
        self.start_rotation_range_deg = np.asarray(start_rotation_range_deg, dtype=np.float64)
        self.min_start_visible_fraction = float(min_start_visible_fraction)
        self._camera_id = self.model.camera("eye").id
        self._camera_body = int(self.model.cam_bodyid[self._camera_id])
        self._q = np.array(IK_SEEDS[0])
        self._qdot = np.zeros(6)
        self._q_desired = self._q.copy()
        self._target: PointsInView | None = None
        super().__init__(camera=camera, channels=channels, **kwargs)
        if action_mode == "joint_velocity":
            limit = np.full(6, JOINT_SPEED_LIMIT, np.float32)
            self.action_space = spaces.Box(-limit, limit, dtype=np.float32)
            self._low, self._high = -limit.astype(np.float64), limit.astype(np.float64)
            self.action_names = tuple(f"qdot{i + 1}" for i in range(6))

    def _build_spec(self, *args: Any, **kwargs: Any) -> mujoco.MjSpec:
        """The scene (``ur5_model.build_spec``); variants add to it."""
        return build_spec(*args, **kwargs)

    # ------------------------------------------------------------------ kinematics
    def _kinematics(self, q: np.ndarray) -> Pose:
        """Set the joints, update the kinematics; the camera pose wTc (vision convention)."""
        self.data.qpos[:6] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        pose = np.eye(4)
        pose[:3, :3] = self.data.cam_xmat[self._camera_id].reshape(3, 3) @ VISION_FROM_MUJOCO
        pose[:3, 3] = self.data.cam_xpos[self._camera_id]
        return pose

    def camera_jacobian(self) -> np.ndarray:
        """6 x 6 Jacobian of the camera twist (camera frame) in the joint velocities, at the
        configuration of the last ``_kinematics`` call."""
        jacp, jacr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        mujoco.mj_jac(
            self.model,
            self.data,
            jacp,
            jacr,
            self.data.cam_xpos[self._camera_id],
            self._camera_body,
        )
        R = self.data.cam_xmat[self._camera_id].reshape(3, 3) @ VISION_FROM_MUJOCO
        return np.vstack([R.T @ jacp[:, :6], R.T @ jacr[:, :6]])

    def _dls(self, J: np.ndarray, twist: np.ndarray) -> np.ndarray:
        lam2 = self.dls_damping**2
        return J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), twist)

    def solve_ik(self, wTc: Pose, iterations: int = 300) -> tuple[np.ndarray, float]:
        """Joint angles reaching camera pose ``wTc``; also the residual (m + rad)."""
        best_q, best = None, math.inf
        for seed in IK_SEEDS:
            q = np.array(seed)
            for _ in range(iterations):
                error = se3_log(invert_pose(self._kinematics(q)) @ wTc)
                residual = float(np.linalg.norm(error))
                if residual < 1e-9:
                    break
                step = self._dls(self.camera_jacobian(), error)
                q = q + step * min(1.0, 0.5 / max(np.abs(step).max(), 1e-12))
            q = (q + math.pi) % (2 * math.pi) - math.pi  # equivalent angles in [-pi, pi)
            residual = float(np.linalg.norm(se3_log(invert_pose(self._kinematics(q)) @ wTc)))
            if residual < best and self._collision(q) is None:
                best_q, best = q, residual
            if best < 1e-6:
                break
        return (best_q if best_q is not None else np.array(IK_SEEDS[0])), best

    def _collision(self, q: np.ndarray) -> str | None:
        self._kinematics(q)
        mujoco.mj_collision(self.model, self.data)
        return "collision" if self.data.ncon > 0 else None

    # ------------------------------------------------------------------ ServoEnv hooks
    extra_reset_options = ("start_joints",)

    def _reach(self, wTc: Pose, name: str) -> np.ndarray:
        q, residual = self.solve_ik(wTc)
        if residual > 1e-6:
            raise ValueError(
                f"the arm cannot reach the {name} camera pose "
                f"{np.round(wTc[:3, 3], 4).tolist()} (m, world) with "
                f"orientation {np.round(wTc[:3, :3], 3).tolist()}: IK residual "
                f"{residual:.2e} from every seed"
            )
        return q

    def _set_desired(self, wTd: Pose) -> None:
        self._q_desired = self._reach(wTd, "desired")
        image, depth, mask = self._render_at(self._q_desired, with_target=True)
        if mask.sum() < 10:
            raise ValueError("the desired view does not show the target objects")
        v, u = np.nonzero(mask)
        keep = np.linspace(0, len(u) - 1, min(len(u), 300)).astype(int)
        z = depth[v[keep], u[keep]]
        c = self.camera
        points_c = np.column_stack([(u[keep] - c.cx) / c.fx * z, (v[keep] - c.cy) / c.fy * z, z])
        self._target = PointsInView(points_c @ wTd[:3, :3].T + wTd[:3, 3], c)
        self._target_depth = float(np.median(depth[mask]))
        far = self.model.vis.map.zfar * self.model.stat.extent
        self._desired_depth_map = np.where(depth < 0.999 * far, depth, 0.0).astype(np.float32)
        self._desired_render = image

    def desired_depth(self, wTd: Pose) -> float:
        """Median depth (m) of the target objects in the desired view."""
        return self._target_depth

    def desired_depth_map(self, wTd: Pose) -> np.ndarray:
        """The desired view's rendered depth (m, 0 where no surface is within the far plane)."""
        return self._desired_depth_map.copy()

    def _start_from_joints(self, joints: Any) -> Pose:
        """Validate a start joint configuration (rad) and return its camera pose."""
        q = np.asarray(joints, dtype=np.float64)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"start_joints must be 6 finite joint angles (rad), got {joints!r}")
        if np.any(np.abs(q) >= JOINT_LIMIT):
            raise ValueError(
                f"start_joints {q.round(4).tolist()} exceed the joint range +-{JOINT_LIMIT:.4f} rad"
            )
        if self._collision(q) is not None:
            raise ValueError(
                f"start_joints {q.round(4).tolist()} put the arm in collision with "
                "the table or an object"
            )
        self._start_joints = q
        return self._kinematics(q)

    def _check_poses(self, wTc: Pose, wTd: Pose) -> None:
        q = getattr(self, "_start_joints", None)
        self._start_joints = None
        self._q = q if q is not None else self._reach(wTc, "start")
        self._qdot = np.zeros(6)
        reason = self._workspace_failure(wTc)
        if reason is not None:
            raise ValueError(f"the start configuration is invalid: {reason}")

    def _sample_start(self, wTd: Pose) -> Pose:
        for _ in range(200):
            t_range = self.start_scale * self.start_translation_range
            r_range = self.start_scale * self.start_rotation_range_deg
            t = self.np_random.uniform(-t_range, t_range)
            angles = self.np_random.uniform(-r_range, r_range)
            wTc = wTd @ make_pose_euler(t, angles)
            if self._target(wTc) < self.min_start_visible_fraction:
                continue
            q, residual = self.solve_ik(wTc)
            if residual < 1e-6 and self._collision(q) is None:
                return wTc
        raise RuntimeError(
            "could not sample a reachable start pose that keeps the target "
            "in view; reduce the start ranges"
        )

    def _advance(self, action: np.ndarray) -> np.ndarray:
        """Joint velocities from the twist (damped least squares), scaled to the joint speed
        limit; returns the twist the camera executed, from its motion over the step."""
        before = self._pose
        if self.action_mode == "joint_velocity":
            qdot = action
        else:
            self._kinematics(self._q)
            qdot = self._dls(self.camera_jacobian(), action)
        peak = float(np.abs(qdot).max())
        if peak > JOINT_SPEED_LIMIT:
            qdot = qdot * (JOINT_SPEED_LIMIT / peak)
        self._qdot = qdot
        self._q = self._q + qdot * self.dt
        self._pose = self._kinematics(self._q)
        return se3_log(invert_pose(before) @ self._pose) / self.dt

    def _workspace_failure(self, wTc: Pose) -> str | None:
        if np.any(np.abs(self._q) >= JOINT_LIMIT):
            return "joint_limit"
        return self._collision(self._q)

    def _visible_fraction(self, wTc: Pose) -> float:
        return self._target(wTc)

    def _landmarks(self, wTd: Pose) -> np.ndarray:
        """The four top corners of each target object's bounding box (world, m)."""
        points = []
        for name in self.target_objects:
            geom = self.data.geom(name)
            aabb = self.model.geom_aabb[self.model.geom(name).id]  # centre (3), half-size (3)
            rotation = geom.xmat.reshape(3, 3)
            for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
                local = aabb[:3] + aabb[3:] * (sx, sy, 1.0)
                points.append(geom.xpos + rotation @ local)
        return np.array(points)

    def _render_view(self, wTc: Pose) -> np.ndarray:
        """The clean view (no occluder) at any camera pose the arm can reach: it depends on
        the pose alone, never on the episode's state (``pca`` learns its basis from it)."""
        q, residual = self.solve_ik(wTc)
        if residual > 1e-6:
            raise ValueError(f"the arm cannot reach camera pose {np.round(wTc[:3, 3], 4).tolist()}")
        image = self._render_at(q, clean=True)[0]
        self._kinematics(self._q)
        return image

    def _render_desired(self, wTd: Pose) -> np.ndarray:
        return self._desired_render

    def _render_current(self) -> np.ndarray:
        return self._render_at(self._q)[0]

    def _info(self, action_clipped: bool) -> dict[str, Any]:
        info = super()._info(action_clipped)
        info["joint_positions"] = self._q.copy()
        info["joint_velocities"] = self._qdot.copy()
        return info

    # ------------------------------------------------------------------ rendering
    @property
    def target_objects(self) -> tuple[str, ...]:
        """Names of the objects the desired view is about."""
        return self.object_names

    def _scene_hook(self, clean: bool) -> None:
        """Adjust the scene before a render of the current view, or of the clean scene (the
        desired view, ``render_view``): the occluded variant moves its cube here."""

    def _update_scene(self, renderer: mujoco.Renderer, wTc: Pose) -> None:
        """The renderer's scene at camera pose ``wTc``, without the geoms whose bounding
        sphere lies wholly outside the view (the same pixels: MuJoCo does not cull, and the
        arm behind the eye-in-hand camera holds most of the scene's triangles, about a third
        of a 100x100 render's time under software EGL)."""
        centres = (self.data.geom_xpos - wTc[:3, 3]) @ wTc[:3, :3]
        outside = self.camera.spheres_outside_view(centres, self.model.geom_rbound)
        outside &= self.model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE  # planes are unbounded
        groups = self.model.geom_group.copy()
        self.model.geom_group[outside] = CULLED_GEOM_GROUP
        try:
            renderer.update_scene(self.data, camera=self._camera_id)
        finally:
            self.model.geom_group[:] = groups

    def _render_at(self, q: np.ndarray, with_target: bool = False, clean: bool = False):
        """Image at joint angles ``q`` (grey or RGB) of the clean scene if ``clean`` or
        ``with_target``, else as the episode shows it; with ``with_target`` also the metric
        depth and the mask of the target objects' pixels."""
        wTc = self._kinematics(q)
        self._scene_hook(clean=clean or with_target)
        mujoco.mj_kinematics(self.model, self.data)
        renderer = self._renderer_for()
        self._update_scene(renderer, wTc)
        rgb = renderer.render()
        image = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if self.channels == 1 else rgb.copy()
        if not with_target:
            return image, None, None
        renderer.enable_depth_rendering()
        self._update_scene(renderer, wTc)
        depth = renderer.render().copy()
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        self._update_scene(renderer, wTc)
        segmentation = renderer.render()
        renderer.disable_segmentation_rendering()
        ids = {self.model.geom(name).id for name in self.target_objects}
        mask = np.isin(segmentation[..., 0], list(ids)) & (
            segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
        )
        return image, depth, mask


#: The geom group a render leaves out (MuJoCo's default scene option shows groups 0-2).
CULLED_GEOM_GROUP = 5
#: The group of objects' centre on the table, for the default views.
GROUP_CENTRE = (TABLE_CENTRE[0] + 0.03, TABLE_CENTRE[1], TABLE_CENTRE[2] + 0.03)
#: The group view's camera from the group's centre (m, world): behind it and above.
GROUP_VIEW_OFFSET = (-0.25, 0.0, 0.45)
