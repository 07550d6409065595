"""The residual's validation starts: the set on which recipe version 4 of ``smm-residual`` was
chosen over version 3 (docs/baselines.md), never the leaderboard's starts.

Usage: python benchmarks/residual_validation.py RUN [RUN ...] [--dead-zone Z] [--episodes N]

Each RUN is a residual run directory (``model.zip``, ``model.json``); ``--dead-zone`` replaces
the deployed gate's dead zone (grey levels), as for version 2's models deployed as version 4.
Starts: the harness's ``random`` scenario on FreeCamera6DoF-v0 (the env's sampler over the
residual recipe's training range), seeds 3,000,000 + i; 400 steps; precise = 1 mm and 0.1 deg.
``smm`` runs on the same starts.
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

import _common

from smm_gym.baselines.common import env_kwargs, load_recipe
from smm_gym.baselines.residual import ResidualGate
from smm_gym.baselines.sb3_policy import ResidualPolicy
from smm_gym.evaluation.runner import evaluate

ENV = "smm_gym/FreeCamera6DoF-v0"
SEED = 3_000_000
STEPS = 400


def residual(path: Path, dead_zone: float | None) -> ResidualPolicy:
    """The run's residual policy, its deployed dead zone replaced if ``dead_zone`` is given."""
    policy = ResidualPolicy(path)
    if dead_zone is not None:
        policy.gate = ResidualGate(policy.gate.full_scale, dead_zone)
    return policy


def precise_rate(controller, episodes: int) -> float:
    """Share of the validation episodes (the ``random`` scenario: the env's own sampler from
    the recipe's training range) ending within 1 mm and 0.1 deg."""
    kwargs = env_kwargs(load_recipe("residual", ENV))
    kwargs.pop("image_size")  # the env's own images, as the leaderboard's
    kwargs.pop("max_episode_steps")
    records = evaluate(
        controller,
        ENV,
        "random",
        episodes=episodes,
        seed=SEED,
        max_steps=STEPS,
        env_kwargs=kwargs,
        trajectories=False,
    )
    return sum(r["success"] for r in records) / len(records)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--dead-zone", type=float, default=None)
    parser.add_argument("--episodes", type=int, default=30)
    args = parser.parse_args()
    _common.one_core()
    rates = {"smm": precise_rate("smm", args.episodes)}
    for run in args.runs:
        factory = functools.partial(residual, run / "model.zip", args.dead_zone)
        rates[str(run)] = precise_rate(factory, args.episodes)
    print(f"{'controller':<40} {'precise':>8}")
    for name, rate in rates.items():
        print(f"{name:<40} {100 * rate:>7.0f}%")
    print(
        json.dumps(
            {
                "benchmark": "residual_validation",
                "versions": _common.versions(),
                "episodes": args.episodes,
                "dead_zone": args.dead_zone,
                "precise": rates,
            }
        )
    )


if __name__ == "__main__":
    main()
