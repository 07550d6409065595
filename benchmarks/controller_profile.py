"""Where each dense controller's policy time goes: the largest costs of ``act``, by self time.

Usage: python benchmarks/controller_profile.py [--steps N] [--top K]

Each controller runs ``--steps`` steps of FreeCamera6DoF-v0 (100x100, one core) from the third
start of the paper's Table 2 after the same steps once (caches built); cProfile records
``act`` only. For each controller: its policy ms per step (profiled, so inflated) and the
``--top`` functions by self time with their share of the policy time.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats

import _common

from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation.harness import make_env, reset_info
from smm_gym.evaluation.scenarios import get_scenario

DENSE = ("smm", "pgm", "photometric", "dct", "pca", "homography", "photometric-robust",
         "pgm-robust", "smm-robust")  # fmt: skip


def profile(name: str, steps: int) -> tuple[int, pstats.Stats]:
    """(steps run, stats of ``act``) over at most ``steps`` steps."""
    scenario = get_scenario("paper-table2")
    env = make_env("FreeCamera6DoF-v0", steps + 1, **scenario.env_kwargs)
    spec = scenario.episodes()[2]
    obs, info = env.reset(seed=0, options=spec.reset_options(env.unwrapped.default_desired_pose))
    policy = make_controller(name)
    policy.reset(obs, reset_info(env, info))
    profiler = cProfile.Profile()
    done = 0
    while done < steps:
        done += 1
        profiler.enable()
        action = policy.act(obs, info)
        profiler.disable()
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return done, pstats.Stats(profiler)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--top", type=int, default=3)
    args = parser.parse_args()
    _common.one_core()
    rows = []
    for name in DENSE:
        profile(name, args.steps)  # caches (banks, bases) built once per process
        steps, stats = profile(name, args.steps)
        total = stats.total_tt
        entries = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[: args.top]
        top = [
            {
                "function": f"{func[2]} ({func[0].rsplit('/', 1)[-1]}:{func[1]})"
                if func[0] != "~"
                else func[2],
                "share": round(values[2] / total, 3),
            }
            for func, values in entries
        ]
        rows.append({"controller": name, "policy_ms": round(1e3 * total / steps, 3), "top": top})
    print(f"{'controller':<20} {'policy ms':>9}  largest costs (share of the policy time)")
    for r in rows:
        costs = "; ".join(f"{t['function']} {100 * t['share']:.0f} %" for t in r["top"])
        print(f"{r['controller']:<20} {r['policy_ms']:>9.3f}  {costs}")
    print(
        json.dumps(
            {"benchmark": "controller_profile", "versions": _common.versions(), "results": rows}
        )
    )


if __name__ == "__main__":
    main()
