"""The comparison table: controllers x envs x scenario sets, from stored episode records.

``run_suite`` evaluates a named suite into one JSONL file: ``quick`` (a subset of the test
split's cells, within 5 minutes on 2 cores) and ``full`` (every test cell) rank each tunable
controller at its tuned and its published settings on scenes and starts no tuning saw
(``smm_gym.evaluation.splits``); ``paper`` holds the seed paper's tables and the development
cells on the default scene. ``build`` turns any set of records into ``leaderboard.md`` (per
cell), ``headline.md`` (aggregated), ``comparisons.md``, ``leaderboard.csv`` and PNG figures,
so ``smm-gym leaderboard --from results.jsonl`` rebuilds everything without rerunning.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import re
import statistics
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from smm_gym.baselines.sb3_policy import SHIPPED, trained_scenes
from smm_gym.evaluation.figures import (
    DISPLACEMENT_BINS,
    OVERLAP_BINS,
    episode_panel,
    severity_curve,
    success_curve,
)
from smm_gym.evaluation.headline import (
    comparisons,
    comparisons_markdown,
    headline_markdown,
    headline_rows,
    succeeded,
)
from smm_gym.evaluation.metrics import mean_ci, wilson_interval
from smm_gym.evaluation.results import atomic_text
from smm_gym.evaluation.runner import run_tasks, tasks_for
from smm_gym.evaluation.scenarios import (
    IMAGE_SIZES,
    LIGHTING_SWEEP,
    OCCLUSION_SWEEP,
    PLANE_TEXTURES,
    SCENARIOS,
    SCENE_CELL_SCENES,
    SCENE_PARALLAX_SCENES,
    TABLE_TEXTURES,
)
from smm_gym.evaluation.splits import TEST

CLASSICAL = ("smm", "pgm", "photometric", "dct", "pca", "homography", "ibvs", "pbvs")
#: The rows of the test-split suites: each tunable controller at its tuned and its published
#: settings (``smm_gym.controllers.settings``); the rest at their defaults.
TEST_ROWS = (
    "smm@tuned",
    "smm@published",
    "pgm@tuned",
    "pgm@published",
    "photometric@tuned",
    "photometric@published",
    "dct@tuned",
    "dct@published",
    "pca@tuned",
    "pca@published",
    "homography@tuned",
    "ibvs",
    "pbvs",
)
DIRECT = ("smm", "pgm", "photometric")


@dataclass(frozen=True)
class Cell:
    """One (env, scenario set) of a suite, with an optional episode count."""

    env: str
    scenario: str
    episodes: int | None = None


#: The dense servos at their tuned settings, each on one depth Z*, on the desired view's
#: depth map (``/depth-map``) and, where their L at the current image allows it, on the plane
#: estimated online (``/depth-plane``): the rows that price the planar assumption in 3-D scenes.
DEPTH_ROWS = (
    "smm@tuned/depth-plane",
    "photometric@tuned/depth-plane",
    *(
        f"{c}@tuned{suffix}"
        for c in ("smm", "pgm", "photometric", "dct", "pca")
        for suffix in ("", "/depth-map")
    ),
)
#: The 3-D scene cells of the test split: shells (12 starts, two per radius) in every test
#: scene and the parallax-occlusion starts of its clutter scenes.
SCENE_CELLS = (
    *(
        Cell("FreeCamera6DoF-Scene-v0", f"test-scene-shells-{s}", 12)
        for s in SCENE_CELL_SCENES["test"]
    ),
    *(
        Cell("FreeCamera6DoF-Scene-v0", f"test-scene-parallax-{s}")
        for s in SCENE_PARALLAX_SCENES["test"]
    ),
)
ROBUST = ("smm-robust", "pgm-robust", "photometric-robust")


SUITES: dict[str, tuple[tuple[str, ...], tuple[Cell, ...]]] = {
    "quick": (
        TEST_ROWS,
        (
            *(Cell("FreeCamera6DoF-v0", f"test-shells-{s}", 8) for s in TEST.scenes(1)),
            *(Cell("Planar3DoF-v0", f"test-shells-{s}", 8) for s in TEST.scenes(1)[1::3]),
            Cell("UR5Tabletop-v0", "test-random", 4),
            Cell(
                "FreeCamera6DoF-Scene-v0", f"test-scene-shells-{SCENE_CELL_SCENES['test'][-1]}", 6
            ),
        ),
    ),
    "full": (
        TEST_ROWS,
        (
            *(Cell("FreeCamera6DoF-v0", f"test-shells-{s}", 24) for s in TEST.scenes()),
            *(Cell("FreeCamera6DoF-v0", f"test-table2-{s}") for s in TEST.scenes()),
            *(Cell("Planar3DoF-v0", f"test-shells-{s}", 8) for s in TEST.scenes()),
            *(Cell("FreeCamera6DoF-Occluded-v0", f"test-table2-{s}") for s in TEST.photographs),
            Cell("UR5Tabletop-v0", "test-random", 20),
            Cell("UR5Tabletop-Occluded-v0", "test-random", 10),
            *SCENE_CELLS,
        ),
    ),
    "scenes": ((*DEPTH_ROWS, "homography@tuned", "ibvs", "pbvs"), SCENE_CELLS),
    "paper": (
        (*CLASSICAL, "smm@paper"),
        (
            Cell("Planar3DoF-v0", "paper-table1"),
            Cell("Planar3DoF-v0", "shells"),
            Cell("Planar3DoF-Occluded-v0", "shells"),
            Cell("FreeCamera6DoF-v0", "paper-table2"),
            Cell("FreeCamera6DoF-v0", "shells"),
            Cell("FreeCamera6DoF-v0", "visp"),
            Cell("FreeCamera6DoF-v0", "visp-mapping"),
            *(
                Cell(f"FreeCamera6DoF-{v}-v0", "paper-table2")
                for v in ("Occluded", "Lighting", "Noisy")
            ),
            Cell("FreeCamera6DoF-v0", "lookat", 100),
            Cell("UR5Tabletop-v0", "paper-table3"),
            Cell("UR5Tabletop-v0", "random", 20),
            Cell("UR5Tabletop-Occluded-v0", "random", 20),
            Cell("UR5Pursuit-v0", "random", 10),
        ),
    ),
    "occlusion": (
        (*DIRECT, *ROBUST),
        (
            Cell("FreeCamera6DoF-v0", "paper-occlusion"),
            *(Cell("FreeCamera6DoF-v0", f"occlusion-{c:g}") for c in OCCLUSION_SWEEP),
        ),
    ),
    "robustness": (
        (*DIRECT, "homography"),
        (
            *(Cell("FreeCamera6DoF-v0", f"paper-size-{n}") for n in IMAGE_SIZES),
            *(Cell("UR5Tabletop-v0", f"paper-table3-{n}") for n in IMAGE_SIZES),
            *(Cell("FreeCamera6DoF-v0", f"content-{t}") for t in PLANE_TEXTURES),
            Cell("UR5Tabletop-v0", "content-other-objects"),
            *(Cell("UR5Tabletop-v0", f"content-table-{t}") for t in TABLE_TEXTURES),
        ),
    ),
    "lighting": (
        (*DIRECT, *ROBUST),
        (
            Cell("FreeCamera6DoF-v0", "paper-table2"),
            *(Cell("FreeCamera6DoF-v0", f"lighting-{s:g}") for s in LIGHTING_SWEEP),
        ),
    ),
}


#: Extra (controller, cell) pairs of a suite: the robust servos where they matter, beside the
#: plain ones (the ``occlusion`` and ``lighting`` suites sweep them).
VARIANTS: dict[str, tuple[tuple[str, Cell], ...]] = {
    "paper": tuple(
        (c, Cell(f"FreeCamera6DoF{v}-v0", "paper-table2"))
        for c in ROBUST
        for v in ("", "-Occluded", "-Lighting")
    ),
    "full": tuple((c, cell) for c in DEPTH_ROWS if "/depth-" in c for cell in SCENE_CELLS),
}


#: The shipped learned baselines of each suite, on the envs they were trained for (those
#: whose model file ships; smm_gym.baselines.sb3_policy.SHIPPED).
LEARNED: dict[str, tuple[tuple[str, Cell], ...]] = {
    "full": (
        *(("ppo", Cell("Planar3DoF-v0", f"test-shells-{s}", 8)) for s in TEST.scenes()),
        *(("posereg", Cell("Planar3DoF-v0", f"test-shells-{s}", 8)) for s in TEST.scenes()),
        *(
            (name, Cell("FreeCamera6DoF-v0", f"test-shells-{s}", 24))
            for name in ("ppo-6dof", "student-smm", "smm-residual", "posereg-6dof")
            for s in TEST.scenes()
        ),
        # the regressor alone and handed over to smm@tuned, beside smm@tuned's Table 2 cells
        *(
            (name, Cell("FreeCamera6DoF-v0", f"test-table2-{s}"))
            for name in ("posereg-6dof", "posereg-6dof+smm")
            for s in TEST.scenes()
        ),
        *(
            ("posereg-6dof+smm", Cell("FreeCamera6DoF-v0", f"test-shells-{s}", 24))
            for s in TEST.scenes()
        ),
        # the 6-DOF models, trained over planes, in the 3-D scenes
        *(
            (name, cell)
            for name in (
                "ppo-6dof",
                "student-smm",
                "smm-residual",
                "posereg-6dof",
                "posereg-6dof+smm",
            )
            for cell in SCENE_CELLS
        ),
    ),
    "paper": (
        ("ppo", Cell("Planar3DoF-v0", "paper-table1")),
        ("ppo", Cell("Planar3DoF-v0", "shells", 24)),
        *(
            (name, cell)
            for name in ("ppo-6dof", "student-smm", "smm-residual")
            for cell in (
                Cell("FreeCamera6DoF-v0", "paper-table2"),
                Cell("FreeCamera6DoF-v0", "shells", 24),
            )
        ),
        ("student-smm", Cell("FreeCamera6DoF-Occluded-v0", "paper-table2")),
        ("smm-residual", Cell("FreeCamera6DoF-Occluded-v0", "paper-table2")),
        ("posereg", Cell("Planar3DoF-v0", "paper-table1")),
        ("posereg", Cell("Planar3DoF-v0", "shells", 24)),
        *(
            ("posereg-6dof", Cell(env, scenario, episodes))
            for env, scenario, episodes in (
                ("FreeCamera6DoF-v0", "paper-table2", None),
                ("FreeCamera6DoF-v0", "shells", 24),
                ("FreeCamera6DoF-Occluded-v0", "paper-table2", None),
                ("FreeCamera6DoF-Lighting-v0", "paper-table2", None),
            )
        ),
    ),
}


def suite_tasks(name: str, controllers: tuple[str, ...] | None = None, max_steps: int = 800):
    """Every episode task of a suite (optionally for other controllers)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}: expected one of {', '.join(SUITES)}")
    default_controllers, cells = SUITES[name]
    pairs = [(c, cell) for cell in cells for c in controllers or default_controllers]
    if controllers is None:
        pairs += list(VARIANTS.get(name, ()))
        if importlib.util.find_spec("stable_baselines3") is not None:
            from smm_gym.controllers.registry import CONTROLLERS

            pairs += [(c, cell) for c, cell in LEARNED.get(name, ()) if c in CONTROLLERS]
        else:
            print(
                "note: the rl extra is not installed; the suite runs without its learned rows",
                file=sys.stderr,
            )
    tasks = []
    for controller, cell in pairs:
        tasks += tasks_for(
            controller, cell.env, cell.scenario, episodes=cell.episodes, max_steps=max_steps
        )
    return tasks


class Progress:
    """A tqdm progress bar on stderr, advanced once per finished episode."""

    def __init__(self, total: int) -> None:
        self.bar = tqdm(total=total, unit="episode", file=sys.stderr, dynamic_ncols=True)

    def __call__(self, record: dict[str, Any]) -> None:
        self.bar.set_postfix_str(f"{record['controller']} {record['env'].split('/')[-1]}")
        self.bar.update()
        if self.bar.n >= self.bar.total:
            self.bar.close()


def run_suite(
    name: str,
    output: str | Path,
    workers: int = 1,
    controllers: tuple[str, ...] | None = None,
    progress: bool = True,
    ray_address: str | None = None,
):
    """Evaluate a suite into ``output`` (resuming what is there); return its records."""
    tasks = suite_tasks(name, controllers)
    return run_tasks(
        tasks,
        output=output,
        workers=workers,
        ray_address=ray_address,
        progress=Progress(len(tasks)) if progress else None,
    )


def summarize(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (env, scenario, controller): success rates with Wilson 95 % intervals, final
    errors of the successful runs (mean +- 95 % CI), iterations, time per step."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in records:
        groups[(r["env"], r["scenario"], r["controller"])].append(r)
    rows = []
    for (env, scenario, controller), rs in sorted(groups.items()):
        n = len(rs)
        ok = [r for r in rs if r["success"]]
        row = {
            "env": env,
            "scenario": scenario,
            "controller": controller,
            "episodes": n,
            "privileged": any(r.get("privileged") for r in rs),
            "reads_depth_map": any(r.get("reads_depth_map") for r in rs),
        }
        for key in SUCCESS_KEYS:
            k = sum(succeeded(r, key) for r in rs)
            low, high = wilson_interval(k, n)
            row[key] = k / n
            row[f"{key}_ci"] = (low, high)
        row["final_t_mm"] = mean_ci([1e3 * r["final_translation_error"] for r in ok])
        row["final_r_deg"] = mean_ci([r["final_rotation_error"] for r in ok])
        row["iterations"] = statistics.median(r["iterations"] for r in ok) if ok else math.nan
        row["ms_per_step"] = statistics.fmean(r["ms_per_step"] for r in rs)
        rows.append(row)
    return rows


#: Success definitions of the summary, in column order (smm_gym.evaluation.metrics).
SUCCESS_KEYS = ("success", "success_1cm", "success_inria", "success_cns")


def _pm(value: tuple[float, float], digits: int) -> str:
    mean, half = value
    if math.isnan(mean):
        return "-"
    return f"{mean:.{digits}f}" + ("" if math.isnan(half) else f" +- {half:.{digits}f}")


def _number(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:g}"


def _rate(row: dict[str, Any], key: str) -> str:
    low, high = row[f"{key}_ci"]
    return f"{100 * row[key]:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def markdown(rows: list[dict[str, Any]]) -> str:
    """The leaderboard as Markdown tables, one per (env, scenario set)."""
    out = [
        "# smm-gym leaderboard",
        "",
        "Success: final error below 1 mm and 0.1 deg (Wilson 95 % interval in brackets); "
        "1 cm: below 1 cm and 1 deg; "
        "Inria: below 10 % of the initial errors or 1 cm / 1 deg; CNS: translation below "
        "10 % of the initial one and rotation below 10 deg. Final errors and iterations are "
        "over the successful runs (mean +- 95 % CI). (oracle) marks policies that read the "
        "true state; (trained on ...) the scenes a learned baseline was trained on.",
        "",
    ]
    cells: dict[tuple, list] = defaultdict(list)
    for row in rows:
        cells[(row["env"], row["scenario"])].append(row)
    for (env, scenario), group in cells.items():
        out += [
            f"## {env.split('/')[-1]}, {scenario} ({group[0]['episodes']} episodes)",
            "",
            "| controller | success | 1 cm | Inria | CNS | final t (mm) | final r (deg) "
            "| iterations | ms/step |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for row in sorted(group, key=lambda r: (-r["success"], r["controller"])):
            out.append(
                f"| {row_label(row)} | {_rate(row, 'success')} | {_rate(row, 'success_1cm')} | "
                f"{_rate(row, 'success_inria')} | "
                f"{_rate(row, 'success_cns')} | {_pm(row['final_t_mm'], 3)} | "
                f"{_pm(row['final_r_deg'], 4)} | {_number(row['iterations'])} | "
                f"{row['ms_per_step']:.2f} |"
            )
        out.append("")
    return "\n".join(out)


#: Columns of leaderboard.csv copied from a summary row as they are.
_PLAIN = (
    "env",
    "scenario",
    "controller",
    "privileged",
    "episodes",
    "success",
    "success_1cm",
    "success_inria",
    "success_cns",
    "iterations",
    "ms_per_step",
)


def write_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    """The summary rows as CSV (intervals as low/high or mean/half-width columns)."""
    fields = [
        *_PLAIN,
        "success_low",
        "success_high",
        "final_t_mm",
        "final_t_mm_ci",
        "final_r_deg",
        "final_r_deg_ci",
    ]
    with atomic_text(path) as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {
                    **{k: row[k] for k in _PLAIN},
                    "success_low": row["success_ci"][0],
                    "success_high": row["success_ci"][1],
                    "final_t_mm": row["final_t_mm"][0],
                    "final_t_mm_ci": row["final_t_mm"][1],
                    "final_r_deg": row["final_r_deg"][0],
                    "final_r_deg_ci": row["final_r_deg"][1],
                }
            )
    return path


README_START, README_END = "<!-- leaderboard:start -->", "<!-- leaderboard:end -->"


def row_label(row: dict[str, Any]) -> str:
    """A row's name, marked (oracle) where it reads the true state, (depth map) where it reads
    the desired view's depth map, and (trained on ...) for a shipped learned baseline."""
    name = row["controller"] + (" (oracle)" if row["privileged"] else "")
    name += " (depth map)" if row.get("reads_depth_map") else ""
    if row["controller"] in SHIPPED:
        scenes = trained_scenes(row["controller"])
        named = ", ".join(scenes) if len(scenes) <= 3 else f"{len(scenes)} scenes"
        name += f" (trained on {named})"
    return name


def headline(records: list[dict[str, Any]]) -> tuple[str, str]:
    """The board's headline table and its comparisons, as Markdown."""
    rows = headline_rows(records)
    cells = sorted({(r["env"].split("/")[-1], r["scenario"]) for r in records})
    table = "\n".join(
        [
            f"Aggregated over {len(cells)} cells ({len(records)} episodes): a rate is the mean "
            "of a controller's per-cell rates with a stratified-bootstrap 95 % interval; "
            "precise: below 1 mm and 0.1 deg, 1 cm: below 1 cm and 1 deg, Inria: below 10 % "
            "of the initial errors or 1 cm / 1 deg; iterations: median over the precise "
            "successes.",
            "",
            headline_markdown(rows, label=row_label),
        ]
    )
    return table, comparisons_markdown(comparisons(records, rows))


def compact_headline(records: list[dict[str, Any]]) -> str:
    """One row per method, at its tuned setting where it has one (``C@tuned``, the suite's
    default setting, named ``C``; every other setting is in headline.md): precise and 1 cm
    rates with their 95 % intervals, median iterations, ms per step."""
    rows = [
        r
        for r in headline_rows(records)
        if "@" not in r["controller"] or r["controller"].endswith("@tuned")
    ]
    cells = len({(r["env"], r["scenario"]) for r in records})
    out = [
        f"Test split, {cells} cells, {len(records)} episodes; each method at its tuned setting "
        "(`C@tuned`). precise: within 1 mm and 0.1 deg; 1 cm: within 1 cm and 1 deg; a rate is "
        "the mean over cells [95 % interval].",
        "",
        "| controller | precise % | 1 cm % | median iterations | ms/step |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        label = row_label({**row, "controller": row["controller"].removesuffix("@tuned")})
        rates = [
            f"{100 * row[k]['rate']:.0f} [{100 * row[k]['ci95'][0]:.0f}, "
            f"{100 * row[k]['ci95'][1]:.0f}]"
            for k in ("success", "success_1cm")
        ]
        iterations = row["median_iterations"]
        out.append(
            f"| {label} | {rates[0]} | {rates[1]} | "
            f"{'-' if math.isnan(iterations) else f'{iterations:g}'} | {row['ms_per_step']:.1f} |"
        )
    return "\n".join(out)


def update_readme(readme: str | Path, records: list[dict[str, Any]]) -> Path:
    """Replace the text between the README's leaderboard markers with the compact headline
    (``compact_headline``)."""
    path = Path(readme)
    text = path.read_text(encoding="utf-8")
    if README_START not in text or README_END not in text:
        raise ValueError(f"{path} has no {README_START} ... {README_END} markers")
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    with atomic_text(path) as handle:
        handle.write(f"{head}{README_START}\n{compact_headline(records)}\n{README_END}{tail}")
    return path


def build(
    records: list[dict[str, Any]],
    directory: str | Path,
    panel: tuple[str, str, str, int] | None = None,
    readme: str | Path | None = None,
) -> dict[str, Path]:
    """Write leaderboard.md, leaderboard.csv and the figures into ``directory``.

    ``panel`` = (env, scenario, controller, episode) picks the episode of the paper-style panel
    (default: the first successful SMM episode of the 6-DOF Table 2, if any)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if not records:
        raise ValueError("no records to build a leaderboard from")
    rows = summarize(records)
    written = {}
    with atomic_text(directory / "leaderboard.md") as handle:
        handle.write(markdown(rows) + "\n")
    written["markdown"] = directory / "leaderboard.md"
    table, tests = headline(records)
    for kind, title, body in (
        ("headline", "headline", f"{table}\n\nPer cell: leaderboard.md; pairwise: comparisons.md."),
        ("comparisons", "comparisons", tests),
    ):
        with atomic_text(directory / f"{kind}.md") as handle:
            handle.write(f"# smm-gym leaderboard: {title}\n\n{body}\n")
        written[kind] = directory / f"{kind}.md"
    written["csv"] = write_csv(rows, directory / "leaderboard.csv")
    written["displacement"] = success_curve(
        records,
        "initial_translation_error",
        DISPLACEMENT_BINS,
        directory / "success_vs_displacement.png",
        "initial translation error (m)",
        "success rate against initial displacement",
    )
    written["overlap"] = success_curve(
        records,
        "initial_visible_fraction",
        OVERLAP_BINS,
        directory / "success_vs_overlap.png",
        "initial overlap (visible fraction of the desired view)",
        "success rate against initial overlap",
    )
    sweeps: dict[str, dict[str, float]] = defaultdict(dict)
    for name in {r["scenario"] for r in records}:
        spec = SCENARIOS.get(name)
        if spec is not None and spec.severity is not None:
            sweeps[spec.severity[0]][name] = spec.severity[1]
    for label, severity in sorted(sweeps.items()):
        slug = re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")
        written[slug] = severity_curve(
            records, severity, directory / f"success_vs_{slug}.png", label
        )
    chosen = _panel_record(records, panel)
    if chosen is not None:
        written["panel"] = episode_panel(chosen, directory / "episode_panel.png")
    if readme is not None:
        written["readme"] = update_readme(readme, records)
    return written


def _panel_record(records, panel):
    if panel is not None:
        env, scenario, controller, episode = panel
        matches = [
            r
            for r in records
            if r["env"].endswith(env)
            and r["scenario"] == scenario
            and r["controller"] == controller
            and r["episode"] == episode
        ]
        if not matches:
            raise ValueError(f"no stored episode {panel!r} for the panel")
        return matches[0]
    candidates = [
        r
        for r in records
        if r["controller"] == "smm"
        and r["success"]
        and r["scenario"] == "paper-table2"
        and r.get("trajectory")
    ]
    candidates = candidates or [r for r in records if r.get("trajectory")]
    return candidates[0] if candidates else None
