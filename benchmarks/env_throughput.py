"""Env steps per second on one core, next to a bare cv2.warpPerspective of the same image size.

Usage: python benchmarks/env_throughput.py [--steps N]

Each env is built with gym.make (so Gymnasium's wrappers are included) and stepped with small
seeded random twists; episodes restart at the time limit. The textured-plane envs run in every
pixel model (``smm_gym.pixel_models``; ``area`` is the default). The bare warp renders the same
texture once per call with a fixed homography: the floor any textured-plane renderer pays.
The UR5 envs' split times a render as the env does it (geoms outside the view left out) beside
MuJoCo's own scene update, which draws every geom, in the same run.
"""

from __future__ import annotations

import argparse
import json
import time

import _common
import cv2
import gymnasium as gym
import numpy as np

from smm_gym.pixel_models import DEFAULT_PIXEL_MODEL, PIXEL_MODELS
from smm_gym.textures import load_texture

ENVS = ("smm_gym/Planar3DoF-v0", "smm_gym/FreeCamera6DoF-v0")
ARM_ENVS = ("smm_gym/UR5Tabletop-v0", "smm_gym/UR5Tabletop-Occluded-v0", "smm_gym/UR5Pursuit-v0")
SIZES = ((100, 100), (240, 320))


def env_steps_per_second(env_id: str, size: tuple[int, int], steps: int, **kwargs) -> float:
    env = gym.make(
        env_id, image_size=size, terminate_on_success=False, max_episode_steps=200, **kwargs
    )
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


def arm_time_split(env_id: str, size: tuple[int, int], calls: int) -> dict[str, float]:
    """Milliseconds per call of the parts of a UR5 step: render, Jacobian, integration."""
    env = gym.make(env_id, image_size=size)
    env.reset(seed=0)
    arm = env.unwrapped
    q, twist = arm._q.copy(), np.full(6, 0.01)

    def render():
        arm._render_at(q)

    def render_unculled():  # MuJoCo's own scene update: every geom drawn
        arm._kinematics(q)
        renderer = arm._renderer_for()
        renderer.update_scene(arm.data, camera=arm._camera_id)
        renderer.render()

    def jacobian():
        arm._kinematics(q)
        arm.camera_jacobian()

    def integrate():
        arm._dls(arm.camera_jacobian(), twist)
        arm._kinematics(q + 1e-4)

    def checks():
        arm._collision(q)
        arm._visible_fraction(arm._pose)

    split = {}
    for name, fn in (
        ("render", render),
        ("render_unculled", render_unculled),
        ("jacobian", jacobian),
        ("integration", integrate),
        ("collision_and_visibility", checks),
    ):
        split[name] = round(_common.median_ms(fn, calls), 4)
    env.close()
    return split


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    _common.one_core()

    rows = []
    for size in SIZES:
        warp = warp_calls_per_second(size, args.steps)
        for env_id in ENVS:
            for model in PIXEL_MODELS:
                sps = env_steps_per_second(env_id, size, args.steps, pixel_model=model)
                rows.append(
                    {
                        "env": env_id,
                        "pixel_model": model,
                        "image_size": list(size),
                        "steps_per_s": round(sps, 1),
                        "warp_calls_per_s": round(warp, 1),
                        "env_step_over_warp": round(warp / sps, 2),
                    }
                )

    arm_rows = []
    for size in SIZES:
        for env_id in ARM_ENVS:
            arm_rows.append(
                {
                    "env": env_id,
                    "image_size": list(size),
                    "steps_per_s": round(env_steps_per_second(env_id, size, args.steps // 5), 1),
                    "split_ms": arm_time_split(env_id, size, 200),
                }
            )

    print(
        f"{'env':<28} {'pixel model':<12} {'size':>9} {'steps/s':>10} {'bare warp/s':>12} "
        f"{'step / warp':>12}"
    )
    for r in rows:
        h, w = r["image_size"]
        print(
            f"{r['env']:<28} {r['pixel_model']:<12} {f'{h}x{w}':>9} {r['steps_per_s']:>10.0f} "
            f"{r['warp_calls_per_s']:>12.0f} {r['env_step_over_warp']:>11.2f}x"
        )
    planar = next(
        r["steps_per_s"]
        for r in rows
        if r["env"] == ENVS[0]
        and r["image_size"] == [100, 100]
        and r["pixel_model"] == DEFAULT_PIXEL_MODEL
    )
    print(
        f"{ENVS[0]} at 100x100, default pixel model ({DEFAULT_PIXEL_MODEL}): {planar:.0f} "
        "steps/s (target >= 5000)"
    )
    print(
        f"\n{'UR5 env':<32} {'size':>9} {'steps/s':>10}   split (ms): render, render "
        "unculled, Jacobian, integration, collision + visibility"
    )
    for r in arm_rows:
        h, w = r["image_size"]
        parts = ", ".join(f"{v:.3f}" for v in r["split_ms"].values())
        print(f"{r['env']:<32} {f'{h}x{w}':>9} {r['steps_per_s']:>10.0f}   {parts}")
    arm_target = min(r["steps_per_s"] for r in arm_rows if r["image_size"] == [100, 100])
    print(f"slowest UR5 env at 100x100: {arm_target:.0f} steps/s (target >= 500, software EGL)")
    for r in arm_rows:
        split = r["split_ms"]
        r["render_speedup_from_culling"] = round(split["render_unculled"] / split["render"], 2)
    print(
        "render time unculled / culled: "
        + ", ".join(f"{r['render_speedup_from_culling']:.2f}x" for r in arm_rows)
    )
    print(
        json.dumps(
            {
                "benchmark": "env_throughput",
                "versions": _common.versions(),
                "results": rows,
                "ur5": arm_rows,
            }
        )
    )


if __name__ == "__main__":
    main()
