"""The feature table: every dense feature x every law, each cell tuned with the same budget.

Usage: python benchmarks/feature_law_grid.py [--budget 40] [--episodes 24] [--test-episodes 24]
       [--features photometric,pgm,smm,dct,pca] [--dir results/tuning/grid] [--workers 2]
       [--figure results/tuning/feature_law_grid.png]

Each (feature, law) cell is a study of ``smm-gym tune`` with the law held fixed
(``smm_gym.evaluation.tuning``; resumable: rerun to continue), then its best configuration runs
``--test-episodes`` of the test split's 6-DOF shells on every test scene. The laws: ViSP's LM
schedule, the adaptive LM, and the adaptive LM with the depth prior (per-pixel features only:
the DCT and PCA projections have no plane estimate). Prints precise and Inria success with
95 % intervals, median iterations and ms per step on the test split, then exact McNemar tests
on the same starts: within each law, every feature against that law's best; within each
feature, every law against that feature's best.
"""

from __future__ import annotations

import argparse
import inspect
import json
import statistics
from pathlib import Path

import _common
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from smm_gym.controllers.registry import CONTROLLERS
from smm_gym.evaluation.comparisons import mcnemar
from smm_gym.evaluation.metrics import wilson_interval
from smm_gym.evaluation.runner import run_tasks, tasks_for
from smm_gym.evaluation.splits import TEST
from smm_gym.evaluation.tuning import (
    DEFAULT_EPISODES,
    DEFAULT_TRIALS,
    REFUSED,
    selection_choice,
    study_name,
    tune,
)

FEATURES = ("photometric", "pgm", "smm", "dct", "pca")
LAWS: dict[str, dict] = {
    "ViSP LM": {"law": "lm"},
    "adaptive LM": {"law": "adaptive-lm"},
    "adaptive LM + depth prior": {"law": "adaptive-lm", "depth_prior": True},
}
#: features without a plane estimate, hence without the depth prior
PROJECTED = ("dct", "pca")


def cells(features: tuple[str, ...] = FEATURES) -> list[tuple[str, str, dict]]:
    """(feature, law, parameters held) of every grid cell. A law without the prior holds
    ``depth_prior=False`` where the feature's default is otherwise (smm's ``None``: on beside an
    interaction at the current image)."""
    out = []
    for feature in features:
        default = inspect.signature(CONTROLLERS[feature][0]).parameters.get("depth_prior")
        for law, fixed in LAWS.items():
            if feature in PROJECTED:
                if "depth_prior" not in fixed:
                    out.append((feature, law, fixed))
                continue
            if "depth_prior" not in fixed and default.default is not False:
                fixed = {**fixed, "depth_prior": False}
            out.append((feature, law, fixed))
    return out


def cell_rates(records: list[dict]) -> dict:
    row = {"episodes": len(records), "outcomes": _outcomes(records)}
    for key in ("success", "success_inria"):
        k = sum(bool(r[key]) for r in records)
        row[key] = {"rate": k / len(records), "ci95": list(wilson_interval(k, len(records)))}
    row["median_iterations"] = statistics.median(r["iterations"] for r in records)
    row["ms_per_step"] = statistics.median(r["ms_per_step"] for r in records)
    return row


def _outcomes(records: list[dict]) -> dict[str, bool]:
    """Precise success keyed by start (``scenario/episode``), for the paired tests."""
    return {f"{r['scenario']}/{r['episode']}": bool(r["success"]) for r in records}


def paired_tests(rows: list[dict]) -> list[dict]:
    """McNemar of every cell against the best cell sharing its law, then its feature (the
    same starts: both ran every test scene's first episodes)."""
    cells = [r for r in rows if "success" in r]
    tests = []
    for group in ("law", "feature"):
        for value in dict.fromkeys(r[group] for r in cells):
            members = [r for r in cells if r[group] == value]
            best = max(members, key=lambda r: r["success"]["rate"])
            for r in members:
                if r is best:
                    continue
                starts = sorted(best["outcomes"].keys() & r["outcomes"].keys())
                only_best, only_other, p = mcnemar(
                    [best["outcomes"][k] for k in starts], [r["outcomes"][k] for k in starts]
                )
                tests.append(
                    {
                        "within": f"{group} {value}",
                        "best": f"{best['feature']} / {best['law']}",
                        "other": f"{r['feature']} / {r['law']}",
                        "starts": len(starts),
                        "only_best": only_best,
                        "only_other": only_other,
                        "p": p,
                    }
                )
    return tests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--budget", type=int, default=DEFAULT_TRIALS)
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES)
    parser.add_argument("--test-episodes", type=int, default=24)
    parser.add_argument("--features", default=",".join(FEATURES))
    parser.add_argument("--dir", default="results/tuning/grid")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--figure")
    args = parser.parse_args()
    rows = []
    for feature, law, fixed in cells(tuple(args.features.split(","))):
        study = tune(
            feature,
            args.budget,
            episodes=args.episodes,
            directory=args.dir,
            fixed=fixed,
            workers=args.workers,
        )
        name, chosen = selection_choice(study)
        params = {**fixed, **chosen}
        if study.best_value == REFUSED:  # every trial a combination the factory refuses
            rows.append({"feature": feature, "law": law, "refused": True})
            continue
        tasks = [
            task
            for scene in TEST.scenes()
            for task in tasks_for(
                feature,
                "FreeCamera6DoF-v0",
                f"test-shells-{scene}",
                episodes=args.test_episodes,
                controller_kwargs=params,
                trajectories=False,
            )
        ]
        output = Path(args.dir) / "test_split.jsonl"
        records = run_tasks(tasks, output=output, workers=args.workers)
        rows.append(
            {
                "feature": feature,
                "law": law,
                "study": study_name(feature, fixed),
                "params": params,
                "selected": name,
                "tune_score": study.user_attrs["selection"]["scores"][name][0],
                **cell_rates(records),
            }
        )
    print(f"feature x law, each tuned ({args.budget} trials x {args.episodes} tune episodes);")
    print(f"test split: FreeCamera6DoF-v0 shells on {len(TEST.scenes())} scenes")
    print(
        f"{'feature':<12} {'law':<26} {'precise %':>18} {'Inria %':>18} {'median it.':>10} "
        f"{'ms/step':>8}"
    )
    for r in rows:
        if r.get("refused"):
            print(f"{r['feature']:<12} {r['law']:<26} every trial refused by the factory")
            continue
        rates = []
        for key in ("success", "success_inria"):
            low, high = (100 * x for x in r[key]["ci95"])
            rates.append(f"{100 * r[key]['rate']:5.1f} [{low:4.1f}, {high:5.1f}]")
        print(
            f"{r['feature']:<12} {r['law']:<26} {rates[0]:>18} {rates[1]:>18} "
            f"{r['median_iterations']:>10.0f} {r['ms_per_step']:>8.2f}"
        )
    tests = paired_tests(rows)
    print("\npaired (McNemar, precise): the best cell against each other one on the same starts")
    print(f"{'within':<34} {'best':<36} {'other':<36} {'best only':>9} {'other only':>10} p")
    for t in tests:
        print(
            f"{t['within']:<34} {t['best']:<36} {t['other']:<36} {t['only_best']:>9} "
            f"{t['only_other']:>10} {t['p']:.2g}"
        )
    if args.figure:
        _figure(rows, Path(args.figure))
    for r in rows:
        r.pop("outcomes", None)
    print(
        json.dumps(
            {
                "benchmark": "feature_law_grid",
                "versions": _common.versions(),
                "cells": rows,
                "paired": tests,
            }
        )
    )


def _figure(rows: list[dict], path: Path) -> None:
    """Precise success on the test split, one group of bars per feature, one bar per law."""
    features = list(dict.fromkeys(r["feature"] for r in rows))
    fig, ax = plt.subplots(figsize=(7.2, 4.0), dpi=110)
    width = 0.8 / len(LAWS)
    for j, law in enumerate(LAWS):
        cells = {r["feature"]: r["success"] for r in rows if r["law"] == law and "success" in r}
        present = [(i, cells[f]) for i, f in enumerate(features) if f in cells]
        xs = [i + (j - (len(LAWS) - 1) / 2) * width for i, _ in present]
        ys = [c["rate"] for _, c in present]
        lo = [c["rate"] - c["ci95"][0] for _, c in present]
        hi = [c["ci95"][1] - c["rate"] for _, c in present]
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=law)
    ax.set_xticks(range(len(features)), features)
    ax.set(ylabel="precise success, test split", ylim=(0, 1.05), title="feature x law, each tuned")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()
