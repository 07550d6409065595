"""Aggregates, probability of improvement and McNemar against direct computations."""

import itertools
import math

import numpy as np
import pytest

from smm_gym.evaluation import comparisons


def records(outcomes):
    """Records of (env, scenario) cells with the given success outcomes."""
    return [
        {"env": env, "scenario": scenario, "episode": i, "success": bool(v)}
        for (env, scenario), values in outcomes.items()
        for i, v in enumerate(values)
    ]


def test_the_aggregate_is_the_mean_of_cell_rates_and_its_interval_the_binomial_one():
    rng = np.random.default_rng(0)
    cells = comparisons.by_cell(
        records({("E", "a"): rng.random(400) < 0.5, ("E", "b"): rng.random(10) < 0.9}), "success"
    )
    point, low, high = comparisons.aggregate(cells)
    assert point == pytest.approx(np.mean([c.mean() for c in cells.values()]))
    assert low < point < high
    # one cell: the percentile interval of a proportion is about p +- 1.96 sqrt(p (1 - p) / n)
    one = {("E", "a"): cells[("E", "a")]}
    p, low, high = comparisons.aggregate(one)
    half = 1.96 * math.sqrt(p * (1 - p) / 400)
    assert low == pytest.approx(p - half, abs=0.01) and high == pytest.approx(p + half, abs=0.01)
    assert comparisons.aggregate(one) == comparisons.aggregate(one)  # seeded


def test_a_cell_without_spread_is_held_fixed_in_the_resampling():
    varied = np.array([0.0, 1.0, 0.0, 1.0, 1.0])
    alone = comparisons.aggregate({("E", "b"): varied})
    for constant in (np.array([1.0]), np.ones(7)):  # one episode, or every episode solved
        point, low, high = comparisons.aggregate({("E", "a"): constant, ("E", "b"): varied})
        assert point == pytest.approx((1 + 0.6) / 2)
        assert (low, high) == pytest.approx((0.5 + alone[1] / 2, 0.5 + alone[2] / 2))
    one = {("E", "a"): np.array([1.0]), ("E", "b"): varied}
    other = {("E", "a"): np.array([0.0]), ("E", "b"): varied}
    p, low, high = comparisons.probability_of_improvement(one, other)
    # cell a: 1 against 0, P = 1; cell b: the same sample, 0.6 * 0.4 + (0.36 + 0.16) / 2 = 0.5
    assert p == pytest.approx((1 + 0.5) / 2) and low <= p <= high


def test_probability_of_improvement_counts_pairs():
    rng = np.random.default_rng(1)
    a = {
        ("E", c): (rng.random(n) < p).astype(float) for c, n, p in (("x", 24, 0.7), ("y", 10, 0.4))
    }
    b = {
        ("E", c): (rng.random(n) < p).astype(float) for c, n, p in (("x", 24, 0.5), ("y", 10, 0.6))
    }
    direct = np.mean(
        [np.mean([(x > y) + 0.5 * (x == y) for x, y in itertools.product(a[c], b[c])]) for c in a]
    )
    point, low, high = comparisons.probability_of_improvement(a, b)
    assert point == pytest.approx(direct) and low < point < high
    assert comparisons.probability_of_improvement(a, a)[0] == pytest.approx(0.5)
    ones, zeros = {("E", "x"): np.ones(5)}, {("E", "x"): np.zeros(5)}
    assert comparisons.probability_of_improvement(ones, zeros) == (1.0, 1.0, 1.0)


def test_mcnemar_is_the_exact_binomial_test_of_the_discordant_pairs():
    a = np.array([1] * 5 + [1] + [0] * 9 + [0] * 5, bool)
    b = np.array([1] * 5 + [0] + [1] * 9 + [0] * 5, bool)
    only_a, only_b, p = comparisons.mcnemar(a, b)
    assert (only_a, only_b) == (1, 9)
    by_hand = 2 * sum(math.comb(10, k) for k in range(0, 2)) / 2**10  # two-sided, k <= 1
    assert p == pytest.approx(by_hand)
    assert comparisons.mcnemar(a, a) == (0, 0, 1.0)


def test_bad_comparisons():
    with pytest.raises(ValueError, match="at least one cell"):
        comparisons.aggregate({})
    with pytest.raises(ValueError, match="share no cell"):
        comparisons.probability_of_improvement({("E", "x"): np.ones(2)}, {("E", "y"): np.ones(2)})
    with pytest.raises(ValueError, match="one shape"):
        comparisons.mcnemar(np.ones(3), np.ones(4))
