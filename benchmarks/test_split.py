"""Controllers on the test split's shells: success over the test cells, with stratified-bootstrap
95 % intervals, the probability of improvement of each pair and, per cell, McNemar's exact test
of the two best.

Usage: python benchmarks/test_split.py --controllers photometric@tuned,photometric@published
       [--env FreeCamera6DoF-v0] [--episodes 24] [--workers 2] [--output runs/test_split.jsonl]

Each controller runs ``--episodes`` of ``test-shells-S`` (starts 0.05-0.5 m drawn from a test
seed) on every test scene ``S`` of ``smm_gym.benchmark.splits.TEST``; episodes are stored in
``--output`` (resumed). No scene or seed of these cells is seen by tuning. A rate is the mean
over the cells (scenes) of the per-cell rates (``smm_gym.benchmark.comparisons``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics

import _common

from smm_gym.benchmark.comparisons import aggregate, by_cell, mcnemar, probability_of_improvement
from smm_gym.benchmark.evaluation import run_tasks, tasks_for
from smm_gym.benchmark.splits import TEST

KEYS = ("success", "success_1cm", "success_inria")


def _rate(entry: dict) -> str:
    low, high = (100 * x for x in entry["ci95"])
    return f"{100 * entry['rate']:5.1f} [{low:4.1f}, {high:5.1f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controllers", required=True)
    parser.add_argument("--env", default="FreeCamera6DoF-v0")
    parser.add_argument("--episodes", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", default="runs/test_split.jsonl")
    args = parser.parse_args()
    rows, outcomes = [], {}
    for controller in args.controllers.split(","):
        tasks = [
            task
            for scene in TEST.scenes()
            for task in tasks_for(
                controller,
                args.env,
                f"test-shells-{scene}",
                episodes=args.episodes,
                trajectories=False,
            )
        ]
        records = run_tasks(tasks, output=args.output, workers=args.workers)
        row = {"controller": controller, "episodes": len(records)}
        outcomes[controller] = by_cell(records, "success")
        for key in KEYS:
            rate, low, high = aggregate(by_cell(records, key))
            row[key] = {"rate": rate, "ci95": [low, high]}
        row["median_iterations"] = statistics.median(r["iterations"] for r in records)
        row["ms_per_step"] = statistics.median(r["ms_per_step"] for r in records)
        rows.append(row)
    print(f"test split: {args.env}, test-shells on {len(TEST.scenes())} scenes")
    print(
        f"{'controller':<24} {'episodes':>8} {'precise %':>18} {'1 cm %':>18} {'Inria %':>18} "
        f"{'median it.':>10} {'ms/step':>8}"
    )
    for r in rows:
        cells = [_rate(r[k]) for k in KEYS]
        print(
            f"{r['controller']:<24} {r['episodes']:>8} {cells[0]:>18} {cells[1]:>18} "
            f"{cells[2]:>18} {r['median_iterations']:>10.0f} {r['ms_per_step']:>8.2f}"
        )
    names = sorted(
        outcomes, key=lambda n: -next(r for r in rows if r["controller"] == n)["success"]["rate"]
    )
    improvement = {
        f"{a} > {b}": probability_of_improvement(outcomes[a], outcomes[b])
        for a, b in itertools.permutations(names, 2)
        if names.index(a) < names.index(b)
    }
    if improvement:
        print("\nprobability of improvement (precise), 95 % interval:")
        for pair, (p, low, high) in improvement.items():
            print(f"  P({pair}) = {p:.3f} [{low:.3f}, {high:.3f}]")
    tests = {}
    if len(names) >= 2:
        best, second = names[:2]
        print(f"\nMcNemar's exact test per cell, {best} against {second}:")
        for cell in outcomes[best]:
            only_a, only_b, p = mcnemar(outcomes[best][cell], outcomes[second][cell])
            tests[cell[1]] = {"only_first": only_a, "only_second": only_b, "p": p}
            print(f"  {cell[1]:<40} {only_a:>3} vs {only_b:>3} discordant, p = {p:.3g}")
    print(
        json.dumps(
            {
                "benchmark": "test_split",
                "versions": _common.versions(),
                "env": args.env,
                "scenes": list(TEST.scenes()),
                "results": rows,
                "probability_of_improvement": improvement,
                "mcnemar": tests,
            }
        )
    )


if __name__ == "__main__":
    main()
