"""One battery over every registered id: API checkers, determinism, pickling, invariants."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import smm_gym
from smm_gym.geometry import make_pose, make_pose_euler

SMALL = {"image_size": (40, 48)}  # fast, and not square, so axes cannot be swapped unseen


def is_plane_env(env_id: str) -> bool:
    """Whether ``env_id`` is a textured-plane env (a ``texture`` argument)."""
    return "UR5" not in env_id and "Scene" not in env_id


def make(env_id, **kwargs):
    return gym.make(env_id, **{**SMALL, **kwargs})


def rollout(env, seed, steps=5):
    obs, info = env.reset(seed=seed)
    frames, infos = [obs], [info]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        action = rng.uniform(env.action_space.low, env.action_space.high) * 0.2
        obs, reward, _, _, info = env.step(action)
        frames.append(obs)
        infos.append({**info, "reward": reward})
    return frames, infos


def assert_same_rollout(a, b):
    for fa, fb in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(fa["image"], fb["image"])
        np.testing.assert_array_equal(fa["desired_image"], fb["desired_image"])
    for ia, ib in zip(a[1], b[1], strict=True):
        np.testing.assert_array_equal(ia["camera_pose"], ib["camera_pose"])
        assert ia.get("reward") == ib.get("reward")


def test_env_ids_are_registered():
    assert len(smm_gym.ENV_IDS) == 13  # 8 textured-plane ids, 3 UR5 ids, 2 3-D scene ids
    for env_id in smm_gym.ENV_IDS:
        assert env_id in gym.registry and env_id.startswith("smm_gym/")


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_gymnasium_checker(env_id):
    env = make(env_id)
    gym_check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_sb3_checker(env_id):
    """SB3's checker passes with one warning only: the actions are in physical units (m/s,
    rad/s), not a symmetric normalised box (the RL baselines rescale them with a wrapper)."""
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_env_checker.check_env(make(env_id).unwrapped, warn=True)
    messages = [str(w.message) for w in caught]
    assert any("symmetric and normalized" in m for m in messages), messages
    assert all("symmetric and normalized" in m for m in messages), messages


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_same_seed_same_episode(env_id):
    assert_same_rollout(rollout(make(env_id), 3), rollout(make(env_id), 3))


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_an_episode_does_not_depend_on_the_episodes_before(env_id):
    """A reused env (the harness's workers keep theirs) replays a seed exactly, whatever it
    rendered before (the renderer's caches hold nothing that changes an image). On the smooth
    ``moon`` at 100x100 smm-gym 0.2.0's first-sight render path differed in 8-bit images."""
    textured = {"texture": "moon"} if is_plane_env(env_id) else {}
    env = make(env_id, image_size=(100, 100), **textured)
    first = rollout(env, 3)
    rollout(env, 4)
    assert_same_rollout(first, rollout(env, 3))


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_randomized_starts_and_informative_observations(env_id):
    env = make(env_id)
    starts = [env.reset(seed=s)[1]["camera_pose"] for s in range(4)]
    assert all(not np.allclose(starts[0], s) for s in starts[1:])
    obs, info = env.reset(seed=5)
    assert obs["image"].std() > 5 and obs["desired_image"].std() > 5
    assert info["visible_fraction"] >= 0.5
    assert not np.array_equal(obs["image"], obs["desired_image"])


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_pickle_round_trip(env_id):
    env = make(env_id)
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    action = env.action_space.sample() * 0.1
    a, b = env.step(action), clone.step(action)
    np.testing.assert_array_equal(a[0]["image"], b[0]["image"])
    assert a[1] == b[1]


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_info_keys_and_render(env_id):
    env = make(env_id, render_mode="rgb_array")
    _, info = env.reset(seed=0)
    for key in (
        "camera_pose",
        "desired_camera_pose",
        "pose_error",
        "translation_error",
        "rotation_error",
        "visible_fraction",
        "is_success",
        "failure",
        "camera",
        "desired_depth",
    ):
        assert key in info
    if env_id.startswith("smm_gym/UR5"):
        assert 0.15 < info["desired_depth"] < 0.7  # median depth of the target objects
        assert info["joint_positions"].shape == (6,) and info["landmarks"].shape[1] == 3
    elif "Scene" in env_id:
        depth_map = info["desired_depth_map"]
        assert depth_map.shape == (40, 48) and depth_map.dtype == np.float32
        assert info["desired_depth"] == pytest.approx(np.median(depth_map[depth_map > 0]))
        assert 0.8 < info["desired_depth"] < 1.5 and info["landmarks"].shape[1] == 3
    else:
        assert info["desired_depth"] == pytest.approx(2.0)
    assert info["translation_error"] == pytest.approx(np.linalg.norm(info["pose_error"][:3]))
    assert info["rotation_error"] == pytest.approx(
        math.degrees(np.linalg.norm(info["pose_error"][3:]))
    )
    frame = env.render()
    assert frame.shape == (40, 3 * 48, 3) and frame.dtype == np.uint8
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["action_clipped"] is False and "camera" not in info


def test_make_vec():
    envs = gym.make_vec("smm_gym/Planar3DoF-v0", num_envs=2, vectorization_mode="sync", **SMALL)
    obs, _ = envs.reset(seed=0)
    assert obs["image"].shape == (2, 40, 48, 1)
    obs, reward, *_ = envs.step(np.zeros((2, 3), np.float32))
    assert reward.shape == (2,)
    envs.close()


def test_perturbations_change_only_the_current_view_and_keep_the_starts():
    clean = make("smm_gym/FreeCamera6DoF-v0")
    for variant in ("Occluded", "Lighting", "Noisy"):
        perturbed = make(f"smm_gym/FreeCamera6DoF-{variant}-v0")
        for seed in (0, 1):
            obs_c, info_c = clean.reset(seed=seed)
            obs_p, info_p = perturbed.reset(seed=seed)
            np.testing.assert_array_equal(info_c["camera_pose"], info_p["camera_pose"])
            np.testing.assert_array_equal(obs_c["desired_image"], obs_p["desired_image"])
            assert not np.array_equal(obs_c["image"], obs_p["image"]), variant
        # a reset without a seed goes on drawing the same starts in both
        np.testing.assert_array_equal(
            clean.reset()[1]["camera_pose"], perturbed.reset()[1]["camera_pose"]
        )


def test_occluder_is_attached_to_the_scene():
    env = make("smm_gym/FreeCamera6DoF-Occluded-v0")
    desired = env.unwrapped.default_desired_pose
    obs, _ = env.reset(seed=2, options={"start_pose": desired})
    changed = obs["image"] != obs["desired_image"]
    assert 0.1 < changed.mean() < 0.45  # covers about a quarter of the desired view
    obs2, _ = env.reset(seed=2, options={"start_pose": desired @ make_pose((0.05, 0, 0))})
    # the patch moves with the scene: it is elsewhere in the image of a shifted camera
    assert not np.array_equal(obs2["image"] != obs2["desired_image"], changed)


@pytest.mark.parametrize("model", ["area", "bilinear", "mipmap"])
def test_pixel_model_reaches_the_scene_and_the_occluder(model):
    env = make("smm_gym/Planar3DoF-Occluded-v0", pixel_model=model)
    obs, _ = env.reset(seed=1)
    assert env.unwrapped.renderer.pixel_model == model
    patch, mask = env.unwrapped.perturbations[0]._renderers
    assert patch.pixel_model == mask.pixel_model == model
    direct = env.unwrapped.renderer.render(env.unwrapped.desired_pose)
    np.testing.assert_array_equal(obs["desired_image"][..., 0], direct)


def test_pixel_models_differ_where_the_texture_is_minified():
    images = {}
    for model in ("area", "bilinear", "mipmap"):
        env = gym.make("smm_gym/Planar3DoF-v0", pixel_model=model)
        images[model] = env.reset(seed=0)[0]["desired_image"].astype(float)
    # 2.7 texels per pixel: point sampling is sharper and the old mip-mapping softer than area
    detail = {m: np.abs(np.diff(im, axis=1)).mean() for m, im in images.items()}
    assert detail["bilinear"] > detail["area"] > detail["mipmap"]


def test_reset_options_reproduce_a_scenario():
    env = make("smm_gym/FreeCamera6DoF-v0")
    desired = make_pose((0.1, 0.0, -1.2))
    start = desired @ make_pose_euler((0.05, -0.02, 0.1), (2.0, -3.0, 10.0))
    _, info = env.reset(seed=0, options={"start_pose": start, "desired_pose": desired})
    np.testing.assert_allclose(info["camera_pose"], start)
    np.testing.assert_allclose(info["pose_error"][:3], (0.05, -0.02, 0.1), atol=1e-12)
    assert info["desired_depth"] == pytest.approx(1.2)


def test_integration_follows_the_twist():
    """One step of vx = 0.5 m/s for dt = 0.04 s moves the camera 2 cm along its own x axis."""
    env = make("smm_gym/Planar3DoF-v0")
    desired = env.unwrapped.default_desired_pose
    start = desired @ make_pose((0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2))
    env.reset(seed=0, options={"start_pose": start})
    _, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0], np.float32))
    # the camera x axis points along world +y after the 90 deg turn
    np.testing.assert_allclose(info["camera_pose"][:3, 3], (0.0, 0.02, -2.0), atol=1e-7)


def test_success_and_termination_flags():
    env = make("smm_gym/Planar3DoF-v0")
    desired = env.unwrapped.default_desired_pose
    env.reset(seed=0, options={"start_pose": desired @ make_pose((2e-4, 0.0, 0.0))})
    _, _, terminated, _, info = env.step(np.zeros(3))
    assert info["is_success"] and terminated and info["failure"] is None
    env = make("smm_gym/Planar3DoF-v0", terminate_on_success=False)
    env.reset(seed=0, options={"start_pose": desired})
    _, _, terminated, _, info = env.step(np.zeros(3))
    assert info["is_success"] and not terminated


def test_failure_when_the_target_is_lost():
    env = make("smm_gym/Planar3DoF-v0")
    env.reset(seed=0)
    for _ in range(200):
        _, reward, terminated, _, info = env.step(np.array([1.0, 0.0, 0.0]))
        if terminated:
            break
    assert info["failure"] == "target_lost" and reward < -100


def test_failure_out_of_workspace():
    env = make("smm_gym/FreeCamera6DoF-v0")
    env.reset(seed=0, options={"start_pose": make_pose((0.0, 0.0, -2.0))})
    for _ in range(300):
        _, _, terminated, _, info = env.step(np.array([0, 0, -1.0, 0, 0, 0]))  # backwards
        if terminated:
            break
    assert info["failure"] == "out_of_workspace"


def test_truncation_by_time_limit():
    env = make("smm_gym/Planar3DoF-v0", max_episode_steps=3)
    env.reset(seed=0)
    flags = [env.step(np.zeros(3))[3] for _ in range(3)]
    assert flags == [False, False, True]


@pytest.mark.parametrize(
    "action, message",
    [
        (np.array([np.nan, 0.0, 0.0]), "finite"),
        (np.array([np.inf, 0.0, 0.0]), "finite"),
        (np.zeros(6), r"shape \(3,\)"),
        (np.zeros((1, 3)), r"shape \(3,\)"),
    ],
)
def test_bad_actions_raise(action, message):
    env = make("smm_gym/Planar3DoF-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_out_of_range_actions_are_clipped_and_flagged():
    env = make("smm_gym/FreeCamera6DoF-v0")
    _, info0 = env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([5.0, 0, 0, 0, 0, 0]))
    assert info["action_clipped"] is True
    moved = np.linalg.norm(info["camera_pose"][:3, 3] - info0["camera_pose"][:3, 3])
    assert moved == pytest.approx(1.0 * 0.04)
    assert np.array_equal(info0["executed_twist"], np.zeros(6))
    assert np.array_equal(info["executed_twist"], [1.0, 0, 0, 0, 0, 0])  # the clipped action


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"image_size": (0, 10)}, "height"),
        ({"image_size": (10, -1)}, "width"),
        ({"image_size": 10}, "image_size"),
        ({"desired_depth": 0.0}, "desired_depth"),
        ({"desired_depth": -1.0}, "desired_depth"),
        ({"texture": "nope"}, "unknown texture"),
        ({"dt": 0.0}, "dt"),
        ({"channels": 2}, "channels"),
        ({"max_linear_velocity": -1.0}, "max_linear_velocity"),
        ({"perturbations": ("fog",)}, "unknown perturbation"),
        ({"intrinsics": (0.0, 100.0, 5.0, 5.0)}, "fx"),
        ({"plane_size": (1.0, 0.0)}, "plane size"),
        ({"pixel_model": "nearest"}, "unknown pixel_model 'nearest': expected one of 'area'"),
    ],
)
def test_bad_constructor_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("smm_gym/FreeCamera6DoF-v0", **{**SMALL, **kwargs})


def test_planar_env_rejects_6dof_poses_and_bad_options():
    env = make("smm_gym/Planar3DoF-v0")
    desired = env.unwrapped.default_desired_pose
    with pytest.raises(ValueError, match="optical axis"):
        env.reset(options={"start_pose": desired @ make_pose_euler((0, 0, 0), (5.0, 0, 0))})
    with pytest.raises(ValueError, match="depth"):
        env.reset(options={"start_pose": desired @ make_pose((0, 0, 0.1))})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"start": desired})
    with pytest.raises(ValueError, match="4x4"):
        env.reset(options={"start_pose": np.eye(3)})


def test_colour_and_image_size_arguments():
    env = gym.make(
        "smm_gym/FreeCamera6DoF-v0", image_size=(50, 50), channels=3, texture="astronaut"
    )
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (50, 50, 3)
    assert np.abs(obs["image"][..., 0].astype(int) - obs["image"][..., 2]).mean() > 5


def episode_return(env, action, seed=0):
    env.reset(seed=seed)
    total, info = 0.0, {}
    while True:
        _, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            return total, info


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_losing_the_target_at_once_earns_less_than_standing_still(env_id):
    """The default (progress) reward has no die-early incentive; 0.1's pose-error reward had it:
    there, failing within a few steps beat servoing for the whole episode."""
    for reward, failing_wins in (("progress", False), ("pose_error", True)):
        env = make(env_id, reward=reward)
        runaway = np.zeros(env.action_space.shape)
        runaway[0] = env.action_space.high[0]  # full speed sideways: the target leaves the view
        lost, info = episode_return(env, runaway)
        assert info["failure"] is not None and env.unwrapped._steps < 100, info["failure"]
        still, info = episode_return(env, np.zeros(env.action_space.shape))
        assert info["failure"] is None and env.unwrapped._steps == 400
        assert (lost > still) == failing_wins, (reward, lost, still)


@pytest.mark.parametrize("env_id", smm_gym.ENV_IDS)
def test_start_scale_shrinks_the_sampled_offsets(env_id):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync", **SMALL)

    def start_spread():
        starts = [envs.reset(seed=seed)[1]["camera_pose"][0][:3, 3] for seed in range(5)]
        return np.std(starts, axis=0).sum()

    full = start_spread()
    envs.call("set_start_scale", 0.1)  # what a curriculum does through a vector env
    assert envs.envs[0].unwrapped.start_scale == 0.1
    assert start_spread() < 0.2 * full
    with pytest.raises(ValueError, match=r"start scale must be in \(0, 1\], got 0"):
        envs.envs[0].unwrapped.set_start_scale(0)


@pytest.mark.parametrize("env_id", ["smm_gym/Planar3DoF-v0", "smm_gym/UR5Tabletop-v0"])
@pytest.mark.parametrize("size", [[100000, 100000], [100, 4097]])
def test_an_image_size_beyond_the_bound_is_a_one_line_error(env_id, size):
    with pytest.raises(ValueError, match=r"beyond the suite's bound of 4096 px") as caught:
        gym.make(env_id, image_size=size)
    assert "\n" not in str(caught.value)
