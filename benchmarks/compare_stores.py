"""Do two runs agree? Two record stores compared cell by cell and episode by episode, or two
leaderboard CSVs cell by cell.

Usage: python benchmarks/compare_stores.py A.jsonl B.jsonl [--suite NAME] [--show N]
       python benchmarks/compare_stores.py A/leaderboard.csv B/leaderboard.csv

Stores: episodes are matched by their key (env, controller, scenario, episode, seed, config;
the last record of a key counts) and compared on every field but the timings and ``meta``
(versions, code digest, machine); ``--suite`` keeps the episodes of one leaderboard suite.
A cell (env, scenario, controller) agrees when its episodes are the same in both and each
agrees. Episodes present in both are also compared by class: whether each of the four success
definitions (precise, 1 cm, Inria, CNS) holds, the failure and the stop reason; every change of
class is listed. CSVs: a cell agrees when its episode count and its four success rates are
equal. The table lists the cells that disagree; the last line is one JSON object with the
counts.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from smm_gym.evaluation.leaderboard import SUCCESS_KEYS, suite_tasks
from smm_gym.evaluation.results import read_records, record_key
from smm_gym.evaluation.runner import TIMING_FIELDS, stored_records

IGNORED = (*TIMING_FIELDS, "meta")


def comparable(record: dict[str, Any]) -> str:
    """A record's outcome as canonical JSON text (NaN equal to NaN)."""
    return json.dumps({k: v for k, v in record.items() if k not in IGNORED}, sort_keys=True)


def compare_stores(a: list[dict], b: list[dict]) -> dict[str, Any]:
    """Per cell: episodes only in A, only in B, equal and different."""
    by_a = {record_key(r): r for r in a}
    by_b = {record_key(r): r for r in b}
    cells: dict[tuple, dict[str, list]] = defaultdict(
        lambda: {"only_a": [], "only_b": [], "equal": [], "different": []}
    )
    for key in by_a.keys() | by_b.keys():
        cell = cells[(key[0].split("/")[-1], key[2], key[1])]
        if key not in by_b:
            cell["only_a"].append(key[3])
        elif key not in by_a:
            cell["only_b"].append(key[3])
        elif comparable(by_a[key]) == comparable(by_b[key]):
            cell["equal"].append(key[3])
        else:
            cell["different"].append(key[3])
    return dict(sorted(cells.items()))


CLASS_FIELDS = (*SUCCESS_KEYS, "failure", "stop_reason")


def class_changes(a: list[dict], b: list[dict]) -> dict[str, list[tuple]]:
    """Per class field: the episodes present in both stores whose value differs, as
    (env, scenario, controller, episode, value in A, value in B)."""
    by_a = {record_key(r): r for r in a}
    by_b = {record_key(r): r for r in b}
    changes: dict[str, list[tuple]] = {field: [] for field in CLASS_FIELDS}
    for key in sorted(by_a.keys() & by_b.keys(), key=str):
        for field in CLASS_FIELDS:
            x, y = by_a[key].get(field), by_b[key].get(field)
            if x != y:
                changes[field].append((key[0].split("/")[-1], key[2], key[1], key[3], x, y))
    return changes


def read_board(path: Path) -> dict[tuple, dict[str, float]]:
    with path.open(newline="") as handle:
        return {
            (r["env"].split("/")[-1], r["scenario"], r["controller"]): {
                k: float(r[k]) for k in ("episodes", *SUCCESS_KEYS)
            }
            for r in csv.DictReader(handle)
        }


def compare_boards(a: Path, b: Path) -> tuple[list[tuple], dict[str, Any]]:
    board_a, board_b = read_board(a), read_board(b)
    rows, agree = [], 0
    for cell in sorted(board_a.keys() | board_b.keys()):
        x, y = board_a.get(cell), board_b.get(cell)
        same = x is not None and y is not None and all(math.isclose(x[k], y[k]) for k in x)
        agree += same
        if not same:
            rows.append((cell, x, y))
    total = len(board_a.keys() | board_b.keys())
    return rows, {"cells": total, "agree": agree, "differ": total - agree}


def _rates(values: dict[str, float] | None) -> str:
    if values is None:
        return "(absent)"
    rates = " / ".join(f"{100 * values[k]:.1f}" for k in SUCCESS_KEYS)
    return f"{int(values['episodes'])} ep, {rates} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--suite", help="only the episodes of this leaderboard suite")
    parser.add_argument("--show", type=int, default=5, help="episodes listed per cell")
    args = parser.parse_args()
    for path in (args.a, args.b):
        if not path.is_file():
            parser.error(f"{path} is not a file")
    if args.a.suffix == ".csv":
        rows, figures = compare_boards(args.a, args.b)
        print(f"{'cell':<62} {'A: success / 1 cm / Inria / CNS':<36} B")
        for cell, x, y in rows:
            print(f"{' '.join(cell):<62} {_rates(x):<36} {_rates(y)}")
        print(f"{figures['agree']} of {figures['cells']} cells agree")
        print(json.dumps({"mode": "boards", **figures}))
        return
    a, b = read_records(args.a), read_records(args.b)
    if args.suite:
        tasks = suite_tasks(args.suite)
        a, b = stored_records(tasks, a)[0], stored_records(tasks, b)[0]
    cells = compare_stores(a, b)
    print(f"{'cell':<62} {'equal':>6} {'differ':>6} {'only A':>6} {'only B':>6}  episodes")
    for cell, found in cells.items():
        counts = [len(found[k]) for k in ("equal", "different", "only_a", "only_b")]
        if counts[1:] == [0, 0, 0]:
            continue
        listed = sorted(found["different"] + found["only_a"] + found["only_b"])[: args.show]
        print(
            f"{' '.join(cell):<62} {counts[0]:>6} {counts[1]:>6} {counts[2]:>6} {counts[3]:>6}"
            f"  {listed}"
        )
    agree = sum(not (c["different"] or c["only_a"] or c["only_b"]) for c in cells.values())
    totals = {k: sum(len(c[k]) for c in cells.values()) for k in next(iter(cells.values()), {})}
    print(f"{agree} of {len(cells)} cells agree episode for episode; episodes: {totals}")
    changes = class_changes(a, b)
    both = totals.get("equal", 0) + totals.get("different", 0)
    print(f"\nclass changes over the {both} episodes in both stores:")
    for field, listed in changes.items():
        print(f"  {field:<14} {len(listed):>5}")
        for env, scenario, controller, episode, x, y in listed[: args.show]:
            print(f"      {env} {scenario} {controller} #{episode}: {x!r} -> {y!r}")
    counts = {field: len(listed) for field, listed in changes.items()}
    print(
        json.dumps(
            {
                "mode": "stores",
                "cells": len(cells),
                "agree": agree,
                **totals,
                "class_changes": counts,
            }
        )
    )


if __name__ == "__main__":
    main()
