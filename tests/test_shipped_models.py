"""The learned baselines that ship: each loads, acts in bounds, and replays its recorded
episode (``tests/record_shipped_episodes.py``); ``smm-gym train`` runs through the CLI."""

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from record_shipped_episodes import EPISODES, FIELDS, OUT, outcome

from smm_gym.baselines.sb3_policy import MODELS, SHIPPED
from smm_gym.cli import main
from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation.harness import make_env, reset_info

RECORDED = json.loads(OUT.read_text())


def test_every_shipped_model_has_a_recorded_episode():
    assert {c for c, _, _ in EPISODES} == set(SHIPPED) == set(RECORDED)
    assert all((MODELS / SHIPPED[name][0]).exists() for name in SHIPPED)


@pytest.mark.parametrize("name, env_id, scenario", EPISODES)
def test_a_shipped_model_takes_a_step_in_bounds(name, env_id, scenario):
    env = make_env(env_id, 10)
    observation, info = env.reset(seed=0)
    policy = make_controller(name)
    policy.reset(observation, reset_info(env, info))
    action = np.asarray(policy.act(observation, info))
    space = env.action_space
    assert action.shape == space.shape and np.all(np.isfinite(action))
    assert np.all(action >= space.low - 1e-9) and np.all(action <= space.high + 1e-9)
    assert np.abs(action).max() > 0  # off the goal, a trained policy moves


@pytest.mark.parametrize("name, env_id, scenario", EPISODES)
def test_a_shipped_model_replays_its_recorded_episode(name, env_id, scenario):
    recorded = RECORDED[name]
    assert (recorded["env"], recorded["scenario"]) == (env_id, scenario)
    replayed = outcome(name, env_id, scenario)
    for field in FIELDS:
        expected = recorded[field]
        if isinstance(expected, float):
            assert replayed[field] == pytest.approx(expected, rel=1e-6, abs=1e-9), field
        else:
            assert replayed[field] == expected, field


def test_smm_gym_train_runs_through_the_cli(tmp_path, capsys):
    out = tmp_path / "run"
    tiny = {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "eval_freq": 64, "eval_episodes": 1}
    tiny.update(image_size=[36, 36], max_episode_steps=10)
    argv = ["train", "--algo", "ppo", "--env", "Planar3DoF-v0", "--timesteps", "64"]
    argv += ["--n-envs", "2", "--seed", "5", "--out", str(out), "--no-progress"]
    for key, value in tiny.items():
        argv += ["--recipe-arg", f"{key}={json.dumps(value)}"]
    assert main(argv) == 0
    model = out / "model.zip"
    assert f"saved {model}" in capsys.readouterr().out
    metadata = json.loads((out / "model.json").read_text())
    assert metadata["timesteps"] == 64 and metadata["seed"] == 5
    assert {k: metadata["recipe"][k] for k in tiny} == tiny
    policy = make_controller(f"sb3:{model}")
    env = gym.make("smm_gym/Planar3DoF-v0", image_size=(36, 36))
    observation, info = env.reset(seed=1)
    policy.reset(observation, info)
    assert policy.act(observation, info).shape == (3,)
    assert main([*argv[:2], "sac", *argv[3:], "--recipe-arg", "nonsense"]) == 2
