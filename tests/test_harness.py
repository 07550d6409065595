"""The harness's episode rules: the stop rule, steps_to_success and success under failure,
with scripted policies whose every step is known."""

import numpy as np
import pytest

from smm_gym.evaluation.harness import StopRule, make_env, run_episode
from smm_gym.evaluation.scenarios import EpisodeSpec

DT = 0.04  # s, the envs' control period
AT_GOAL = EpisodeSpec(seed=0, start_offset=np.eye(4))


class Scripted:
    """Plays a fixed list of twists (vx, vy, wz), then zeros; raises or returns NaN at a
    given step."""

    privileged = False

    def __init__(self, twists=(), raise_at=None, nan_at=None):
        self.name, self.twists, self.raise_at, self.nan_at = (
            "scripted",
            list(twists),
            raise_at,
            nan_at,
        )
        self.diagnostics = {}

    def reset(self, observation, info):
        self.step = 0

    def act(self, observation, info):
        self.step += 1
        if self.step == self.raise_at:
            raise RuntimeError("scripted failure")
        if self.step == self.nan_at:
            return np.full(3, np.nan)
        return np.array(self.twists[self.step - 1] if self.step <= len(self.twists) else [0.0] * 3)


@pytest.fixture(scope="module")
def env():
    return make_env("Planar3DoF-v0", 40, image_size=(32, 32))


def test_zero_twists_converge_after_patience_steps(env):
    result = run_episode(env, Scripted(), AT_GOAL, stop_rule=StopRule(patience=5))
    assert result.stop_reason == "converged" and result.iterations == 5
    result = run_episode(env, Scripted(), AT_GOAL, stop_rule=StopRule(patience=7))
    assert result.iterations == 7
    assert result.success and result.steps_to_success == 0  # at the goal from the start


def test_a_twist_above_the_thresholds_restarts_the_count(env):
    rule = StopRule(linear=1e-3, angular=1e-3, patience=5)
    below, above = [9e-4, 0.0, 0.0], [1.1e-3, 0.0, 0.0]
    twists = [below] * 4 + [above] + [below] * 4 + [[0.0, 0.0, -1.1e-3]]
    result = run_episode(env, Scripted(twists), AT_GOAL, stop_rule=rule)
    # quiet steps 1-4, loud 5, quiet 6-9, loud 10 (angular), then quiet 11-15
    assert result.stop_reason == "converged" and result.iterations == 15


def test_a_twist_that_never_settles_runs_to_the_time_limit(env):
    rule = StopRule(linear=1e-3, angular=1e-3, patience=3)
    wiggle = [[2e-3 * (-1) ** k, 0.0, 0.0] for k in range(40)]
    result = run_episode(env, Scripted(wiggle), AT_GOAL, stop_rule=rule)
    assert result.stop_reason == "max_steps" and result.iterations == 40


def test_steps_to_success_resets_when_the_camera_leaves_the_tolerance(env):
    """0.75 mm a step (success is 1 mm): in at steps 0 and 1, out at 2-4, in again from 5."""
    v = 0.75e-3 / DT
    twists = [[v, 0.0, 0.0]] * 3 + [[-v, 0.0, 0.0]] * 2
    result = run_episode(env, Scripted(twists), AT_GOAL)
    assert result.steps_to_success == 5 and result.success
    away = run_episode(env, Scripted([[v, 0.0, 0.0]] * 3), AT_GOAL)
    assert away.steps_to_success is None and not away.success
    assert away.final_translation_error == pytest.approx(2.25e-3, rel=1e-6)
    assert away.success_1cm and away.success_cns is False  # 2.25 mm from 0: not 10 % of it


@pytest.mark.parametrize(
    "script, failure",
    [
        ({"raise_at": 3}, "controller_error: RuntimeError: scripted failure"),
        ({"nan_at": 3}, "invalid_action"),
    ],
)
def test_every_success_flag_is_false_on_failure(env, script, failure):
    """The camera is at the goal (0 error) when the episode fails: the errors alone would
    pass every criterion."""
    result = run_episode(env, Scripted(**script), AT_GOAL)
    assert result.failure.startswith(failure) and result.stop_reason == "error"
    assert result.final_translation_error < 1e-12 and result.iterations == 2
    assert not any((result.success, result.success_1cm, result.success_inria, result.success_cns))


def test_an_env_failure_ends_the_episode_with_its_reason():
    """Flying off the plane's view: target_lost, every flag False."""
    env = make_env("Planar3DoF-v0", 400, image_size=(32, 32))
    result = run_episode(env, Scripted([[0.5, 0.0, 0.0]] * 400), AT_GOAL)
    assert result.failure == "target_lost" and result.stop_reason == "failure"
    assert not (result.success or result.success_1cm or result.success_inria)
