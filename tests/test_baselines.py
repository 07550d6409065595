"""RL baselines: the wrapper passes SB3's checker, a short training run saves, reloads and is
evaluated by the harness like any controller, deterministically."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env

from smm_gym.baselines.sb3_policy import SB3Policy
from smm_gym.baselines.train import load_hyperparams, train
from smm_gym.baselines.wrappers import make_training_env
from smm_gym.evaluation import TIMING_FIELDS, evaluate

TINY = {
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 1,
    "eval_freq": 128,
    "eval_episodes": 2,
    "image_size": [36, 36],
    "max_episode_steps": 20,
}


@pytest.mark.parametrize("env_id", ["smm_gym/Planar3DoF-v0", "smm_gym/FreeCamera6DoF-v0"])
def test_training_wrapper_passes_sb3_check_env(env_id):
    env = make_training_env(env_id, image_size=(36, 36))
    check_env(env, warn=True)
    assert env.observation_space.shape == (36, 36, 3)  # current, desired, difference
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    path = train(
        "ppo",
        "Planar3DoF-v0",
        256,
        seed=3,
        n_envs=2,
        out_dir=out,
        progress_bar=False,
        overrides=TINY,
    )
    return path


def test_short_training_run_saves_metadata_and_curve(tiny_model):
    out = tiny_model.parent
    metadata = json.loads((out / "model.json").read_text())
    assert metadata["algo"] == "ppo" and metadata["timesteps"] == 256 and metadata["seed"] == 3
    assert metadata["hyperparams"]["n_steps"] == 64 and metadata["wall_time_s"] > 0
    assert (out / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "tensorboard").is_dir()


def test_saved_model_is_evaluated_like_any_controller(tiny_model):
    options = {"episodes": 2, "max_steps": 30}
    first = evaluate(f"sb3:{tiny_model}", "Planar3DoF-v0", "paper-table1", **options)
    again = evaluate(f"sb3:{tiny_model}", "Planar3DoF-v0", "paper-table1", **options)
    assert len(first) == 2 and first[0]["controller"] == f"sb3:{tiny_model}"
    strip = [{k: v for k, v in r.items() if k not in (*TIMING_FIELDS, "meta")} for r in first]
    strip2 = [{k: v for k, v in r.items() if k not in (*TIMING_FIELDS, "meta")} for r in again]
    assert strip == strip2  # deterministic evaluation for a given seed
    twist = np.array(first[0]["trajectory"]["twist"])
    assert twist.shape == (first[0]["iterations"], 3)
    assert np.all(np.abs(twist[:, :2]) <= 1.0) and np.all(np.abs(twist[:, 2]) <= np.pi / 2)


def test_policy_errors(tiny_model, tmp_path):
    with pytest.raises(FileNotFoundError, match="no saved model"):
        SB3Policy(tmp_path / "missing.zip")
    policy = SB3Policy(tiny_model)
    import gymnasium as gym

    env = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=(36, 36))
    obs, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="acts on 3 twist components"):
        policy.reset(obs, info)


def test_hyperparameter_files():
    params = load_hyperparams("ppo", "Planar3DoF-v0")
    assert params["version"] >= 1 and params["policy"] == "CnnPolicy"
    with pytest.raises(ValueError, match="algo"):
        load_hyperparams("dqn", "Planar3DoF-v0")
    with pytest.raises(ValueError, match="no sac hyperparameters"):
        load_hyperparams("sac", "UR5Pursuit-v0")
