"""The plug-in's env id, registered through smm-gym's ``smm_gym.envs`` entry point when
``smm_gym`` is imported."""

import gymnasium as gym


def register_envs() -> None:
    """The suite's planar env over scikit-image's coffee photograph."""
    gym.register(
        id="smm_gym_example/Planar3DoF-Coffee-v0",
        entry_point="smm_gym.envs.planar_3dof:Planar3DoFEnv",
        max_episode_steps=400,
        kwargs={"texture": "coffee"},
    )
