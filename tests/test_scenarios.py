import math

import gymnasium as gym
import numpy as np
import pytest

from smm_gym.scenarios import PAPER_TABLE1, PAPER_TABLE2, SCENARIOS, get_scenario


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
