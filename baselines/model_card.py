"""Model cards for the shipped learned baselines: every seed of a recipe evaluated on held-out
starts, the mean and spread over seeds, the shipped (named) seed, the learning curve.

``python -m smm_gym.baselines.model_card NAME RUN [RUN ...] --ship SEED`` evaluates each run's
saved model (``model.zip``, or ``model.pt`` for ``posereg``) through the harness on the cells
of ``CELLS[NAME]`` (the leaderboard's starts, never seen in training: training starts come
from the env's seeded sampler or, for ``posereg``, its own offsets), copies the run of
seed ``SEED`` into ``baselines/models`` under the shipped file name, and writes
``<file>.json`` (the training metadata plus the held-out results of every seed) and
``<file>.md`` (the card). Each run's held-out results are kept in ``RUN/held_out.json``.
"""

from __future__ import annotations

import argparse
import functools
import json
import shutil
import statistics
from pathlib import Path
from typing import Any

from smm_gym.baselines.common import write_json
from smm_gym.baselines.sb3_policy import MODELS, SHIPPED, load
from smm_gym.benchmark.evaluation import evaluate

#: Held-out cells of each shipped model: (env, scenario, episodes or None for all).
CELLS: dict[str, tuple[tuple[str, str, int | None], ...]] = {
    "ppo": (("Planar3DoF-v0", "paper-table1", None), ("Planar3DoF-v0", "shells", None)),
    "ppo-6dof": (
        ("FreeCamera6DoF-v0", "paper-table2", None),
        ("FreeCamera6DoF-v0", "shells", None),
    ),
    "student-smm": (
        ("FreeCamera6DoF-v0", "paper-table2", None),
        ("FreeCamera6DoF-v0", "shells", None),
    ),
    "smm-residual": (
        ("FreeCamera6DoF-v0", "paper-table2", None),
        ("FreeCamera6DoF-v0", "shells", None),
        ("FreeCamera6DoF-Occluded-v0", "paper-table2", None),
    ),
    "posereg": (("Planar3DoF-v0", "paper-table1", None), ("Planar3DoF-v0", "shells", None)),
    "posereg-6dof": (
        ("FreeCamera6DoF-v0", "paper-table2", None),
        ("FreeCamera6DoF-v0", "shells", None),
        ("FreeCamera6DoF-Occluded-v0", "paper-table2", None),
        ("FreeCamera6DoF-Lighting-v0", "paper-table2", None),
    ),
}
#: The targets' subset of the shells: starts up to this translation (m).
NEAR_SHELLS = 0.3
#: The issue's targets of each model: (cell, rate, least value), checked against the seeds' mean.
TARGETS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "ppo": (
        ("Planar3DoF-v0/paper-table1", "within_1cm", 1.0),
        ("Planar3DoF-v0/shells", "near_within_1cm", 0.9),
    ),
    "ppo-6dof": (("FreeCamera6DoF-v0/shells", "near_within_1cm", 0.7),),
    "posereg": (("Planar3DoF-v0/paper-table1", "within_1cm", 1.0),),
    "posereg-6dof": (("FreeCamera6DoF-v0/shells", "near_within_1cm", 0.9),),
}
#: The classical controller each learned model is compared with on the same cells: the run
#: metadata's key naming it (the student's teacher, the residual's base).
REFERENCE = {"student-smm": "teacher", "smm-residual": "base"}
#: Targets relative to the reference: (cell, rate, least margin over the reference's rate),
#: checked against the seeds' mean; and whether the model may fall below it on any cell.
RELATIVE_TARGETS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "smm-residual": (("FreeCamera6DoF-v0/shells", "precise", 0.10),),
}
NEVER_BELOW_REFERENCE = ("smm-residual",)
#: Learned models another must match within 1 cm and 1 deg on their shared cells (seeds'
#: means), read from the peer's shipped card.
PEERS = {"student-smm": "ppo-6dof"}


#: Step limit of the held-out episodes.
HELD_OUT_STEPS = 400


def _rates(records: list[dict[str, Any]], scenario: str) -> dict[str, Any]:
    cell = {
        "episodes": len(records),
        "precise": statistics.fmean(r["success"] for r in records),
        "within_1cm": statistics.fmean(r["success_1cm"] for r in records),
    }
    if scenario == "shells":
        near = [r for r in records if r["initial_translation_error"] <= NEAR_SHELLS + 1e-9]
        cell["near_episodes"] = len(near)
        cell["near_within_1cm"] = statistics.fmean(r["success_1cm"] for r in near)
    return cell


def held_out(controller, cells, workers: int = 1) -> dict[str, Any]:
    """Success rates of a controller (a registry name or a Policy factory) on each cell:
    precise (1 mm, 0.1 deg), within 1 cm and 1 deg, and within 1 cm and 1 deg on the shells up
    to ``NEAR_SHELLS``."""
    results = {}
    for env_id, scenario, episodes in cells:
        records = evaluate(
            controller,
            env_id,
            scenario,
            episodes=episodes,
            max_steps=HELD_OUT_STEPS,
            workers=workers,
        )
        results[f"{env_id}/{scenario}"] = _rates(records, scenario)
    return results


def run_model(run: Path) -> Path:
    """A run directory's saved model: ``model.zip`` (SB3) or ``model.pt`` (``posereg``)."""
    for name in ("model.zip", "model.pt"):
        if (run / name).is_file():
            return run / name
    raise FileNotFoundError(f"no model.zip or model.pt in {str(run)!r}")


def cached_held_out(run: Path, cells, workers: int = 1) -> dict[str, Any]:
    """``held_out`` of a run's model, kept in ``run/held_out.json`` with the cells it was
    measured on (recomputed when the model or the cells change)."""
    path = run / "held_out.json"
    model = run_model(run)
    stamp = {"cells": [list(c) for c in cells], "model_mtime": model.stat().st_mtime}
    if path.exists():
        stored = json.loads(path.read_text())
        if stored.get("stamp") == stamp:
            return stored["results"]
    results = held_out(functools.partial(load, model, name=run.name), cells, workers)
    write_json(path, {"stamp": stamp, "results": results})
    return results


def summarise(per_seed: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """Mean, min and max over seeds of every rate of every cell."""
    first = next(iter(per_seed.values()))
    summary = {}
    for cell, rates in first.items():
        summary[cell] = {}
        for key in rates:
            if key.endswith("episodes"):
                continue
            values = [per_seed[s][cell][key] for s in per_seed]
            summary[cell][key] = {
                "mean": statistics.fmean(values),
                "min": min(values),
                "max": max(values),
            }
    return summary


def _verdict(got: float, least: float) -> str:
    return "met" if got >= least - 1e-9 else f"missed by {100 * (least - got):.0f} points"


def peer_summary(name: str) -> dict[str, Any]:
    """The held-out summary of a shipped model's card (``baselines/models/<file>.json``)."""
    path = (MODELS / SHIPPED[name][0]).with_suffix(".json")
    try:
        return json.loads(path.read_text())["held_out"]["summary"]
    except (OSError, KeyError, json.JSONDecodeError) as exc:
        raise ValueError(
            f"no held-out results in {str(path)!r} ({exc}): ship {name} first"
        ) from None


def _targets(
    name: str, summary, reference: dict[str, Any] | None, reference_name: str | None
) -> list[str]:
    """The card's target lines: absolute, relative to a learned peer, relative to the
    reference (the controller ``reference_name``), never below it."""
    lines = []
    for cell, key, least in TARGETS.get(name, ()):
        got = summary[cell][key]["mean"]
        lines.append(
            f"- {cell} {key} >= {100 * least:.0f} %: {100 * got:.0f} %, {_verdict(got, least)}."
        )
    if name in PEERS:
        peer = peer_summary(PEERS[name])
        for cell in (c for c in summary if c in peer):
            got, least = summary[cell]["within_1cm"]["mean"], peer[cell]["within_1cm"]["mean"]
            lines.append(
                f"- {cell} within_1cm >= `{PEERS[name]}`'s ({100 * least:.0f} %): "
                f"{100 * got:.0f} %, {_verdict(got, least)}."
            )
    if reference is None:
        return lines
    for cell, key, margin in RELATIVE_TARGETS.get(name, ()):
        got, ref = summary[cell][key]["mean"], reference[cell][key]
        lines.append(
            f"- {cell} {key} >= `{reference_name}` + {100 * margin:.0f} points "
            f"({100 * (ref + margin):.0f} %): {100 * got:.0f} %, {_verdict(got, ref + margin)}."
        )
    if name in NEVER_BELOW_REFERENCE:
        for cell, rates in reference.items():
            for key in ("precise", "within_1cm"):
                got = summary[cell][key]["mean"]
                lines.append(
                    f"- {cell} {key} never below `{reference_name}` "
                    f"({100 * rates[key]:.0f} %): {100 * got:.0f} %, "
                    f"{_verdict(got, rates[key])}."
                )
    return lines


def card(
    name: str,
    metadata: dict[str, Any],
    per_seed,
    summary,
    shipped_seed: int,
    reference: dict[str, Any] | None = None,
) -> str:
    """The Markdown model card."""
    file = SHIPPED[name][0]
    stem = Path(file).stem
    reference_name = metadata[REFERENCE[name]] if reference is not None else None
    lines = [
        f"# {name}: {SHIPPED[name][1]}",
        "",
        f"- Algorithm: `{metadata['algo']}`"
        + (f", teacher `{metadata['teacher']}`" if "teacher" in metadata else "")
        + (f", base `{metadata['base']}`" if "base" in metadata else "")
        + f"; env `{metadata['env']}`; recipe `baselines/hyperparams/{metadata['algo']}.toml` "
        f"version {metadata['recipe']['version']}.",
        *([f"- Deployment: {metadata['deployment']}."] if "deployment" in metadata else []),
        f"- Seeds trained: {', '.join(map(str, sorted(per_seed)))}; shipped: seed {shipped_seed} "
        "(named in advance, not picked by its results).",
        f"- Steps: {metadata['timesteps']:,}; wall time of the shipped seed: "
        f"{metadata['wall_time_s'] / 60:.1f} min ({metadata['env_steps_per_s']:.0f} env steps/s).",
        "- Learning curve (held-out success against steps and wall time): "
        f"`{stem}_learning_curve.png`.",
        "",
        "Held-out success (leaderboard starts; mean over seeds [min, max]):",
        "",
        "| cell | within 1 cm, 1 deg | precise (1 mm, 0.1 deg) | shells <= 0.3 m within 1 cm |",
        "|---|---|---|---|",
    ]

    def rate(cell, key):
        if key not in summary[cell]:
            return "-"
        r = summary[cell][key]
        return f"{100 * r['mean']:.0f} % [{100 * r['min']:.0f}, {100 * r['max']:.0f}]"

    for cell in summary:
        lines.append(
            f"| {cell} | {rate(cell, 'within_1cm')} | {rate(cell, 'precise')} | "
            f"{rate(cell, 'near_within_1cm')} |"
        )
    if reference is not None:
        for cell, r in reference.items():
            near = f"{100 * r['near_within_1cm']:.0f} %" if "near_within_1cm" in r else "-"
            lines.append(
                f"| {cell}: `{reference_name}` (reference) | {100 * r['within_1cm']:.0f} % | "
                f"{100 * r['precise']:.0f} % | {near} |"
            )
    targets = _targets(name, summary, reference, reference_name)
    if targets:
        lines += ["", "Targets (seeds' mean):", "", *targets]
    seeds = metadata.get("seeds", {})
    if seeds:
        times = ", ".join(
            f"seed {s}: {v['wall_time_s'] / 60:.1f} min" for s, v in sorted(seeds.items())
        )
        lines += [
            "",
            f"Wall time per seed ({times}), measured while other training runs shared the 2 "
            "cores (docs/baselines.md gives each kind's throughput alone).",
        ]
    lines += [
        "",
        "Per seed:",
        "",
        "| seed | cell | within 1 cm | precise | near shells |",
        "|---|---|---|---|---|",
    ]
    for seed, cells in sorted(per_seed.items()):
        for cell, r in cells.items():
            near = f"{100 * r['near_within_1cm']:.0f} %" if "near_within_1cm" in r else "-"
            lines.append(
                f"| {seed} | {cell} | {100 * r['within_1cm']:.0f} % | {100 * r['precise']:.0f} % "
                f"| {near} |"
            )
    return "\n".join(lines) + "\n"


def ship(name: str, runs: list[Path], shipped_seed: int, workers: int = 1) -> Path:
    """Evaluate every run, copy the shipped seed into ``baselines/models``, write its card."""
    if name not in SHIPPED:
        raise ValueError(f"unknown shipped model {name!r}: expected one of {', '.join(SHIPPED)}")
    metas = {}
    for run in runs:
        meta = json.loads((run / "model.json").read_text())
        metas[meta["seed"]] = (run, meta)
    if shipped_seed not in metas:
        raise ValueError(f"no run of seed {shipped_seed} among {sorted(metas)}")
    per_seed = {
        seed: cached_held_out(run, CELLS[name], workers) for seed, (run, _) in metas.items()
    }
    summary = summarise(per_seed)
    run, meta = metas[shipped_seed]
    reference = held_out(meta[REFERENCE[name]], CELLS[name], workers) if name in REFERENCE else None
    target = MODELS / SHIPPED[name][0]
    shutil.copyfile(run_model(run), target)
    shutil.copyfile(
        run / "learning_curve.png", target.with_name(f"{target.stem}_learning_curve.png")
    )
    meta = {
        **meta,
        "held_out": {"per_seed": per_seed, "summary": summary, "reference": reference},
        "seeds": {
            str(s): {"wall_time_s": m["wall_time_s"], "timesteps": m["timesteps"]}
            for s, (_, m) in metas.items()
        },
    }
    write_json(target.with_suffix(".json"), meta)
    target.with_suffix(".md").write_text(
        card(name, meta, per_seed, summary, shipped_seed, reference)
    )
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("name", choices=sorted(SHIPPED))
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--ship", type=int, required=True, help="the seed to ship")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    print(ship(args.name, args.runs, args.ship, args.workers))


if __name__ == "__main__":
    main()
