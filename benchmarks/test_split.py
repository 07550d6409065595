"""Controllers on the test split's shells: success over the test cells, with stratified-bootstrap
95 % intervals, the probability of improvement of each pair of the best and, per cell, McNemar's
exact test of the two best (``smm_gym.evaluation.headline``, as on every board).

Usage: python benchmarks/test_split.py --controllers photometric@tuned,photometric@published
       [--env FreeCamera6DoF-v0] [--episodes 24] [--workers 2] [--output runs/test_split.jsonl]

Each controller runs ``--episodes`` of ``test-shells-S`` (starts 0.05-0.5 m drawn from a test
seed) on every test scene ``S`` of ``smm_gym.evaluation.splits.TEST``; episodes are stored in
``--output`` (resumed). No scene or seed of these cells is seen by tuning. A rate is the mean
over the cells (scenes) of the per-cell rates.
"""

from __future__ import annotations

import argparse
import json

import _common

from smm_gym.evaluation.headline import (
    comparisons,
    comparisons_markdown,
    headline_markdown,
    headline_rows,
)
from smm_gym.evaluation.runner import run_tasks, tasks_for
from smm_gym.evaluation.splits import TEST


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controllers", required=True)
    parser.add_argument("--env", default="FreeCamera6DoF-v0")
    parser.add_argument("--episodes", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", default="runs/test_split.jsonl")
    args = parser.parse_args()
    tasks = [
        task
        for controller in args.controllers.split(",")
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
    rows = headline_rows(records)
    tests = comparisons(records, rows)
    print(f"test split: {args.env}, test-shells on {len(TEST.scenes())} scenes\n")
    print(headline_markdown(rows))
    print(f"\n{comparisons_markdown(tests)}")
    print(
        json.dumps(
            {
                "benchmark": "test_split",
                "versions": _common.versions(),
                "env": args.env,
                "scenes": list(TEST.scenes()),
                "results": rows,
                "probability_of_improvement": {
                    f"{a} > {b}": list(v) for (a, b), v in tests["improvement"].items()
                },
                "mcnemar": {
                    f"{env} {scenario}": list(v) for (env, scenario), v in tests["mcnemar"].items()
                },
            }
        )
    )


if __name__ == "__main__":
    main()
