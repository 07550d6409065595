import math

import numpy as np
import pytest

from smm_gym.evaluation.metrics import (
    mean_ci,
    path_length,
    success_1cm,
    success_cns,
    success_inria,
    success_precise,
    velocity_smoothness,
    wilson_interval,
)


def test_success_definitions_by_hand():
    # 0.3 m / 20 deg start, 2 cm / 1.5 deg end: ratios 0.067 and 0.075 -> Inria yes
    assert success_inria(0.3, 20.0, 0.02, 1.5)
    assert not success_inria(0.3, 20.0, 0.04, 1.5)  # 0.133 > 0.1 and 4 cm > 1 cm
    assert success_inria(0.05, 0.0, 0.009, 0.5)  # absolute branch, zero initial rotation
    assert not success_inria(0.05, 0.0, 0.009, 1.5)
    assert success_cns(0.3, 0.029, 9.9) and not success_cns(0.3, 0.031, 1.0)
    assert not success_cns(0.3, 0.01, 10.0)
    assert success_precise(0.0009, 0.09) and not success_precise(0.001, 0.05)
    assert success_1cm(0.0099, 0.99) and not success_1cm(0.01, 0.5)
    assert not success_1cm(0.005, 1.0)


def test_path_length_and_smoothness():
    assert path_length([[0, 0, 0], [3, 4, 0], [3, 4, 12]]) == pytest.approx(17.0)
    assert path_length([[1, 2, 3]]) == 0.0
    assert velocity_smoothness(np.ones((5, 6)), 0.04) == 0.0
    # steps of 0.1 on one axis every 0.04 s: 2.5 per second
    v = np.zeros((3, 6))
    v[:, 0] = [0.0, 0.1, 0.2]
    assert velocity_smoothness(v, 0.04) == pytest.approx(2.5)


def test_wilson_interval_by_hand():
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 5)[0] == 0.0 and wilson_interval(5, 5)[1] == 1.0
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def test_mean_ci_by_hand():
    mean, half = mean_ci([1.0, 2.0, 3.0])
    # t(0.975, 2) = 4.3027, s = 1, n = 3
    assert mean == 2.0 and half == pytest.approx(4.302653 / math.sqrt(3), rel=1e-5)
    assert math.isnan(mean_ci([5.0])[1]) and math.isnan(mean_ci([])[0])


def test_success_thresholds_are_strict():
    """Each criterion at its exact threshold fails; each branch is needed on its own."""
    assert not success_precise(0.0005, 0.1) and not success_precise(0.001, 0.05)
    assert not success_1cm(0.005, 1.5) and not success_1cm(0.01, 0.5)
    assert not success_cns(0.3, 0.03, 1.0)  # ratio exactly 0.1
    # translation ratio met, rotation ratio 0.2 and not within 1 cm: fails
    assert not success_inria(0.3, 20.0, 0.02, 4.0)
    # ratios 0.2 and 0.18; 1 cm exactly: fails on both branches
    assert not success_inria(0.05, 5.0, 0.01, 0.9)
    assert not success_inria(0.05, 5.0, 0.009, 1.0)
    assert success_inria(0.05, 5.0, 0.009, 0.99)


def test_a_start_at_the_goal():
    """A zero initial error: success needs a zero final error (ratio 0), else the ratio is
    infinite."""
    assert success_cns(0.0, 0.0, 5.0) and not success_cns(0.0, 1e-9, 5.0)
    assert success_inria(0.0, 0.0, 0.0, 0.0)
    assert not success_inria(0.0, 2.0, 0.02, 0.1)  # t ratio infinite, not within 1 cm


def test_smoothness_of_two_twists_and_interval_edge_cases():
    v = np.zeros((2, 6))
    v[1, 2] = 0.04  # one change of 0.04 in 0.04 s: 1 per second
    assert velocity_smoothness(v, 0.04) == pytest.approx(1.0)
    assert velocity_smoothness(v[:1], 0.04) == 0.0
    assert all(math.isnan(x) for x in wilson_interval(0, -1))
    low, high = wilson_interval(1, 1)
    assert low == pytest.approx(0.2065, abs=1e-4) and high == 1.0


def test_mean_ci_scales_with_the_spread_and_the_level():
    mean, half = mean_ci([1.0, 3.0, 5.0])  # s = 2
    assert mean == 3.0 and half == pytest.approx(4.302653 * 2 / math.sqrt(3), rel=1e-5)
    _, narrow = mean_ci([1.0, 3.0, 5.0], level=0.9)  # t(0.95, 2) = 2.919986
    assert narrow == pytest.approx(2.919986 * 2 / math.sqrt(3), rel=1e-5)
    assert mean_ci([5.0])[0] == 5.0 and math.isnan(mean_ci([])[1])


def test_each_comparison_is_the_intended_one():
    """Errors above a threshold fail (an inverted or != comparison would pass them)."""
    assert not success_cns(0.3, 0.01, 12.0) and not success_cns(0.3, 0.06, 1.0)
    assert not success_precise(0.002, 0.05) and not success_precise(0.0005, 0.2)
    assert not success_1cm(0.02, 0.5)


def test_the_wilson_interval_is_clipped_to_0_1():
    """Rounding puts the unclipped bounds just outside [0, 1] (0 of 21: -1.4e-17; 16 of 16:
    1 + 2.2e-16)."""
    assert wilson_interval(0, 21)[0] == 0.0 and wilson_interval(16, 16)[1] == 1.0


def test_degenerate_inputs_give_nan_without_numpy_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert all(math.isnan(x) for x in mean_ci([]))
        mean, half = mean_ci([5.0])
        assert mean == 5.0 and math.isnan(half)
        assert path_length(np.zeros((0, 3))) == 0.0


def test_a_ratio_of_exactly_a_tenth_fails():
    """0.05 / 0.5 and 2 / 20 are exactly 0.1 in floating point: not below it."""
    assert not success_inria(0.5, 20.0, 0.05, 1.5)
    assert not success_inria(0.3, 20.0, 0.02, 2.0)
    assert not success_cns(0.5, 0.05, 1.0)
