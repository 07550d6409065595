"""The seed paper's Tables 1 and 2 beside this suite's controllers on the same starts.

Usage: python benchmarks/paper_tables.py [--controllers smm,pgm,...] [--max-steps N]

Table 1 runs on Planar3DoF-v0, Table 2 on FreeCamera6DoF-v0 (default scenes). Final errors are
measured at convergence (the harness stop rule); rotations are theta-u components in degrees
(the paper lists Euler angles; for these small rotations the two agree to well under the
digits shown). Prints Markdown tables, a success summary, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math

import _common

from smm_gym.controllers.registry import make_controller
from smm_gym.harness import make_env, run_episode
from smm_gym.scenarios import (
    PAPER_TABLE1,
    PAPER_TABLE1_FINAL,
    PAPER_TABLE2,
    PAPER_TABLE2_FINAL,
    get_scenario,
)

TABLES = {
    "paper-table1": ("Planar3DoF-v0", PAPER_TABLE1, PAPER_TABLE1_FINAL, (0, 1, 5)),
    "paper-table2": ("FreeCamera6DoF-v0", PAPER_TABLE2, PAPER_TABLE2_FINAL, (0, 1, 2, 3, 4, 5)),
}


def axis_values(error: list[float], axes: tuple[int, ...]) -> list[float]:
    """Translations in m, rotations in deg, for the listed pose-error axes."""
    return [error[a] if a < 3 else math.degrees(error[a]) for a in axes]


def fmt(values: list[float], axes: tuple[int, ...], unit_m: float = 1.0) -> str:
    """Translations scaled by ``unit_m`` (1 for m, 1e3 for mm), rotations in deg."""
    digits = 4 if unit_m == 1.0 else 3
    return ", ".join(
        f"{v * unit_m:.{digits}f}" if a < 3 else f"{v:.3f}"
        for v, a in zip(values, axes, strict=True)
    )


def run_table(name: str, controllers: list[str], max_steps: int) -> list[dict]:
    env_id, _, paper_final, axes = TABLES[name]
    env = make_env(env_id, max_steps)
    rows = []
    for index, spec in enumerate(get_scenario(name).episodes()):
        row = {
            "table": name,
            "exp": index + 1,
            "initial": axis_values(list(spec_initial(env, spec)), axes),
            "paper_final": list(paper_final[index]),
            "ours": {},
        }
        for controller in controllers:
            r = run_episode(env, make_controller(controller), spec, scenario=name)
            row["ours"][controller] = {
                "final": axis_values(r.final_pose_error, axes),
                "success": r.success,
                "iterations": r.iterations,
            }
        rows.append(row)
    return rows


def spec_initial(env, spec):
    _, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    return info["pose_error"]


def print_markdown(name: str, rows: list[dict], controllers: list[str]) -> None:
    env_id, axes = TABLES[name][0], TABLES[name][3]
    labels = ["tx", "ty", "tz", "rx", "ry", "rz"]
    header = ", ".join(labels[a] + (" (mm)" if a < 3 else " (deg)") for a in axes)
    first = controllers[0]
    print(f"\n### {name} on {env_id}: final errors of {first} beside the paper's SMM\n")
    print(f"Initial errors in m and deg; final errors: {header}.\n")
    print(f"| exp | initial | paper (SMM) | {first} | iterations |")
    print("|---|---|---|---|---|")
    for row in rows:
        o = row["ours"][first]
        mark = "" if o["success"] else " (not converged)"
        print(
            f"| {row['exp']} | {fmt(row['initial'], axes)} | "
            f"{fmt(row['paper_final'], axes, 1e3)} | {fmt(o['final'], axes, 1e3)}{mark} | "
            f"{o['iterations']} |"
        )
    print(f"\n### {name} on {env_id}: every controller\n")
    print(
        "| controller | converged (1 mm, 0.1 deg) | worst converged error (mm, deg) "
        "| median iterations |"
    )
    print("|---|---|---|---|")
    for c in controllers:
        done = [r["ours"][c] for r in rows if r["ours"][c]["success"]]
        worst_t = max(
            (math.hypot(*o["final"][: sum(a < 3 for a in axes)]) for o in done), default=math.nan
        )
        worst_r = max(
            (math.hypot(*o["final"][sum(a < 3 for a in axes) :]) for o in done), default=math.nan
        )
        iterations = sorted(o["iterations"] for o in done)
        median = iterations[len(iterations) // 2] if iterations else "-"
        failed = [str(r["exp"]) for r in rows if not r["ours"][c]["success"]]
        miss = f" (not: {', '.join(failed)})" if failed else ""
        print(
            f"| {c} | {len(done)}/{len(rows)}{miss} | {1e3 * worst_t:.3f}, {worst_r:.4f} | "
            f"{median} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controllers", default="smm,smm-paper,pgm,photometric,ibvs,pbvs")
    parser.add_argument("--max-steps", type=int, default=800)
    args = parser.parse_args()
    _common.one_core()
    controllers = args.controllers.split(",")
    results = {}
    for name in TABLES:
        results[name] = run_table(name, controllers, args.max_steps)
        print_markdown(name, results[name], controllers)
    print(
        json.dumps(
            {"benchmark": "paper_tables", "versions": _common.versions(), "results": results}
        )
    )


if __name__ == "__main__":
    main()
