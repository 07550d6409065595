"""Registration of every smm-gym environment id, in one place."""

from __future__ import annotations

import importlib.metadata
import sys

import gymnasium as gym

NAMESPACE = "smm_gym"
MAX_EPISODE_STEPS = 400

#: family name -> (entry point, vector entry point, one-line description)
_FAMILIES = {
    "Planar3DoF": (
        "smm_gym.envs.planar_3dof:Planar3DoFEnv",
        "smm_gym.envs.plane_vector_env:Planar3DoFVectorEnv",
        "camera parallel to a textured plane at fixed depth (vx, vy, wz)",
    ),
    "FreeCamera6DoF": (
        "smm_gym.envs.free_camera_6dof:FreeCamera6DoFEnv",
        "smm_gym.envs.plane_vector_env:FreeCamera6DoFVectorEnv",
        "free 6-DOF camera over a textured plane",
    ),
}
#: variant suffix -> (perturbations, description)
_VARIANTS = {
    "": ((), ""),
    "-Occluded": (("occluded",), "; a patch in the scene occludes 25% of the desired view"),
    "-Lighting": (("lighting",), "; gain/bias drift and moving light spots"),
    "-Noisy": (("noisy",), "; Gaussian sensor noise (std 4 grey levels)"),
}

DESCRIPTIONS: dict[str, str] = {}
for _family, (_entry_point, _vector_entry_point, _text) in _FAMILIES.items():
    for _suffix, (_perturbations, _extra) in _VARIANTS.items():
        _id = f"{NAMESPACE}/{_family}{_suffix}-v0"
        DESCRIPTIONS[_id] = _text + _extra
        if _id not in gym.registry:
            gym.register(
                id=_id,
                entry_point=_entry_point,
                vector_entry_point=_vector_entry_point,
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs={"perturbations": _perturbations},
            )

#: The MuJoCo envs (the UR5 arm, the free camera in 3-D scenes): id -> (entry point, kwargs,
#: description).
_MUJOCO_ENVS = {
    "UR5Tabletop-v0": (
        "smm_gym.envs.ur5_tabletop:UR5TabletopEnv",
        {},
        "UR5 eye-in-hand camera to a view of a group of objects (MuJoCo)",
    ),
    "UR5Tabletop-Occluded-v0": (
        "smm_gym.envs.ur5_tabletop:UR5TabletopEnv",
        {"occluded": True},
        "UR5Tabletop; a cube slides into the view during the episode",
    ),
    "UR5Pursuit-v0": (
        "smm_gym.envs.ur5_pursuit:UR5PursuitEnv",
        {},
        "UR5 from a view of the cluster to a close view of one object",
    ),
    "FreeCamera6DoF-Scene-v0": (
        "smm_gym.envs.free_camera_scene:FreeCamera6DoFSceneEnv",
        {},
        "free 6-DOF camera in a 3-D scene: relief or tabletop clutter (MuJoCo)",
    ),
    "FreeCamera6DoF-Scene-Occluded-v0": (
        "smm_gym.envs.free_camera_scene:FreeCamera6DoFSceneEnv",
        {"occluded": True},
        "FreeCamera6DoF-Scene; a box slides between the camera and the scene",
    ),
}
for _name, (_entry_point, _kwargs, _text) in _MUJOCO_ENVS.items():
    _id = f"{NAMESPACE}/{_name}"
    DESCRIPTIONS[_id] = _text
    if _id not in gym.registry:
        gym.register(
            id=_id, entry_point=_entry_point, max_episode_steps=MAX_EPISODE_STEPS, kwargs=_kwargs
        )

ENV_IDS: tuple[str, ...] = tuple(DESCRIPTIONS)

#: Entry-point group through which installed packages register their own env ids: each entry
#: names a function that calls ``gymnasium.register`` (Gymnasium 1.x no longer loads plug-ins).
ENV_ENTRY_POINT_GROUP = "smm_gym.envs"
#: Env ids registered by plug-ins -> the entry point (package) that registered them.
PLUGIN_ENV_IDS: dict[str, str] = {}


def _register_plugin_envs() -> None:
    for entry in importlib.metadata.entry_points(group=ENV_ENTRY_POINT_GROUP):
        before = set(gym.registry)
        try:
            entry.load()()
        except Exception as exc:  # a broken plug-in must not break the suite
            print(
                f"smm-gym: warning: plug-in envs {entry.value!r} failed to register "
                f"({type(exc).__name__}: {exc})",
                file=sys.stderr,
            )
            continue
        origin = f"{entry.dist.name} {entry.dist.version}" if entry.dist else entry.value
        PLUGIN_ENV_IDS.update({i: origin for i in sorted(set(gym.registry) - before)})


_register_plugin_envs()
