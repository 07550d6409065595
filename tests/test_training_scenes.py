"""Every recipe trains on the tune split's scenes when it says so, and never renders a
test-split scene or start: tiny runs of each algorithm record every texture loaded and every
reset seed drawn (training envs and learning-curve envs alike)."""

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("torch")

from smm_gym.baselines.train import train
from smm_gym.baselines.wrappers import SceneSampler
from smm_gym.evaluation import splits

SMALL = {"image_size": [36, 36], "max_episode_steps": 10, "eval_episodes": 2}
SCENES = {"scenes": "tune", "scene_count": 3}
RUNS = {
    "ppo": ("Planar3DoF-v0", {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "eval_freq": 32}),
    "dagger": ("FreeCamera6DoF-v0", {"rounds": 1, "epochs": 1, "finetune_timesteps": 0}),
    "residual": (
        "FreeCamera6DoF-v0",
        {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "eval_freq": 32, "n_envs": 2},
    ),
}


@pytest.mark.parametrize("algo", sorted(RUNS))
def test_training_on_the_tune_split_renders_no_test_scene_and_no_test_start(
    algo, recorded, tmp_path
):
    env_id, budget = RUNS[algo]
    path = train(
        algo,
        env_id,
        64,
        out_dir=tmp_path,
        progress_bar=False,
        overrides={**SMALL, **SCENES, **budget},
        **({"base": "pbvs"} if algo == "residual" else {}),
        **({"teacher": "pbvs"} if algo == "dagger" else {}),
    )
    textures, seeds = recorded
    meta = json.loads(path.with_name("model.json").read_text())
    assert len(meta["scenes"]) == 3 and meta["eval_scenes"]
    assert set(textures) <= set(meta["scenes"]) | set(meta["eval_scenes"])
    assert len(set(textures) & set(meta["scenes"])) >= 2  # more than one training scene ran
    assert all(splits.split_of_scene(t) == "tune" for t in textures)
    assert all(s is not None and s < splits.TEST_SEED_START for s in seeds)


def test_a_scene_sampler_draws_scenes_from_the_reset_seed():
    def make(scene):
        return gym.make("smm_gym/Planar3DoF-v0", texture=scene, image_size=(24, 24))

    scenes = ("coffee", "brick", "grass")

    def episodes(seed):
        env = SceneSampler(make, scenes)
        out = [env.reset(seed=seed)]
        out += [env.reset() for _ in range(5)]
        return [(info["scene"], obs["image"]) for obs, info in out]

    first, again = episodes(3), episodes(3)
    assert [s for s, _ in first] == [s for s, _ in again]
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(first, again, strict=True))
    assert len({s for s, _ in first}) > 1
    with pytest.raises(ValueError, match="at least one scene"):
        SceneSampler(make, ())
    # a cache of one env rebuilds each scene it draws again: the same episodes
    small = SceneSampler(make, scenes, cache=1)
    out = [small.reset(seed=3)] + [small.reset() for _ in range(5)]
    assert [info["scene"] for _, info in out] == [s for s, _ in first]
    assert all(np.array_equal(o["image"], a) for (o, _), (_, a) in zip(out, first, strict=True))
    assert len(small._envs) == 1
