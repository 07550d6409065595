"""Robust weighting and photometric normalisation against hand-computed values."""

import numpy as np
import pytest

from smm_gym.controllers.registry import make_controller
from smm_gym.controllers.robustness.robust_weights import (
    CAUCHY,
    HUBER,
    TUKEY,
    AffineNormalization,
    RobustWeights,
    m_weights,
    make_normalization,
    robust_scale,
)


def test_m_estimator_weights_by_hand():
    r = np.array([0.0, 1.0, 2.0, 10.0])
    np.testing.assert_allclose(
        m_weights(r, "tukey", 1.0),
        [1.0, (1 - (1 / TUKEY) ** 2) ** 2, (1 - (2 / TUKEY) ** 2) ** 2, 0],
    )
    np.testing.assert_allclose(m_weights(r, "huber", 1.0), [1.0, 1.0, HUBER / 2, HUBER / 10])
    np.testing.assert_allclose(m_weights(r, "cauchy", 1.0), 1 / (1 + (r / CAUCHY) ** 2))
    assert np.all(m_weights(-r, "tukey", 1.0) == m_weights(r, "tukey", 1.0))


def test_scale_is_the_mad_with_a_floor():
    rng = np.random.default_rng(0)
    inliers = rng.normal(0.0, 3.0, 20_000)
    outliers = np.full(2_000, 200.0)  # 9 % gross outliers barely move the MAD
    assert robust_scale(np.r_[inliers, outliers], 0.5) == pytest.approx(3.0, rel=0.15)
    assert robust_scale(np.zeros(100), 2.0) == 2.0


def test_huber_until_the_cost_drops_then_tukey():
    weights = RobustWeights(switch_ratio=0.1, scale_floor=1.0)
    big = np.linspace(-50, 50, 101)
    weights(big)
    assert weights.active == "huber"
    weights(big * 0.5)  # cost down to a quarter: not yet
    assert weights.active == "huber"
    weights(big * 0.2)  # a twenty-fifth: switch
    assert weights.active == "tukey"
    weights.reset()
    assert weights.active == "huber"


def test_irls_rejects_an_occluded_block_of_a_linear_problem():
    """Weighted normal equations with Tukey weights recover the true motion of a linear model
    whose residuals carry a block of gross outliers; plain least squares does not."""
    rng = np.random.default_rng(1)
    L = rng.normal(size=(2000, 6))
    truth = rng.normal(size=6)
    e = L @ truth + rng.normal(0, 0.1, 2000)
    e[:400] += 50.0  # an occluder: 20 % of the pixels
    plain = np.linalg.lstsq(L, e, rcond=None)[0]
    weights = RobustWeights("tukey", "tukey", scale_floor=0.05)
    x = plain
    for _ in range(10):
        w = weights(e - L @ x)
        x = np.linalg.solve(L.T @ (L * w[:, None]), L.T @ (w * e))
    assert np.linalg.norm(plain - truth) > 1.0 and np.linalg.norm(x - truth) < 0.02


def test_affine_normalisation_removes_a_gain_and_bias():
    rng = np.random.default_rng(2)
    desired = rng.uniform(20, 230, 5000)
    current = 0.7 * desired + 25.0
    gain, bias = AffineNormalization().fit(current, desired)
    np.testing.assert_allclose(gain * current + bias, desired, atol=1e-9)
    current[:1000] = 255.0  # an occluder, weighted out
    weights = (np.arange(5000) >= 1000).astype(float)
    gain, bias = AffineNormalization().fit(current, desired, weights)
    assert gain == pytest.approx(1 / 0.7) and bias == pytest.approx(-25 / 0.7)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"estimator": "bisquare"}, "unknown M-estimator 'bisquare': expected one of 'tukey'"),
        ({"early": "l1"}, "unknown early M-estimator 'l1'"),
        ({"scale_floor": 0.0}, "scale_floor must be a positive number, got 0.0"),
        ({"switch_ratio": -1.0}, "switch_ratio must be a positive number"),
    ],
)
def test_bad_robust_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RobustWeights(**kwargs)


def test_bad_normalisation_and_targets():
    with pytest.raises(ValueError, match="unknown normalization 'zncc': expected one of 'none'"):
        make_normalization("zncc")
    with pytest.raises(ValueError, match="robust_on must be one of"):
        make_controller("pgm-robust", robust_on="mixture")
    with pytest.raises(ValueError, match="max_gain must be a number above 1"):
        AffineNormalization(max_gain=0.5)


def test_eroded_weights_distrust_the_neighbours_of_a_rejected_pixel():
    from smm_gym.controllers.robustness.robust_weights import erode_weights

    mask = np.zeros((8, 9), bool)
    mask[1:7, 1:8] = True
    weights = np.ones(mask.sum())
    image = np.ones(mask.shape)
    image[3, 4] = 0.0  # one rejected pixel
    image[1, 1] = 0.5
    out = np.ones(mask.shape)
    out[mask] = erode_weights(image[mask], mask, 1)
    # by hand: the least weight over each pixel's 3x3 square, pixels outside the mask at 1
    expected = np.ones(mask.shape)
    expected[2:5, 3:6] = 0.0
    expected[1:3, 1:3] = 0.5
    np.testing.assert_array_equal(out[mask], expected[mask])
    np.testing.assert_array_equal(erode_weights(weights, mask, 2), weights)
    with pytest.raises(ValueError, match="5 weights for a mask of 42 pixels"):
        erode_weights(np.ones(5), mask, 1)
    with pytest.raises(ValueError, match="erosion must be a non-negative integer"):
        RobustWeights(erosion=-1)
    # the switch is counted before erosion; the eroded weights are returned
    robust = RobustWeights(estimator="tukey", early="tukey", erosion=1)
    residual = np.zeros(mask.sum())
    residual[np.flatnonzero(image[mask] == 0.0)] = 1e3
    eroded = robust(residual, mask=mask)
    assert eroded.sum() == mask.sum() - 9 and robust(residual).sum() == mask.sum() - 1
