"""Demonstrations as Minari datasets, and behaviour cloning from one."""

import json

import numpy as np
import pytest

pytest.importorskip("minari")
pytest.importorskip("torch")

import minari

from smm_gym.baselines.demos import INFO_KEYS, record_demos
from smm_gym.baselines.train import train
from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation import splits
from smm_gym.evaluation.harness import make_env


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """Two `smm` episodes on Planar3DoF-v0's tune split, in a fresh Minari root."""
    root = tmp_path_factory.mktemp("minari")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MINARI_DATASETS_PATH", str(root))
        yield record_demos("smm", "Planar3DoF-v0", "tune", 2, progress_bar=False).spec.dataset_id


def test_a_dataset_reloads_with_its_steps_images_and_metadata(demos):
    name = demos
    assert name == "smm_gym/planar3dof/smm-tune-v0"
    dataset = minari.load_dataset(name)
    meta = dataset.storage.metadata["smm_gym"]
    assert meta["controller"] == "smm" and meta["split"] == "tune" and meta["suite"]
    assert len(meta["controller_fingerprint"]) >= 12 and len(meta["source_digest"]) == 12
    assert dataset.total_episodes == 2 and len(meta["episodes"]) == 2
    for episode, recorded in zip(dataset.iterate_episodes(), meta["episodes"], strict=True):
        assert splits.split_of_scene(recorded["scene"]) == "tune"
        assert recorded["start_seed"] < splits.TEST_SEED_START
        steps = len(episode.actions)
        assert episode.observations["image"].shape == (steps + 1, 100, 100, 1)
        assert set(episode.infos) == set(INFO_KEYS) and episode.infos["pose_error"].shape == (
            steps + 1,
            6,
        )
        assert episode.terminations[-1] or episode.truncations[-1]
        # the first image is the env's own reset on that scene and seed, bit for bit
        env = make_env("Planar3DoF-v0", 10, texture=recorded["scene"])
        first, _ = env.reset(seed=recorded["start_seed"])
        np.testing.assert_array_equal(episode.observations["image"][0], first["image"])
        assert np.all(np.abs(episode.actions) <= env.action_space.high + 1e-6)
    with pytest.raises(ValueError, match="exists already"):
        record_demos("smm", "Planar3DoF-v0", "tune", 1, progress_bar=False)


def test_behaviour_cloning_trains_from_the_dataset_and_loads_as_a_controller(demos, tmp_path):
    name = demos
    tiny = {
        "epochs": 1,
        "eval_episodes": 1,
        "image_size": [36, 36],
        "n_steps": 64,
        "batch_size": 64,
    }
    path = train("bc", "Planar3DoF-v0", 20, out_dir=tmp_path, dataset=name, overrides=tiny)
    meta = json.loads(path.with_name("model.json").read_text())
    assert meta["algo"] == "bc" and meta["timesteps"] == 20 and meta["dataset"]["name"] == name
    assert meta["dataset"]["controller"] == "smm" and np.isfinite(meta["loss"])
    policy = make_controller(f"sb3:{path}")
    env = make_env("Planar3DoF-v0", 10)
    observation, info = env.reset(seed=0)
    policy.reset(observation, info)
    assert policy.act(observation, info).shape == (3,)
    with pytest.raises(ValueError, match="recorded on 'smm_gym/Planar3DoF-v0', not on"):
        train("bc", "FreeCamera6DoF-v0", 20, out_dir=tmp_path, dataset=name, overrides=tiny)
    with pytest.raises(ValueError, match="give its name"):
        train("bc", "Planar3DoF-v0", 20, out_dir=tmp_path)


def test_dagger_rounds_can_start_from_the_bc_student(demos, tmp_path):
    """With a zero learning rate the DAgger student ends with the BC student's weights, so
    they were carried over; a student of another env is refused by name."""
    import torch
    from stable_baselines3 import PPO

    small = {"image_size": [36, 36], "n_steps": 64, "batch_size": 64, "eval_episodes": 1}
    bc = train(
        "bc",
        "Planar3DoF-v0",
        20,
        out_dir=tmp_path / "bc",
        dataset=demos,
        overrides={**small, "epochs": 1, "max_episode_steps": 10},
    )
    short = {**small, "rounds": 1, "epochs": 1, "max_episode_steps": 10}
    path = train(
        "dagger",
        "Planar3DoF-v0",
        10,
        out_dir=tmp_path / "dagger",
        progress_bar=False,
        init_student=bc.parent,
        overrides={**short, "student_learning_rate": 0.0},
    )
    meta = json.loads(path.with_name("model.json").read_text())
    assert meta["init_student"]["algo"] == "bc" and meta["init_student"]["dataset"]["name"] == demos
    started, cloned = (PPO.load(p, device="cpu").policy.state_dict() for p in (path, bc))
    assert all(torch.equal(started[k], cloned[k]) for k in cloned)
    with pytest.raises(ValueError, match="expected a bc or dagger student on 'smm_gym/FreeCamera"):
        train(
            "dagger",
            "FreeCamera6DoF-v0",
            10,
            out_dir=tmp_path / "wrong",
            init_student=bc.parent,
            overrides=short,
        )
