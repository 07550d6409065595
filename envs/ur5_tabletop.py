"""``smm_gym/UR5Tabletop-v0`` and ``-Occluded-v0``: a UR5 servoing its camera to a group view."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from smm_gym.envs.ur5_env import GROUP_CENTRE, GROUP_VIEW_OFFSET, UR5Env, look_down_at
from smm_gym.geometry import Pose, make_pose_euler


class UR5TabletopEnv(UR5Env):
    """
    ## Description
    The seed paper's UR5 experiment (Section 6.2, Table 3), in MuJoCo: a UR5 on a stand before
    a textured table with two cans, a bowl and two boxes (textures from the suite's set,
    layout jittered by `layout_seed`); the eye-in-hand camera at the flange servos to a fixed
    view of the whole group, 0.25 m behind and 0.45 m above it. With `occluded=True`
    (`UR5Tabletop-Occluded-v0`) a textured cube slides into the view between steps 10 and 60
    of the episode from a side drawn from the perturbation generator; it is absent from the
    desired image.

    ## Action Space
    `camera_twist` (default): `Box(-limits, limits, (6,), float32)`, the camera twist in the
    camera frame (m/s, rad/s; limits 1 m/s and pi/2 rad/s), mapped to joint velocities by
    damped least squares on the camera Jacobian and scaled to the joint speed limit (pi
    rad/s). `joint_velocity`: `Box(-pi, pi, (6,), float32)` joint velocities (rad/s).

    ## Observation Space
    `Dict(image, desired_image)`, uint8 (H, W, C), 100 x 100 grey by default.

    ## Rewards
    As the textured-plane envs: `reward="progress"` by default (potential-based progress on the
    pose error, +1 per step within 1 cm and 1 deg, success and failure terms that make ending
    an episode early, by a collision included, never pay); `reward="pose_error"` for
    smm-gym 0.1's `-(translation_error / 0.1 m + rotation_error / 10 deg)`, minus 100 on failure.

    ## Starting State
    `reset(options={"start_pose": wTc, "desired_pose": wTd})` reaches both camera poses by
    inverse kinematics (ValueError naming the pose if the arm cannot). Without options the
    start offset in the desired camera frame is drawn from `np_random`: translations
    U(+-0.1 m), rotations Rx Ry Rz with U(+-5, +-5, +-10 deg), redrawn until reachable,
    collision-free and keeping 60 % of the target in view.

    ## Episode End
    Success (1 mm, 0.1 deg) if `terminate_on_success`; failure `joint_limit` (|q| >= 2 pi),
    `collision` (the arm touches the table or an object), `target_lost` (under 20 % of the
    desired view's target points in view); truncation at 400 steps when registered.

    ## Info
    As the textured-plane envs, plus `joint_positions` and `joint_velocities` (rad, rad/s);
    `executed_twist` is the camera's realised motion over the step, which the damped least
    squares and the joint speed limit make differ from the action (what the arm's odometry
    reports).

    ## Arguments
    `image_size=(H, W)`, `channels`, `fovy_deg` (60), `action_mode`, `shadows` and
    `multisampling` (off, for speed), `layout_seed`, `layout_jitter` (0.02 m),
    `dls_damping` (0.02), start ranges, `occluded`, the layout (`base_height`, 0.8 m;
    `desired_offset`, the desired camera from the group's centre, (-0.25, 0, 0.45) m;
    `desired_roll_deg`, 0), the content (`objects`, `"default"` or `"other"` or a tuple of
    `SceneObject`; `table_texture`, `"grass"`), and the ServoEnv arguments (dt, limits,
    tolerances, reward scales, `render_mode`).

    ## Version History
    - v0 (smm-gym 0.3.1, later): `info["executed_twist"]`; observations, dynamics and
      rewards unchanged.
    - v0 (smm-gym 0.2, later): layout and content arguments (`base_height`,
      `desired_offset`, `desired_roll_deg`, `objects`, `table_texture`) for the paper's Table 3
      and robustness experiments; their defaults leave observations and dynamics unchanged.
    - v0 (smm-gym 0.2): the default reward is `"progress"` (potential-based, success and
      failure terms as above) instead of 0.1's pose-error reward (`reward="pose_error"`);
      returns differ from 0.1's, observations and dynamics do not.
    - v0 (smm-gym 0.1): initial release.
    """

    def __init__(
        self,
        *,
        occluded: bool = False,
        desired_offset: Sequence[float] = GROUP_VIEW_OFFSET,
        desired_roll_deg: float = 0.0,
        **kwargs: Any,
    ) -> None:
        self.occluded = bool(occluded)
        offset = np.asarray(desired_offset, dtype=np.float64)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)) or offset[2] <= 0.1:
            raise ValueError(
                "desired_offset must be 3 finite coordinates (m, world) of the desired camera "
                f"from the group's centre, more than 0.1 m above it, got {desired_offset!r}"
            )
        if not (isinstance(desired_roll_deg, int | float) and math.isfinite(desired_roll_deg)):
            raise ValueError(
                f"desired_roll_deg must be a finite angle (deg), got {desired_roll_deg!r}"
            )
        self.desired_offset, self.desired_roll_deg = offset, float(desired_roll_deg)
        super().__init__(**kwargs)

    def _build_spec(self, *args, **kwargs):
        return super()._build_spec(*args, occluder=self.occluded, **kwargs)

    @property
    def default_desired_pose(self) -> Pose:
        roll = make_pose_euler((0.0, 0.0, 0.0), (0.0, 0.0, self.desired_roll_deg))
        return look_down_at(GROUP_CENTRE, self.desired_offset) @ roll

    def _scene_hook(self, clean: bool) -> None:
        if not self.occluded:
            return
        mocap = self.model.body("occluder").mocapid[0]
        if clean or not hasattr(self, "_cube_path"):
            self.data.mocap_pos[mocap] = (0.0, 0.0, -5.0)
            return
        start, end = self._cube_path
        s = float(np.clip((self._steps - 10) / 50.0, 0.0, 1.0))
        self.data.mocap_pos[mocap] = start + s * (end - start)

    def _reset_scene_perturbations(self, rng: np.random.Generator) -> None:
        if self.occluded:
            side = rng.choice((-1.0, 1.0))
            centre = np.add(GROUP_CENTRE, (0.0, 0.0, 0.17))
            along = rng.uniform(-0.05, 0.05)
            self._cube_path = (
                np.add(centre, (along, side * 0.35, 0.0)),
                np.add(centre, (along, side * 0.06, 0.0)),
            )
