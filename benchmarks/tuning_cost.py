"""What the committed studies cost: each study's trial time, read from its Optuna storage.

Usage: python benchmarks/tuning_cost.py [results/tuning results/tuning/grid ...]

For every ``*.db`` study in the given directories: the finished trials, the sum of their
durations (Optuna's start and completion times, so the pauses of a resumed study do not count)
and the selection stage's wall time where the study recorded it (``selection.seconds``; older
studies did not). Prints one row per study and the total against the issue's 2-hour target for
the grid and all controllers together. The times are what the runs took on the machine that ran
them, shared or not: see docs/tuning.md for which ran alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _common
import optuna

TARGET_SECONDS = 2 * 3600


def study_cost(path: Path) -> dict:
    """Trials, trial seconds and selection seconds (``None`` if not recorded) of one study."""
    storage = f"sqlite:///{path}"
    (summary,) = optuna.get_all_study_summaries(storage)
    study = optuna.load_study(study_name=summary.study_name, storage=storage)
    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    seconds = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in done)
    return {
        "study": f"{path.parent.name}/{summary.study_name}",
        "trials": len(done),
        "trial_seconds": round(seconds, 1),
        "selection_seconds": study.user_attrs.get("selection", {}).get("seconds"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("dirs", nargs="*", default=["results/tuning", "results/tuning/grid"])
    args = parser.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    paths = [p for d in args.dirs for p in sorted(Path(d).glob("*.db"))]
    if not paths:
        raise SystemExit(f"no *.db study in {', '.join(args.dirs)}")
    rows = [study_cost(p) for p in paths]
    print(f"{'study':<52} {'trials':>6} {'trials min':>10} {'selection min':>13}")
    for r in rows:
        sel = r["selection_seconds"]
        sel_text = "not recorded" if sel is None else f"{sel / 60:.1f}"
        print(f"{r['study']:<52} {r['trials']:>6} {r['trial_seconds'] / 60:>10.1f} {sel_text:>13}")
    total = sum(r["trial_seconds"] + (r["selection_seconds"] or 0.0) for r in rows)
    unrecorded = sum(r["selection_seconds"] is None for r in rows)
    print(
        f"total {total / 60:.1f} min over {len(rows)} studies ({unrecorded} selection stages "
        f"not recorded); target {TARGET_SECONDS / 60:.0f} min: "
        f"{'met' if total <= TARGET_SECONDS and not unrecorded else 'not shown met'}"
    )
    print(
        json.dumps(
            {
                "benchmark": "tuning_cost",
                "versions": _common.versions(),
                "studies": rows,
                "total_seconds": round(total, 1),
                "selection_stages_unrecorded": unrecorded,
                "target_seconds": TARGET_SECONDS,
            }
        )
    )


if __name__ == "__main__":
    main()
