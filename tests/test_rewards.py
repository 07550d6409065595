"""The progress reward's properties on hand-made error sequences."""

import numpy as np
import pytest

from smm_gym.envs.rewards import REWARDS, ProgressReward, make_reward


def info(t, r, failure=None, success=False):
    return {
        "translation_error": t,
        "rotation_error": r,
        "failure": failure,
        "is_success": success,
    }


def run(reward, errors, horizon=50):
    reward.reset(info(*errors[0]))
    return [reward(info(*e), k + 1, horizon) for k, e in enumerate(errors[1:])]


def test_shaped_return_telescopes_to_the_potential_drop():
    rng = np.random.default_rng(0)
    errors = [(float(t), float(r)) for t, r in rng.uniform([0.05, 2.0], [0.4, 20.0], (30, 2))]
    reward = ProgressReward()
    total = sum(run(reward, errors))
    (t0, r0), (t1, r1) = errors[0], errors[-1]
    assert total == pytest.approx(10 * ((t0 / 0.1 + r0 / 10) - (t1 / 0.1 + r1 / 10)))


def test_hold_bonus_near_the_goal_and_success_pays_the_rest_of_the_horizon():
    reward = ProgressReward()
    steps = run(reward, [(0.02, 2.0), (0.005, 0.5), (0.005, 0.5)], horizon=50)
    assert steps[1] == pytest.approx(1.0)  # no progress, inside 1 cm and 1 deg
    reward.reset(info(0.005, 0.5))
    success = reward(info(0.0005, 0.05, success=True), 10, 50)
    progress = 10 * ((0.005 / 0.1 + 0.05) - (0.0005 / 0.1 + 0.005))
    assert success == pytest.approx(progress + 1.0 + 40 * 1.0 + 10.0)
    # hovering near the goal until the limit earns less than succeeding now
    assert 40 * 1.0 + 1.0 < success


def test_failure_costs_at_least_what_the_episode_could_still_collect():
    reward = ProgressReward()
    reward.reset(info(0.3, 10.0))
    penalty = reward(info(0.6, 10.0, failure="target_lost"), 5, 50)
    best_left = 10 * (0.3 / 0.1 + 10 / 10) + 1.0 * (50 - 5 + 1) + 10.0
    assert penalty == pytest.approx(-best_left)


def test_reward_names_and_the_old_reward():
    old = make_reward("pose_error", True, failure_penalty=100.0)
    old.reset(info(0.1, 10.0))
    assert old(info(0.1, 10.0), 1, 400) == pytest.approx(-2.0)
    assert old(info(0.1, 10.0, failure="target_lost"), 2, 400) == pytest.approx(-102.0)
    assert REWARDS[0] == "progress"
    with pytest.raises(ValueError, match="unknown reward 'sparse': expected one of 'progress'"):
        make_reward("sparse", True)
