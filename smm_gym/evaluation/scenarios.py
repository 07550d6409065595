"""Named, versioned sets of (start pose, desired pose) episodes.

A scenario lists episodes by seed with either a start offset (a pose in the desired camera
frame: ``start = wTd @ offset``, so ``info["pose_error"]`` at reset is the offset's
``(t, theta-u)``) or absolute poses, and may fix env arguments (the ``visp`` scene). ``random``
leaves the start to the env's own seeded sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smm_gym.evaluation.parallax_starts import load as load_parallax_starts
from smm_gym.evaluation.scenario_files import is_scenario_file, load_scenario_file
from smm_gym.evaluation.splits import TEST, TUNE, get_split
from smm_gym.geometry import Pose, invert_pose, look_at, make_pose, make_pose_euler


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: its seed and either a start offset or absolute poses (or neither)."""

    seed: int
    start_offset: Pose | None = None
    start_pose: Pose | None = None
    desired_pose: Pose | None = None
    label: str = ""

    def reset_options(self, default_desired_pose: Pose) -> dict[str, Pose] | None:
        """``reset`` options for an env whose default desired pose is given."""
        if self.start_offset is None and self.start_pose is None and self.desired_pose is None:
            return None
        wTd = default_desired_pose if self.desired_pose is None else self.desired_pose
        options: dict[str, Pose] = {"desired_pose": wTd}
        if self.start_pose is not None:
            options["start_pose"] = self.start_pose
        elif self.start_offset is not None:
            options["start_pose"] = wTd @ self.start_offset
        return options


@dataclass(frozen=True)
class Scenario:
    """A named episode set, the env families it fits and the env arguments it fixes."""

    name: str
    version: int
    description: str
    families: tuple[str, ...]
    offsets: tuple[Pose, ...] = ()
    absolute: tuple[tuple[Pose, Pose], ...] = ()
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    #: labels of the offsets (default "exp 1", "exp 2", ...), optionally followed by those of
    #: the absolute episodes (default "NAME 1", "NAME 2", ...)
    labels: tuple[str, ...] = ()
    #: (sweep, severity) of a member of a severity sweep, for success-versus-severity figures
    severity: tuple[str, float] | None = None
    #: the first episode's seed (the test split's cells start in its seed range)
    first_seed: int = 0

    def episodes(self, seed: int = 0, count: int | None = None) -> list[EpisodeSpec]:
        """The episodes, seeded ``first_seed + seed``, then ``+ 1, ...``; ``count`` repeats or
        truncates the fixed list (and sets the number of ``random`` episodes, default 10)."""
        seed = self.first_seed + seed
        n_offsets = len(self.offsets)
        labels = self.labels or tuple(f"exp {i + 1}" for i in range(n_offsets))
        absolute_labels = labels[n_offsets:] or tuple(
            f"{self.name} {i + 1}" for i in range(len(self.absolute))
        )
        fixed = [
            EpisodeSpec(0, start_offset=o, label=label)
            for o, label in zip(self.offsets, labels[:n_offsets], strict=True)
        ]
        fixed += [
            EpisodeSpec(0, start_pose=s, desired_pose=d, label=label)
            for (s, d), label in zip(self.absolute, absolute_labels, strict=True)
        ]
        if not fixed:
            fixed = [
                EpisodeSpec(0, label=f"random {i}") for i in range(10 if count is None else count)
            ]
        n = len(fixed) if count is None else count
        if n <= 0:
            raise ValueError(f"episode count must be positive, got {count!r}")
        return [
            EpisodeSpec(
                seed + i,
                fixed[i % len(fixed)].start_offset,
                fixed[i % len(fixed)].start_pose,
                fixed[i % len(fixed)].desired_pose,
                fixed[i % len(fixed)].label,
            )
            for i in range(n)
        ]

    def check_env(self, env_id: str) -> None:
        """Raise ValueError if the scenario does not fit the env id."""
        family = env_family(env_id)
        if family not in self.families:
            raise ValueError(
                f"scenario {self.name!r} is for {', '.join(self.families)} envs, not {env_id!r}"
            )


#: The suite's env families whose name holds a dash: their ids' first token is another's.
DASHED_FAMILIES = ("FreeCamera6DoF-Scene",)


def env_family(env_id: str) -> str:
    """The family of an env id: a dashed family its name starts with
    (``smm_gym/FreeCamera6DoF-Scene-Occluded-v0`` -> ``FreeCamera6DoF-Scene``), else its
    name's first token (``smm_gym_example/Planar3DoF-Coffee-v0`` -> ``Planar3DoF``)."""
    name = env_id.split(":")[-1].split("/")[-1]
    for family in DASHED_FAMILIES:
        if name.startswith(f"{family}-"):
            return family
    return name.split("-")[0]


#: Seed paper, Table 1: (tx m, ty m, theta_z deg) starts of the 2-D positioning task.
PAPER_TABLE1 = (
    (0.3, 0.3, 0.0),
    (0.25, 0.25, -15.0),
    (0.25, 0.25, 10.0),
    (-0.3, 0.25, -18.0),
    (0.4, 0.35, 5.0),
)
#: Seed paper, Table 1: final (tx m, ty m, theta_z deg) errors of SMM.
PAPER_TABLE1_FINAL = (
    (0.0021, 0.0083, 0.0),
    (-0.0002, 0.0050, -0.0892),
    (0.0007, 0.0058, -0.01),
    (-0.0012, 0.0077, -0.0081),
    (0.0015, 0.0076, 0.054),
)
#: Seed paper, Table 2: (px, py, pz m, theta_x, theta_y, theta_z deg) starts of the 6-DOF task.
PAPER_TABLE2 = (
    (-0.4, -0.4, -0.50, 0.5, 1.0, -10.0),
    (-0.4, -0.4, -0.53, 1.0, 0.3, -20.0),
    (0.36, 0.38, -0.48, 0.0, 0.3, -12.0),
    (0.35, 0.37, -0.55, 0.0, 0.0, 8.0),
    (0.22, -0.32, -0.51, 0.1, 1.2, 20.0),
    (0.37, 0.42, -0.46, 0.8, 0.5, 8.0),
    (0.30, -0.45, -0.48, 1.0, 0.5, -20.0),
    (-0.37, 0.28, -0.52, -0.6, -0.1, -20.0),
    (0.35, 0.38, -0.53, 0.4, 0.3, -20.0),
    (0.27, -0.35, -0.49, 0.4, 1.0, 14.0),
)
#: Seed paper, Table 2: final errors of SMM, same units.
PAPER_TABLE2_FINAL = (
    (-0.0071, -0.1220, -0.0500, 0.0156, 0.0023, -1.8307),
    (-0.1193, -0.0035, -0.0013, 0.0089, 0.0171, -1.1296),
    (0.0286, 0.0249, -0.0028, 0.0269, 0.0311, -0.6179),
    (0.0210, 0.0322, -0.0012, -0.0080, 0.0046, 0.1668),
    (0.0274, 0.0231, -0.0164, 0.0885, 0.7329, 0.4003),
    (0.0204, 0.0315, -0.0050, 0.1583, 0.0519, 0.9347),
    (0.0274, -0.0125, -0.0081, 0.4828, 0.1682, -0.8595),
    (-0.0123, 0.0352, -0.0021, -0.1498, -0.0718, 0.0590),
    (0.0181, 0.0136, -0.0210, -0.0602, 0.0348, -1.3683),
    (0.0112, 0.0833, -0.0089, 0.0951, 0.0743, 0.9961),
)


def _lookat_poses(count: int = 500, seed: int = 2024) -> tuple[tuple[Pose, Pose], ...]:
    """Inria protocol: desired camera 0.6 m in front of the plane centre; starts uniform in
    +-0.6 / +-0.6 / +-0.15 m around it, each looking at the scene origin."""
    rng = np.random.default_rng(seed)
    desired = make_pose((0.0, 0.0, -0.6))
    offsets = rng.uniform((-0.6, -0.6, -0.15), (0.6, 0.6, 0.15), (count, 3))
    return tuple((look_at(desired[:3, 3] + o), desired) for o in offsets)


def _shell_offsets(per_shell: int = 8, seed: int = 7) -> tuple[Pose, ...]:
    """Planar offsets of graded size: for each radius (m) a seeded random direction in the image
    plane and a roll of +- (radius / 0.4) * 20 deg; usable by planar and 6-DOF envs."""
    rng = np.random.default_rng(seed)
    offsets = []
    for _ in range(per_shell):  # radii interleaved: the first k x 6 episodes cover every shell
        for radius in SHELL_RADII:
            angle = rng.uniform(0, 2 * math.pi)
            roll = math.radians(radius / 0.4 * 20.0) * rng.choice((-1.0, 1.0))
            offsets.append(
                make_pose(
                    (radius * math.cos(angle), radius * math.sin(angle), 0.0), (0.0, 0.0, roll)
                )
            )
    return tuple(offsets)


#: Translation radii (m) of the ``shells`` scenario, one shell each.
SHELL_RADII = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5)


#: Seed paper, Table 3 (UR5 in Gazebo): initial (px, py, pz m, theta_x, theta_y, theta_z deg).
PAPER_TABLE3 = (
    (0.1, 0.07, 0.23, -5.73, 0.46, -11.46),
    (-0.1, 0.12, 0.23, -5.73, 0.46, 11.46),
    (0.0018, 0.082, 0.23, -5.73, 0.46, 0.0),
    (-0.052, 0.36, 0.21, -6.87, 0.0, 8.59),
    (0.17, -0.4, 0.24, -22.9, 0.02, -20.05),
    (0.16, 0.28, 0.15, -5.73, 0.0, -14.32),
)
#: The UR5Tabletop layout where all six Table 3 starts are reachable, collision-free and keep
#: over half of the target in view (docs/ur5.md): the arm's base on a 1.0 m stand, the desired
#: view 0.15 m behind and 0.7 m above the group, turned 90 deg about its optical axis so that
#: the table's long side (world y) runs along the image's y axis, the axis of Table 3's largest
#: offsets (ty from -0.4 to 0.36 m).
TABLE3_LAYOUT: dict[str, Any] = {
    "base_height": 1.0,
    "desired_offset": (-0.15, 0.0, 0.7),
    "desired_roll_deg": 90.0,
}
#: Seed paper, Table 3: final errors of SMM, same units.
PAPER_TABLE3_FINAL = (
    (0.0122, -0.0257, -0.0242, 1.19, -0.51, 0.54),
    (-0.078, 0.033, 0.046, -1.66, 1.03, -2.29),
    (-0.0105, 0.0048, 0.011, -0.04, 0.28, 0.49),
    (-0.0037, -0.0094, 0.015, -1.54, 0.47, 3.78),
    (-0.0014, -0.0011, 0.0016, -0.12, -0.034, -0.057),
    (0.0012, -0.0012, -0.0011, -0.085, 0.47, 0.25),
)


def _visp_poses() -> tuple[Pose, Pose]:
    """ViSP's photometric example: cMo start (t = (0, 0, 1.2) m, theta-u = (15, -5, 20) deg),
    desired (t = (0, 0, 1) m, identity); the world is the object frame, so wTc = inv(cMo)."""
    start = make_pose((0.0, 0.0, 1.2), np.radians((15.0, -5.0, 20.0)))
    desired = make_pose((0.0, 0.0, 1.0))
    return invert_pose(start), invert_pose(desired)


def _visp_mapping_poses() -> tuple[Pose, Pose]:
    """ViSP's ``photometricMappingVisualServoing`` example: cMo start (t = (0, 0, 1) m,
    theta-u = (15, -5, 5) deg), desired (t = (0, 0, 0.8) m, identity)."""
    start = make_pose((0.0, 0.0, 1.0), np.radians((15.0, -5.0, 5.0)))
    desired = make_pose((0.0, 0.0, 0.8))
    return invert_pose(start), invert_pose(desired)


#: ViSP's photometric scene: 320x240 px, px = py = 870, the 0.6 x 0.43 m plane.
VISP_SCENE: dict[str, Any] = {
    "image_size": (240, 320),
    "intrinsics": (870.0, 870.0, 160.0, 120.0),
    "plane_size": (0.6, 0.43),
}


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "visp",
            1,
            "ViSP photometric example: 320x240, px=py=870, 0.6x0.43 m plane, start 0.36 m and "
            "25.5 deg from the desired view 1 m in front of the plane",
            families=("FreeCamera6DoF",),
            absolute=(_visp_poses(),),
            env_kwargs={**VISP_SCENE, "desired_depth": 1.0},
        ),
        Scenario(
            "visp-mapping",
            1,
            "ViSP photometricMappingVisualServoing example (DCT / PCA): the visp scene, start "
            "0.2 m and 16.5 deg from the desired view 0.8 m in front of the plane",
            families=("FreeCamera6DoF",),
            absolute=(_visp_mapping_poses(),),
            env_kwargs={**VISP_SCENE, "desired_depth": 0.8},
        ),
        Scenario(
            "paper-table1",
            1,
            "the 5 planar starts of the SMM paper's Table 1",
            families=("Planar3DoF", "FreeCamera6DoF"),
            offsets=tuple(
                make_pose((x, y, 0.0), (0.0, 0.0, math.radians(th))) for x, y, th in PAPER_TABLE1
            ),
        ),
        Scenario(
            "paper-table2",
            1,
            "the 10 6-DOF starts of the SMM paper's Table 2 (0.5 m farther, R = Rx Ry Rz)",
            families=("FreeCamera6DoF",),
            offsets=tuple(make_pose_euler(r[:3], r[3:]) for r in PAPER_TABLE2),
        ),
        Scenario(
            "paper-table3",
            2,
            "the 6 UR5 starts of the SMM paper's Table 3 as camera offsets from the desired "
            "view (pz read as farther from the scene, as Table 2's depth offset), in the "
            "Table 3 layout: base 1.0 m high, the view 0.7 m above the group, image y along "
            "the table's long side",
            families=("UR5Tabletop",),
            offsets=tuple(make_pose_euler((r[0], r[1], -r[2]), r[3:]) for r in PAPER_TABLE3),
            env_kwargs=TABLE3_LAYOUT,
        ),
        Scenario(
            "lookat",
            1,
            "Inria protocol: 500 starts uniform in +-0.6/+-0.6/+-0.15 m around a desired camera "
            "0.6 m from the plane, each looking at the scene origin",
            families=("FreeCamera6DoF",),
            absolute=_lookat_poses(),
            env_kwargs={"desired_depth": 0.6},
        ),
        Scenario(
            "shells",
            1,
            f"planar starts of graded size: 8 per radius in {SHELL_RADII} m, roll up to "
            "25 deg, for success-rate-versus-displacement curves",
            families=("Planar3DoF", "FreeCamera6DoF"),
            offsets=_shell_offsets(),
        ),
        Scenario(
            "random",
            1,
            "starts sampled by the env's own seeded np_random (its documented range)",
            families=(
                "Planar3DoF",
                "FreeCamera6DoF",
                "FreeCamera6DoF-Scene",
                "UR5Tabletop",
                "UR5Pursuit",
            ),
        ),
    )
}


#: Occluder coverages of the ``occlusion-C`` sweep (share of the desired view's footprint).
OCCLUSION_SWEEP = (0.05, 0.1, 0.2, 0.3, 0.4)
#: Severities of the ``lighting-S`` sweep: gain drift 0.2 S, bias drift 20 S grey levels, light
#: spots up to 60 S grey levels (S = 1 is the Lighting variants' default).
LIGHTING_SWEEP = (0.25, 0.5, 1.0, 1.5, 2.0)
_TABLE2 = SCENARIOS["paper-table2"].offsets


def _sweeps() -> list[Scenario]:
    occlusion = [
        Scenario(
            f"occlusion-{c:g}",
            1,
            f"the 10 starts of paper-table2 with a brick patch over {c:.0%} of the desired view "
            "(2 cm in front of the plane, placed by the episode's seed; desired image clean)",
            families=("FreeCamera6DoF",),
            offsets=_TABLE2,
            env_kwargs={"perturbations": ("occluded",), "occluder_coverage": c},
            severity=("occluder coverage", c),
        )
        for c in OCCLUSION_SWEEP
    ]
    lighting = [
        Scenario(
            f"lighting-{s:g}",
            1,
            f"the 10 starts of paper-table2 under lighting severity {s:g}: gain drift "
            f"+-{0.2 * s:g}, bias drift +-{20 * s:g} and two moving spots up to {60 * s:g} "
            "grey levels",
            families=("FreeCamera6DoF",),
            offsets=_TABLE2,
            env_kwargs={
                "perturbations": ("lighting",),
                "lighting_gain": 0.2 * s,
                "lighting_bias": 20.0 * s,
                "lighting_spot_amplitude": 60.0 * s,
            },
            severity=("lighting severity", s),
        )
        for s in LIGHTING_SWEEP
    ]
    paper = Scenario(
        "paper-occlusion",
        1,
        "the SMM paper's occlusion experiment: the start of Table 2's experiment 5, a brick "
        "patch over 10 % of the desired view (the paper gives no size), desired image clean; "
        "10 episodes, the patch placed by each episode's seed",
        families=("FreeCamera6DoF",),
        offsets=(_TABLE2[4],) * 10,
        env_kwargs={"perturbations": ("occluded",), "occluder_coverage": 0.1},
        labels=tuple(f"exp 5, patch {i + 1}" for i in range(10)),
    )
    return [paper, *occlusion, *lighting]


#: The image sizes of the SMM paper's image-size experiment (Section 6.3, Cases A and B), px.
IMAGE_SIZES = (50, 100)
#: Table textures and object groups of the image-content experiments on the arm.
TABLE_TEXTURES = ("camera", "low-texture")
#: Textures of the image-content experiments on the free camera (a standard test image and a
#: photograph of real objects, as the paper's Fig. "diff_img_cont").
PLANE_TEXTURES = ("astronaut", "coffee")


def _robustness() -> list[Scenario]:
    """The SMM paper's robustness experiments (Section 6.3): image size and image content."""
    size = [
        Scenario(
            f"paper-size-{n}",
            1,
            f"the SMM paper's image-size experiment: the start of Table 2's experiment 4 at "
            f"{n}x{n} px",
            families=("FreeCamera6DoF",),
            offsets=(_TABLE2[3],),
            env_kwargs={"image_size": (n, n)},
            labels=(f"exp 4, {n}x{n}",),
            severity=("image size, Table 2 exp 4 (px)", float(n)),
        )
        for n in IMAGE_SIZES
    ]
    size += [
        Scenario(
            f"paper-table3-{n}",
            1,
            f"the six Table 3 starts in the Table 3 layout at {n}x{n} px (the paper's "
            "image-size experiment on the arm)",
            families=("UR5Tabletop",),
            offsets=SCENARIOS["paper-table3"].offsets,
            env_kwargs={**TABLE3_LAYOUT, "image_size": (n, n)},
            severity=("image size, Table 3 (px)", float(n)),
        )
        for n in IMAGE_SIZES
    ]
    content = [
        Scenario(
            f"content-{texture}",
            1,
            f"the 10 starts of paper-table2 over scikit-image's {texture!r} (the paper's "
            "image-content experiment on the free camera)",
            families=("FreeCamera6DoF",),
            offsets=_TABLE2,
            env_kwargs={"texture": texture},
        )
        for texture in PLANE_TEXTURES
    ]
    content.append(
        Scenario(
            "content-other-objects",
            1,
            "the six Table 3 starts in the Table 3 layout with another group of objects "
            "(other shapes, places and textures; envs/ur5_model.py OTHER_OBJECTS)",
            families=("UR5Tabletop",),
            offsets=SCENARIOS["paper-table3"].offsets,
            env_kwargs={**TABLE3_LAYOUT, "objects": "other"},
        )
    )
    content += [
        Scenario(
            f"content-table-{texture}",
            1,
            f"the six Table 3 starts in the Table 3 layout with the table textured {texture!r}",
            families=("UR5Tabletop",),
            offsets=SCENARIOS["paper-table3"].offsets,
            env_kwargs={**TABLE3_LAYOUT, "table_texture": texture},
        )
        for texture in TABLE_TEXTURES
    ]
    return [*size, *content]


def _test_split() -> list[Scenario]:
    """The test split's cells (``smm_gym.evaluation.splits.TEST``): on each of its scenes,
    shells of starts drawn from a test seed and the paper's Table 2 starts; and the envs' own
    random starts from test seeds (the arm's). Every episode seed is a test seed."""
    first = TEST.start_seed(0)
    shells = _shell_offsets(seed=first)
    cells = [
        Scenario(
            "test-random",
            1,
            "test split: starts sampled by the env's own np_random from test seeds",
            families=("Planar3DoF", "FreeCamera6DoF", "UR5Tabletop", "UR5Pursuit"),
            first_seed=first,
        )
    ]
    for scene in TEST.scenes():
        cells += [
            _split_shells("test", scene, first, shells),
            Scenario(
                f"test-table2-{scene}",
                1,
                f"test split: the paper's Table 2 starts over {scene!r}",
                families=("FreeCamera6DoF",),
                offsets=_TABLE2,
                env_kwargs={"texture": scene},
                first_seed=first,
            ),
        ]
    return cells


def _tune_split() -> list[Scenario]:
    """Shells over each of the tune split's scenes (``TUNE.scenes()``), starts drawn from its
    first start seed: the in-distribution side of a learned model's card (it trained on these
    photographs and on dead-leaves scenes of the same family)."""
    first = TUNE.start_seed(0)
    shells = _shell_offsets(seed=first)
    return [_split_shells("tune", scene, first, shells) for scene in TUNE.scenes()]


def _split_shells(split: str, scene: str, first: int, shells: tuple[Pose, ...]) -> Scenario:
    """``<split>-shells-<scene>``: the split's shells (drawn from its seed ``first``) over
    ``scene``, episode seeds from ``first``."""
    return Scenario(
        f"{split}-shells-{scene}",
        1,
        f"{split} split: 8 starts per radius in {SHELL_RADII} m drawn from {split} seed {first}, "
        f"over {scene!r}",
        families=("Planar3DoF", "FreeCamera6DoF"),
        offsets=shells,
        env_kwargs={"texture": scene},
        first_seed=first,
    )


#: The 3-D scenes (``FreeCamera6DoF-Scene``) of each split's cells.
SCENE_CELL_SCENES = {
    "tune": ("relief-0", "relief-1", "clutter-0", "clutter-1"),
    "test": (
        *(f"relief-{s}" for s in range(TEST.start_seed(0), TEST.start_seed(4))),
        *(f"clutter-{s}" for s in range(TEST.start_seed(0), TEST.start_seed(4))),
    ),
}
#: Displacement radii (m) of the 3-D scenes' shells; rotations grow to 10 deg with them.
SCENE_SHELL_RADII = (0.02, 0.05, 0.1, 0.15, 0.2, 0.25)


def _scene_shell_offsets(seed: int, per_shell: int = 8) -> tuple[Pose, ...]:
    """3-D offsets of graded size: for each radius (m) a seeded direction in space and a
    rotation of (radius / 0.25) * 10 deg about a seeded axis, radii interleaved."""
    rng = np.random.default_rng(seed)
    offsets = []
    for _ in range(per_shell):
        for radius in SCENE_SHELL_RADII:
            direction, axis = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
            angle = math.radians(radius / SCENE_SHELL_RADII[-1] * 10.0)
            offsets.append(make_pose(radius * direction, angle * axis))
    return tuple(offsets)


#: Each split's parallax-occlusion starts by scene (``parallax_starts``): offsets.
PARALLAX_STARTS = load_parallax_starts()
#: The clutter scenes holding each split's parallax set.
SCENE_PARALLAX_SCENES = {split: tuple(scenes) for split, scenes in PARALLAX_STARTS.items()}


def _scene_cells() -> list[Scenario]:
    """Each split's 3-D scene cells: shells on every scene of ``SCENE_CELL_SCENES`` and the
    parallax-occlusion starts of its clutter scenes (``PARALLAX_STARTS``)."""
    cells = []
    for split, scenes in SCENE_CELL_SCENES.items():
        first = get_split(split).start_seed(0)
        shells = _scene_shell_offsets(first)
        cells += [
            Scenario(
                f"{split}-scene-shells-{scene}",
                1,
                f"{split} split: 8 3-D starts per radius in {SCENE_SHELL_RADII} m (rotations up "
                f"to 10 deg) drawn from {split} seed {first}, in the 3-D scene {scene!r}",
                families=("FreeCamera6DoF-Scene",),
                offsets=shells,
                env_kwargs={"scene": scene},
                first_seed=first,
            )
            for scene in scenes
        ]
        cells += [
            Scenario(
                f"{split}-scene-parallax-{scene}",
                1,
                f"{split} split: starts in the 3-D scene {scene!r} from which nearer objects "
                "hide at least 20 % of the desired view (parallax occlusion)",
                families=("FreeCamera6DoF-Scene",),
                offsets=tuple(make_pose_euler(o[:3], o[3:]) for o in offsets),
                env_kwargs={"scene": scene},
                first_seed=first,
            )
            for scene, offsets in PARALLAX_STARTS[split].items()
        ]
    return cells


SCENARIOS.update(
    {
        s.name: s
        for s in (*_sweeps(), *_robustness(), *_test_split(), *_tune_split(), *_scene_cells())
    }
)


def get_scenario(name: str) -> Scenario:
    """The scenario of that name or of a ``.toml`` / ``.json`` file
    (``smm_gym.evaluation.scenario_files``), or a ValueError listing the known ones."""
    if is_scenario_file(name):
        return load_scenario_file(name)
    if name not in SCENARIOS:
        raise ValueError(
            f"unknown scenario {name!r}: expected one of {', '.join(SCENARIOS)} or a "
            ".toml / .json file of starts"
        )
    return SCENARIOS[name]
