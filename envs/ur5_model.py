"""A UR5 arm on a stand before a textured table with objects, built in code with MjSpec.

Kinematics: the standard UR5 Denavit-Hartenberg parameters (REFERENCES.md s. 6),
``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; link ``i`` of the MuJoCo model carries DH frame
``i - 1`` and the hinge of joint ``i`` along its z axis, so the model's flange site is exactly
the DH flange (tested). Links are capsules between consecutive frame origins plus joint
housings, close to the real arm's envelope. The eye-in-hand camera sits ``camera_offset`` m
along the flange axis; MuJoCo cameras look along -z with +y up, and ``VISION_FROM_MUJOCO``
converts to the vision convention (x right, y down, z forward) in this one place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smm_gym.envs.mujoco_backend import mujoco
from smm_gym.textures import load_texture

#: Standard UR5 DH parameters (m, rad).
UR5_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR5_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
JOINT_LIMIT = 2 * math.pi  # rad, each joint
JOINT_SPEED_LIMIT = math.pi  # rad/s, each joint
LINK_RADII = (0.06, 0.055, 0.045, 0.04, 0.04, 0.035)  # m

#: Rotation from the MuJoCo camera frame (y up, looking along -z) to the vision frame.
VISION_FROM_MUJOCO = np.diag([1.0, -1.0, -1.0])

BASE_HEIGHT = 0.8  # m, top of the stand (the arm's base frame on the world z axis)
TABLE_CENTRE = (0.55, 0.0, 0.7)  # m, top surface centre
TABLE_SIZE = (0.45, 0.6)  # m, half-extents of the top


def dh_transform(d: float, a: float, alpha: float, q: float) -> NDArray[np.float64]:
    """``Rz(q) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 matrix."""
    cq, sq, ca, sa = math.cos(q), math.sin(q), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [cq, -sq * ca, sq * sa, a * cq],
            [sq, cq * ca, -cq * sa, a * sq],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_forward(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flange pose in the arm's base frame by the DH product (the reference for tests)."""
    pose = np.eye(4)
    for i in range(6):
        pose = pose @ dh_transform(UR5_D[i], UR5_A[i], UR5_ALPHA[i], float(q[i]))
    return pose


def _quat(rotation: NDArray[np.float64]) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return q.tolist()


@dataclass(frozen=True)
class SceneObject:
    """A textured primitive on the table: ``kind`` box/cylinder/bowl, half-sizes (m)."""

    name: str
    kind: str
    size: tuple[float, ...]
    xy: tuple[float, float]
    texture: str


#: The default group of objects (the paper's bowls and cans, plus boxes), table coordinates.
DEFAULT_OBJECTS = (
    SceneObject("can_a", "cylinder", (0.033, 0.06), (0.05, -0.08), "coffee"),
    SceneObject("can_b", "cylinder", (0.033, 0.06), (-0.07, 0.05), "chelsea"),
    SceneObject("bowl", "bowl", (0.07, 0.03), (0.06, 0.09), "rocket"),
    SceneObject("box_a", "box", (0.05, 0.035, 0.025), (-0.06, -0.09), "astronaut"),
    SceneObject("box_b", "box", (0.04, 0.04, 0.04), (0.13, 0.0), "brick"),
)
#: Another group for the image-content experiments: other shapes, sizes, places and textures
#: (a low-texture plate and a tall carton among them); a ``bowl`` too, the pursuit's target.
OTHER_OBJECTS = (
    SceneObject("mug", "cylinder", (0.04, 0.05), (0.02, -0.1), "gravel"),
    SceneObject("bowl", "bowl", (0.06, 0.025), (-0.05, 0.07), "coins"),
    SceneObject("plate", "bowl", (0.09, 0.012), (0.1, 0.08), "moon"),
    SceneObject("carton", "box", (0.035, 0.05, 0.07), (-0.09, -0.06), "camera"),
    SceneObject("tin", "cylinder", (0.05, 0.025), (0.12, -0.04), "astronaut"),
)
#: The object groups by name (``UR5Env(objects=NAME)``).
OBJECT_SETS = {"default": DEFAULT_OBJECTS, "other": OTHER_OBJECTS}


def _add_texture(spec: mujoco.MjSpec, name: str, texture: str, channels: int = 3) -> str:
    image = load_texture(texture, 3)
    image = np.ascontiguousarray(image[:256, :256])
    tex = spec.add_texture(
        name=f"tex_{name}",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=image.shape[1],
        height=image.shape[0],
        nchannel=3,
    )
    tex.data = image.tobytes()
    spec.add_material(name=f"mat_{name}", textures=["", f"tex_{name}"])
    return f"mat_{name}"


def build_spec(
    objects: tuple[SceneObject, ...] = DEFAULT_OBJECTS,
    layout_jitter: NDArray[np.float64] | None = None,
    camera_offset: float = 0.03,
    fovy_deg: float = 60.0,
    shadows: bool = False,
    multisampling: bool = False,
    table_texture: str = "grass",
    occluder: bool = False,
    base_height: float = BASE_HEIGHT,
) -> mujoco.MjSpec:
    """The scene's MjSpec. ``layout_jitter`` (len(objects), 2) shifts the objects (m);
    ``occluder`` adds a textured cube on a mocap body (``occluder``), parked out of sight;
    the arm's base stands on a column ``base_height`` (m) tall at the world origin."""
    spec = mujoco.MjSpec()
    spec.modelname = "ur5_tabletop"
    spec.visual.quality.shadowsize = 4096 if shadows else 0
    spec.visual.quality.offsamples = 4 if multisampling else 0
    spec.stat.extent, spec.stat.center = 2.0, [0.3, 0.0, 0.8]  # fixed clip planes for variants
    world = spec.worldbody
    world.add_light(
        pos=[0.4, -0.6, 2.2], dir=[0.0, 0.3, -1.0], diffuse=[0.7, 0.7, 0.7], castshadow=shadows
    )
    world.add_light(
        pos=[0.9, 0.6, 2.0], dir=[-0.3, -0.3, -1.0], diffuse=[0.4, 0.4, 0.4], castshadow=False
    )
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.35, 0.35, 0.38, 1]
    )
    world.add_geom(
        name="stand",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.08, base_height / 2],
        pos=[0, 0, base_height / 2],
        rgba=[0.3, 0.3, 0.32, 1],
    )
    top = _add_texture(spec, "table", table_texture)
    tx, ty, tz = TABLE_CENTRE
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[TABLE_SIZE[0], TABLE_SIZE[1], 0.02],
        pos=[tx, ty, tz - 0.02],
        material=top,
    )
    jitter = np.zeros((len(objects), 2)) if layout_jitter is None else layout_jitter
    for obj, (jx, jy) in zip(objects, jitter, strict=True):
        material = _add_texture(spec, obj.name, obj.texture)
        x, y = tx + obj.xy[0] + jx, ty + obj.xy[1] + jy
        if obj.kind == "bowl":  # a flattened ellipsoid, half sunk into the table
            r, h = obj.size
            kind, size, z = mujoco.mjtGeom.mjGEOM_ELLIPSOID, [r, r, h], tz
        else:  # boxes and cylinders stand on the table; their last half-size is the height
            kind = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}[
                obj.kind
            ]
            size, z = list(obj.size), tz + obj.size[-1]
        world.add_geom(name=obj.name, type=kind, size=size, pos=[x, y, z], material=material)
    if occluder:
        cube = world.add_body(name="occluder", mocap=True, pos=[0.0, 0.0, -5.0])
        cube.add_geom(
            name="occluder_cube",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.035, 0.035, 0.035],
            material=_add_texture(spec, "cube", "gravel"),
        )
    parent = world.add_body(name="base", pos=[0.0, 0.0, base_height])
    parent.add_geom(
        name="base_housing",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.075, 0.04],
        pos=[0, 0, 0.04],
        rgba=[0.6, 0.62, 0.65, 1],
    )
    offset = np.eye(4)
    for i in range(6):
        body = parent.add_body(
            name=f"link{i + 1}", pos=offset[:3, 3].tolist(), quat=_quat(offset[:3, :3])
        )
        body.add_joint(
            name=f"joint{i + 1}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=[-JOINT_LIMIT, JOINT_LIMIT],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        radius = LINK_RADII[i]
        body.add_geom(
            name=f"housing{i + 1}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[radius, radius],
            rgba=[0.6, 0.62, 0.65, 1],
            mass=1.0,
        )
        end = (UR5_A[i], 0.0, UR5_D[i])
        if math.hypot(end[0], end[2]) > 1e-6:
            body.add_geom(
                name=f"link{i + 1}_geom",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, *end],
                size=[0.8 * radius, 0, 0],
                rgba=[0.45, 0.6, 0.75, 1],
                mass=1.0,
            )
        offset = dh_transform(UR5_D[i], UR5_A[i], UR5_ALPHA[i], 0.0)
        parent = body
    parent.add_site(name="flange", pos=offset[:3, 3].tolist(), quat=_quat(offset[:3, :3]))
    lens = offset.copy()
    lens[:3, 3] += camera_offset * offset[:3, 2]
    parent.add_camera(
        name="eye",
        pos=lens[:3, 3].tolist(),
        quat=_quat(offset[:3, :3] @ VISION_FROM_MUJOCO),
        fovy=fovy_deg,
    )
    return spec
