"""The scenes a learned baseline trains on: the env's default, or scenes of the tune split.

A recipe's ``scenes`` key says which:
- ``"default"`` (or absent): the env's own scene (``camera`` unless ``env_kwargs`` names one);
- ``"tune"``: ``scene_count`` scenes drawn from the tune split with the run's seed
  (``Split.sample_scenes``: a ``dead_leaves_share`` of fresh dead-leaves seeds, the rest the
  tune photographs and patterns);
- a list of texture names or image paths, each checked to be of the tune split or of neither.

No test-split scene is ever a training scene: a named one is refused with its name. The
learning-curve episodes run on ``eval_scenes(recipe, seed)``: tune-split scenes drawn apart
from the training ones, from start seeds of the tune split (``EVAL_SEED``).

Domain randomisation is the recipe's ``randomize``: a list of the envs' own perturbations of
the current view (``"lighting"``: gain and bias drift and moving light spots; ``"noisy"``:
Gaussian sensor noise; ``envs.textured_plane_env``), applied to every training view and
never to the desired image (``randomization``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from smm_gym.evaluation.splits import DEAD_LEAVES_SHARE, TEST_SEED_START, TUNE

#: Seeds of the learning curves' episodes start here: tune-split start seeds (the test split's
#: begin at ``splits.TEST_SEED_START``), far from the training seeds.
EVAL_SEED = TEST_SEED_START - 100_000

#: The perturbations a recipe's ``randomize`` may name.
RANDOMIZATIONS = ("lighting", "noisy")

#: Offset of the generator that draws the learning curve's scenes from the training ones'.
EVAL_STREAM = 7919


def _draw(recipe: dict[str, Any], seed: int, count: int, stream: int) -> tuple[str, ...]:
    rng = np.random.default_rng([int(seed), stream])
    return TUNE.sample_scenes(rng, count, float(recipe.get("dead_leaves_share", DEAD_LEAVES_SHARE)))


def training_scenes(recipe: dict[str, Any], seed: int) -> tuple[str | None, ...]:
    """The recipe's training scenes for the run of ``seed`` (``None``: the env's default)."""
    spec = recipe.get("scenes", "default")
    if spec == "default":
        texture = recipe.get("env_kwargs", {}).get("texture")
        if texture is not None:
            TUNE.check_scenes([texture], "recipe texture")
        return (texture,)
    if spec == "tune":
        count = recipe.get("scene_count")
        if not (isinstance(count, int) and count >= 1):
            raise ValueError(f"a recipe with scenes = 'tune' needs scene_count >= 1, got {count!r}")
        return _draw(recipe, seed, count, 0)
    if isinstance(spec, list) and spec and all(isinstance(s, str) for s in spec):
        TUNE.check_scenes(spec, "recipe scene")
        return tuple(spec)
    raise ValueError(
        f"recipe scenes must be 'default', 'tune' or a list of scene names, got {spec!r}"
    )


def eval_scenes(recipe: dict[str, Any], seed: int, count: int) -> tuple[str | None, ...]:
    """``count`` scenes of the learning-curve episodes: the default scene for a recipe trained
    on it, else tune-split scenes drawn on their own stream (not the training draw)."""
    if recipe.get("scenes", "default") == "default":
        return training_scenes(recipe, seed) * count
    return _draw(recipe, seed, count, EVAL_STREAM)


def randomization(recipe: dict[str, Any]) -> tuple[str, ...]:
    """The recipe's domain randomisation: perturbation names of ``RANDOMIZATIONS``."""
    names = recipe.get("randomize", [])
    if not (isinstance(names, list) and all(n in RANDOMIZATIONS for n in names)):
        raise ValueError(
            f"recipe randomize must be a list of {', '.join(map(repr, RANDOMIZATIONS))}, "
            f"got {names!r}"
        )
    return tuple(names)


def scene_metadata(scenes: tuple, curve: tuple) -> dict[str, Any]:
    """The model card's record of the training and learning-curve scenes (none: the env's
    own scene)."""
    if tuple(scenes) == (None,):
        return {}
    return {"scenes": list(scenes), "eval_scenes": list(dict.fromkeys(curve))}


def training_seed(rng: np.random.Generator) -> int:
    """A fresh episode seed for training: a tune-split start seed below ``EVAL_SEED``."""
    return int(rng.integers(EVAL_SEED))
