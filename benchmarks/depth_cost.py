"""What the planar assumption costs each dense feature in 3-D scenes, and what a depth map buys.

Usage: python benchmarks/depth_cost.py [--store results/scenes/records.jsonl] [--workers 2]
       [--no-run]

Runs (or resumes, in ``--store``) the ``scenes`` suite (``smm_gym.evaluation.leaderboard``): the
dense servos at their tuned settings with L on the constant Z*, on the desired view's depth
map (``C/depth-map``) and, for the per-pixel features whose L is taken at the current image,
on the plane estimated online (``C/depth-plane``), in the test split's 3-D scenes (shells in
every relief and clutter scene, and the parallax-occlusion starts). Prints, per feature and
depth, precise and 1 cm success with Wilson 95 % intervals on the shells and on the parallax
starts, and exact McNemar tests of the depth map and of the estimated plane against Z* on the
same episodes. ``--no-run`` reads the store's records of the suite's tasks as they are (those of
an earlier source digest included, as ``smm-gym leaderboard --from`` does). The last line is one
JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _common
import numpy as np

from smm_gym.evaluation.comparisons import mcnemar
from smm_gym.evaluation.leaderboard import DEPTH_ROWS, Progress, suite_tasks
from smm_gym.evaluation.metrics import wilson_interval
from smm_gym.evaluation.results import read_records
from smm_gym.evaluation.runner import run_tasks, stored_records

FEATURES = ("smm", "pgm", "photometric", "dct", "pca")
DEPTHS = {"constant Z*": "", "depth map": "/depth-map", "estimated plane": "/depth-plane"}
CELL_KINDS = ("shells", "parallax")


def outcomes(records: list[dict], controller: str, kind: str, key: str) -> dict[tuple, bool]:
    """(scenario, episode) -> success by ``key``, for one row on one kind of cell."""
    return {
        (r["scenario"], r["episode"]): bool(r[key])
        for r in records
        if r["controller"] == controller and f"-scene-{kind}-" in r["scenario"]
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--store", default="results/scenes/records.jsonl")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-run", action="store_true", help="read the store only")
    args = parser.parse_args()
    tasks = suite_tasks("scenes")
    if not args.no_run:
        Path(args.store).parent.mkdir(parents=True, exist_ok=True)
        run_tasks(tasks, output=args.store, workers=args.workers, progress=Progress(len(tasks)))
    records, missing = stored_records(tasks, read_records(args.store))
    if missing:
        print(f"note: {missing} of the suite's {len(tasks)} episodes are not in {args.store}")

    rows = []
    print(f"{'feature':<12} {'depth of L':<16} {'cells':<9} {'n':>4} {'precise':>22} {'1 cm':>22}")
    for feature in FEATURES:
        for depth, suffix in DEPTHS.items():
            controller = f"{feature}@tuned{suffix}"
            if controller not in DEPTH_ROWS:
                continue
            for kind in CELL_KINDS:
                row = {"feature": feature, "depth": depth, "cells": kind}
                for key in ("success", "success_1cm"):
                    values = list(outcomes(records, controller, kind, key).values())
                    low, high = wilson_interval(sum(values), len(values)) if values else (0, 0)
                    row["n"] = len(values)
                    row[key] = [sum(values) / max(len(values), 1), low, high]
                if suffix:
                    base = outcomes(records, f"{feature}@tuned", kind, "success")
                    this = outcomes(records, controller, kind, "success")
                    common = sorted(set(base) & set(this))
                    only_this, only_base, p = mcnemar(
                        np.array([this[k] for k in common]), np.array([base[k] for k in common])
                    )
                    row["mcnemar_vs_constant"] = [only_this, only_base, p]
                rows.append(row)
                rates = "  ".join(
                    f"{100 * row[k][0]:5.1f} % [{100 * row[k][1]:4.1f}, {100 * row[k][2]:4.1f}]"
                    for k in ("success", "success_1cm")
                )
                test = row.get("mcnemar_vs_constant")
                extra = f"  vs Z*: +{test[0]} -{test[1]} (p = {test[2]:.2g})" if test else ""
                print(f"{feature:<12} {depth:<16} {kind:<9} {row['n']:>4} {rates}{extra}")
    print(json.dumps({"benchmark": "depth_cost", "versions": _common.versions(), "rows": rows}))


if __name__ == "__main__":
    main()
