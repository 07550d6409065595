"""The seed paper's Tables 1 and 2 beside this suite's controllers on the same starts.

Table 1 runs on Planar3DoF-v0, Table 2 on FreeCamera6DoF-v0, Table 3 on UR5Tabletop-v0
(default scenes). Final errors are
measured at convergence (the harness stop rule); rotations are theta-u components in degrees
(the paper lists Euler angles: at these magnitudes the two agree to the digits shown).
"""

from __future__ import annotations

import math
from typing import Any

from smm_gym.evaluation.runner import evaluate
from smm_gym.evaluation.scenarios import PAPER_TABLE1_FINAL, PAPER_TABLE2_FINAL, PAPER_TABLE3_FINAL

TABLES = {
    "paper-table1": ("Planar3DoF-v0", PAPER_TABLE1_FINAL, (0, 1, 5)),
    "paper-table2": ("FreeCamera6DoF-v0", PAPER_TABLE2_FINAL, (0, 1, 2, 3, 4, 5)),
    "paper-table3": ("UR5Tabletop-v0", PAPER_TABLE3_FINAL, (0, 1, 2, 3, 4, 5)),
}
DEFAULT_CONTROLLERS = ("smm", "smm@paper", "pgm", "photometric", "ibvs", "pbvs")
LABELS = ("tx", "ty", "tz", "rx", "ry", "rz")


def _axes(error: list[float], axes: tuple[int, ...]) -> list[float]:
    """Translations in m, rotations in deg."""
    return [error[a] if a < 3 else math.degrees(error[a]) for a in axes]


def _fmt(values: list[float], axes: tuple[int, ...], scale: float = 1.0) -> str:
    digits = 4 if scale == 1.0 else 3
    return ", ".join(
        f"{v * scale:.{digits}f}" if a < 3 else f"{v:.3f}"
        for v, a in zip(values, axes, strict=True)
    )


def reproduce(
    table: str,
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS,
    max_steps: int = 800,
    workers: int = 1,
) -> dict[str, list[dict[str, Any]]]:
    """Records of every controller on the table's starts, by controller."""
    if table not in TABLES:
        raise ValueError(f"unknown table {table!r}: expected one of {', '.join(TABLES)}")
    env_id = TABLES[table][0]
    return {
        c: evaluate(c, env_id, table, max_steps=max_steps, workers=workers, trajectories=False)
        for c in controllers
    }


def markdown(table: str, results: dict[str, list[dict[str, Any]]]) -> str:
    """Paper-style table of the first controller next to the paper, then a summary of all."""
    env_id, paper_final, axes = TABLES[table]
    controllers = list(results)
    first = controllers[0]
    header = ", ".join(LABELS[a] + (" (mm)" if a < 3 else " (deg)") for a in axes)
    lines = [
        f"### {table} on {env_id}: {first} beside the paper's SMM",
        "",
        f"Initial errors in m and deg; final errors: {header}.",
        "",
        f"| exp | initial | paper (SMM) | {first} | iterations |",
        "|---|---|---|---|---|",
    ]
    for record, paper in zip(results[first], paper_final, strict=True):
        if str(record["failure"]).startswith("invalid_start"):
            lines.append(
                f"| {record['episode'] + 1} | (unreachable start) | "
                f"{_fmt(list(paper), axes, 1e3)} | - | - |"
            )
            continue
        mark = "" if record["success"] else f" ({record['failure'] or 'not converged'})"
        lines.append(
            f"| {record['episode'] + 1} | {_fmt(_axes(record['initial_pose_error'], axes), axes)}"
            f" | {_fmt(list(paper), axes, 1e3)} | "
            f"{_fmt(_axes(record['final_pose_error'], axes), axes, 1e3)}{mark} | "
            f"{record['iterations']} |"
        )
    lines += [
        "",
        f"### {table} on {env_id}: every controller",
        "",
        "| controller | converged (1 mm, 0.1 deg) | worst converged error (mm, deg) "
        "| median iterations |",
        "|---|---|---|---|",
    ]
    for c in controllers:
        done = [r for r in results[c] if r["success"]]
        failed = [str(r["episode"] + 1) for r in results[c] if not r["success"]]
        worst_t = max((1e3 * r["final_translation_error"] for r in done), default=math.nan)
        worst_r = max((r["final_rotation_error"] for r in done), default=math.nan)
        its = sorted(r["iterations"] for r in done)
        miss = f" (not: {', '.join(failed)})" if failed else ""
        worst = f"{worst_t:.3f}, {worst_r:.4f}" if done else "-"
        median = its[len(its) // 2] if its else "-"
        lines.append(f"| {c} | {len(done)}/{len(results[c])}{miss} | {worst} | {median} |")
    return "\n".join(lines)
