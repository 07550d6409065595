"""Does the heavy tail widen the basin? SMM variants against photometric and PGM servoing.

Usage: python benchmarks/smm_study.py [--workers N] [--lookat N] [--out DIR] [--variants A,B]
                                      [--texture NAME_OR_FILE]

Every variant is a named SMM preset of the registry (``features.smm.SMM_PRESETS``)
that changes one choice of the study's base ``smm@desired``, the adaptive Levenberg-Marquardt
law with L at the desired image (the default ``smm`` runs as ``smm@mean``, L at the mean image):
the mixing weights, the dof (from sigma, fixed at 3, or the Gaussian limit 1e6), the bandwidth
(1-8 px, and coarse to fine from 8 px), the law (Gauss-Newton, constant-mu LM) and the
interaction matrix (desired, mean, current); photometric and PGM run with their default law
and with the adaptive one. Each runs on FreeCamera6DoF-v0 over the 48 starts of ``shells`` and
the first N (100) of the Inria ``lookat`` set, on the default texture unless ``--texture``,
800 iterations at most.
Success is the precise criterion (1 mm, 0.1 deg), with Wilson 95 % intervals. Episodes are
stored in ``DIR/records.jsonl`` (a rerun resumes); the figure is
``DIR/success_vs_displacement.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _common
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from smm_gym.controllers.features.smm import SMM_PRESETS
from smm_gym.evaluation.figures import plot_rates
from smm_gym.evaluation.metrics import wilson_interval
from smm_gym.evaluation.runner import evaluate

#: variant name -> (registry controller, keyword overrides): the default ``smm`` (the mean's
#: basin, L* near the goal, its fine stage down to 0.5 px), the SMM presets of the registry
#: (``SMM_PRESETS``, one choice changed from ``smm@desired``; ``smm@mean`` is the default ``smm``
#: up to the adaptive rule's release, where ``smm`` turns to L at the desired image), and
#: photometric and PGM with their default law and with the adaptive one (PGM also with L at the
#: current image, at Z* and at the depth estimated online).
VARIANTS: dict[str, tuple[str, dict]] = {
    "smm": ("smm", {}),
    **{name: ("smm", {**overrides, "name": name}) for name, (overrides, _) in SMM_PRESETS.items()},
    "photometric": ("photometric", {}),
    "photometric-alm": ("photometric", {"law": "adaptive-lm", "name": "photometric-alm"}),
    "pgm": ("pgm", {}),
    "pgm-alm": ("pgm", {"law": "adaptive-lm", "name": "pgm-alm"}),
    "pgm-current-alm": (
        "pgm",
        {"law": "adaptive-lm", "interaction": "current", "name": "pgm-current-alm"},
    ),
    "pgm-current-alm-estimated": (
        "pgm",
        {
            "law": "adaptive-lm",
            "interaction": "current",
            "current_depth": "estimated",
            "name": "pgm-current-alm-estimated",
        },
    ),
}
GROUPS = {
    "model": ("smm@desired", "smm@uniform", "smm@nu3", "smm@gauss"),
    "feature": ("smm@desired", "smm@mean", "photometric", "photometric-alm", "pgm", "pgm-alm"),
    "bandwidth": (
        "smm@desired",
        "smm@h1",
        "smm@h4",
        "smm@h8",
        "smm@c2f",
        "smm",
        "smm@single-scale",
    ),
    "law and interaction": (
        "smm@desired",
        "smm@gn",
        "smm@lm",
        "smm@mean",
        "smm@current",
        "smm",
        "smm@at-current",
    ),
    "depth at the current image": (
        "smm",
        "smm@estimated",
        "smm@at-current",
        "smm@at-current-estimated",
        "pgm-current-alm",
        "pgm-current-alm-estimated",
    ),
    "depth prior": (
        "smm",
        "smm@without-depth-prior",
        "smm@at-current-depth-prior",
        "smm@at-current-estimated",
    ),
    "normaliser, floor, shape": (
        "smm@0.3",
        "smm@floor-stop",
        "smm@own",
        "smm@own-exact",
        "smm",
        "smm@iso",
    ),
}
CELLS = ("shells", "lookat")
BINS = {"shells": (0.0, 0.075, 0.15, 0.25, 0.35, 0.45, 0.55), "lookat": (0.0, 0.2, 0.4, 0.6, 0.9)}


def run(
    out: Path, workers: int, lookat: int, names: list[str], env_kwargs: dict
) -> dict[str, dict[str, list[dict]]]:
    """The variants' records per scenario (resumed from ``out/records.jsonl``)."""
    records: dict[str, dict[str, list[dict]]] = {}
    for name in names:
        controller, overrides = VARIANTS[name]
        for scenario in CELLS if lookat else CELLS[:1]:
            records.setdefault(name, {})[scenario] = evaluate(
                controller,
                "FreeCamera6DoF-v0",
                scenario,
                episodes=lookat if scenario == "lookat" else None,
                controller_kwargs=overrides,
                env_kwargs=env_kwargs,
                output=out / "records.jsonl",
                workers=workers,
                trajectories=False,
            )
    return records


def rate(rows: list[dict], key: str = "success") -> tuple[int, int, float, float]:
    """Successes (``key``: precise, or ``success_1cm``), valid starts, the Wilson 95 %
    interval."""
    valid = [r for r in rows if np.isfinite(r["initial_translation_error"])]
    k = sum(bool(r[key]) for r in valid)
    return (k, len(valid), *wilson_interval(k, len(valid)))


def figure(records: dict[str, dict[str, list[dict]]], path: Path) -> None:
    """Success against initial translation error, one row per group, one column per set (the
    variants that ran)."""
    groups = {g: [n for n in names if n in records] for g, names in GROUPS.items()}
    groups = {g: names for g, names in groups.items() if names}
    sets = list(next(iter(records.values())))
    fig, axes = plt.subplots(
        len(groups), len(sets), figsize=(11, 2.5 * len(groups)), dpi=100, squeeze=False
    )
    for row, (group, names) in enumerate(groups.items()):
        for col, scenario in enumerate(sets):
            ax = axes[row, col]
            rows = {name: records[name][scenario] for name in names}
            plot_rates(ax, rows, "initial_translation_error", BINS[scenario])
            ax.set(ylim=(-0.05, 1.05), title=f"{group}: {scenario}")
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel("precise (1 mm, 0.1 deg)")
            if row == len(groups) - 1:
                ax.set_xlabel("initial translation error (m)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--lookat", type=int, default=100, help="lookat starts (of 500; 0: shells only)"
    )
    parser.add_argument("--out", type=Path, default=Path("results/smm_study"))
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset")
    parser.add_argument("--texture", help="a texture name or image file (default: the env's)")
    args = parser.parse_args()
    names = args.variants.split(",")
    unknown = sorted(set(names) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variants {unknown}: expected some of {', '.join(VARIANTS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    env_kwargs = {} if args.texture is None else {"texture": args.texture}
    records = run(args.out, args.workers, args.lookat, names, env_kwargs)
    suffix = "" if args.texture is None else f"_{Path(args.texture).stem}"
    figure(records, args.out / f"success_vs_displacement{suffix}.png")
    summary = {}
    sets = list(records[names[0]])
    header = "".join(f" {s + ' precise':>22} {s + ' 1 cm':>11}" for s in sets)
    print(f"{'variant':<15}{header} {'median it.':>10}")
    for name in names:
        cells, text = {}, []
        for scenario in sets:
            k, n, low, high = rate(records[name][scenario])
            k_cm = rate(records[name][scenario], "success_1cm")[0]
            cells[scenario] = {
                "successes": k,
                "starts": n,
                "wilson_95": [low, high],
                "within_1cm": k_cm,
            }
            text.append(f" {f'{k:>3}/{n:<3} [{low:.2f}, {high:.2f}]':>22} {f'{k_cm}/{n}':>11}")
        its = [r["iterations"] for s in records[name].values() for r in s if r["success"]]
        median = float(np.median(its)) if its else None
        summary[name] = {**cells, "median_iterations": median}
        print(f"{name:<15}{''.join(text)} {median if median else '-':>10}")
    print(json.dumps({"benchmark": "smm_study", "versions": _common.versions(), **summary}))


if __name__ == "__main__":
    main()
