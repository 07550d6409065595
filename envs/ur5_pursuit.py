"""``smm_gym/UR5Pursuit-v0``: from a view of the whole cluster to a close view of one object."""

from __future__ import annotations

from typing import Any

import numpy as np

from smm_gym.envs.ur5_env import GROUP_CENTRE, GROUP_VIEW_OFFSET, UR5Env, look_down_at
from smm_gym.envs.ur5_model import TABLE_CENTRE
from smm_gym.geometry import Pose


class UR5PursuitEnv(UR5Env):
    """
    ## Description
    The seed paper's close-object pursuit (Section 6.2.2): the camera starts where it sees the
    whole cluster of objects (the `UR5Tabletop-v0` desired view, jittered) and must reach a
    close view of one object (`target`, the bowl by default) 0.2 m above it, a large camera
    motion (about 0.35 m and 20 deg).

    ## Action Space, Observation Space, Rewards, Episode End, Info
    As `UR5Tabletop-v0`; the visible fraction counts the target object's points only.

    ## Starting State
    Without options: the cluster view with an offset from `np_random` (translations
    U(+-0.03 m), rotations U(+-3 deg)); with options, any reachable poses.

    ## Arguments
    As `UR5Tabletop-v0`, plus `target` (an object name: can_a, can_b, bowl, box_a, box_b).

    ## Version History
    - v0 (smm-gym 0.2): the default reward is `"progress"` (potential-based, success and
      failure terms as above) instead of 0.1's pose-error reward (`reward="pose_error"`);
      returns differ from 0.1's, observations and dynamics do not.
    - v0 (smm-gym 0.1): initial release.
    """

    def __init__(self, *, target: str = "bowl", **kwargs: Any) -> None:
        self.target = target
        kwargs.setdefault("start_translation_range", (0.03, 0.03, 0.03))
        kwargs.setdefault("start_rotation_range_deg", (3.0, 3.0, 3.0))
        kwargs.setdefault("min_start_visible_fraction", 0.8)
        super().__init__(**kwargs)
        if target not in self.object_names:
            raise ValueError(f"target must be one of {self.object_names}, got {target!r}")

    @property
    def target_objects(self) -> tuple[str, ...]:
        return (self.target,)

    @property
    def default_desired_pose(self) -> Pose:
        mujoco_position = self.model.geom(self.target).pos
        centre = np.array([mujoco_position[0], mujoco_position[1], TABLE_CENTRE[2] + 0.03])
        return look_down_at(centre, (-0.06, 0.0, 0.2))

    def _sample_start(self, wTd: Pose) -> Pose:
        # offsets are drawn around the cluster view, not around the close desired view
        return super()._sample_start(look_down_at(GROUP_CENTRE, GROUP_VIEW_OFFSET))
