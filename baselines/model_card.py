"""Model cards for the shipped learned baselines: every seed of a recipe evaluated on held-out
starts on three sides, the mean and spread over seeds, the shipped (named) seed, the curves.

``python -m smm_gym.baselines.model_card NAME RUN [RUN ...] --ship SEED`` evaluates each run's
saved model (``model.zip``, or ``model.pt`` for ``posereg``) through the harness on the cells
of ``cells(NAME)``: the ``default`` scene's (the leaderboard's starts on ``camera``), shells over
the ``tune`` split's scenes and over the ``test`` split's (``SPLIT_EPISODES`` starts each,
never seen in training: training starts come from the env's seeded sampler or, for
``posereg``, its own offsets). The generalisation gap is the tune side's rate minus the test
side's. It copies the run of seed ``SEED`` into ``baselines/models`` under the shipped file
name and writes ``<file>.json`` (the training metadata plus the held-out results of every
seed) and ``<file>.md`` (the card), with the shipped seed's curve on held-out scenes
(``smm_gym.baselines.held_out_curve``) when the run kept checkpoints. Each run's held-out
results are kept in ``RUN/held_out.json``.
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
from smm_gym.baselines.held_out_curve import (
    checkpoints,
    held_out_curve,
    plot_held_out_curve,
    split_cells,
)
from smm_gym.baselines.sb3_policy import MODELS, SHIPPED, load
from smm_gym.evaluation.runner import evaluate

Cell = tuple[str, str, int | None]
#: Held-out cells of each shipped model on its default scene: (env, scenario, episodes or None
#: for all).
DEFAULT_CELLS: dict[str, tuple[Cell, ...]] = {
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
#: Starts per scene of the tune and test sides' shells (the test side's as the full board's).
SPLIT_EPISODES = {"tune": 8, "test": 24}
#: The card's sides, in order.
SIDES = ("default", "tune", "test")


def cells(name: str) -> dict[str, tuple[Cell, ...]]:
    """A shipped model's held-out cells on each side: its default scene's, shells over the
    tune split's scenes (two dead-leaves seeds of each kind) and over every test-split scene,
    on the env of its first default cell."""
    if name not in DEFAULT_CELLS:
        raise ValueError(f"unknown shipped model {name!r}: expected one of {', '.join(SHIPPED)}")
    return {
        "default": DEFAULT_CELLS[name],
        **split_cells(DEFAULT_CELLS[name][0][0], SPLIT_EPISODES),
    }


#: The targets' subset of the shells: starts up to this translation (m).
NEAR_SHELLS = 0.3
#: The issues' targets of each model: (cell or side, rate, least value), checked against the
#: seeds' mean. The test side's are issue 41's (learned baselines on unseen scenes).
TARGETS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "ppo": (
        ("Planar3DoF-v0/paper-table1", "within_1cm", 1.0),
        ("Planar3DoF-v0/shells", "near_within_1cm", 0.9),
    ),
    "ppo-6dof": (
        ("FreeCamera6DoF-v0/shells", "near_within_1cm", 0.7),
        ("test", "near_within_1cm", 0.7),
    ),
    "posereg": (("Planar3DoF-v0/paper-table1", "within_1cm", 1.0), ("test", "within_1cm", 0.9)),
    "posereg-6dof": (
        ("FreeCamera6DoF-v0/shells", "near_within_1cm", 0.9),
        ("test", "within_1cm", 0.8),
    ),
}
#: The classical controller each learned model is compared with on the same cells: the run
#: metadata's key naming it (the student's teacher, the residual's base).
REFERENCE = {"student-smm": "teacher", "smm-residual": "base"}
#: Targets relative to the reference: (cell or side, rate, least margin over the reference's
#: rate), checked against the seeds' mean; and whether the model may fall below it on any cell.
RELATIVE_TARGETS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "student-smm": (("test", "within_1cm", 0.0),),
    "smm-residual": (("FreeCamera6DoF-v0/shells", "precise", 0.10), ("test", "precise", 0.05)),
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
    if "shells" in scenario.split("-"):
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


def pooled(results: dict[str, Any], sides: dict[str, tuple[Cell, ...]]) -> dict[str, Any]:
    """Each side's rates over all its cells' episodes (``results``: ``held_out``'s)."""
    out = {}
    for side, side_cells in sides.items():
        rows = [results[f"{env}/{scenario}"] for env, scenario, _ in side_cells]
        side_rates = {"episodes": sum(r["episodes"] for r in rows)}
        for key in ("precise", "within_1cm"):
            side_rates[key] = sum(r[key] * r["episodes"] for r in rows) / side_rates["episodes"]
        near = [r for r in rows if "near_episodes" in r]
        if near:
            side_rates["near_episodes"] = sum(r["near_episodes"] for r in near)
            side_rates["near_within_1cm"] = sum(
                r["near_within_1cm"] * r["near_episodes"] for r in near
            ) / max(side_rates["near_episodes"], 1)
        out[side] = side_rates
    return out


def summarise(per_seed: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """Mean, min and max over the seeds measured on it (``seeds``) of every rate of every
    cell."""
    summary: dict[str, Any] = {}
    for results in per_seed.values():
        for cell, rates in results.items():
            if cell in summary:
                continue
            measured = [s for s in per_seed if cell in per_seed[s]]
            summary[cell] = {"seeds": len(measured)}
            for key in rates:
                if key.endswith("episodes"):
                    continue
                values = [per_seed[s][cell][key] for s in measured]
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
        if cell not in summary:
            lines.append(f"- {cell} {key} >= {100 * least:.0f} %: not measured on this card.")
            continue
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
        if cell not in summary or cell not in reference:
            lines.append(
                f"- {cell} {key} >= `{reference_name}` + {100 * margin:.0f} points: "
                "not measured on this card."
            )
            continue
        got, ref = summary[cell][key]["mean"], reference[cell][key]
        lines.append(
            f"- {cell} {key} >= `{reference_name}` + {100 * margin:.0f} points "
            f"({100 * (ref + margin):.0f} %): {100 * got:.0f} %, {_verdict(got, ref + margin)}."
        )
    if name in NEVER_BELOW_REFERENCE:
        for cell, rates in reference.items():
            for key in ("precise", "within_1cm"):
                if cell not in summary:
                    continue
                got = summary[cell][key]["mean"]
                lines.append(
                    f"- {cell} {key} never below `{reference_name}` "
                    f"({100 * rates[key]:.0f} %): {100 * got:.0f} %, "
                    f"{_verdict(got, rates[key])}."
                )
    return lines


def _scenes_line(metadata: dict[str, Any]) -> str:
    """How the recipe drew its training scenes, from the run's metadata."""
    recipe = metadata["recipe"]
    spec = recipe.get("scenes", "default")
    if spec == "tune":
        return (
            f"{recipe['scene_count']} drawn from the tune split with the run's seed "
            f"({100 * recipe.get('dead_leaves_share', 0.75):.0f} % dead-leaves scenes, the rest "
            "its photographs and patterns)"
        )
    if spec == "default":
        scenes = metadata.get("scenes") or [metadata.get("env_kwargs", {}).get("texture")]
        return f"the default scene only ({scenes[0] or 'camera'})"
    return f"the recipe's list ({', '.join(spec)})"


def card(
    name: str,
    metadata: dict[str, Any],
    per_seed,
    summary,
    shipped_seed: int,
    reference: dict[str, Any] | None = None,
    per_seed_sides: dict[int, dict[str, Any]] | None = None,
) -> str:
    """The Markdown model card: ``summary`` holds the cells' and the sides' summaries,
    ``per_seed_sides`` each seed's side rates (the per-seed table; else the cells')."""
    per_seed_sides = per_seed_sides or {}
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
        *(
            [
                "- Curve on held-out scenes, measured after training from the saved checkpoints "
                f"(tune and test split): `{stem}_held_out_curve.png`."
            ]
            if metadata.get("held_out_curve")
            else []
        ),
        *([f"- Training scenes: {_scenes_line(metadata)}."] if "recipe" in metadata else []),
        "",
    ]
    sides = [side for side in SIDES if side in summary]
    if sides:
        only_shipped = metadata.get("held_out", {}).get("sides_of_shipped_seed_only")
        lines += [
            "Held-out success on each side (mean over seeds [min, max]): `default` the "
            "leaderboard's starts on the default scene, `tune` shells over the tune split's "
            "scenes, `test` shells over the test split's (scenes and starts no training or "
            "tuning saw)"
            + (
                f"; the sides are of the shipped seed {shipped_seed} alone (the other seeds' "
                "runs were not kept), the default cells below of every seed:"
                if only_shipped
                else ":"
            ),
            "",
            "| side | episodes per seed | within 1 cm, 1 deg | precise (1 mm, 0.1 deg) | "
            "shells <= 0.3 m within 1 cm |",
            "|---|---|---|---|---|",
        ]
    cell_rows = [cell for cell in summary if cell not in SIDES]

    def rate(cell, key):
        if key not in summary[cell]:
            return "-"
        r = summary[cell][key]
        return f"{100 * r['mean']:.0f} % [{100 * r['min']:.0f}, {100 * r['max']:.0f}]"

    first = per_seed_sides[min(per_seed_sides)] if per_seed_sides else {}
    for side in sides:
        lines.append(
            f"| {side} | {first.get(side, {}).get('episodes', '-')} | "
            f"{rate(side, 'within_1cm')} | {rate(side, 'precise')} | "
            f"{rate(side, 'near_within_1cm')} |"
        )
    if "tune" in summary and "test" in summary:
        gap = {
            key: summary["tune"][key]["mean"] - summary["test"][key]["mean"]
            for key in ("within_1cm", "precise")
        }
        lines += [
            "",
            f"Generalisation gap (tune minus test): {100 * gap['within_1cm']:+.0f} points "
            f"within 1 cm, {100 * gap['precise']:+.0f} points precise.",
        ]
    lines += [
        "",
        "Held-out success per cell (mean over seeds [min, max]):",
        "",
        "| cell | within 1 cm, 1 deg | precise (1 mm, 0.1 deg) | shells <= 0.3 m within 1 cm |",
        "|---|---|---|---|",
    ]
    for cell in cell_rows:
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
    curve = metadata.get("held_out_curve") or []
    if curve:
        lines += [
            "",
            f"Curve on held-out scenes (shipped seed; {curve[0]['tune']['episodes']} tune and "
            f"{curve[0]['test']['episodes']} test starts a checkpoint):",
            "",
            "| steps | tune within 1 cm | tune precise | test within 1 cm | test precise |",
            "|---|---|---|---|---|",
            *(
                f"| {p['steps']:,} | {100 * p['tune']['within_1cm']:.0f} % | "
                f"{100 * p['tune']['precise']:.0f} % | {100 * p['test']['within_1cm']:.0f} % | "
                f"{100 * p['test']['precise']:.0f} % |"
                for p in curve
            ),
        ]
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
        "Per seed" + (" and side:" if per_seed_sides else ":"),
        "",
        f"| seed | {'side' if per_seed_sides else 'cell'} | within 1 cm | precise | near shells |",
        "|---|---|---|---|---|",
    ]
    for seed, seed_cells in sorted((per_seed_sides or per_seed).items()):
        for cell, r in seed_cells.items():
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
    sides = cells(name)
    flat = tuple(c for side in sides.values() for c in side)
    per_seed = {seed: cached_held_out(run, flat, workers) for seed, (run, _) in metas.items()}
    per_seed_sides = {seed: pooled(results, sides) for seed, results in per_seed.items()}
    summary = {**summarise(per_seed), **summarise(per_seed_sides)}
    run, meta = metas[shipped_seed]
    reference = None
    if name in REFERENCE:
        reference = held_out(meta[REFERENCE[name]], flat, workers)
        reference.update(pooled(reference, sides))
    target = MODELS / SHIPPED[name][0]
    shutil.copyfile(run_model(run), target)
    shutil.copyfile(
        run / "learning_curve.png", target.with_name(f"{target.stem}_learning_curve.png")
    )
    curve = None
    if checkpoints(run):
        curve = held_out_curve(run, sides["default"][0][0], workers)
        plot_held_out_curve(
            curve,
            target.with_name(f"{target.stem}_held_out_curve.png"),
            f"{name}, seed {shipped_seed}: held-out success",
        )
    meta = {
        **meta,
        "held_out": {
            "per_seed": per_seed,
            "per_seed_sides": per_seed_sides,
            "summary": summary,
            "reference": reference,
        },
        "held_out_curve": curve,
        "seeds": {
            str(s): {"wall_time_s": m["wall_time_s"], "timesteps": m["timesteps"]}
            for s, (_, m) in metas.items()
        },
    }
    write_json(target.with_suffix(".json"), meta)
    target.with_suffix(".md").write_text(
        card(name, meta, per_seed, summary, shipped_seed, reference, per_seed_sides)
    )
    return target


def recard(name: str, workers: int = 1, cache: Path = Path("runs/recard")) -> Path:
    """Add the tune and test sides to a shipped model's card whose other seeds' runs were not
    kept: the shipped model alone on those sides (its card says so), every seed on the default
    side as before. The shipped model's results are kept in ``cache/NAME``; the card's held-out
    results go to ``<file>_sides.json``, the model's metadata left unchanged."""
    if name not in SHIPPED:
        raise ValueError(f"unknown shipped model {name!r}: expected one of {', '.join(SHIPPED)}")
    target = MODELS / SHIPPED[name][0]
    meta = json.loads(target.with_suffix(".json").read_text())
    run = cache / name
    run.mkdir(parents=True, exist_ok=True)
    copy = run / ("model.pt" if target.suffix == ".pt" else "model.zip")
    if not copy.exists() or copy.read_bytes() != target.read_bytes():
        shutil.copyfile(target, copy)
    shutil.copyfile(target.with_suffix(".json"), run / "model.json")
    sides = cells(name)
    new_cells = sides["tune"] + sides["test"]
    shipped_seed = int(meta["seed"])
    per_seed = {int(s): r for s, r in meta["held_out"]["per_seed"].items()}
    per_seed[shipped_seed] = {**per_seed[shipped_seed], **cached_held_out(run, new_cells, workers)}
    per_seed_sides = {shipped_seed: pooled(per_seed[shipped_seed], sides)}
    summary = {**summarise(per_seed), **summarise(per_seed_sides)}
    reference = meta["held_out"].get("reference")
    if name in REFERENCE:
        reference = {**reference, **held_out(meta[REFERENCE[name]], new_cells, workers)}
        reference.update(pooled(reference, sides))
    meta["held_out"] = {
        "per_seed": per_seed,
        "per_seed_sides": per_seed_sides,
        "summary": summary,
        "reference": reference,
        "sides_of_shipped_seed_only": True,
    }
    # the model's metadata stays as it was: the policy reads it, so it is part of the
    # controller's fingerprint and of every stored episode's identity
    write_json(target.with_name(f"{target.stem}_sides.json"), meta["held_out"])
    target.with_suffix(".md").write_text(
        card(name, meta, per_seed, summary, shipped_seed, reference, per_seed_sides)
    )
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("name", choices=sorted(SHIPPED))
    parser.add_argument("runs", nargs="*", type=Path)
    parser.add_argument("--ship", type=int, help="the seed to ship")
    parser.add_argument(
        "--recard",
        action="store_true",
        help="add the tune and test sides to the shipped model's card (its runs not kept)",
    )
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    if args.recard:
        print(recard(args.name, args.workers))
    elif args.runs and args.ship is not None:
        print(ship(args.name, args.runs, args.ship, args.workers))
    else:
        parser.error("give the runs and --ship SEED, or --recard")


if __name__ == "__main__":
    main()
