"""The benchmark's tune and test splits of scenes and starts.

Tuning (``smm-gym tune``) sees the ``TUNE`` split only; the leaderboard ranks on ``TEST``.

- Photographs: every photograph an earlier study of this suite looked at is on the tune side
  (``PHOTOGRAPH_REASONS`` says which study). The test side holds photographs no study has
  run on.
- Procedural patterns: the suite's three fixed patterns were studied, so they are tune scenes.
- Dead-leaves scenes (``smm_gym.dead_leaves``): grey and colour, from disjoint seed ranges, so
  fresh test scenes never run out.
- 3-D scenes (``FreeCamera6DoF-Scene``, ``relief-SEED`` and ``clutter-SEED``): the seed
  decides the side, as for dead-leaves scenes, and their textures come from that side.
- Starts: random starts come from env reset seeds; the two sides' seed ranges are disjoint, for
  the planes and the UR5 arm alike. The paper's fixed tables are test starts: no tuning runs
  them.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from smm_gym.dead_leaves import NAME_PATTERN
from smm_gym.textures import PROCEDURAL_TEXTURES, SKIMAGE_TEXTURES

#: Why each photograph is on its side.
PHOTOGRAPH_REASONS: dict[str, str] = {
    "camera": "tune: the default scene; every study and the paper's tables ran on it",
    "astronaut": "tune: one of the seven scenes of the SMM study (docs/smm-study.md)",
    "coffee": "tune: one of the seven scenes of the SMM study",
    "brick": "tune: one of the seven scenes of the SMM study",
    "moon": "tune: one of the seven scenes of the SMM study; the fine stage's demonstrations",
    "grass": "tune: the SMM study's held-out set A, which chose between readings",
    "gravel": "tune: the SMM study's held-out set A",
    "chelsea": "tune: the SMM study's held-out set A",
    "rocket": "tune: the SMM study's held-out set A",
    "coins": "tune: the SMM study's held-out set A",
    "immunohistochemistry": "test: no study ran on it (stained tissue: colour, fine texture)",
    "motorcycle": "test: no study ran on it (a street photograph: edges, flat paint, clutter)",
    "text": "test: no study ran on it (printed text: sparse, high-contrast strokes)",
}

#: Names of the generated 3-D scenes (``smm_gym.envs.scene_builder``): kind and seed.
SCENE_3D_PATTERN = re.compile(r"(relief|clutter)-(\d+)")
#: Default share of dead-leaves scenes among those ``Split.sample_scenes`` draws.
DEAD_LEAVES_SHARE = 0.75
#: Seeds at or above this are test seeds (scenes and starts); below, tune seeds.
TEST_SEED_START = 1_000_000
SEED_END = 2_000_000


@dataclass(frozen=True)
class Split:
    """One side: its photographs, procedural patterns, and dead-leaves and start seed ranges."""

    name: str
    photographs: tuple[str, ...]
    procedural: tuple[str, ...]
    dead_leaves_seeds: range
    start_seeds: range

    def scenes(self, dead_leaves: int = 4) -> tuple[str, ...]:
        """The split's scenes: its photographs and patterns, then ``dead_leaves`` grey and as
        many colour dead-leaves scenes from the start of its seed range."""
        if not (isinstance(dead_leaves, int) and 0 <= dead_leaves <= len(self.dead_leaves_seeds)):
            raise ValueError(
                f"dead_leaves must be an integer in [0, {len(self.dead_leaves_seeds)}], "
                f"got {dead_leaves!r}"
            )
        seeds = self.dead_leaves_seeds[:dead_leaves]
        return (
            *self.photographs,
            *self.procedural,
            *(f"dead-leaves-{s}" for s in seeds),
            *(f"dead-leaves-colour-{s}" for s in seeds),
        )

    def sample_scenes(
        self, rng: np.random.Generator, count: int, dead_leaves_share: float = DEAD_LEAVES_SHARE
    ) -> tuple[str, ...]:
        """``count`` scenes of the split drawn with ``rng``: each a dead-leaves scene (grey or
        colour at even odds, its seed uniform over the split's range) with probability
        ``dead_leaves_share``, else one of its photographs and patterns (uniform)."""
        if not (isinstance(count, int) and count >= 1):
            raise ValueError(f"scene count must be an integer >= 1, got {count!r}")
        named = self.photographs + self.procedural
        if not 0.0 <= dead_leaves_share <= 1.0 or (dead_leaves_share < 1.0 and not named):
            raise ValueError(
                f"dead_leaves_share must be in [0, 1] (1 for a split without photographs or "
                f"patterns), got {dead_leaves_share!r}"
            )
        seeds = self.dead_leaves_seeds
        scenes = []
        for _ in range(count):
            if rng.random() < dead_leaves_share:
                colour = "-colour" if rng.random() < 0.5 else ""
                scenes.append(f"dead-leaves{colour}-{int(rng.integers(seeds.start, seeds.stop))}")
            else:
                scenes.append(named[int(rng.integers(len(named)))])
        return tuple(scenes)

    def check_scenes(self, scenes: Sequence[str], what: str = "scene") -> None:
        """Raise if a named scene of ``scenes`` belongs to the other split (a user's file,
        of neither split, passes)."""
        for scene in scenes:
            side = split_of_scene(scene)
            if side is not None and side != self.name:
                raise ValueError(
                    f"{what} {scene!r} is a {side}-split scene: only {self.name}-split scenes "
                    f"(or a user's own images) are allowed here"
                )

    def start_seed(self, index: int) -> int:
        """The ``index``-th start seed of the split."""
        if not 0 <= index < len(self.start_seeds):
            raise ValueError(
                f"start index must be in [0, {len(self.start_seeds)}) for the {self.name} "
                f"split, got {index!r}"
            )
        return self.start_seeds[index]


def _side(reason: str) -> str:
    return reason.split(":")[0]


TUNE = Split(
    "tune",
    tuple(p for p, why in PHOTOGRAPH_REASONS.items() if _side(why) == "tune"),
    tuple(PROCEDURAL_TEXTURES),
    range(0, TEST_SEED_START),
    range(0, TEST_SEED_START),
)
TEST = Split(
    "test",
    tuple(p for p, why in PHOTOGRAPH_REASONS.items() if _side(why) == "test"),
    (),
    range(TEST_SEED_START, SEED_END),
    range(TEST_SEED_START, SEED_END),
)
SPLITS: dict[str, Split] = {"tune": TUNE, "test": TEST}


def get_split(name: str) -> Split:
    """The split called ``name`` (``"tune"`` or ``"test"``)."""
    if name not in SPLITS:
        raise ValueError(f"unknown split {name!r}: expected one of {', '.join(SPLITS)}")
    return SPLITS[name]


def split_of_scene(scene: str) -> str | None:
    """``"tune"`` or ``"test"`` for a scene of either split (a texture or a generated 3-D
    scene), None for any other (a user's file or array)."""
    match = NAME_PATTERN.fullmatch(scene) or SCENE_3D_PATTERN.fullmatch(scene)
    if match is not None:
        return "test" if int(match.group(2)) >= TEST_SEED_START else "tune"
    for split in SPLITS.values():
        if scene in split.photographs or scene in split.procedural:
            return split.name
    return None


def check_disjoint() -> None:
    """Raise if a scene, a dead-leaves seed or a start seed falls in both splits, or a
    photograph of the suite has no side."""
    sides = set(PHOTOGRAPH_REASONS)
    if sides != set(SKIMAGE_TEXTURES):
        raise ValueError(
            f"photographs without a side: {sorted(set(SKIMAGE_TEXTURES) - sides)}; "
            f"sides of unknown photographs: {sorted(sides - set(SKIMAGE_TEXTURES))}"
        )
    shared = set(TUNE.photographs + TUNE.procedural) & set(TEST.photographs + TEST.procedural)
    for name, a, b in (
        ("dead-leaves seeds", TUNE.dead_leaves_seeds, TEST.dead_leaves_seeds),
        ("start seeds", TUNE.start_seeds, TEST.start_seeds),
    ):
        if max(a.start, b.start) < min(a.stop, b.stop):
            shared.add(name)
    if shared:
        raise ValueError(f"the tune and test splits share {sorted(shared)}")
