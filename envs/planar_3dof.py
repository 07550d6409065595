"""``smm_gym/Planar3DoF-v0``: a camera translating and turning parallel to a textured plane."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smm_gym.envs.textured_plane_env import TexturedPlaneEnv
from smm_gym.geometry import Pose, make_pose


class Planar3DoFEnv(TexturedPlaneEnv):
    """
    ## Description
    The 2-D positioning task of the SMM paper (Section 6.1, Table 1): a camera keeps its optical
    axis normal to a textured plane at a fixed depth and moves in `x`, `y` and around its optical
    axis until its image matches the desired image. The default scene: the scikit-image
    `camera` photograph on a 3.2 m x 3.2 m plane, a 100 x 100 camera with a 46 deg horizontal
    field of view, desired depth 2 m (the desired view covers 1.70 m x 1.70 m of the plane).
    Every start of the paper's Table 1 keeps at least 58 % of the desired view in sight.

    ## Action Space
    `Box(-limits, limits, (3,), float32)`: the camera twist `(vx, vy, wz)` in the camera frame,
    in m/s and rad/s, applied for `dt` seconds through the SE(3) exponential. Limits:
    `max_linear_velocity` (1 m/s) and `max_angular_velocity` (pi/2 rad/s). Out-of-bound actions
    are clipped per axis and flagged in `info["action_clipped"]`; NaN, infinite or mis-shaped
    actions raise `ValueError`.

    ## Observation Space
    `Dict(image=Box(0, 255, (H, W, C), uint8), desired_image=Box(0, 255, (H, W, C), uint8))`,
    `C = 1` (grey, default) or 3 (`channels=3`). Perturbations change `image` only.
    Pixel model (`pixel_model`, `smm_gym.pixel_models`): `"area"` (default) averages the texture
    over each pixel's footprint, as a sensor pixel integrates light: free of aliasing under
    minification and equal to bilinear interpolation at 1:1 and closer; `"bilinear"` samples the
    texture at the pixel centre (ViSP's `vpImageSimulator`); `"mipmap"` is smm-gym 0.1's softer
    rendering. At the default scene a pixel covers 2.7 texels of the photograph.

    ## Rewards
    `reward="progress"` (default, `smm_gym.envs.rewards`): potential-based progress
    `10 (Phi_prev - Phi)` with `Phi = translation_error / 0.1 m + rotation_error / 10 deg`
    (`reward_translation_scale`, `reward_rotation_scale_deg`), +1 per step within 1 cm and
    1 deg; on success (with `terminate_on_success`) +1 for every step left to the horizon
    (`reward_horizon`, default the time limit, 400) and +10; on failure, instead of the step's
    progress, minus what the episode could still have collected (`10 Phi_prev` + 1 per step left
    + 10). So no policy gains by ending an episode early: losing the target scores below
    standing still. `reward="pose_error"` is smm-gym 0.1's reward,
    `-(translation_error / 0.1 m + rotation_error / 10 deg)` minus `failure_penalty` (100) on
    the failing step, under which failing within ~10 steps beats servoing a whole episode.
    A `Reward` object is accepted too.

    ## Starting State
    `reset(options={"start_pose": wTc, "desired_pose": wTd})` sets both poses exactly (both must
    keep the optical axis along world +z at the desired depth). Without options the desired pose
    is `translation(0, 0, -desired_depth)` and the start offset, in the desired camera frame, is
    drawn from `np_random`: `tx, ty ~ U(+-0.3 m)`, `theta_z ~ U(+-20 deg)`
    (`start_translation_range`, `start_rotation_range_deg`), redrawn until at least
    `min_start_visible_fraction` (0.5) of the desired view is visible.

    ## Episode End
    - Termination on success when `terminate_on_success` (default True): translation error
      <= `success_translation` (1 mm) and rotation error <= `success_rotation_deg` (0.1 deg).
    - Termination on failure, `info["failure"]`: `"target_lost"` (visible fraction of the
      desired view below `min_visible_fraction`, 0.2) or `"out_of_workspace"` (camera
      distance to the plane outside `workspace_depth`, default 0.2 to 3 times the desired
      depth).
    - Truncation after `max_episode_steps` (400 when registered;
      `gym.make(..., max_episode_steps=N)` changes it).

    ## Info
    Every step: `camera_pose`, `desired_camera_pose` (4x4 `wTc`), `pose_error` (6-vector: t in m,
    theta-u in rad of the current camera in the desired frame), `translation_error` (m),
    `rotation_error` (deg), `visible_fraction`, `is_success`, `failure`, `action_clipped`,
    `executed_twist` (the 6-vector twist the camera executed over the step, camera frame, m/s
    and rad/s: here the clipped action's; zeros at reset). At reset also `camera` (intrinsics),
    `desired_depth` (m) and `twist_axes`.

    ## Arguments
    `image_size=(H, W)` (100, 100); `channels` (1); `texture` (a name of
    `smm_gym.textures.TEXTURE_NAMES`, an image path or an array); `plane_size` (m, default 3.2 m
    on the shorter side, texture aspect kept); `horizontal_fov_deg` (46) or
    `intrinsics=(fx, fy, cx, cy)` in pixels; `desired_depth` (2.0 m); `background` (0);
    `pixel_model` (`"area"`, `"bilinear"` or `"mipmap"`);
    `dt` (0.04 s); velocity limits; success tolerances; `terminate_on_success`; `reward`
    (`"progress"` or `"pose_error"`), its scales, `failure_penalty` and `reward_horizon`;
    `min_visible_fraction`; start ranges; `workspace_depth`; `perturbations` (names from
    `"occluded"`, `"lighting"`, `"noisy"`, or Perturbation objects) with strengths
    `occluder_coverage` (0.25 of the desired view), `lighting_gain` (0.2), `lighting_bias`
    (20 grey levels), `lighting_spot_amplitude` (60 grey levels, the brightest spot's peak),
    `noise_std` (4 grey levels); `render_mode` (`"rgb_array"`: current |
    desired | (I - I*)/2 + 128).

    Registered variants: `Planar3DoF-Occluded-v0` (a brick-textured patch covering 25 % of the
    desired view, 2 cm in front of the plane), `Planar3DoF-Lighting-v0` (gain/bias drift and two
    moving light spots), `Planar3DoF-Noisy-v0` (Gaussian noise, std 4 grey levels).

    ## Vector Env
    `gym.make_vec("smm_gym/Planar3DoF-v0", num_envs=N, vectorization_mode="vector_entry_point")`
    (and the variants): N envs stepped as one batch (`smm_gym.envs.plane_vector_env`), equal to
    N `gym.make` envs in a `SyncVectorEnv` for the same seeds; `autoreset_mode` as Gymnasium's.

    ## Version History
    - v0 (unreleased, on 0.3.1): native vector envs. Poses are integrated, and pose errors,
      visible fractions and homographies computed, by batched kernels (the same as before to
      1e-13); the `"area"` model reads texture points at float32 through `cv2.remap` (images
      within 0.003 grey levels of 0.3.1's: about one pixel in 20,000 rounds the other way).
      Episodes may end a step apart where a success or failure threshold is met at rounding.
    - v0 (smm-gym 0.3.1, later): `info["executed_twist"]`; observations, dynamics and
      rewards unchanged.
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

    twist_axes = (0, 1, 5)

    def __init__(
        self,
        *,
        start_translation_range: Sequence[float] = (0.3, 0.3, 0.0),
        start_rotation_range_deg: Sequence[float] = (0.0, 0.0, 20.0),
        **kwargs,
    ) -> None:
        super().__init__(
            start_translation_range=start_translation_range,
            start_rotation_range_deg=start_rotation_range_deg,
            **kwargs,
        )

    def _sample_offset(self) -> Pose:
        t_range = self.start_scale * self.start_translation_range
        r_range = self.start_scale * self.start_rotation_range
        tx, ty, _ = self.np_random.uniform(-t_range, t_range)
        wz = self.np_random.uniform(-r_range[2], r_range[2])
        return make_pose((tx, ty, 0.0), (0.0, 0.0, wz))

    def _check_poses(self, wTc: Pose, wTd: Pose) -> None:
        depth = self.desired_depth_default
        for name, pose in (("desired_pose", wTd), ("start_pose", wTc)):
            if not (
                np.allclose(pose[:3, 2], (0.0, 0.0, 1.0), atol=1e-6)
                and abs(-pose[2, 3] - depth) < 1e-6
            ):
                raise ValueError(
                    f"Planar3DoF {name} must keep the optical axis along world +z at depth "
                    f"{depth} m (camera z = {-depth}); got axis {pose[:3, 2].round(6).tolist()} "
                    f"and camera z = {pose[2, 3]:.6f}. Use FreeCamera6DoF-v0 for 6-DOF poses."
                )
        super()._check_poses(wTc, wTd)
