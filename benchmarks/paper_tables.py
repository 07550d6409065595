"""The seed paper's Tables 1 and 2 beside every controller (``smm-gym reproduce`` as a script).

Usage: python benchmarks/paper_tables.py [--controllers smm,pgm,...] [--max-steps N]

Prints the Markdown tables of ``smm_gym.evaluation.reproduce``, then one JSON line with the
final errors.
"""

from __future__ import annotations

import argparse
import json

import _common

from smm_gym.evaluation.reproduce import DEFAULT_CONTROLLERS, TABLES, markdown, reproduce


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS))
    parser.add_argument("--max-steps", type=int, default=800)
    args = parser.parse_args()
    _common.one_core()
    summary = {}
    for table in TABLES:
        results = reproduce(table, tuple(args.controllers.split(",")), args.max_steps)
        print("\n" + markdown(table, results))
        summary[table] = {
            c: [
                {
                    "exp": r["episode"] + 1,
                    "success": r["success"],
                    "final_pose_error": r["final_pose_error"],
                    "iterations": r["iterations"],
                }
                for r in rs
            ]
            for c, rs in results.items()
        }
    print(
        json.dumps(
            {"benchmark": "paper_tables", "versions": _common.versions(), "results": summary}
        )
    )


if __name__ == "__main__":
    main()
