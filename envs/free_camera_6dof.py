"""``smm_gym/FreeCamera6DoF-v0``: a free-flying 6-DOF camera over a textured plane."""

from __future__ import annotations

from smm_gym.envs.textured_plane_env import TexturedPlaneEnv
from smm_gym.geometry import Pose, make_pose_euler


class FreeCamera6DoFEnv(TexturedPlaneEnv):
    """
    ## Description
    The 3-D positioning task of the SMM paper (Section 6.1, Table 2) and of ViSP's photometric
    servoing example: a camera with six degrees of freedom servos towards the desired view of a
    textured plane. Default scene as `Planar3DoF-v0` (scikit-image `camera` photograph on a
    3.2 m x 3.2 m plane, 100 x 100 camera, 46 deg horizontal field of view, desired depth 2 m);
    every start of the paper's Table 2 (0.5 m farther than the desired pose, up to 0.45 m aside
    and 20 deg about the optical axis) keeps at least 74 % of the desired view in sight.

    ## Action Space
    `Box(-limits, limits, (6,), float32)`: the camera twist `(vx, vy, vz, wx, wy, wz)` in the
    camera frame, in m/s and rad/s, applied for `dt` seconds through the SE(3) exponential.
    Limits `max_linear_velocity` (1 m/s) and `max_angular_velocity` (pi/2 rad/s, ViSP's 90
    deg/s). Out-of-bound actions are clipped per axis and flagged in `info["action_clipped"]`;
    NaN, infinite or mis-shaped actions raise `ValueError`.

    ## Observation Space
    `Dict(image=Box(0, 255, (H, W, C), uint8), desired_image=Box(0, 255, (H, W, C), uint8))`,
    `C = 1` (grey, default) or 3 (`channels=3`). Perturbations change `image` only.
    Pixel model as `Planar3DoF-v0` (`pixel_model`, default `"area"`: each pixel averages the
    texture over its own footprint, per pixel on tilted views).

    ## Rewards
    As `Planar3DoF-v0`: `reward="progress"` by default (potential-based progress on the pose
    error, +1 per step within 1 cm and 1 deg, success and failure terms that make ending an
    episode early never pay), `reward="pose_error"` for smm-gym 0.1's reward.

    ## Starting State
    `reset(options={"start_pose": wTc, "desired_pose": wTd})` sets both poses exactly. Without
    options the desired pose is `translation(0, 0, -desired_depth)` and the start offset, in the
    desired camera frame, is drawn from `np_random`: translations `U(+-0.3 m)` on each axis,
    rotations `R = Rx(a) Ry(b) Rz(c)` with `a, b ~ U(+-10 deg)`, `c ~ U(+-20 deg)`
    (`start_translation_range`, `start_rotation_range_deg`), redrawn until at least
    `min_start_visible_fraction` (0.5) of the desired view is visible and the camera is in its
    workspace.

    ## Episode End
    As `Planar3DoF-v0`: success (1 mm and 0.1 deg, if `terminate_on_success`), failure
    (`"target_lost"` below 20 % of the desired view visible, `"out_of_workspace"`), truncation
    at `max_episode_steps` (400 when registered).

    ## Info
    As `Planar3DoF-v0`.

    ## Arguments
    As `Planar3DoF-v0`. The ViSP reference scene is
    `intrinsics=(870, 870, 160, 120), image_size=(240, 320), plane_size=(0.6, 0.43)` (the
    `visp` scenario of `smm_gym.evaluation.scenarios` sets it).

    Registered variants: `FreeCamera6DoF-Occluded-v0`, `FreeCamera6DoF-Lighting-v0`,
    `FreeCamera6DoF-Noisy-v0` (as for `Planar3DoF-v0`).

    ## Vector Env
    As `Planar3DoF-v0`: `vectorization_mode="vector_entry_point"` steps N envs as one batch.

    ## Version History
    - v0 (unreleased, on 0.3.1): native vector envs, batched pose kernels, float32 texture
      points in the `"area"` model (as `Planar3DoF-v0`). On tilted views the per-pixel
      footprints are read by cell of odd widths, the same model.
    - v0 (smm-gym 0.2.1): a fronto-parallel view renders the same whatever the env rendered
      before. The `"area"` model summed four warps at a footprint's first sight and warped one
      prefiltered texture afterwards (up to 1 grey level apart), so a reused env's episode
      depended on the ones before it; images now always take the prefiltered path.
    - v0 (smm-gym 0.2): the default reward is `"progress"` (potential-based, success and
      failure terms as above) instead of 0.1's pose-error reward (`reward="pose_error"`);
      returns differ from 0.1's, observations and dynamics do not.
    - v0 (smm-gym 0.2): images rendered with the `"area"` pixel model by default. smm-gym 0.1
      used trilinear mip-mapping with a 0.5-level bias (now `pixel_model="mipmap"`), whose
      images averaged each pixel over about twice its footprint; results differ from 0.1's.
    - v0 (smm-gym 0.1): initial release.
    """

    def _sample_offset(self) -> Pose:
        t_range = self.start_scale * self.start_translation_range
        r_range = self.start_scale * self.start_rotation_range
        t = self.np_random.uniform(-t_range, t_range)
        angles = self.np_random.uniform(-r_range, r_range)
        return make_pose_euler(t, angles * 180.0 / 3.141592653589793)
