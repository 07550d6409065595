"""The laws' rules value by value: saturation, argument checks, documented defaults, Nielsen's
damping update (Madsen, Nielsen and Tingleff 2004, eq. 3.14-3.16) and the hand-back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smm_gym.controllers.laws.control_laws import (
    AdaptiveLevenbergMarquardt,
    GaussNewton,
    LevenbergMarquardt,
    make_law,
    saturate,
)

H, G = np.eye(2), np.array([1.0, -1.0])


def test_saturate_scales_the_whole_twist_only_past_a_limit():
    limits = np.array([1.0, 2.0])
    np.testing.assert_allclose(saturate(np.array([3.0, 2.0]), limits), [1.0, 2.0 / 3.0])
    np.testing.assert_array_equal(saturate(np.array([-0.5, 1.0]), limits), [-0.5, 1.0])
    np.testing.assert_array_equal(saturate(np.array([1.0, -2.0]), limits), [1.0, -2.0])


def test_documented_defaults():
    lm = make_law("lm", 30.0)
    assert (lm.mu, lm.mu_final, lm.mu_switch_iteration) == (0.01, 1e-4, 90)
    assert (lm.damping(89), lm.damping(90)) == (0.01, 1e-4)
    assert LevenbergMarquardt() == LevenbergMarquardt(30.0, 0.01, 1e-4, 90)
    assert GaussNewton().gain == 1.0
    adaptive = AdaptiveLevenbergMarquardt()
    assert (adaptive.gain, adaptive.mu, adaptive.mu_min, adaptive.mu_max) == (30.0, 0.01, 1e-6, 1e4)
    assert (adaptive.release_ratio, adaptive.handback) == (0.01, None)
    assert make_law("adaptive-lm", 5.0).mu == 0.01
    assert not GaussNewton().remembers_steps and not lm.remembers_steps
    assert adaptive.remembers_steps


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: make_law("gn", 1.0, handback=2.0), "handback applies"),
        (lambda: make_law("aaa", 1.0, handback=2.0), "handback applies"),
        (lambda: make_law("aaa", 1.0), "law must be one of"),
        (lambda: GaussNewton(0.0), "gain"),
        (lambda: GaussNewton(math.inf), "gain"),
        (lambda: GaussNewton("2"), "gain"),
        (lambda: LevenbergMarquardt(mu=-0.1), "mu must be"),
        (lambda: LevenbergMarquardt(mu=math.inf), "mu must be"),
        (lambda: LevenbergMarquardt(mu_final=math.nan), "mu_final must be"),
        (lambda: AdaptiveLevenbergMarquardt(mu_min=0.0), "mu_min"),
        (lambda: AdaptiveLevenbergMarquardt(mu=1e-7), "mu_min"),
        (lambda: AdaptiveLevenbergMarquardt(mu=2e4), "mu_max"),
        (lambda: AdaptiveLevenbergMarquardt(mu_max=math.inf), "finite"),
        (lambda: AdaptiveLevenbergMarquardt(release_ratio=0.0), "release_ratio"),
        (lambda: AdaptiveLevenbergMarquardt(release_ratio=1.5), "release_ratio"),
        (lambda: AdaptiveLevenbergMarquardt(handback=0.01), "handback"),
        (lambda: AdaptiveLevenbergMarquardt(handback=2e4), "handback"),
    ],
)
def test_bad_arguments_are_named(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_the_edges_of_the_ranges_are_accepted():
    GaussNewton(1e-9)
    LevenbergMarquardt(mu=0.0, mu_final=0.0)
    AdaptiveLevenbergMarquardt(mu=1e-6, mu_min=1e-6)
    AdaptiveLevenbergMarquardt(mu=1e4, mu_max=1e4)
    AdaptiveLevenbergMarquardt(release_ratio=1.0, handback=1e4)


@pytest.mark.parametrize("dt", [0.0, -0.04, math.inf, "0.04", None])
def test_reset_needs_a_positive_time_step(dt):
    with pytest.raises(ValueError, match="time step dt"):
        AdaptiveLevenbergMarquardt().reset(dt)


def released(**kwargs) -> AdaptiveLevenbergMarquardt:
    law = AdaptiveLevenbergMarquardt(gain=1.0, mu=0.01, release_ratio=1.0, **kwargs)
    law.reset(0.04)
    return law


def step(law, cost, velocity):
    """Review ``cost`` (True: accepted), then take ``velocity`` on ``H = I, g = G``."""
    accepted = law.review(cost)
    law.taken(np.asarray(velocity, dtype=np.float64), H, G)
    return accepted


def test_the_predicted_decrease_is_the_linear_models():
    law = released()
    step(law, 5.0, [0.5, 0.25])  # d = v dt = (0.02, 0.01)
    d = np.array([0.02, 0.01])
    assert law._pending == (5.0, pytest.approx(-(2.0 * G @ d + d @ d)))


@pytest.mark.parametrize(
    "rho, factor", [(1.0, 1.0 / 3.0), (0.5, 1.0), (0.25, 1.125), (0.75, 0.875)]
)
def test_an_accepted_step_scales_the_damping_by_nielsens_factor(rho, factor):
    law = released()
    step(law, 5.0, [-0.5, 0.5])  # d = (-0.02, 0.02): predicted 2 * 0.04 - 0.0008 = 0.0792
    predicted = law._pending[1]
    assert law.review(5.0 - rho * predicted)
    assert law.damping == pytest.approx(0.01 * factor) and law.nu == 2.0


def test_the_damping_stays_within_its_bounds():
    law = released(mu_min=0.005)
    step(law, 5.0, [-0.5, 0.5])
    assert law.review(5.0 - law._pending[1])  # rho = 1: 0.01 / 3, floored at 0.005
    assert law.damping == 0.005
    law = AdaptiveLevenbergMarquardt(gain=1.0, mu=0.01, mu_max=0.03, release_ratio=1.0)
    law.reset(0.04)
    for expected in (0.02, 0.03, 0.03):  # doubled, then capped at mu_max
        step(law, 5.0, [-0.5, 0.5])
        assert not law.review(6.0) and law.damping == pytest.approx(expected)
        law.taken(np.zeros(2), None, None)  # the undo


def test_rejections_multiply_the_damping_by_a_doubling_nu():
    law = released()
    for damping, nu in ((0.02, 4.0), (0.08, 8.0), (0.64, 16.0)):
        step(law, 5.0, [-0.5, 0.5])
        assert not law.review(5.5)
        assert (law.damping, law.nu) == (pytest.approx(damping), nu)
        law.taken(np.zeros(2), None, None)
    assert law.rejections == 3
    step(law, 5.0, [-0.5, 0.5])
    assert law.review(4.0) and law.nu == 2.0  # an accepted step resets nu


@pytest.mark.parametrize(
    "predicted_sign, cost, accepted", [(0.0, 4.0, True), (0.0, 6.0, False), (-1.0, 6.0, False)]
)
def test_a_step_predicted_not_to_descend_is_judged_by_the_cost_alone(
    predicted_sign, cost, accepted
):
    law = released()
    law.review(5.0)
    law.taken(np.zeros(2), H, G)  # a zero step predicts no decrease
    if predicted_sign < 0:
        law._pending = (5.0, -0.01)
    assert law.review(cost) is accepted
    assert law.damping == pytest.approx(0.01 / 3.0 if accepted else 0.02)  # rho = +-1


def test_an_undo_or_a_step_before_any_review_tests_nothing():
    law = released()
    law.taken(np.array([1.0, 1.0]), H, G)  # no cost reviewed yet
    assert law._pending is None
    law.review(5.0)
    law.taken(np.array([1.0, 1.0]), None, G)
    assert law._pending is None
    law.taken(np.array([1.0, 1.0]), H, None)
    assert law._pending is None and law.review(100.0)
    with pytest.raises(RuntimeError, match="reset"):
        AdaptiveLevenbergMarquardt().taken(np.zeros(2), H, G)


def test_the_hand_back_fires_at_its_damping_and_restarts_plain_lm():
    law = released(handback=0.04)
    step(law, 5.0, [-0.5, 0.5])
    assert not law.review(5.5) and law.handbacks == 0  # 0.02: below
    law.taken(np.zeros(2), None, None)
    step(law, 5.0, [-0.5, 0.5])
    assert not law.review(5.5)  # 0.02 * 4 = 0.08 >= 0.04: handed back
    assert (law.handbacks, law.damping, law.nu, law.released) == (1, 0.01, 2.0, False)
    exact = released(handback=0.02)
    step(exact, 5.0, [-0.5, 0.5])
    assert not exact.review(5.5) and exact.handbacks == 1  # reaching it exactly counts


def test_arm_handback_checks_its_damping():
    law = released()
    for bad in (0.01, 2e4, "1"):
        with pytest.raises(ValueError, match="handback must be"):
            law.arm_handback(bad)
    law.arm_handback(1e4)
    assert law._handback == 1e4


def test_rescaled_restarts_the_damping_and_forgets_the_pending_step():
    law = released()
    step(law, 5.0, [-0.5, 0.5])
    assert not law.review(5.5)
    step(law, 5.0, [-0.5, 0.5])
    law.rescaled()
    assert (law.damping, law.nu, law._pending) == (0.01, 2.0, None)
    assert law.released  # the rule stays on


def test_edges_the_first_pass_missed():
    """Mutation survivors: each is a value on the wrong side of a bound."""
    np.testing.assert_allclose(saturate(np.array([1.5, 0.0]), np.ones(2)), [1.0, 0.0])
    for build in (
        lambda: GaussNewton(-1.0),
        lambda: AdaptiveLevenbergMarquardt(mu_min=-1.0),
        lambda: AdaptiveLevenbergMarquardt(release_ratio=-0.5),
        lambda: AdaptiveLevenbergMarquardt(handback=0.001),
    ):
        with pytest.raises(ValueError):
            build()
    law = released()
    for bad in (0.001,):
        with pytest.raises(ValueError, match="handback must be"):
            law.arm_handback(bad)
    law.arm_handback(1.0)
    assert law._handback == 1.0


@pytest.mark.parametrize("predicted", [0.0, 0.0792])
def test_an_unchanged_cost_is_rejected(predicted):
    """rho = 0 (or, with no predicted decrease, a cost that did not fall): not a descent."""
    law = released()
    law.review(5.0)
    law._pending = (5.0, predicted)
    assert not law.review(5.0)


def test_a_slightly_negative_rho_is_rejected():
    law = released()
    law.review(5.0)
    law._pending = (5.0, 0.08)
    assert not law.review(5.04)  # rho = -0.5
