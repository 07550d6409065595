"""Learned baselines: wrappers pass SB3's checker; each kind trains briefly, saves, reloads and
is evaluated by the harness like any controller; the untrained residual is its base controller;
the curriculum widens starts through the vector env; bad input gets clear errors."""

import functools
import json
import time
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env

from smm_gym.baselines.common import load_recipe, policy_class, training_env_kwargs
from smm_gym.baselines.dagger import make_teacher
from smm_gym.baselines.residual import (
    ResidualAction,
    ResidualGate,
    make_residual_env,
    zero_residual,
)
from smm_gym.baselines.sb3_policy import ResidualPolicy, SB3Policy, load
from smm_gym.baselines.train import train
from smm_gym.baselines.wrappers import make_training_env, servo_images
from smm_gym.evaluation.runner import TIMING_FIELDS, evaluate
from smm_gym.evaluation.splits import TEST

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
def test_training_wrappers_pass_sb3_check_env(env_id):
    env = make_training_env(env_id, image_size=(36, 36))
    check_env(env, warn=True)
    assert env.observation_space.shape == (36, 36, 3)  # current, desired, difference
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    resized = make_training_env(env_id, size=(36, 36), image_size=(40, 48))
    check_env(resized, warn=True)
    assert resized.observation_space.shape == (36, 36, 3)
    assert resized.unwrapped.observation_space["image"].shape[:2] == (40, 48)
    residual = make_residual_env(
        env_id, "pbvs", 0.3, ResidualGate(8.0), (36, 36), image_size=(40, 48)
    )
    check_env(residual, warn=True)
    assert residual.observation_space.shape == (36, 36, 3)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    overrides = {**TINY, "curriculum": {"scales": [0.5, 1.0], "threshold": 0.0}}
    start = time.perf_counter()
    path = train(
        "ppo",
        "Planar3DoF-v0",
        256,
        seed=3,
        n_envs=2,
        out_dir=out,
        progress_bar=False,
        overrides=overrides,
    )
    (out / "elapsed_s").write_text(str(time.perf_counter() - start))
    return path


def test_a_recipe_trains_on_the_pipeline_it_is_evaluated_on():
    """``render_size``: the training envs render at the leaderboard's size and the learning
    images are area-resized from those renders, exactly as ``SB3Policy`` does at test time."""
    recipe = load_recipe("ppo", "FreeCamera6DoF-v0")
    kwargs = training_env_kwargs(recipe)
    assert kwargs["image_size"] == tuple(recipe["render_size"]) == (100, 100)
    assert kwargs["size"] == tuple(recipe["image_size"])
    observation, _ = make_training_env("smm_gym/FreeCamera6DoF-v0", **kwargs).reset(seed=4)
    kwargs.pop("size")
    render, _ = gym.make("smm_gym/FreeCamera6DoF-v0", **kwargs).reset(seed=4)
    assert render["image"].shape[:2] == (100, 100)
    assert observation.shape == (*recipe["image_size"], 3)
    np.testing.assert_array_equal(observation, servo_images(render, tuple(recipe["image_size"])))


def test_goal_centred_policy_stops_exactly_at_the_goal_after_training(tmp_path):
    """``GoalCentredCnnPolicy``: after PPO updates (weights, biases and all moved) the
    deterministic action at the goal view is zero, elsewhere not; it saves and reloads."""
    from stable_baselines3 import PPO

    from smm_gym.baselines.goal_policy import goal_observation

    path = train(
        "ppo",
        "Planar3DoF-v0",
        128,
        seed=1,
        n_envs=2,
        out_dir=tmp_path,
        progress_bar=False,
        overrides={**TINY, "policy": "smm_gym.baselines.goal_policy.GoalCentredCnnPolicy"},
    )
    model = PPO.load(path, device="cpu")
    assert type(model.policy).__name__ == "GoalCentredCnnPolicy"
    env = make_training_env("smm_gym/Planar3DoF-v0", image_size=(36, 36))
    observation, _ = env.reset(seed=2)
    off_goal = observation.transpose(2, 0, 1)[None]
    import torch

    at_goal = goal_observation(torch.as_tensor(off_goal)).numpy()
    assert not np.array_equal(at_goal, off_goal)
    assert np.abs(model.predict(off_goal, deterministic=True)[0]).max() > 1e-6
    with torch.no_grad():  # any head: the zero is by construction, not by initialisation
        model.policy.action_net.bias.fill_(0.3)
        model.policy.action_net.weight.add_(0.1)
    assert np.all(model.predict(at_goal, deterministic=True)[0] == 0.0)


def test_short_training_run_saves_metadata_curve_and_curriculum(tiny_model, check_figure):
    out = tiny_model.parent
    metadata = json.loads((out / "model.json").read_text())
    assert metadata["algo"] == "ppo" and metadata["timesteps"] == 256 and metadata["seed"] == 3
    elapsed = float((out / "elapsed_s").read_text())  # the fixture's train() call, timed
    assert 0 < metadata["wall_time_s"] <= elapsed and metadata["recipe"]["n_steps"] == 64
    wall, rate = metadata["wall_time_s"], metadata["env_steps_per_s"]  # both rounded to 0.1
    assert 256 / (wall + 0.051) - 0.051 <= rate <= 256 / max(wall - 0.051, 1e-3) + 0.051
    # threshold 0: the curriculum widens at its first evaluation, then stays at the full range
    scales = [h["scale"] for h in metadata["curriculum"]]
    assert scales == [0.5, 1.0] and all(h["wall_s"] >= 0 for h in metadata["curriculum"])
    check_figure(out / "learning_curve.png")
    assert (out / "tensorboard").is_dir()


def test_keep_best_ships_the_best_full_range_evaluation(tmp_path):
    """``keep_best``: model.zip is the checkpoint of the best evaluation at the full start
    range (the latest of equals), the final model beside it."""
    overrides = {**TINY, "eval_freq": 64, "keep_best": True}
    overrides["curriculum"] = {"scales": [0.5, 1.0], "threshold": 0.0}
    path = train(
        "ppo",
        "Planar3DoF-v0",
        384,
        seed=2,
        n_envs=2,
        out_dir=tmp_path,
        progress_bar=False,
        overrides=overrides,
    )
    metadata = json.loads((tmp_path / "model.json").read_text())
    full = [h for h in metadata["curriculum"] if h["scale"] == 1.0]
    assert len(full) >= 3
    best = max(h["success"] for h in full)
    latest = [h for h in full if h["success"] == best][-1]
    assert metadata["checkpoint"] == latest
    assert (tmp_path / "final.zip").is_file() and not (tmp_path / "best.zip").exists()
    assert load(path).metadata["checkpoint"]["timesteps"] == latest["timesteps"]


def test_sac_trains_on_normalised_rewards_and_its_model_servos_in_the_harness(tmp_path):
    """SAC stores VecNormalize's original observations in its replay buffer: they must already
    be channels-first (a layout mismatch failed the first transition)."""
    overrides = {
        "image_size": [36, 36],
        "max_episode_steps": 20,
        "buffer_size": 500,
        "learning_starts": 32,
        "batch_size": 16,
        "eval_freq": 10_000,
        "eval_episodes": 1,
    }
    model = train(
        "sac",
        "Planar3DoF-v0",
        96,
        seed=0,
        out_dir=tmp_path,
        progress_bar=False,
        overrides=overrides,
    )
    assert json.loads((tmp_path / "model.json").read_text())["recipe"]["normalize_reward"]
    records = evaluate(f"sb3:{model}", "Planar3DoF-v0", "paper-table1", episodes=1, max_steps=5)
    assert records[0]["iterations"] == 5


def test_actions_scale_to_the_training_limits_never_beyond_the_envs(tiny_model, tmp_path):
    """model.json's velocity_limits say what an action of 1 meant in training."""
    metadata = json.loads((tiny_model.parent / "model.json").read_text())
    assert metadata["velocity_limits"] == pytest.approx([1.0, 1.0, np.pi / 2])
    (tmp_path / "model.zip").write_bytes(tiny_model.read_bytes())
    (tmp_path / "model.json").write_text(json.dumps({**metadata, "velocity_limits": [0.25] * 3}))
    policy = load(tmp_path / "model.zip")
    for env_limit, expected in ((1.0, [0.25, 0.25, 0.25]), (0.1, [0.1, 0.1, 0.25])):
        env = gym.make("smm_gym/Planar3DoF-v0", image_size=(36, 36), max_linear_velocity=env_limit)
        observation, info = env.reset(seed=0)
        policy.reset(observation, info)
        np.testing.assert_allclose(policy.limits, expected)
        action = policy.act(observation, info)
        np.testing.assert_allclose(action, policy._predict(observation) * policy.limits)


def test_a_replaced_model_is_never_served_its_predecessors_stored_episodes(tiny_model, tmp_path):
    """The results store keys a learned controller's episodes by its model file's digest."""
    from smm_gym.evaluation.results import read_records

    (tmp_path / "model.zip").write_bytes(tiny_model.read_bytes())
    meta = json.loads((tiny_model.parent / "model.json").read_text())
    (tmp_path / "model.json").write_text(json.dumps(meta))
    out, name = tmp_path / "r.jsonl", f"sb3:{tmp_path / 'model.zip'}"
    kwargs = {"episodes": 1, "max_steps": 3, "output": out}
    evaluate(name, "Planar3DoF-v0", "paper-table1", **kwargs)
    evaluate(name, "Planar3DoF-v0", "paper-table1", **kwargs)
    assert len(read_records(out)) == 1  # the same model: resumed
    (tmp_path / "model.json").write_text(json.dumps({**meta, "velocity_limits": [0.5] * 3}))
    evaluate(name, "Planar3DoF-v0", "paper-table1", **kwargs)
    records = read_records(out)
    assert len(records) == 2 and records[0]["config"] != records[1]["config"]


def test_a_model_file_loads_once_per_process_until_it_is_replaced(tmp_path, tiny_model):
    """Episodes of the same file share one loaded model; a file replaced in place is reloaded."""
    import os

    path = tmp_path / "model.zip"
    path.write_bytes(tiny_model.read_bytes())
    first, second = load(path), load(path)
    assert first.model is second.model
    other = train(
        "ppo",
        "Planar3DoF-v0",
        64,
        seed=5,
        n_envs=1,
        out_dir=tmp_path / "b",
        progress_bar=False,
        overrides={**TINY, "n_steps": 64},
    )
    path.write_bytes(other.read_bytes())
    os.utime(path, ns=(1, 1))  # a new version even where the clock does not move
    replaced = load(path)
    assert replaced.model is not first.model
    weights = [p.detach().numpy() for p in replaced.model.policy.parameters()]
    before = [p.detach().numpy() for p in first.model.policy.parameters()]
    assert any(not np.array_equal(a, b) for a, b in zip(weights, before, strict=True))


def test_saved_model_is_evaluated_by_the_harness_deterministically(tiny_model):
    def run():
        return evaluate(f"sb3:{tiny_model}", "Planar3DoF-v0", "paper-table1", max_steps=15)

    first, second = run(), run()
    assert len(first) == 5 and all(r["iterations"] == 15 or r["failure"] for r in first)
    strip = ("timestamp", *TIMING_FIELDS)
    assert [{k: v for k, v in r.items() if k not in strip} for r in first] == [
        {k: v for k, v in r.items() if k not in strip} for r in second
    ]


def test_dagger_student_learns_the_teachers_actions(tmp_path):
    short = {"rounds": 2, "epochs": 20, "eval_episodes": 1, "max_episode_steps": 20}
    short.update(image_size=[36, 36], finetune_timesteps=0)
    path = train(
        "dagger",
        "FreeCamera6DoF-v0",
        120,
        seed=0,
        out_dir=tmp_path,
        teacher="pbvs",
        overrides=short,
    )
    metadata = json.loads((tmp_path / "model.json").read_text())
    assert metadata["algo"] == "dagger" and metadata["teacher"] == "pbvs"
    for round_ in metadata["curriculum"]:  # the student explains most of the teacher's actions
        assert round_["loss"] < 0.5 * round_["label_variance"], round_
    student = load(path)
    assert isinstance(student, SB3Policy) and not isinstance(student, ResidualPolicy)
    records = evaluate(f"sb3:{path}", "FreeCamera6DoF-v0", "paper-table2", episodes=1, max_steps=5)
    assert records[0]["iterations"] == 5
    # a checkpoint a round, each loadable (the held-out curve after training)
    from smm_gym.baselines.held_out_curve import checkpoints

    kept = checkpoints(tmp_path)
    assert [steps for steps, _ in kept] == [60, 120]
    assert all(isinstance(load(p), SB3Policy) for _, p in kept)


def test_dagger_keep_best_saves_the_round_of_the_best_evaluation(tmp_path, monkeypatch):
    import copy

    import torch

    from smm_gym.baselines import dagger

    scripted, weights = iter([0.5, 1.0, 0.0]), []

    def evaluation(env_id, recipe, teacher, student, episodes, seed):
        weights.append(copy.deepcopy(student.model.policy.state_dict()))
        return next(scripted)

    monkeypatch.setattr(dagger, "held_out_success", evaluation)
    short = {"rounds": 3, "epochs": 2, "max_episode_steps": 10, "keep_best": True}
    short.update(image_size=[36, 36], finetune_timesteps=0)
    path = train(
        "dagger", "Planar3DoF-v0", 60, seed=0, out_dir=tmp_path, teacher="pbvs", overrides=short
    )
    assert json.loads((tmp_path / "model.json").read_text())["kept_round"] == 1
    saved = load(path).model.policy.state_dict()
    for name, tensor in saved.items():
        assert torch.equal(tensor, weights[1][name]), name
    assert any(not torch.equal(saved[n], weights[2][n]) for n in saved)  # not the last round


def test_ppo_fine_tuning_starts_from_the_dagger_student_and_continues_its_curve(tmp_path):
    """With a zero learning rate the fine-tuned model acts exactly as the DAgger student of the
    same seed (the weights are carried over, the shared CNN copied to the critic), whether the
    rounds run first or a saved student is read; the learning curve continues the rounds'
    through the critic's warm-up."""
    short = {"rounds": 2, "epochs": 2, "eval_episodes": 1, "max_episode_steps": 20}
    short.update(image_size=[36, 36], n_envs=2, n_steps=32, batch_size=64, eval_freq=64)
    short.update(learning_rate=0.0, critic_warmup_timesteps=64)
    runs = {}
    for name, finetune, source in (
        ("dagger", 0, None),
        ("both", 128, None),
        ("saved", 128, "dagger"),
    ):
        runs[name] = train(
            "dagger",
            "FreeCamera6DoF-v0",
            60,
            out_dir=tmp_path / name,
            progress_bar=False,
            overrides={**short, "finetune_timesteps": finetune},
            **({"from_student": tmp_path / source} if source else {}),
        )
    for name in ("both", "saved"):
        metadata = json.loads((tmp_path / name / "model.json").read_text())
        assert metadata["dagger_timesteps"] == 60 and metadata["timesteps"] == 60 + 64 + 128
        steps = [h["timesteps"] for h in metadata["curriculum"]]
        assert steps[:3] == [30, 60, 124] and len(steps) > 3 and steps == sorted(steps)
        assert metadata["curriculum"][2]["stage"] == "critic warm-up"
    assert json.loads((tmp_path / "saved" / "model.json").read_text())["from_student"]["run"]
    env = gym.make("smm_gym/FreeCamera6DoF-v0")
    observation, info = env.reset(seed=7)
    actions = []
    for path in runs.values():
        policy = load(path)
        policy.reset(observation, info)
        actions.append(policy.act(observation, info))
    np.testing.assert_array_equal(actions[0], actions[1])
    np.testing.assert_array_equal(actions[0], actions[2])
    assert np.abs(actions[0]).max() > 0
    again = functools.partial(train, "dagger", "FreeCamera6DoF-v0", 60, out_dir=tmp_path / "x")
    tuned = {**short, "finetune_timesteps": 128}
    with pytest.raises(ValueError, match=r"expected a dagger student on .* seed 1"):
        again(seed=1, overrides=tuned, from_student=tmp_path / "dagger")
    with pytest.raises(FileNotFoundError, match="no saved student in"):
        again(overrides=tuned, from_student=tmp_path / "none")
    with pytest.raises(ValueError, match="from_student needs a recipe with finetune_timesteps"):
        again(overrides={**short, "finetune_timesteps": 0}, from_student=tmp_path / "dagger")


def test_untrained_residual_acts_exactly_as_its_base(tmp_path):
    """The residual's action network starts at zero: deterministic actions are the base's."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    settings = {"env_id": "smm_gym/FreeCamera6DoF-v0", "base": "pbvs", "scale": 0.3}
    settings.update(
        gate=ResidualGate(8.0), size=(36, 36), image_size=(40, 48), max_episode_steps=20
    )
    venv = make_vec_env(make_residual_env, n_envs=1, env_kwargs=settings)
    model = PPO("CnnPolicy", venv, n_steps=64)
    zero_residual(model)
    model.save(tmp_path / "model.zip")
    meta = {"algo": "residual", "base": "pbvs", "residual_scale": 0.3, "residual_gate": 8.0}
    (tmp_path / "model.json").write_text(json.dumps(meta))
    factory = functools.partial(load, tmp_path / "model.zip", name="pbvs-residual")
    assert isinstance(factory(), ResidualPolicy)
    kwargs = {"max_steps": 12, "env_kwargs": {"image_size": (40, 48)}}
    with_residual = evaluate(factory, "FreeCamera6DoF-v0", "paper-table2", episodes=2, **kwargs)
    base = evaluate("pbvs", "FreeCamera6DoF-v0", "paper-table2", episodes=2, **kwargs)
    for a, b in zip(with_residual, base, strict=True):
        np.testing.assert_allclose(a["final_pose_error"], b["final_pose_error"], atol=1e-12)


def test_residual_training_records_the_deployed_gate(tmp_path):
    """The recipe's residual_dead_zone is the deployed gate's, training_dead_zone the trained."""
    overrides = {**TINY, "n_envs": 1, "eval_freq": 10_000, "residual_dead_zone": 2.5}
    path = train(
        "residual",
        "FreeCamera6DoF-v0",
        64,
        out_dir=tmp_path,
        base="pbvs",
        progress_bar=False,
        overrides={**overrides, "training_dead_zone": 1.0, "image_size": [36, 36]},
    )
    metadata = json.loads((tmp_path / "model.json").read_text())
    assert metadata["residual_dead_zone"] == 2.5 and metadata["training_dead_zone"] == 1.0
    policy = load(path)
    assert isinstance(policy, ResidualPolicy)
    assert policy.gate == ResidualGate(8.0, dead_zone=2.5)


def test_residual_gate_fades_out_and_is_zero_within_its_dead_zone():
    image = np.full((10, 10, 1), 100, np.uint8)

    def off_by(grey: int) -> dict[str, np.ndarray]:
        return {"image": image + grey, "desired_image": image}

    linear = ResidualGate(8.0)
    assert linear(off_by(0)) == 0.0
    assert linear(off_by(2)) == pytest.approx(0.25)
    assert linear(off_by(4)) == pytest.approx(0.5)
    assert linear(off_by(40)) == 1.0
    dead = ResidualGate(8.0, dead_zone=3.0)
    assert dead(off_by(2)) == 0.0 and dead(off_by(3)) == 0.0
    assert dead(off_by(4)) == pytest.approx(0.2)
    assert dead(off_by(8)) == 1.0
    with pytest.raises(
        ValueError, match=r"residual_dead_zone must be in \[0, residual_gate = 8.0\)"
    ):
        ResidualGate(8.0, dead_zone=8.0)
    with pytest.raises(ValueError, match="residual_gate must be a positive grey level, got 0"):
        ResidualGate(0)


def test_bad_input_gets_clear_errors(tiny_model, tmp_path):
    with pytest.raises(ValueError, match="unknown algorithm 'dqn': expected one of ppo"):
        train("dqn", "Planar3DoF-v0", 10)
    with pytest.raises(ValueError, match="no sac recipe for 'smm_gym/UR5Pursuit-v0'"):
        load_recipe("sac", "UR5Pursuit-v0")
    with pytest.raises(ValueError, match="unknown controller 'oracle'"):
        make_teacher("oracle", {})
    with pytest.raises(ValueError, match="teacher 'pbvs' reads privileged state"):
        make_teacher("pbvs", {"camera": None, "desired_depth": 1.0})
    for stateful in ("smm", "smm@c2f"):  # the adaptive law, a bandwidth schedule
        with pytest.raises(ValueError, match=f"teacher '{stateful}' remembers its own steps"):
            make_teacher(stateful, {})
    assert make_teacher("smm@lm-mean", {}).interaction == "mean"
    env = gym.make("smm_gym/Planar3DoF-v0", image_size=(36, 36))
    with pytest.raises(ValueError, match="unknown controller 'nope'"):
        ResidualAction(env, "nope", 0.3, ResidualGate(8.0))
    with pytest.raises(ValueError, match="residual_scale must be in"):
        ResidualAction(env, "smm", 2.0, ResidualGate(8.0))
    with pytest.raises(
        ValueError, match=r"recipe policy 'smm_gym\.nope\.Policy' cannot be imported"
    ):
        policy_class("smm_gym.nope.Policy")
    from stable_baselines3 import PPO

    from smm_gym.baselines.goal_policy import GoalCentredCnnPolicy

    with pytest.raises(ValueError, match=r"reads ServoImages observations .* got 2 channels"):
        two = gym.spaces.Box(0, 255, (36, 36, 2), np.uint8)  # current and desired only
        planar = make_training_env("smm_gym/Planar3DoF-v0", image_size=(36, 36))
        PPO(GoalCentredCnnPolicy, gym.wrappers.TransformObservation(planar, lambda o: o, two))
    with pytest.raises(FileNotFoundError, match="no saved model"):
        load(tmp_path / "missing.zip")
    corrupt = tmp_path / "corrupt.zip"
    with zipfile.ZipFile(corrupt, "w") as archive:
        archive.writestr("data", "not a model")
    with pytest.raises(ValueError, match="not a loadable PPO or SAC model"):
        load(corrupt)
    policy = load(tiny_model)  # trained on grey Planar3DoF images, 3 twist components
    six = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=(36, 36))
    with pytest.raises(ValueError, match="acts on 3 twist components, the env on 6"):
        policy.reset(*six.reset(seed=0))
    colour = gym.make("smm_gym/Planar3DoF-v0", image_size=(36, 36), channels=3)
    with pytest.raises(ValueError, match="trained on 1-channel images, the env gives 3"):
        policy.reset(*colour.reset(seed=0))


def test_rl_zoo_trains_the_same_agent(tmp_path):
    """The generated zoo hyperparameters train an agent the suite evaluates like its own."""
    pytest.importorskip("rl_zoo3")
    import subprocess
    import sys

    from smm_gym.baselines.zoo import zoo_hyperparams

    conf = tmp_path / "ppo.yml"
    hyper = zoo_hyperparams("ppo")
    hyper["smm_gym/Planar3DoF-v0"].update(n_envs=2, n_steps=64, batch_size=64)
    hyper["smm_gym/Planar3DoF-v0"]["env_kwargs"]["image_size"] = [36, 36]
    hyper["smm_gym/Planar3DoF-v0"]["env_wrapper"][1] = {
        "smm_gym.baselines.wrappers.ServoImages": {"size": [36, 36]}
    }
    conf.write_text(json.dumps(hyper))
    command = [sys.executable, "-m", "rl_zoo3.train", "--gym-packages", "smm_gym", "--algo"]
    command += ["ppo", "--env", "smm_gym/Planar3DoF-v0", "--conf-file", str(conf), "-n", "128"]
    command += ["--log-folder", str(tmp_path / "logs"), "--eval-freq", "-1", "--seed", "0"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    (model,) = (tmp_path / "logs").rglob("smm_gym-Planar3DoF-v0.zip")
    policy = load(model)
    assert policy._size == (36, 36) and policy._channels == 3  # ServoImages, as the suite's
    records = evaluate(f"sb3:{model}", "Planar3DoF-v0", "paper-table1", episodes=1, max_steps=5)
    assert records[0]["iterations"] == 5


def test_model_card_reports_spread_targets_and_reference():
    from smm_gym.baselines.model_card import card, summarise

    cell = "FreeCamera6DoF-v0/shells"
    per_seed = {
        s: {cell: {"episodes": 48, "precise": 0.0, "within_1cm": w, "near_within_1cm": w}}
        for s, w in ((0, 0.5), (1, 0.3), (2, 0.4))
    }
    summary = summarise(per_seed)
    assert summary[cell]["within_1cm"] == {"mean": pytest.approx(0.4), "min": 0.3, "max": 0.5}
    meta = {
        "algo": "ppo",
        "env": "smm_gym/FreeCamera6DoF-v0",
        "recipe": {"version": 5},
        "timesteps": 300000,
        "wall_time_s": 1200.0,
        "env_steps_per_s": 250.0,
        "seeds": {"0": {"wall_time_s": 1200.0, "timesteps": 300000}},
    }
    text = card("ppo-6dof", meta, per_seed, summary, 0)
    assert "40 % [30, 50]" in text and "missed by 30 points" in text and "seed 0: 20.0 min" in text
    reference = {cell: {"episodes": 48, "precise": 0.8, "within_1cm": 0.9, "near_within_1cm": 1.0}}
    text = card(
        "smm-residual",
        {**meta, "algo": "residual", "base": "smm@lm"},
        per_seed,
        summary,
        0,
        reference,
    )
    assert "`smm@lm` (reference) | 90 % | 80 % | 100 %" in text
    # precise 0 % against smm@lm's 80 % + 10: missed by 90; within 1 cm 40 % against 90 %
    assert "precise >= `smm@lm` + 10 points (90 %): 0 %, missed by 90 points." in text
    assert "within_1cm never below `smm@lm` (90 %): 40 %, missed by 50 points." in text


def test_model_card_pools_the_sides_and_states_the_gap():
    from smm_gym.baselines.model_card import card, cells, pooled, summarise

    sides = cells("posereg")
    assert [s for s in sides] == ["default", "tune", "test"]
    assert all(c[1].startswith("tune-shells-") for c in sides["tune"])
    assert {c[1].removeprefix("test-shells-") for c in sides["test"]} == set(TEST.scenes())

    def results(tune_hit: float, test_hit: float) -> dict:
        out = {}
        for side, hit in (("default", 1.0), ("tune", tune_hit), ("test", test_hit)):
            for k, (env, scenario, _) in enumerate(sides[side]):
                rate = hit if k else 0.0  # the first cell of a side fails: pooled by episodes
                out[f"{env}/{scenario}"] = {
                    "episodes": 10 if k else 30,
                    "precise": rate / 2,
                    "within_1cm": rate,
                }
        return out

    per_seed = {0: results(1.0, 0.5), 1: results(1.0, 0.7)}
    per_side = {s: pooled(r, sides) for s, r in per_seed.items()}
    n_test = len(sides["test"])
    assert per_side[0]["test"]["episodes"] == 30 + 10 * (n_test - 1)
    assert per_side[0]["test"]["within_1cm"] == pytest.approx(
        0.5 * 10 * (n_test - 1) / (30 + 10 * (n_test - 1))
    )
    summary = {**summarise(per_seed), **summarise(per_side)}
    meta = {
        "algo": "posereg",
        "env": "smm_gym/Planar3DoF-v0",
        "recipe": {"version": 3, "scenes": "tune", "scene_count": 512},
        "timesteps": 1000,
        "wall_time_s": 60.0,
        "env_steps_per_s": 20.0,
    }
    text = card("posereg", meta, per_seed, summary, 0, None, per_side)
    gap = summary["tune"]["within_1cm"]["mean"] - summary["test"]["within_1cm"]["mean"]
    assert f"Generalisation gap (tune minus test): {100 * gap:+.0f} points within 1 cm" in text
    test_mean = summary["test"]["within_1cm"]["mean"]
    assert f"test within_1cm >= 90 %: {100 * test_mean:.0f} %, missed by" in text
    assert "512 drawn from the tune split" in text


def test_student_card_checks_the_shipped_ppo_6dof_on_shared_cells(monkeypatch):
    from smm_gym.baselines import model_card

    shipped = model_card.peer_summary("ppo-6dof")  # the shipped card's held-out summary
    assert {"FreeCamera6DoF-v0/paper-table2", "FreeCamera6DoF-v0/shells"} <= set(shipped)
    cell = "FreeCamera6DoF-v0/shells"
    peer = {cell: {"within_1cm": {"mean": 0.9, "min": 0.8, "max": 1.0}}}
    monkeypatch.setattr(model_card, "peer_summary", lambda name: peer)
    per_seed = {s: {cell: {"episodes": 48, "precise": 0.1, "within_1cm": 0.8}} for s in (0, 1)}
    meta = {
        "algo": "dagger",
        "env": "smm_gym/FreeCamera6DoF-v0",
        "recipe": {"version": 1},
        "timesteps": 1000,
        "wall_time_s": 60.0,
        "env_steps_per_s": 20.0,
    }
    text = model_card.card("student-smm", meta, per_seed, model_card.summarise(per_seed), 0)
    assert "shells within_1cm >= `ppo-6dof`'s (90 %): 80 %, missed by 10 points." in text


def test_recard_adds_the_split_sides_of_the_shipped_seed(monkeypatch, tmp_path):
    import shutil

    from smm_gym.baselines import model_card
    from smm_gym.baselines.sb3_policy import MODELS

    for path in MODELS.glob("ppo_freecamera6dof*"):
        shutil.copyfile(path, tmp_path / path.name)
    before = json.loads((tmp_path / "ppo_freecamera6dof.json").read_text())["held_out"]
    monkeypatch.setattr(model_card, "MODELS", tmp_path)

    def fake(run, cells, workers=1):
        assert (run / "model.zip").read_bytes() == (
            tmp_path / "ppo_freecamera6dof.zip"
        ).read_bytes()
        return {
            f"{e}/{s}": {
                "episodes": 4,
                "precise": 0.0,
                "within_1cm": 0.25 if "tune" in s else 0.0,
                "near_episodes": 2,
                "near_within_1cm": 0.5 if "tune" in s else 0.0,
            }
            for e, s, _ in cells
        }

    monkeypatch.setattr(model_card, "cached_held_out", fake)
    target = model_card.recard("ppo-6dof", cache=tmp_path / "cache")
    text = target.with_suffix(".md").read_text()
    assert json.loads(target.with_suffix(".json").read_text())["held_out"] == before
    meta = json.loads((tmp_path / "ppo_freecamera6dof_sides.json").read_text())
    assert "the sides are of the shipped seed 0 alone" in text
    assert "Generalisation gap (tune minus test): +25 points within 1 cm" in text
    assert "test near_within_1cm >= 70 %: 0 %, missed by 70 points." in text
    assert meta["summary"]["test"]["seeds"] == 1
    cell = "FreeCamera6DoF-v0/shells"
    assert meta["summary"][cell]["seeds"] == 3
    assert meta["summary"][cell]["within_1cm"] == before["summary"][cell]["within_1cm"]
