"""Learning curves on held-out scenes, drawn after training: every checkpoint a run kept
(``RUN/checkpoints/step_<steps>.pt`` or ``.zip``) servoed on tune-split and test-split starts.

Training never renders a test-split scene (its own learning curve runs on tune-split scenes);
this curve is measured afterwards, from the saved checkpoints, so the test split's side shows
how held-out success grew with training without the run ever seeing it. The points are kept in
``RUN/held_out_curve.json`` as each is measured: a stopped run resumes where it stopped.
"""

from __future__ import annotations

import functools
import json
import re
import statistics
from pathlib import Path
from typing import Any

from smm_gym.baselines.common import write_json
from smm_gym.evaluation.runner import evaluate
from smm_gym.evaluation.splits import TEST, TUNE

#: Starts per scene of the curve's cells (fewer than the card's: one row per checkpoint).
CURVE_EPISODES = {"tune": 2, "test": 4}
#: Step limit of the curve's episodes (the card's).
CURVE_STEPS = 400
_STEP = re.compile(r"step_(\d+)\.(pt|zip)$")


def split_cells(
    env_id: str, episodes: dict[str, int]
) -> dict[str, tuple[tuple[str, str, int], ...]]:
    """Shells on each side, ``episodes[side]`` starts per scene: over the tune split's scenes
    (two dead-leaves seeds of each kind) and over every test-split scene."""
    return {
        "tune": tuple((env_id, f"tune-shells-{s}", episodes["tune"]) for s in TUNE.scenes(2)),
        "test": tuple((env_id, f"test-shells-{s}", episodes["test"]) for s in TEST.scenes()),
    }


def curve_cells(env_id: str) -> dict[str, tuple[tuple[str, str, int], ...]]:
    """The curve's cells on each side (``CURVE_EPISODES`` starts per scene)."""
    return split_cells(env_id, CURVE_EPISODES)


def checkpoints(run: Path) -> list[tuple[int, Path]]:
    """The run's checkpoints, ``(steps, path)`` by steps."""
    found = []
    for path in (run / "checkpoints").glob("step_*"):
        match = _STEP.search(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found)


def held_out_curve(run: Path, env_id: str, workers: int = 1) -> list[dict[str, Any]]:
    """Per checkpoint: steps and, on each side, the success rates within 1 cm and 1 deg and
    precise (1 mm, 0.1 deg). Measured points are read back from ``run/held_out_curve.json``."""
    from smm_gym.baselines.sb3_policy import load

    path = run / "held_out_curve.json"
    cells = curve_cells(env_id)
    stamp = [[list(c) for c in side] for side in cells.values()]
    stored = json.loads(path.read_text()) if path.exists() else {}
    points = stored.get("points", {}) if stored.get("cells") == stamp else {}
    for steps, model in checkpoints(run):
        key = f"{steps}:{model.stat().st_mtime}"
        if key in points:
            continue
        point: dict[str, Any] = {"steps": steps}
        policy = functools.partial(load, model, name=f"{run.name}@{steps}")
        for side, side_cells in cells.items():
            records = []
            for env, scenario, episodes in side_cells:
                records += evaluate(
                    policy,
                    env,
                    scenario,
                    episodes=episodes,
                    max_steps=CURVE_STEPS,
                    workers=workers,
                )
            point[side] = {
                "episodes": len(records),
                "within_1cm": statistics.fmean(r["success_1cm"] for r in records),
                "precise": statistics.fmean(r["success"] for r in records),
            }
        points[key] = point
        write_json(path, {"cells": stamp, "points": points})
    return sorted(points.values(), key=lambda p: p["steps"])


def plot_held_out_curve(points: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Held-out success on the tune and the test split against training steps."""
    import matplotlib.pyplot as plt

    from smm_gym.evaluation import figures  # noqa: F401  (selects the Agg backend)

    steps = [p["steps"] for p in points]
    fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=110)
    for side, colour in (("tune", "C0"), ("test", "C3")):
        for key, style in (("within_1cm", "-"), ("precise", ":")):
            ax.plot(
                steps,
                [p[side][key] for p in points],
                style,
                color=colour,
                marker="o",
                label=f"{side} split, {'within 1 cm' if key == 'within_1cm' else 'precise'}",
            )
    ax.set(xlabel="training steps", ylabel="success", ylim=(-0.05, 1.05), title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
