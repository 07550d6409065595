"""The seed paper's claims, each beside the suite's cells that test it and a verdict
(``smm-gym claims`` writes docs/paper-claims.md).

The figures come from the boards' per-cell tables (``results/BOARD/leaderboard.csv``, which
``smm-gym leaderboard`` writes from the records). The verdict rule was fixed before any figure
was read, and it is the same for every claim. Over the claim's cells, the judged SMM row:
- holds: within 1 cm and 1 deg on at least 90 % of the starts of every cell;
- holds with a qualification: the Inria criterion (10 % of the initial errors, or 1 cm and
  1 deg) on at least half of the starts of every cell, or a claim the suite shows in a figure
  but does not measure;
- does not hold: otherwise.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from smm_gym.controllers.names import current_name
from smm_gym.evaluation.splits import TEST

HOLDS, QUALIFIED, FAILS = "holds", "holds with a qualification", "does not hold"
#: The rates a board's row gives, in the page's column order.
RATES = ("success", "success_1cm", "success_inria")


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, in one line, and where the suite tests it: ``board`` (a
    results sub-directory), its ``env`` and ``scenarios``, the SMM row judged (``controller``)
    and the rows shown beside it (``beside``), and the figure to look at. No ``scenarios``:
    the suite shows it (``figure``), but does not measure it."""

    text: str
    board: str
    env: str
    scenarios: tuple[str, ...]
    figure: str
    controller: str = "smm"
    beside: tuple[str, ...] = ()


CLAIMS = (
    Claim(
        "SMM converges from the five planar 3-DOF starts of Table 1.",
        "paper",
        "smm_gym/Planar3DoF-v0",
        ("paper-table1",),
        "paper/success_vs_displacement.png",
        beside=("smm@paper", "photometric", "pgm"),
    ),
    Claim(
        "SMM converges from the ten 6-DOF starts of Table 2 (final errors of 1-12 cm, up to "
        "1.8 deg).",
        "paper",
        "smm_gym/FreeCamera6DoF-v0",
        ("paper-table2",),
        "paper/episode_panel.png",
        beside=("smm@paper", "photometric", "pgm"),
    ),
    Claim(
        "SMM drives the UR5's eye-in-hand camera from the six starts of Table 3.",
        "paper",
        "smm_gym/UR5Tabletop-v0",
        ("paper-table3",),
        "ur5/table3_smm_exp6.png",
        beside=("photometric", "pgm"),
    ),
    Claim(
        "The camera's velocities and path converge smoothly (the paper's trajectory figures).",
        "paper",
        "smm_gym/FreeCamera6DoF-v0",
        (),
        "paper/episode_panel.png",
    ),
    Claim(
        "SMM is robust to distinct image scenes (other content than the tuned one).",
        "full",
        "smm_gym/FreeCamera6DoF-v0",
        tuple(f"test-shells-{scene}" for scene in TEST.scenes()),
        "full/success_vs_displacement.png",
        controller="smm@tuned",
        beside=("pgm@tuned", "photometric@tuned", "homography@tuned"),
    ),
    Claim(
        "SMM works at 50 x 50 as at 100 x 100 images.",
        "robustness",
        "smm_gym/FreeCamera6DoF-v0",
        ("paper-size-50", "paper-size-100"),
        "robustness/success_vs_displacement.png",
        beside=("photometric", "pgm"),
    ),
    Claim(
        "SMM is robust to partial occlusion (a synthetic occluding patch).",
        "occlusion",
        "smm_gym/FreeCamera6DoF-v0",
        ("paper-occlusion",),
        "occlusion/success_vs_occluder_coverage.png",
        beside=("smm-robust", "pgm", "photometric"),
    ),
    Claim(
        "SMM is robust to a cube entering the UR5's view.",
        "paper",
        "smm_gym/UR5Tabletop-Occluded-v0",
        ("random",),
        "paper/success_vs_overlap.png",
        beside=("photometric", "pgm"),
    ),
    Claim(
        "SMM pursues a close view of one object among a cluster (UR5).",
        "paper",
        "smm_gym/UR5Pursuit-v0",
        ("random",),
        "paper/success_vs_displacement.png",
        beside=("photometric", "pgm"),
    ),
)


def read_board(path: Path) -> dict[tuple[str, str, str], dict[str, float]]:
    """``(env, scenario, controller) -> {episodes, success, success_1cm, success_inria}`` of
    a board's leaderboard.csv (controller names as today's)."""
    rows = {}
    with path.open(newline="", encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            key = (row["env"], row["scenario"], current_name(row["controller"]))
            rows[key] = {k: float(row[k]) for k in ("episodes", *RATES)}
    return rows


def _cells(claim: Claim, board: dict, controller: str) -> list[dict[str, float]] | None:
    """The controller's rows of the claim's cells, or None if the board lacks one."""
    cells = [board.get((claim.env, s, controller)) for s in claim.scenarios]
    return None if any(c is None for c in cells) else cells


def _pooled(cells: list[dict[str, float]]) -> dict[str, float]:
    n = sum(c["episodes"] for c in cells)
    return {"episodes": n, **{k: sum(c[k] * c["episodes"] for c in cells) / n for k in RATES}}


def judge(claim: Claim, board: dict) -> tuple[str, dict[str, dict[str, float]]]:
    """The verdict and, per row shown, its rates pooled over the claim's cells."""
    if not claim.scenarios:
        return QUALIFIED, {}
    rows = {c: _cells(claim, board, c) for c in (claim.controller, *claim.beside)}
    pooled = {c: _pooled(cells) for c, cells in rows.items() if cells is not None}
    judged = rows[claim.controller]
    if judged is None:
        return "not measured (the board lacks a cell)", pooled
    if all(c["success_1cm"] >= 0.9 for c in judged):
        return HOLDS, pooled
    if all(c["success_inria"] >= 0.5 for c in judged):
        return QUALIFIED, pooled
    return FAILS, pooled


def markdown(results: Path, link_prefix: str = "../results/") -> str:
    """docs/paper-claims.md from the boards under ``results``."""
    boards = {}
    for board in dict.fromkeys(claim.board for claim in CLAIMS):
        path = results / board / "leaderboard.csv"
        boards[board] = read_board(path) if path.is_file() else {}
    lines = [
        "# The seed paper's claims, answered",
        "",
        "Each claim of Mithun et al.'s SMM paper is listed in one line, with the suite's cells",
        "that test it, a figure, the SMM row's rates and a verdict. Verdict rule (the same for",
        "every claim, fixed before reading the figures): holds = within 1 cm on >= 90 % of",
        "every cell's starts; with a qualification = the Inria criterion on >= half of every",
        "cell's starts, or shown in a figure but not measured; otherwise does not hold.",
        "",
        "Generated by `smm-gym claims` from the boards' per-cell tables",
        "(results/*/leaderboard.csv, written from the records by `smm-gym leaderboard`). Rates:",
        "precise / 1 cm / Inria, %, pooled over the claim's cells.",
        "",
        "| claim | cells | figure | SMM row: precise / 1 cm / Inria (episodes) | beside it | "
        "verdict |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for claim in CLAIMS:
        verdict, pooled = judge(claim, boards[claim.board])
        board_link = f"[{claim.board}]({link_prefix}{claim.board}/leaderboard.md)"
        cells = (
            f"{board_link}: `{claim.env.split('/')[-1]}` "
            + (
                ", ".join(f"`{s}`" for s in claim.scenarios)
                if len(claim.scenarios) <= 3
                else f"{len(claim.scenarios)} test-split shells cells"
            )
            if claim.scenarios
            else f"{board_link}: the episode panel"
        )
        figure = f"[{Path(claim.figure).name}]({link_prefix}{claim.figure})"
        judged = pooled.get(claim.controller)
        row = (
            f"`{claim.controller}`: {_rates(judged)} ({judged['episodes']:.0f})" if judged else "-"
        )
        if judged and len(claim.scenarios) > 1:
            rates = [c["success_1cm"] for c in _cells(claim, boards[claim.board], claim.controller)]
            rate, worst = min(zip(rates, claim.scenarios, strict=True), key=lambda p: p[0])
            row += f"; worst cell `{worst}`: {100 * rate:.0f} % within 1 cm"
        beside = "; ".join(
            f"`{c}` {_rates(pooled[c])}" for c in claim.beside if c in pooled and claim.scenarios
        )
        lines.append(
            f"| {claim.text} | {cells} | {figure} | {row} | {beside or '-'} | **{verdict}** |"
        )
    return "\n".join(lines) + "\n"


def _rates(rates: dict[str, float]) -> str:
    return " / ".join(f"{100 * rates[k]:.0f}" for k in RATES)
