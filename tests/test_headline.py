"""The board's headline (rates aggregated over cells) and its comparisons, on hand-made records."""

import math

import pytest

from smm_gym.evaluation.headline import (
    comparisons,
    comparisons_markdown,
    headline_markdown,
    headline_rows,
)


def episode(controller, scenario, index, success, iterations=10, privileged=False):
    return {
        "env": "smm_gym/FreeCamera6DoF-v0",
        "scenario": scenario,
        "controller": controller,
        "episode": index,
        "success": success,
        "success_inria": True,
        "final_translation_error": 0.0005 if success else 0.5,
        "final_rotation_error": 0.05 if success else 20.0,
        "failure": None,
        "iterations": iterations,
        "ms_per_step": 1.0 if controller == "a" else 3.0,
        "privileged": privileged,
    }


def board():
    """a: 4/4 on cell x, 1/2 on y; b: 2/4 on x, 0/2 on y; c: an oracle, all successes."""
    records = [episode("a", "x", i, True, 10 + i) for i in range(4)]
    records += [episode("a", "y", i, i == 0, 50) for i in range(2)]
    records += [episode("b", "x", i, i < 2, 20) for i in range(4)]
    records += [episode("b", "y", i, False) for i in range(2)]
    records += [episode("c", s, i, True, privileged=True) for s in "xy" for i in range(2)]
    return records


def test_a_rate_is_the_mean_of_the_per_cell_rates():
    rows = {r["controller"]: r for r in headline_rows(board())}
    a = rows["a"]
    assert a["success"]["rate"] == pytest.approx((1.0 + 0.5) / 2)  # not 5 / 6 pooled
    low, high = a["success"]["ci95"]
    assert 0.5 <= low <= a["success"]["rate"] <= high <= 1.0
    assert a["success_1cm"]["rate"] == a["success"]["rate"]  # from the final errors
    assert a["median_iterations"] == 12  # over the 5 precise successes: 10, 11, 12, 13, 50
    assert (a["cells"], a["episodes"], a["ms_per_step"]) == (2, 6, 1.0)
    assert rows["b"]["success"]["rate"] == pytest.approx(0.25)
    assert [r["controller"] for r in headline_rows(board())] == ["c", "a", "b"]


def test_comparisons_leave_out_the_oracle_and_pair_the_same_starts():
    records = board()
    result = comparisons(records, headline_rows(records))
    assert result["best"] == ["a", "b"]
    p, low, high = result["improvement"][("a", "b")]
    # per cell p_a (1 - p_b) + (p_a p_b + (1 - p_a)(1 - p_b)) / 2: x 0.75, y 0.75
    assert p == pytest.approx(0.75) and low <= p <= high
    only_a, only_b, p_value = result["mcnemar"][("smm_gym/FreeCamera6DoF-v0", "x")]
    assert (only_a, only_b) == (2, 0) and p_value == pytest.approx(0.5)
    text = comparisons_markdown(result)
    assert "| a | b | 0.750" in text and "| FreeCamera6DoF-v0 | x | 2 | 0 | 0.5 |" in text
    apart = [*records, *(episode("e", "z", i, True) for i in range(3))]  # no cell with a, b
    assert ("a", "e") not in comparisons(apart, headline_rows(apart))["improvement"]
    alone = [r for r in records if r["controller"] != "b"]
    assert "nothing to compare" in comparisons_markdown(comparisons(alone, headline_rows(alone)))


def test_the_headline_table_has_one_row_per_controller():
    rows = headline_rows(board())
    text = headline_markdown(rows)
    assert text.count("\n") == 1 + len(rows)
    assert "| a | 2 | 6 | 75 [" in text
    nothing = headline_rows([episode("d", "x", 0, False)])
    assert math.isnan(nothing[0]["median_iterations"]) and "| d | 1 | 1 | 0 [0, 0]" in (
        headline_markdown(nothing)
    )
