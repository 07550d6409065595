"""Milliseconds per iteration of every registered controller at 100x100 and 320x240.

Usage: python benchmarks/controller_step.py [--steps N]

Each controller runs on FreeCamera6DoF-v0 (one core) from the third start of the paper's
Table 2 (100x100, the default scene) and from ViSP's start (320x240, px = 870). The policy time
is ``act`` alone; the iteration adds the env step (render, integration, info). Set-up cached
per process is excluded: the PCA basis learned from 2000 rendered views at reset, and the SMM
bank factorization of each bandwidth, at reset and at each halving of ``smm``'s fine stage
(0.3 s per level at 100x100, mid-episode). Each controller first runs the same episode once to
build them; that first run's reset and its policy time per step ("cold") are reported apart.
The shipped learned models trained on FreeCamera6DoF-v0 (``ppo-6dof``, ``student-smm``,
``smm-residual``, ``posereg-6dof``) are timed on its 100x100 scene.
"""

from __future__ import annotations

import argparse
import json
import time

import _common

from smm_gym.baselines.sb3_policy import MODELS, SHIPPED
from smm_gym.controllers.registry import CONTROLLERS, make_controller
from smm_gym.evaluation.harness import make_env, reset_info
from smm_gym.evaluation.scenarios import get_scenario

SCENES = {"100x100": ("paper-table2", 2), "320x240": ("visp", 0)}


def measure(name: str, scene: str, steps: int) -> dict[str, float]:
    scenario_name, index = SCENES[scene]
    scenario = get_scenario(scenario_name)
    env = make_env("FreeCamera6DoF-v0", steps + 1, **scenario.env_kwargs)
    spec = scenario.episodes()[index]
    obs, info = env.reset(seed=0, options=spec.reset_options(env.unwrapped.default_desired_pose))
    policy = make_controller(name)
    tic = time.perf_counter()
    policy.reset(obs, reset_info(env, info))
    reset_ms = 1e3 * (time.perf_counter() - tic)
    policy_s = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        tic = time.perf_counter()
        action = policy.act(obs, info)
        policy_s += time.perf_counter() - tic
        obs, _, _, _, info = env.step(action)
    total = time.perf_counter() - start
    return {
        "controller": name,
        "scene": scene,
        "reset_ms": round(reset_ms, 2),
        "policy_ms": round(1e3 * policy_s / steps, 3),
        "iteration_ms": round(1e3 * total / steps, 3),
    }


def _trained_env(name: str) -> str:
    """The env id a shipped model was trained on (its metadata), without the namespace."""
    meta = json.loads((MODELS / SHIPPED[name][0]).with_suffix(".json").read_text())
    return meta.get("env", "").split("/")[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=50)
    args = parser.parse_args()
    _common.one_core()
    # gmm is an alias of pgm; the shipped learned models act on the env they were trained on
    # (FreeCamera6DoF-v0's default 100x100 scene: timed there only)
    names = [n for n in CONTROLLERS if n != "gmm" and n not in SHIPPED]
    learned = [n for n in SHIPPED if n in CONTROLLERS and _trained_env(n) == "FreeCamera6DoF-v0"]
    rows = []
    for scene in SCENES:
        for name in names + (learned if scene == "100x100" else []):
            # the same episode fills every cache the timed run meets (deterministic env)
            cold = measure(name, scene, args.steps)
            rows.append(
                {
                    **measure(name, scene, args.steps),
                    "first_reset_ms": cold["reset_ms"],
                    "cold_policy_ms": cold["policy_ms"],
                }
            )
    print(
        f"{'controller':<14} {'scene':>8} {'policy ms':>10} {'iteration ms':>13} "
        f"{'reset ms':>9} {'first reset ms':>15} {'cold policy ms':>15}"
    )
    for r in rows:
        print(
            f"{r['controller']:<14} {r['scene']:>8} {r['policy_ms']:>10.3f} "
            f"{r['iteration_ms']:>13.3f} {r['reset_ms']:>9.1f} {r['first_reset_ms']:>15.1f} "
            f"{r['cold_policy_ms']:>15.3f}"
        )
    print(
        json.dumps(
            {"benchmark": "controller_step", "versions": _common.versions(), "results": rows}
        )
    )


if __name__ == "__main__":
    main()
