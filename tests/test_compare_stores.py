"""benchmarks/compare_stores.py: two stores, or two boards, cell by cell."""

import json
import subprocess
import sys
from pathlib import Path

from smm_gym.evaluation.leaderboard import build
from smm_gym.evaluation.runner import evaluate

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "compare_stores.py"
FAST = {"env_kwargs": {"image_size": (32, 32)}, "max_steps": 60, "episodes": 3}


def compare(a, b):
    out = subprocess.run([sys.executable, SCRIPT, a, b], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout, json.loads(out.stdout.splitlines()[-1])


def test_stores_and_boards_agree_and_disagree_where_they_should(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    for out in (a, b):
        evaluate("pbvs", "Planar3DoF-v0", "paper-table1", output=out, **FAST)
    evaluate("ibvs", "Planar3DoF-v0", "paper-table1", output=a, **FAST)
    _, same = compare(a, b)
    assert same["equal"] == 3 and same["different"] == 0 and same["only_a"] == 3
    assert (same["cells"], same["agree"]) == (2, 1)  # ibvs is only in A

    lines = b.read_text().splitlines()
    changed = json.loads(lines[1])
    changed["iterations"] += 1
    b.write_text("\n".join([lines[0], json.dumps(changed), lines[2]]) + "\n")
    table, figures = compare(a, b)
    assert figures["different"] == 1 and figures["equal"] == 2
    assert "Planar3DoF-v0 paper-table1 pbvs" in table and "[1]" in table
    assert not any(figures["class_changes"].values())  # more iterations, the same classes

    changed["success_cns"] = not changed["success_cns"]
    changed["stop_reason"] = "edited"
    b.write_text("\n".join([lines[0], json.dumps(changed), lines[2]]) + "\n")
    table, figures = compare(a, b)
    assert figures["class_changes"]["success_cns"] == 1
    assert figures["class_changes"]["stop_reason"] == 1
    assert figures["class_changes"]["success"] == 0
    assert "pbvs #1" in table and "-> 'edited'" in table
    changed["success_cns"] = not changed["success_cns"]
    changed["stop_reason"] = json.loads(lines[1])["stop_reason"]
    b.write_text("\n".join([lines[0], json.dumps(changed), lines[2]]) + "\n")

    boards = []
    for store in (a, b):
        records = [json.loads(line) for line in store.read_text().splitlines()]
        boards.append(build(records, tmp_path / store.stem)["csv"])
    _, board = compare(*boards)
    assert board == {"mode": "boards", "cells": 2, "agree": 1, "differ": 1}
