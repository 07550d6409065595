"""3-D scenes for the free camera, built in code from a seed (MjSpec), or read from a user's MJCF.

World frame: MuJoCo's, z up; the scene's ground (the relief's base, the table top) at z = 0,
inside |x|, |y| <= ``SCENE_HALF_SIZE``. Names:

- ``relief-SEED``: a height field (``RELIEF_GRID`` x ``RELIEF_GRID`` samples, up to
  ``RELIEF_HEIGHT`` m) from smooth seeded noise, textured with one texture;
- ``clutter-SEED``: a textured table top with ``CLUTTER_OBJECTS`` textured objects at varied
  heights: at least one box, cylinder, sphere and convex mesh (a seeded "rock"), and a tall
  post (``POST_HEIGHTS``) off the centre, which hides the scene behind it as the camera moves.

Textures come from the split of the seed (``smm_gym.evaluation.splits``: seeds from
``TEST_SEED_START`` are test scenes, with test-split textures; below, tune scenes with tune-split
textures). The desired camera looks at the scene's centre from ``DESIRED_DISTANCE`` m, tilted
``DESIRED_TILT_DEG`` off the vertical towards a seeded azimuth. Every surface is matte
(Lambertian) under fixed lights, so a point's grey level does not depend on the viewpoint.

A user's file (``scene="my_scene.xml"``) is any MJCF with a camera named ``desired``: its
pose is the desired pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import ConvexHull

from smm_gym.envs.mujoco_backend import mujoco
from smm_gym.evaluation.splits import SCENE_3D_PATTERN as NAME_PATTERN
from smm_gym.evaluation.splits import TEST_SEED_START, get_split
from smm_gym.geometry import Pose
from smm_gym.textures import load_texture

#: Half-extent (m) of the square the generated scenes occupy around the world origin.
SCENE_HALF_SIZE = 0.8
#: Height-field samples per side, and its top (m) above the ground.
RELIEF_GRID = 32
RELIEF_HEIGHT = 0.4
#: Objects of a clutter scene, and their height range (m).
CLUTTER_OBJECTS = 7
CLUTTER_HEIGHTS = (0.08, 0.4)
#: The clutter's post: height range (m) and its distance range from the centre (m).
POST_HEIGHTS = (0.55, 0.7)
POST_DISTANCES = (0.22, 0.32)
#: The desired camera: distance (m) to the scene's centre and tilt off the vertical (deg).
DESIRED_DISTANCE = 1.1
DESIRED_TILT_DEG = (10.0, 25.0)
#: Texture side (px) uploaded to MuJoCo.
TEXTURE_SIDE = 256
#: Camera name that marks a user's scene file's desired pose.
DESIRED_CAMERA = "desired"
#: Rotation from a MuJoCo camera frame (y up, looking along -z) to the vision frame.
VISION_FROM_MUJOCO = np.diag([1.0, -1.0, -1.0])
#: Collision bits: scene geoms (``SCENE_GROUP``) collide with the camera's lens sphere only.
LENS_GROUP, SCENE_GROUP = 1, 2


@dataclass(frozen=True)
class Scene:
    """A scene ready to compile: its name, MjSpec and desired camera pose (vision frame,
    world)."""

    name: str
    spec: mujoco.MjSpec
    desired_pose: Pose


def build_scene(scene: str | Path) -> Scene:
    """The scene called ``scene`` (``relief-SEED``, ``clutter-SEED``) or read from an MJCF file
    path; a ValueError names a bad one."""
    text = str(scene)
    match = NAME_PATTERN.fullmatch(text)
    if match is not None:
        kind, seed = match.group(1), int(match.group(2))
        builder = _relief if kind == "relief" else _clutter
        return builder(text, seed)
    if text.endswith(".xml"):
        return _from_file(Path(text))
    raise ValueError(
        f"unknown scene {scene!r}: expected relief-SEED, clutter-SEED (seeds from "
        f"{TEST_SEED_START} are test scenes) or the path of an MJCF file (.xml) with a camera "
        f"named {DESIRED_CAMERA!r}"
    )


def _textures(seed: int, count: int, rng: np.random.Generator) -> tuple[str, ...]:
    """``count`` texture names drawn with ``rng`` from the split of scene seed ``seed``."""
    return get_split("test" if seed >= TEST_SEED_START else "tune").sample_scenes(rng, count)


def _base_spec(name: str) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.stat.extent, spec.stat.center = 3.0, [0.0, 0.0, 0.3]  # clip planes 0.03-150 m
    world = spec.worldbody
    for direction, level in (((0.3, 0.2, -1.0), 0.55), ((-0.4, -0.3, -0.8), 0.25)):
        world.add_light(
            pos=[0.0, 0.0, 3.0],
            dir=list(direction),
            diffuse=[level] * 3,
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            castshadow=False,
            specular=[0.0, 0.0, 0.0],
        )
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[4.0, 4.0, 4.0],  # the third: the render grid's spacing (few triangles)
        pos=[0.0, 0.0, -0.3],
        rgba=[0.32, 0.32, 0.34, 1.0],
    )
    return spec


def textured_material(spec: mujoco.MjSpec, name: str, texture: str) -> str:
    """A matte material ``mat_NAME`` of ``texture`` (any ``load_texture`` name), added to
    ``spec``; its name."""
    image = load_texture(texture, 3)
    image = np.ascontiguousarray(
        cv2.resize(image, (TEXTURE_SIDE, TEXTURE_SIDE), interpolation=cv2.INTER_AREA)
    )
    tex = spec.add_texture(
        name=f"tex_{name}",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=TEXTURE_SIDE,
        height=TEXTURE_SIDE,
        nchannel=3,
    )
    tex.data = image.tobytes()
    spec.add_material(name=f"mat_{name}", textures=["", f"tex_{name}"], specular=0.0, shininess=0.0)
    return f"mat_{name}"


def _desired_pose(rng: np.random.Generator, target: tuple[float, float, float]) -> Pose:
    """Camera ``DESIRED_DISTANCE`` m from ``target``, tilted off the vertical by a seeded angle
    in ``DESIRED_TILT_DEG`` towards a seeded azimuth, image x level."""
    tilt = math.radians(rng.uniform(*DESIRED_TILT_DEG))
    azimuth = rng.uniform(0.0, 2.0 * math.pi)
    direction = np.array(
        [math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), math.cos(tilt)]
    )
    return look_at_from(np.asarray(target) + DESIRED_DISTANCE * direction, target)


def look_at_from(position: np.ndarray, target: tuple[float, float, float]) -> Pose:
    """Vision-frame camera pose at ``position`` looking at ``target``; its image x axis
    horizontal (world z-free), so a view from above has no roll."""
    z = np.asarray(target, dtype=np.float64) - position
    z /= np.linalg.norm(z)
    x = np.cross(z, (0.0, 0.0, 1.0))
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pose[:3, 3] = position
    return pose


def _scene_geom(geom: mujoco.MjsGeom) -> None:
    geom.contype, geom.conaffinity = SCENE_GROUP, LENS_GROUP


def _relief(name: str, seed: int) -> Scene:
    rng = np.random.default_rng([seed, 0x3D])
    (texture,) = _textures(seed, 1, rng)
    coarse = rng.normal(size=(6, 6))
    detail = rng.normal(size=(14, 14))
    heights = cv2.resize(coarse, (RELIEF_GRID, RELIEF_GRID), interpolation=cv2.INTER_CUBIC)
    heights += 0.25 * cv2.resize(detail, (RELIEF_GRID, RELIEF_GRID), interpolation=cv2.INTER_CUBIC)
    heights = (heights - heights.min()) / (heights.max() - heights.min())
    spec = _base_spec(name)
    field = spec.add_hfield(
        name="relief",
        size=[SCENE_HALF_SIZE, SCENE_HALF_SIZE, RELIEF_HEIGHT, 0.05],
        nrow=RELIEF_GRID,
        ncol=RELIEF_GRID,
    )
    field.userdata = heights.ravel().tolist()
    geom = spec.worldbody.add_geom(
        name="relief",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="relief",
        material=textured_material(spec, "relief", texture),
    )
    _scene_geom(geom)
    centre = (0.0, 0.0, float(RELIEF_HEIGHT * heights[RELIEF_GRID // 2, RELIEF_GRID // 2]))
    return Scene(name, spec, _desired_pose(rng, centre))


def _rock_mesh(rng: np.random.Generator, radius: float, height: float):
    """Vertices, faces and texture coordinates of a seeded convex rock (half-sizes in m)."""
    directions = rng.normal(size=(16, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = directions * rng.uniform(0.75, 1.0, (16, 1)) * (radius, radius, height / 2)
    points[:, 2] -= points[:, 2].min()  # resting on the table
    hull = ConvexHull(points)
    vertices = points[hull.vertices]
    index = {v: i for i, v in enumerate(hull.vertices)}
    faces = []
    for simplex, equation in zip(hull.simplices, hull.equations, strict=True):
        a, b, c = (index[v] for v in simplex)
        normal = np.cross(vertices[b] - vertices[a], vertices[c] - vertices[a])
        faces.append((a, b, c) if normal @ equation[:3] > 0 else (a, c, b))  # outward
    uv = (vertices[:, :2] - vertices[:, :2].min(0)) / np.ptp(vertices[:, :2], axis=0)
    return vertices, np.array(faces), uv


def _clutter(name: str, seed: int) -> Scene:
    rng = np.random.default_rng([seed, 0xC1])
    textures = _textures(seed, CLUTTER_OBJECTS + 2, rng)
    spec = _base_spec(name)
    world = spec.worldbody
    table = world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[SCENE_HALF_SIZE, SCENE_HALF_SIZE, 0.02],
        pos=[0.0, 0.0, -0.02],
        material=textured_material(spec, "table", textures[0]),
    )
    _scene_geom(table)
    kinds = ["box", "cylinder", "sphere", "mesh"]
    kinds += [str(k) for k in rng.choice(kinds, CLUTTER_OBJECTS - len(kinds))]
    angle, distance = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(*POST_DISTANCES)
    post_radius, post_height = rng.uniform(0.08, 0.11), rng.uniform(*POST_HEIGHTS)
    post_xy = (distance * math.cos(angle), distance * math.sin(angle))
    post = world.add_geom(
        name="post",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[post_radius, post_height / 2],
        pos=[*post_xy, post_height / 2],
        material=textured_material(spec, "post", textures[-1]),
    )
    _scene_geom(post)
    placed: list[tuple[float, float, float]] = [(*post_xy, post_radius)]
    for i, kind in enumerate(kinds):
        height = rng.uniform(*CLUTTER_HEIGHTS)
        radius = rng.uniform(0.05, 0.11)
        for _ in range(200):
            x, y = rng.uniform(-0.38, 0.38, 2)
            if all(math.hypot(x - px, y - py) > radius + pr + 0.03 for px, py, pr in placed):
                break
        placed.append((x, y, radius))
        material = textured_material(spec, f"object{i}", textures[i + 1])
        geom_name = f"{kind}{i}"
        if kind == "box":
            yaw = rng.uniform(0.0, math.pi)
            geom = world.add_geom(
                name=geom_name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[radius * 0.8, radius * 0.6, height / 2],
                pos=[x, y, height / 2],
                quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
                material=material,
            )
        elif kind == "cylinder":
            geom = world.add_geom(
                name=geom_name,
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[radius * 0.7, height / 2],
                pos=[x, y, height / 2],
                material=material,
            )
        elif kind == "sphere":
            r = min(radius, height / 2)
            geom = world.add_geom(
                name=geom_name,
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[r, 0.0, 0.0],
                pos=[x, y, r],
                material=material,
            )
        else:
            vertices, faces, uv = _rock_mesh(rng, radius, height)
            mesh = spec.add_mesh(name=f"rock{i}")
            mesh.uservert = vertices.ravel().tolist()
            mesh.userface = faces.ravel().tolist()
            mesh.usertexcoord = uv.ravel().tolist()
            geom = world.add_geom(
                name=geom_name,
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=f"rock{i}",
                pos=[x, y, 0.0],
                material=material,
            )
        _scene_geom(geom)
    return Scene(name, spec, _desired_pose(rng, (0.0, 0.0, 0.0)))


def _from_file(path: Path) -> Scene:
    if not path.is_file():
        raise FileNotFoundError(f"scene file {str(path)!r} does not exist")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except Exception as exc:
        reason = " ".join(str(exc).split())
        raise ValueError(f"scene file {str(path)!r} is not a valid MJCF model: {reason}") from None
    if DESIRED_CAMERA not in {model.camera(i).name for i in range(model.ncam)}:
        raise ValueError(
            f"scene file {str(path)!r} has no camera named {DESIRED_CAMERA!r}: add "
            f'<camera name="{DESIRED_CAMERA}" pos="..." xyaxes="..."/> for the desired view'
        )
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    camera = model.camera(DESIRED_CAMERA).id
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[camera].reshape(3, 3) @ VISION_FROM_MUJOCO
    pose[:3, 3] = data.cam_xpos[camera]
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    if not spec.geoms:
        raise ValueError(f"scene file {str(path)!r} holds no geoms: nothing to see")
    for geom in spec.geoms:
        _scene_geom(geom)
    return Scene(path.stem, spec, pose)
