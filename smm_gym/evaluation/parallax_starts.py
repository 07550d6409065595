"""The parallax-occlusion starts of the 3-D clutter scenes, stored in ``parallax_starts.json``.

A start qualifies when a foreground object (the clutter's post or another object) hides at
least ``MIN_HIDDEN`` of the desired view's surface pixels from it (``hidden_fraction``), while
``MIN_VISIBLE`` of the desired view stays in its image and the camera touches nothing.
Candidates are offsets in the desired camera frame, uniform in +-``TRANSLATION`` m and
+-``ROTATION_DEG`` deg (R = Rx Ry Rz), drawn from a generator seeded by the scene's seed; the
first ``PER_SCENE`` that qualify are kept. Each split's set holds the first
``SCENES_PER_SPLIT`` clutter scenes, by seed from the split's first, with that many
qualifying starts among ``CANDIDATES``. Rebuild with
``python -m smm_gym.evaluation.parallax_starts`` (deterministic).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: The stored starts: split -> scene -> list of (tx, ty, tz m, rx, ry, rz deg) offsets.
STARTS_FILE = Path(__file__).with_name("parallax_starts.json")
SCENES_PER_SPLIT = {"tune": 2, "test": 4}
MIN_HIDDEN, MIN_VISIBLE = 0.2, 0.5
TRANSLATION, ROTATION_DEG = 0.4, 15.0
PER_SCENE, CANDIDATES = 4, 2000


def search(scene: str) -> list[tuple[float, ...]]:
    """The first ``PER_SCENE`` qualifying offsets of ``scene``, or fewer if its candidates
    run out."""
    from smm_gym.envs.free_camera_scene import FreeCamera6DoFSceneEnv
    from smm_gym.envs.scene_builder import NAME_PATTERN
    from smm_gym.geometry import make_pose_euler

    env = FreeCamera6DoFSceneEnv(scene=scene)
    _, info = env.reset(seed=0)
    wTd = info["desired_camera_pose"]
    rng = np.random.default_rng([int(NAME_PATTERN.fullmatch(scene).group(2)), 0xA11A])
    found: list[tuple[float, ...]] = []
    for _ in range(CANDIDATES):
        t = rng.uniform(-TRANSLATION, TRANSLATION, 3)
        angles = rng.uniform(-ROTATION_DEG, ROTATION_DEG, 3)
        wTc = wTd @ make_pose_euler(t, angles)
        if env._target(wTc) < MIN_VISIBLE or env._workspace_failure(wTc) is not None:
            continue
        if env.hidden_fraction(wTc) >= MIN_HIDDEN:
            found.append(tuple(round(float(x), 6) for x in (*t, *angles)))
            if len(found) == PER_SCENE:
                break
    return found


def split_starts(split: str) -> dict[str, list[tuple[float, ...]]]:
    """The split's parallax set: scene -> offsets."""
    from smm_gym.evaluation.splits import get_split

    starts: dict[str, list[tuple[float, ...]]] = {}
    seed = get_split(split).start_seeds.start
    while len(starts) < SCENES_PER_SPLIT[split]:
        offsets = search(f"clutter-{seed}")
        if len(offsets) == PER_SCENE:
            starts[f"clutter-{seed}"] = offsets
        seed += 1
    return starts


def load() -> dict[str, dict[str, list[tuple[float, ...]]]]:
    """The stored starts: split -> scene -> offsets."""
    data = json.loads(STARTS_FILE.read_text())
    return {
        split: {scene: [tuple(o) for o in offsets] for scene, offsets in scenes.items()}
        for split, scenes in data.items()
    }


def main() -> None:
    starts = {split: split_starts(split) for split in SCENES_PER_SPLIT}
    temporary = STARTS_FILE.with_suffix(".tmp")
    temporary.write_text(json.dumps(starts, indent=1) + "\n")
    temporary.replace(STARTS_FILE)
    for split, scenes in starts.items():
        print(f"{split}: {', '.join(scenes)} ({PER_SCENE} starts each)")
    print(f"wrote {STARTS_FILE}")


if __name__ == "__main__":
    main()
