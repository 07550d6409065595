"""How many injected bugs do the tests catch? Mutation testing (cosmic-ray) of the modules the
records and the control laws rest on.

Usage: python benchmarks/mutation_score.py [--module NAME ...] [--out DIR] [--retest-survivors]
       (needs the mutation extra: pip install -e ".[test,mutation]")

For each module cosmic-ray makes every mutant its operators allow (a comparison flipped, a
number changed, a statement removed, ...), applies it to the file on disk, runs the module's
own tests (``MODULES``, stopping at the first failure) and restores the file. A mutant is
killed when the tests fail or time out. Sessions are kept in ``DIR/NAME.sqlite``: a rerun
resumes where an interrupted one stopped, and ``--retest-survivors`` runs the survivors again
against today's tests (after new tests are written). Mutants inside type annotations are
skipped (never evaluated). The survivors are written to ``DIR/survivors.txt``.

It edits the checkout's files while it runs: run it in a clean checkout, not beside other
work (``git checkout -- .`` restores a run that was killed). Not part of CI: it takes tens of
minutes.
"""

from __future__ import annotations

import argparse
import ast
import json
import sqlite3
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTEST = f"{sys.executable} -m pytest -x -q -p no:cacheprovider -p no:randomly"
#: module -> the tests that are about it
MODULES = {
    "metrics": ("smm_gym/evaluation/metrics.py", "tests/test_metrics.py tests/test_harness.py"),
    "results": (
        "smm_gym/evaluation/results.py",
        "tests/test_records.py tests/test_evaluation.py -k 'not two_processes and not ur5 and "
        "not order_or_workers and not killed and not spawned and not every_suite'",
    ),
    "geometry": ("smm_gym/geometry.py", "tests/test_geometry.py"),
    "laws": ("controllers/laws/control_laws.py", "tests/test_laws.py tests/test_law_rules.py"),
}
#: seconds a mutant's test run may take before it counts as killed (an infinite loop)
TIMEOUT = 120
#: Operators left out (``cr-filter-operators``): replacing an arithmetic operator by a bitwise,
#: shift, power, modulo, floor-division or matrix one, or a comparison by an identity or
#: membership test, mostly makes code that cannot run on floats (an "incompetent" mutant); the
#: arithmetic (+ - * /) and order (< <= > >= == !=) swaps stay.
EXCLUDED_OPERATORS = (
    r"core/ReplaceBinaryOperator_\w+_(BitOr|BitAnd|BitXor|LShift|RShift|MatMult|Pow|Mod|FloorDiv)$",
    r"core/ReplaceComparisonOperator_\w+_(Is|IsNot|In|NotIn)$",
)


def run(*command: str) -> str:
    return subprocess.run(command, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def session(name: str, out: Path, retest_survivors: bool = False) -> Path:
    """Initialise (once) and execute the module's session; its sqlite file."""
    path, tests = MODULES[name]
    config = out / f"{name}.toml"
    config.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{path}"\n'
        f"timeout = {TIMEOUT}\n"
        "excluded-modules = []\n"
        f'test-command = "{PYTEST} {tests}"\n'
        '[cosmic-ray.distributor]\nname = "local"\n'
        "[cosmic-ray.filters.operators-filter]\n"
        f"exclude-operators = {json.dumps(list(EXCLUDED_OPERATORS))}\n"
    )
    database = out / f"{name}.sqlite"
    if not database.exists():
        run("cosmic-ray", "init", str(config), str(database))
        run("cr-filter-pragma", str(database))  # lines marked `# pragma: no mutate`
        run("cr-filter-operators", str(database), str(config))
    skip_annotations(database, ROOT / path)
    if retest_survivors:
        with sqlite3.connect(database) as db:
            db.execute("DELETE FROM work_results WHERE upper(test_outcome) = 'SURVIVED'")
    run("cosmic-ray", "exec", str(config), str(database))
    return database


def annotation_spans(source: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) positions (line, column) of every type annotation of a module."""
    spans = []
    for node in ast.walk(ast.parse(source)):
        found = []
        if isinstance(node, ast.arg | ast.AnnAssign) and node.annotation is not None:
            found.append(node.annotation)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns:
            found.append(node.returns)
        spans += [((a.lineno, a.col_offset), (a.end_lineno, a.end_col_offset)) for a in found]
    return spans


def skip_annotations(database: Path, module: Path) -> None:
    """Mark the mutants inside type annotations skipped: under ``from __future__ import
    annotations`` Python never evaluates them, so such a mutant cannot change what runs (an
    equivalent mutant, ``int | float`` made ``int + float``)."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    spans = annotation_spans(module.read_text())
    with use_db(str(database), mode=WorkDB.Mode.open) as db:
        for item in db.work_items:
            start = tuple(item.mutations[0].start_pos)
            if any(low <= start < high for low, high in spans):
                db.set_result(
                    item.job_id,
                    WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output="annotation"),
                )


def outcomes(database: Path) -> list[tuple[dict, str]]:
    """(mutation, outcome) of every mutant: killed, survived, skipped or incompetent."""
    found = []
    for line in run("cosmic-ray", "dump", str(database)).splitlines():
        item, result = json.loads(line)
        mutation = item["mutations"][0]
        if result is None:
            outcome = "pending"
        elif result["worker_outcome"] == "skipped":
            outcome = "skipped"
        else:
            outcome = result["test_outcome"]
        found.append((mutation, outcome))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--module", action="append", choices=sorted(MODULES))
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "mutation")
    parser.add_argument(
        "--retest-survivors", action="store_true", help="run the survivors again (new tests)"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows, survivors = {}, []
    for name in args.module or MODULES:
        counts = {"killed": 0, "survived": 0, "incompetent": 0, "skipped": 0, "pending": 0}
        for mutation, outcome in outcomes(session(name, args.out, args.retest_survivors)):
            counts[outcome] += 1
            if outcome == "survived":
                line = mutation["start_pos"][0]
                survivors.append(
                    f"{mutation['module_path']}:{line}: {mutation['operator_name']} "
                    f"#{mutation['occurrence']}"
                )
        tested = counts["killed"] + counts["survived"]
        rows[name] = {**counts, "score": counts["killed"] / tested if tested else float("nan")}
    (args.out / "survivors.txt").write_text("\n".join(survivors) + "\n")
    print(f"{'module':<10} {'mutants':>8} {'killed':>7} {'survived':>9} {'score':>7}")
    for name, row in rows.items():
        total = row["killed"] + row["survived"]
        print(
            f"{name:<10} {total:>8} {row['killed']:>7} {row['survived']:>9} "
            f"{100 * row['score']:>6.1f}%"
        )
    killed = sum(r["killed"] for r in rows.values())
    tested = killed + sum(r["survived"] for r in rows.values())
    print(
        f"all {tested} mutants: {100 * killed / tested:.1f} % killed; survivors in "
        f"{args.out / 'survivors.txt'}"
    )
    print(
        json.dumps({"modules": rows, "killed": killed, "mutants": tested, "score": killed / tested})
    )


if __name__ == "__main__":
    main()
