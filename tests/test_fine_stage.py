"""SMM's fine stage: the bandwidth halves once the released adaptive law's damping says the
cost's 8-bit noise drowns the predicted decrease (``FinerOnNoise``), and the law restarts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smm_gym.controllers.features.smm import STUDY_POINT, smm, smm_preset
from smm_gym.controllers.laws.control_laws import AdaptiveLevenbergMarquardt
from smm_gym.controllers.laws.schedules import FinerOnNoise
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.scenarios import get_scenario


class ScaledFeature:
    """Records the scales a schedule sets."""

    def __init__(self) -> None:
        self.scales: list[float] = []

    def set_scale(self, scale: float) -> None:
        self.scales.append(scale)


def test_finer_on_noise_waits_for_the_released_law_and_halves_down_to_final():
    schedule, feature = FinerOnNoise("bandwidth", 4.0, 1.0, damping=1.0), ScaledFeature()
    schedule.reset(feature)
    assert feature.scales == [4.0] and schedule.state() == {"bandwidth": 4.0}
    # a high damping before the release (far from the goal) changes nothing
    assert not schedule.update(feature, 1.0, {"released": 0.0, "mu": 100.0})
    assert not schedule.update(feature, 1.0, {"released": 1.0, "mu": 0.5})
    assert schedule.update(feature, 1.0, {"released": 1.0, "mu": 1.0})
    assert schedule.update(feature, 1.0, {"released": 1.0, "mu": 50.0})
    assert not schedule.update(feature, 1.0, {"released": 1.0, "mu": 50.0})  # at final
    assert feature.scales == [4.0, 2.0, 1.0] and schedule.state() == {"bandwidth": 1.0}
    schedule.reset(feature)  # a new episode starts coarse again
    assert feature.scales[-1] == 4.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((2.0, 2.0), "need 0 < final < start"),
        ((2.0, 0.0), "need 0 < final < start"),
        ((2.0, math.nan), "need 0 < final < start"),
        ((2.0, 1.0, 0.0), "damping must be a positive number, got 0.0"),
        ((2.0, 1.0, math.inf), "damping must be a positive number, got inf"),
    ],
)
def test_finer_on_noise_bad_input(args, message):
    with pytest.raises(ValueError, match=message):
        FinerOnNoise("bandwidth", *args)


def test_finer_on_noise_needs_the_adaptive_laws_state():
    schedule = FinerOnNoise("bandwidth", 2.0, 1.0)
    schedule.reset(ScaledFeature())
    with pytest.raises(ValueError, match=r"needs the adaptive law's state.*\['gain'\]"):
        schedule.update(ScaledFeature(), 1.0, {"gain": 30.0})


def test_rescaled_restarts_the_damping_and_keeps_the_rule():
    law = AdaptiveLevenbergMarquardt(gain=30.0, mu=0.01, release_ratio=1.0)
    law.reset(0.04)
    law.review(2.0)  # released from the first cost
    law.damping, law.nu = 5.0, 8.0  # as after three rejections at the noise floor
    law.taken(np.ones(2), np.eye(2), np.ones(2))  # a step awaiting its review
    law.rescaled()
    assert law.damping == 0.01 and law.nu == 2.0 and law.released
    assert law.review(9.0)  # nothing pending: the first cost of the new scale is accepted


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"final_bandwidth": 2.0}, r"final_bandwidth must be in \(0, bandwidth = 2\) px, got 2.0"),
        ({"final_bandwidth": -1.0}, r"final_bandwidth must be in \(0, bandwidth = 2\) px"),
        ({"final_bandwidth": "half"}, "final_bandwidth must be 'auto', None or a bandwidth"),
        ({"final_bandwidth": 1.0, "law": "lm"}, "final_bandwidth waits for the adaptive law"),
        ({"final_bandwidth": 1.0, "coarse_to_fine": 8.0}, "both schedule the bandwidth"),
        ({"stall_damping": 0.0}, "stall_damping must be a positive damping, got 0.0"),
        ({"stall_damping": math.nan}, "stall_damping must be a positive damping, got nan"),
    ],
)
def test_smm_fine_stage_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        smm(**{**STUDY_POINT, **kwargs})


def test_auto_gives_the_fine_stage_to_the_adaptive_law_only():
    assert isinstance(smm().schedule, FinerOnNoise)
    assert smm().schedule.final == 0.5 and smm(bandwidth=3.0).schedule.final == 0.5
    assert smm(bandwidth=0.5).schedule is None  # already at the floor
    assert smm_preset("fine1").schedule.final == 1.0
    assert smm(law="lm", interaction="desired").schedule is None
    assert type(smm(coarse_to_fine=8.0).schedule).__name__ == "CoarseToFine"
    assert smm_preset("single-scale").schedule is None


def run(controller, texture, env_id, scenario, index):
    env = make_env(env_id, 800, texture=texture)
    spec = get_scenario(scenario).episodes()[index]
    return run_episode(env, controller, spec, record_trajectory=False)


def test_the_fine_stage_ends_precise_where_one_scale_stops_short():
    """moon is smooth and low-contrast: at 2 px the servo stops 1.18 mm off on this start, the
    fine stage ends within 0.1 mm. (Shells #36 showed it until the env's arithmetic changed at
    rounding: its single-scale run now ends 0.75 mm off; #12 is the first start that shows it
    now, of the 48 searched in order.)"""
    single = run(smm_preset("single-scale"), "moon", "FreeCamera6DoF-v0", "shells", 12)
    fine = run(smm(**STUDY_POINT), "moon", "FreeCamera6DoF-v0", "shells", 12)
    assert single.final_translation_error > 1e-3 and not single.success
    assert fine.success and fine.final_translation_error < 0.6e-3


@pytest.mark.parametrize(
    ("texture", "env_id", "scenario", "index"),
    [
        ("astronaut", "FreeCamera6DoF-v0", "paper-table2", 2),
        ("coffee", "Planar3DoF-v0", "shells", 5),
        ("brick", "Planar3DoF-v0", "shells", 2),
    ],
)
def test_the_fine_stage_keeps_precise_episodes_precise(texture, env_id, scenario, index):
    single = run(smm_preset("single-scale"), texture, env_id, scenario, index)
    fine = run(smm(**STUDY_POINT), texture, env_id, scenario, index)
    assert single.success and fine.success
    assert fine.final_translation_error < 1e-3 and fine.final_rotation_error < 0.1


def test_the_floor_arms_the_handback_once_no_finer_scale_is_left():
    schedule, feature = FinerOnNoise("bandwidth", 2.0, 0.5, handback=True), ScaledFeature()
    schedule.reset(feature)
    stall = {"released": 1.0, "mu": 1.0}
    assert schedule.handback_damping() is None
    assert schedule.update(feature, 1.0, stall) and schedule.handback_damping() is None  # 1 px
    assert schedule.update(feature, 1.0, stall) and schedule.handback_damping() == 1.0  # floor
    schedule.reset(feature)
    assert schedule.handback_damping() is None  # a new episode starts coarse, unarmed
    without = FinerOnNoise("bandwidth", 2.0, 1.0)
    without.reset(feature)
    without.update(feature, 1.0, stall)
    assert without.handback_damping() is None


def test_an_armed_law_hands_back_until_the_episode_ends():
    law = AdaptiveLevenbergMarquardt(gain=75.0, mu=0.01, release_ratio=1.0)
    law.reset(0.04)
    H, g = np.eye(2), np.array([1.0, -1.0])
    law.arm_handback(0.015)
    law.review(2.0)
    law.taken(law.velocity(H, g, 0), H, g)
    assert not law.review(8.0)  # rejected: 0.02 >= 0.015 hands back to LM at mu
    assert law.damping == 0.01 and not law.released and law.handbacks == 1
    law.reset(0.04)  # the next episode: unarmed, as constructed
    law.review(2.0)
    law.taken(law.velocity(H, g, 0), H, g)
    assert not law.review(8.0) and law.damping == pytest.approx(0.02) and law.handbacks == 0
    for bad in (0.01, 2e4, "1"):
        with pytest.raises(ValueError, match=r"handback must be a damping in \(mu, mu_max\]"):
            law.arm_handback(bad)


def test_the_handback_at_the_floor_steps_through_the_noise_where_the_floor_stops():
    """moon, 6-DOF shells #8: at 0.5 px every step from 1.16 mm is rejected and the servo
    stops; handed back to constant-mu LM it goes on to within 0.3 mm (measured 0.09 mm).
    (Shells #19 showed it until the env's arithmetic changed at rounding; #8 is the first
    start that shows it now, of the starts searched in order.)"""
    stop = run(smm_preset("floor-stop"), "moon", "FreeCamera6DoF-v0", "shells", 8)
    handback = run(smm(**STUDY_POINT), "moon", "FreeCamera6DoF-v0", "shells", 8)
    assert not stop.success and stop.final_translation_error > 1e-3
    assert handback.success and handback.final_translation_error < 0.3e-3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stall_damping": 0.005}, r"floor_handback hands back at stall_damping.*got 0.005"),
        ({"normaliser": "mean"}, "normaliser must be one of"),
    ],
)
def test_smm_floor_and_normaliser_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        smm(**kwargs)
    assert smm(stall_damping=0.005, floor_handback=False).schedule.damping == 0.005


def test_the_current_image_interaction_wins_the_start_the_desired_one_loses():
    """moon, Planar3DoF Table 1 #2 (0.31 m, 11 deg): with L at the mean image, then at I*,
    smm descends to a spurious minimum 0.35 m and 32 deg off; with L at the current image
    (exact on Planar3DoF: the depth stays Z*, smm's default there) it converges (measured
    0.004 mm)."""
    desired = run(smm_preset("mean-then-desired"), "moon", "Planar3DoF-v0", "paper-table1", 2)
    current = run(smm(**STUDY_POINT), "moon", "Planar3DoF-v0", "paper-table1", 2)
    assert not desired.success and desired.final_translation_error > 0.1
    assert current.success and current.final_translation_error < 0.1e-3
