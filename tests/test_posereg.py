"""The pose-regression servo: training pairs, a short training run through the CLI's entry
point, the saved model as a harness controller, the PBVS law on its prediction, bad input."""

import json

import numpy as np
import pytest

pytest.importorskip("torch")

from smm_gym.baselines.common import env_kwargs
from smm_gym.baselines.posereg import (
    PoseRegressionServo,
    build_net,
    prepare,
    render_pairs,
    sample_offsets,
)
from smm_gym.baselines.train import train
from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation import splits
from smm_gym.evaluation.harness import make_env
from smm_gym.evaluation.runner import evaluate
from smm_gym.geometry import make_pose


def test_offsets_fill_the_box_on_the_env_axes_and_lookat_ones_face_the_centre():
    box = np.array([0.3, 0.3, 0.1, np.radians(5), np.radians(5), np.radians(20)])
    rng = np.random.default_rng(0)
    offsets = sample_offsets(rng, 2000, box, 0.01)
    assert np.all(np.abs(offsets) <= box) and np.all(np.abs(offsets).max(0) > 0.9 * box)
    # log-uniform scale: a quarter of the offsets within 3.5 % of the box
    assert 0.15 < np.mean(np.abs(offsets / box).max(1) < 0.035) < 0.35
    planar = sample_offsets(rng, 50, box * [1, 1, 0, 0, 0, 1], 0.01, lookat_fraction=1.0)
    assert np.all(planar[:, 2:5] == 0)
    lookat = sample_offsets(rng, 50, box, 0.01, lookat_fraction=1.0, depth=2.0)
    for offset in lookat:
        pose = make_pose(offset[:3], offset[3:])
        axis_hit = pose[:3, 3] + pose[:3, 2] * (2.0 - pose[2, 3]) / pose[2, 2]
        np.testing.assert_allclose(axis_hit[:2], 0.0, atol=1e-9)


@pytest.mark.parametrize("architecture", ["siamese", "stacked"])
def test_both_networks_take_one_desired_image_or_one_per_pair(architecture):
    import torch

    torch.manual_seed(0)
    net = build_net(32, 3, architecture)
    current, desired = torch.rand(4, 1, 32, 32), torch.rand(1, 1, 32, 32)
    with torch.no_grad():
        once = net(current, desired, net.encode_desired(desired))
        each = net(current, desired.expand(4, -1, -1, -1))
        other = net(current, torch.rand(4, 1, 32, 32))
    np.testing.assert_allclose(once, each, atol=1e-6)
    assert once.shape == (4, 3)
    assert not torch.allclose(once, other)  # the desired image matters
    with pytest.raises(ValueError, match="unknown posereg architecture 'unet'"):
        build_net(32, 3, "unet")


def test_network_input_is_grey_resampled_and_centred():
    image = np.full((100, 100, 3), 255, np.uint8)
    x = prepare(image, 32)
    assert x.shape == (1, 32, 32) and x.dtype == np.float32
    np.testing.assert_allclose(x, 0.5)


@pytest.fixture(scope="module")
def tiny_posereg(tmp_path_factory):
    """A network trained for one epoch on 400 pairs of Planar3DoF-v0 (seconds)."""
    out = tmp_path_factory.mktemp("posereg")
    path = train(
        "posereg",
        "Planar3DoF-v0",
        400,
        seed=3,
        out_dir=out,
        progress_bar=False,
        recipe_overrides={"epochs": 1, "eval_episodes": 1, "image_size": 32, "scene_count": 2},
    )
    return path


def test_training_on_the_tune_split_renders_no_test_scene_and_no_test_start(recorded, tmp_path):
    """Every texture the run loads and every reset seed it draws, training pairs and learning
    curve alike, are of the tune split."""
    textures, seeds = recorded
    path = train(
        "posereg",
        "Planar3DoF-v0",
        30,
        seed=4,
        out_dir=tmp_path,
        progress_bar=False,
        recipe_overrides={"epochs": 1, "eval_episodes": 2, "image_size": 32, "scene_count": 3},
    )
    meta = json.loads(path.with_suffix(".json").read_text())
    assert len(meta["scenes"]) == 3 and len(meta["eval_scenes"]) == 2
    assert set(meta["scenes"] + meta["eval_scenes"]) <= set(textures)
    assert all(splits.split_of_scene(t) == "tune" for t in textures)
    assert seeds and all(s is not None and s < splits.TEST_SEED_START for s in seeds)


def test_domain_randomisation_perturbs_the_training_views_only(tmp_path):
    """``randomize`` puts the env's lighting and noise on every training view (the labels and
    the desired image stay clean); the same generator seed gives the same views."""
    env = make_env("Planar3DoF-v0", 5, perturbations=("lighting", "noisy"))
    observation, _ = env.reset(seed=0)
    offsets = np.zeros((4, 6))
    offsets[:, 0] = np.linspace(0.0, 0.1, 4)
    clean, labels = render_pairs(env, offsets, 32, [0, 1, 5])
    noisy, noisy_labels = render_pairs(env, offsets, 32, [0, 1, 5], np.random.default_rng(1))
    again, _ = render_pairs(env, offsets, 32, [0, 1, 5], np.random.default_rng(1))
    np.testing.assert_array_equal(labels, noisy_labels)
    np.testing.assert_array_equal(noisy, again)
    assert np.abs(noisy - clean).mean() > 0.5 / 255  # more than rounding
    np.testing.assert_array_equal(
        observation["desired_image"], env.unwrapped.render_view(env.unwrapped.desired_pose)
    )
    with pytest.raises(ValueError, match="recipe randomize must be a list of 'lighting', 'noisy'"):
        train(
            "posereg",
            "Planar3DoF-v0",
            10,
            out_dir=tmp_path,
            recipe_overrides={"randomize": ["fog"]},
        )
    assert env_kwargs({"image_size": [8, 8], "max_episode_steps": 5, "randomize": ["noisy"]})[
        "perturbations"
    ] == ("noisy",)


def test_a_recipe_naming_a_test_scene_is_refused(tmp_path):
    with pytest.raises(ValueError, match="recipe scene 'text' is a test-split scene"):
        train(
            "posereg",
            "Planar3DoF-v0",
            10,
            out_dir=tmp_path,
            recipe_overrides={"scenes": ["camera", "text"]},
        )
    with pytest.raises(ValueError, match="recipe scenes must be"):
        train("posereg", "Planar3DoF-v0", 10, out_dir=tmp_path, recipe_overrides={"scenes": 3})


def test_training_saves_weights_metadata_and_curve(tiny_posereg, check_figure):
    meta = json.loads(tiny_posereg.with_suffix(".json").read_text())
    assert meta["algo"] == "posereg" and meta["axes"] == ["vx", "vy", "wz"]
    assert meta["recipe"]["epochs"] == 1 and meta["timesteps"] == 400
    # one evaluation episode: its success rate is 0 or 1, nothing between
    assert len(meta["history"]) == 1 and meta["history"][0]["success"] in (0.0, 1.0)
    check_figure(tiny_posereg.parent / "learning_curve.png")
    assert not list(tiny_posereg.parent.glob("*.tmp"))
    # the epoch's checkpoint, with its metadata: a loadable model for the held-out curve
    checkpoint = tiny_posereg.parent / "checkpoints" / "step_400.pt"
    assert checkpoint.read_bytes() == tiny_posereg.read_bytes()
    assert isinstance(make_controller(f"sb3:{checkpoint}"), PoseRegressionServo)


def test_saved_model_is_a_harness_controller_acting_pbvs_on_its_prediction(tiny_posereg):
    policy = make_controller(f"sb3:{tiny_posereg}")
    assert isinstance(policy, PoseRegressionServo) and not policy.privileged
    env = make_env("Planar3DoF-v0", 5)
    observation, info = env.reset(seed=0)
    policy.reset(observation, info)
    error = policy.predict(observation)
    assert error.shape == (6,) and np.all(error[2:5] == 0)
    action = policy.act(observation, info)
    expected = -policy.gain * np.array(
        [*(make_pose((0, 0, 0), error[3:])[:3, :3].T @ error[:3])[:2], error[5]]
    )
    scale = max(1.0, float(np.max(np.abs(expected) / info["velocity_limits"])))
    np.testing.assert_allclose(action, expected / scale, rtol=1e-6)
    records = evaluate(f"sb3:{tiny_posereg}", "Planar3DoF-v0", "paper-table1", episodes=1)
    again = evaluate(f"sb3:{tiny_posereg}", "Planar3DoF-v0", "paper-table1", episodes=1)
    assert records[0]["final_pose_error"] == again[0]["final_pose_error"]


def test_bad_input(tiny_posereg, tmp_path):
    with pytest.raises(ValueError, match="unknown posereg recipe keys \\['epoch'\\]"):
        train("posereg", "Planar3DoF-v0", 10, out_dir=tmp_path, recipe_overrides={"epoch": 1})
    with pytest.raises(ValueError, match="no posereg recipe for 'smm_gym/UR5Tabletop-v0'"):
        train("posereg", "UR5Tabletop-v0", 10, out_dir=tmp_path)
    with pytest.raises(ValueError, match="gain"):
        PoseRegressionServo(tiny_posereg, gain=0.0)
    with pytest.raises(FileNotFoundError, match="no saved model"):
        PoseRegressionServo(tmp_path / "missing.pt")
    env = make_env("FreeCamera6DoF-v0", 5)
    observation, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="trained on the axes \\('vx', 'vy', 'wz'\\)"):
        PoseRegressionServo(tiny_posereg).reset(observation, info)


@pytest.mark.parametrize(
    ("name", "env_id", "scenario"),
    [
        ("posereg", "Planar3DoF-v0", "paper-table1"),
        ("posereg-6dof", "FreeCamera6DoF-v0", "shells"),
    ],
)
def test_shipped_models_servo_held_out_starts(name, env_id, scenario):
    """The shipped seeds end their first held-out starts within 1 cm and 1 deg (their cards:
    baselines/models/posereg_*.md)."""
    records = evaluate(name, env_id, scenario, episodes=2, max_steps=400)
    assert all(r["success_1cm"] for r in records), [r["final_translation_error"] for r in records]
