import math

import gymnasium as gym
import numpy as np
import pytest

from smm_gym.evaluation.scenarios import PAPER_TABLE1, PAPER_TABLE2, SCENARIOS, get_scenario


@pytest.mark.parametrize(
    "env_id, scenario",
    [
        ("smm_gym/Planar3DoF-v0", "paper-table1"),
        ("smm_gym/FreeCamera6DoF-v0", "paper-table1"),
        ("smm_gym/FreeCamera6DoF-v0", "paper-table2"),
    ],
)
def test_paper_starts_keep_half_the_desired_view_in_the_default_scene(env_id, scenario):
    env = gym.make(env_id)
    s = get_scenario(scenario)
    for spec in s.episodes():
        _, info = env.reset(
            seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
        )
        assert info["visible_fraction"] >= 0.5, spec.label


def test_offsets_are_the_pose_errors_at_reset():
    env = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=(32, 32))
    for spec, row in zip(get_scenario("paper-table2").episodes(), PAPER_TABLE2, strict=True):
        _, info = env.reset(seed=0, options=spec.reset_options(env.unwrapped.default_desired_pose))
        np.testing.assert_allclose(info["pose_error"][:3], row[:3], atol=1e-12)
    env = gym.make("smm_gym/Planar3DoF-v0", image_size=(32, 32))
    for spec, (x, y, theta) in zip(
        get_scenario("paper-table1").episodes(), PAPER_TABLE1, strict=True
    ):
        _, info = env.reset(seed=0, options=spec.reset_options(env.unwrapped.default_desired_pose))
        np.testing.assert_allclose(
            info["pose_error"], [x, y, 0, 0, 0, math.radians(theta)], atol=1e-12
        )


def test_visp_scenario_geometry():
    """ViSP's example: the camera centres are 0.360 m apart, the rotation is 25.5 deg."""
    s = get_scenario("visp")
    (spec,) = s.episodes()
    options = spec.reset_options(np.eye(4))
    start, desired = options["start_pose"], options["desired_pose"]
    np.testing.assert_allclose(desired[:3, 3], (0.0, 0.0, -1.0))
    assert np.linalg.norm(start[:3, 3] - desired[:3, 3]) == pytest.approx(0.3604, abs=1e-4)
    assert s.env_kwargs["intrinsics"] == (870.0, 870.0, 160.0, 120.0)


def test_episode_seeds_and_counts():
    s = get_scenario("paper-table1")
    episodes = s.episodes(seed=10)
    assert [e.seed for e in episodes] == [10, 11, 12, 13, 14]
    repeated = s.episodes(seed=0, count=7)
    assert len(repeated) == 7 and repeated[5].label == "exp 1"
    randoms = get_scenario("random").episodes(seed=3, count=4)
    assert [e.seed for e in randoms] == [3, 4, 5, 6]
    assert randoms[0].reset_options(np.eye(4)) is None
    with pytest.raises(ValueError, match="positive"):
        s.episodes(count=0)


def test_lookup_errors():
    assert set(SCENARIOS) >= {"visp", "paper-table1", "paper-table2", "random"}
    with pytest.raises(ValueError, match="unknown scenario 'table9'"):
        get_scenario("table9")
    with pytest.raises(ValueError, match="FreeCamera6DoF"):
        get_scenario("paper-table2").check_env("smm_gym/Planar3DoF-v0")


def _view_at_goal(scenario: str, seed: int, texture: str = "camera") -> tuple[np.ndarray, ...]:
    """Current and desired image with the camera at the desired pose, under the scenario's
    env arguments (its perturbation) and ``seed`` (its placement)."""
    spec = get_scenario(scenario)
    env = gym.make("smm_gym/FreeCamera6DoF-v0", texture=texture, **spec.env_kwargs).unwrapped
    wTd = env.default_desired_pose
    obs, _ = env.reset(seed=seed, options={"start_pose": wTd, "desired_pose": wTd})
    return obs["image"].astype(float), obs["desired_image"].astype(float)


@pytest.mark.parametrize("texture", ["camera", "astronaut"])
def test_paper_occlusion_is_experiment_5_under_a_seeded_patch(texture):
    spec = get_scenario("paper-occlusion")
    episodes = spec.episodes()
    assert len(episodes) == 10 and len({e.seed for e in episodes}) == 10
    for e in episodes:
        np.testing.assert_allclose(e.start_offset, get_scenario("paper-table2").offsets[4])
    masks = []
    for seed in (0, 1):
        current, desired = _view_at_goal("paper-occlusion", seed, texture)
        masks.append(np.abs(current - desired) > 3)
        assert 0.05 < masks[-1].mean() < 0.13  # a 10 % patch, textured like brick
    assert (masks[0] != masks[1]).mean() > 0.05  # placed by the episode's seed


def test_occlusion_and_lighting_sweeps_grow_in_severity():
    covered = [
        (np.abs(np.subtract(*_view_at_goal(f"occlusion-{c:g}", 3))) > 3).mean()
        for c in (0.05, 0.1, 0.2, 0.3, 0.4)
    ]
    assert np.all(np.diff(covered) > 0) and covered[-1] > 0.3
    change = [
        np.abs(np.subtract(*_view_at_goal(f"lighting-{s:g}", 3))).mean()
        for s in (0.25, 0.5, 1.0, 1.5, 2.0)
    ]
    assert np.all(np.diff(change) > 0)
    for name in ("occlusion-0.2", "lighting-1.5"):
        assert get_scenario(name).offsets == get_scenario("paper-table2").offsets
