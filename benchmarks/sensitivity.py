"""How touchy each controller is: test-split success against its main gain, around a setting.

Usage: python benchmarks/sensitivity.py --controller photometric@tuned [--factors 0.25,0.5,1,2,4]
       [--episodes 6] [--env FreeCamera6DoF-v0] [--workers 2] [--output runs/sensitivity.jsonl]
       [--figure results/tuning/sensitivity_photometric.png]

The gain of ``--controller`` (its setting's, e.g. ``@tuned``) is scaled by each factor, the
rest held; each point runs ``--episodes`` of ``test-shells-S`` on every test scene ``S``.
Prints precise success with a Wilson 95 % interval per gain and writes the figure.
"""

from __future__ import annotations

import argparse
import inspect
import json
from pathlib import Path

import _common

from smm_gym.controllers.registry import CONTROLLERS
from smm_gym.controllers.settings import setting_parameters, split_setting
from smm_gym.evaluation.figures import rate_curve
from smm_gym.evaluation.metrics import wilson_interval
from smm_gym.evaluation.runner import run_tasks, tasks_for
from smm_gym.evaluation.splits import TEST


def base_gain(controller: str) -> float:
    """The gain of ``controller`` at its setting (its factory's default without one)."""
    base, setting = split_setting(controller)
    params = setting_parameters(base, setting) if setting else {}
    default = inspect.signature(CONTROLLERS[base][0]).parameters["gain"].default
    return float(params.get("gain", default))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controller", required=True)
    parser.add_argument("--factors", default="0.25,0.5,1,2,4")
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--env", default="FreeCamera6DoF-v0")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", default="runs/sensitivity.jsonl")
    parser.add_argument("--figure")
    args = parser.parse_args()
    gain = base_gain(args.controller)
    points: dict[float, list[bool]] = {}
    for factor in (float(f) for f in args.factors.split(",")):
        tasks = [
            task
            for scene in TEST.scenes()
            for task in tasks_for(
                args.controller,
                args.env,
                f"test-shells-{scene}",
                episodes=args.episodes,
                controller_kwargs={"gain": gain * factor},
                trajectories=False,
            )
        ]
        records = run_tasks(tasks, output=args.output, workers=args.workers)
        points[gain * factor] = [bool(r["success"]) for r in records]
    print(f"{args.controller} on the test split's shells ({args.env}), gain {gain:g} 1/s tuned")
    print(f"{'gain 1/s':>9} {'episodes':>8} {'precise %':>9} {'95 % interval':>15}")
    rows = []
    for g, successes in sorted(points.items()):
        k, n = sum(successes), len(successes)
        low, high = wilson_interval(k, n)
        rows.append({"gain": g, "episodes": n, "precise": k / n, "ci95": [low, high]})
        print(f"{g:>9.3g} {n:>8} {100 * k / n:>9.1f} [{100 * low:5.1f}, {100 * high:5.1f}]")
    if args.figure:
        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        rate_curve(
            {args.controller: points},
            Path(args.figure),
            "gain (1/s)",
            f"{args.controller}: test-split success against its gain",
            log_x=True,
        )
    print(
        json.dumps(
            {
                "benchmark": "sensitivity",
                "versions": _common.versions(),
                "controller": args.controller,
                "env": args.env,
                "tuned_gain": gain,
                "results": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
