"""The headline of a board: one row per controller aggregated over the board's cells, and the
pairwise comparisons of the best (``smm_gym.evaluation.comparisons``).

A rate is the mean over a controller's cells of its per-cell rates, with a stratified-bootstrap
95 % interval; iterations are the median over its precise successes; ms per step the mean over
its episodes. The comparisons: the probability of improvement of each pair of the ``top`` best
(precise success, on the cells both ran), and per cell McNemar's exact test of the two best on
the same starts.
"""

from __future__ import annotations

import itertools
import math
import statistics
from collections import defaultdict
from typing import Any

from smm_gym.evaluation.comparisons import aggregate, by_cell, mcnemar, probability_of_improvement
from smm_gym.evaluation.metrics import success_1cm

#: Success definitions of the headline, in column order, and their column titles.
HEADLINE_KEYS = {"success": "precise", "success_1cm": "1 cm", "success_inria": "Inria"}


def succeeded(record: dict[str, Any], key: str) -> bool:
    """The record's success under ``key``; records written before ``success_1cm`` existed get
    it from their final errors."""
    if key == "success_1cm" and key not in record:
        t, r = record["final_translation_error"], record["final_rotation_error"]
        return record.get("failure") is None and success_1cm(t, r)
    return bool(record[key])


def _outcomes(records: list[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    """Records with ``key`` present (``succeeded``)."""
    return [r if key in r else {**r, key: succeeded(r, key)} for r in records]


def headline_rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per controller, best precise rate first."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        groups[r["controller"]].append(r)
    rows = []
    for controller, rs in groups.items():
        row: dict[str, Any] = {
            "controller": controller,
            "cells": len({(r["env"], r["scenario"]) for r in rs}),
            "episodes": len(rs),
            "privileged": any(r.get("privileged") for r in rs),
            "reads_depth_map": any(r.get("reads_depth_map") for r in rs),
        }
        for key in HEADLINE_KEYS:
            rate, low, high = aggregate(by_cell(_outcomes(rs, key), key))
            row[key] = {"rate": rate, "ci95": [low, high]}
        precise = [r["iterations"] for r in rs if r["success"]]
        row["median_iterations"] = statistics.median(precise) if precise else math.nan
        row["ms_per_step"] = statistics.fmean(r["ms_per_step"] for r in rs)
        rows.append(row)
    return sorted(rows, key=lambda r: (-r["success"]["rate"], r["controller"]))


def _rate(entry: dict[str, Any]) -> str:
    low, high = (100 * x for x in entry["ci95"])
    return f"{100 * entry['rate']:.0f} [{low:.0f}, {high:.0f}]"


def headline_markdown(rows: list[dict[str, Any]], label=lambda row: row["controller"]) -> str:
    """The headline as one Markdown table (``label(row)`` names a row)."""
    titles = " | ".join(f"{t} % [95 %]" for t in HEADLINE_KEYS.values())
    out = [
        f"| controller | cells | episodes | {titles} | median iterations | ms/step |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        rates = " | ".join(_rate(row[k]) for k in HEADLINE_KEYS)
        iterations = (
            "-" if math.isnan(row["median_iterations"]) else f"{row['median_iterations']:g}"
        )
        out.append(
            f"| {label(row)} | {row['cells']} | {row['episodes']} | {rates} | {iterations} | "
            f"{row['ms_per_step']:.2f} |"
        )
    return "\n".join(out)


def comparisons(
    records: list[dict[str, Any]], rows: list[dict[str, Any]], top: int = 4
) -> dict[str, Any]:
    """The probability of improvement (precise) of each ordered pair of the ``top`` best
    non-oracle rows that share a cell, and per cell McNemar's test of the two best on the
    episodes both ran."""
    best = [r["controller"] for r in rows if not r["privileged"]][:top]
    outcomes = {
        name: by_cell([r for r in records if r["controller"] == name], "success") for name in best
    }
    improvement = {
        (a, b): probability_of_improvement(outcomes[a], outcomes[b])
        for a, b in itertools.combinations(best, 2)
        if set(outcomes[a]) & set(outcomes[b])
    }
    tests = {}
    if len(best) >= 2:
        a, b = outcomes[best[0]], outcomes[best[1]]
        for cell in sorted(set(a) & set(b)):
            if len(a[cell]) == len(b[cell]):
                tests[cell] = mcnemar(a[cell], b[cell])
    return {"best": best, "improvement": improvement, "mcnemar": tests}


def comparisons_markdown(result: dict[str, Any]) -> str:
    """The comparisons as two Markdown tables."""
    best = result["best"]
    if len(best) < 2:
        return "Fewer than two controllers that do not read the true state: nothing to compare."
    out = [
        "## Probability of improvement (precise success)",
        "",
        "P(A > B): the chance that A's episode succeeds where B's fails on the same cell, ties "
        "counted half, averaged over the cells both ran (Agarwal et al. 2021), with its "
        "stratified-bootstrap 95 % interval. Above 0.5: A is better.",
        "",
        "| A | B | P(A > B) [95 %] |",
        "|---|---|---|",
    ]
    for (a, b), (p, low, high) in result["improvement"].items():
        out.append(f"| {a} | {b} | {p:.3f} [{low:.3f}, {high:.3f}] |")
    out += [
        "",
        f"## McNemar's exact test per cell: {best[0]} against {best[1]}",
        "",
        "Discordant pairs on the same starts (only the first succeeds, only the second) and "
        "the two-sided exact p-value.",
        "",
        f"| env | scenario | only {best[0]} | only {best[1]} | p |",
        "|---|---|---|---|---|",
    ]
    for (env, scenario), (only_a, only_b, p) in result["mcnemar"].items():
        out.append(f"| {env.split('/')[-1]} | {scenario} | {only_a} | {only_b} | {p:.3g} |")
    return "\n".join(out)
