"""Env steps per second on one core, next to a bare cv2.warpPerspective of the same image size.

Usage: python benchmarks/env_throughput.py [--steps N]

Each env is built with gym.make (so Gymnasium's wrappers are included) and stepped with small
seeded random twists; episodes restart at the time limit. The bare warp renders the same
texture once per call with a fixed homography: the floor any textured-plane renderer pays.
"""

from __future__ import annotations

import argparse
import json
import time

import _common
import cv2
import gymnasium as gym
import numpy as np

from smm_gym.textures import load_texture

ENVS = ("smm_gym/Planar3DoF-v0", "smm_gym/FreeCamera6DoF-v0")
SIZES = ((100, 100), (240, 320))


def env_steps_per_second(env_id: str, size: tuple[int, int], steps: int) -> float:
    env = gym.make(env_id, image_size=size, terminate_on_success=False, max_episode_steps=200)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    actions = (
        rng.uniform(env.action_space.low, env.action_space.high, (steps, env.action_space.shape[0]))
        * 0.05
    )
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def warp_calls_per_second(size: tuple[int, int], calls: int) -> float:
    texture = load_texture("camera")
    h, w = size
    M = np.array([[2.0, 0.05, 100.0], [-0.05, 2.0, 120.0], [1e-5, 2e-5, 1.0]])
    start = time.perf_counter()
    for _ in range(calls):
        cv2.warpPerspective(texture, M, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    return calls / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    _common.one_core()

    rows = []
    for size in SIZES:
        warp = warp_calls_per_second(size, args.steps)
        for env_id in ENVS:
            sps = env_steps_per_second(env_id, size, args.steps)
            rows.append(
                {
                    "env": env_id,
                    "image_size": list(size),
                    "steps_per_s": round(sps, 1),
                    "warp_calls_per_s": round(warp, 1),
                    "env_step_over_warp": round(warp / sps, 2),
                }
            )

    print(f"{'env':<28} {'size':>9} {'steps/s':>10} {'bare warp/s':>12} {'step / warp':>12}")
    for r in rows:
        h, w = r["image_size"]
        print(
            f"{r['env']:<28} {f'{h}x{w}':>9} {r['steps_per_s']:>10.0f} "
            f"{r['warp_calls_per_s']:>12.0f} {r['env_step_over_warp']:>11.2f}x"
        )
    target = min(r["steps_per_s"] for r in rows if r["image_size"] == [100, 100])
    print(f"slowest env at 100x100: {target:.0f} steps/s (target >= 5000 on one core)")
    print(
        json.dumps({"benchmark": "env_throughput", "versions": _common.versions(), "results": rows})
    )


if __name__ == "__main__":
    main()
