"""Env steps per second on one core, next to a bare cv2.warpPerspective of the same image size.

Usage: python benchmarks/env_throughput.py [--steps N] [--split-only] [--no-arm] [--no-scene]

Each env is built with gym.make (so Gymnasium's wrappers are included) and stepped with small
seeded random twists; episodes restart at the time limit. The textured-plane envs run in every
pixel model (``smm_gym.pixel_models``; ``area`` is the default), their variants in ``area``.
The bare warp renders the same texture once per call with a fixed homography: the floor any
textured-plane renderer pays. The split times the parts of one step of the two base envs
(render, pose integration, visibility, the rest of the info) through the env's own hooks, so the
same script measures an older checkout (``--split-only`` with that checkout's interpreter).
The native vector envs (``gym.make_vec(..., vectorization_mode="vector_entry_point")``) run
beside a ``SyncVectorEnv`` over the same single envs at N = 16 and 64, alternated, best of 3.
The UR5 envs' split times a render as the env does it (geoms outside the view left out) beside
MuJoCo's own scene update, which draws every geom, in the same run. The 3-D scene envs run
on a relief and a clutter scene, with the image observation and with ``rgbd`` (one render
read as colour and depth).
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
VARIANTS = tuple(f"{e[:-3]}-{v}-v0" for e in ENVS for v in ("Occluded", "Lighting", "Noisy"))
VECTOR_SIZES = (16, 64)
ARM_ENVS = ("smm_gym/UR5Tabletop-v0", "smm_gym/UR5Tabletop-Occluded-v0", "smm_gym/UR5Pursuit-v0")
SIZES = ((100, 100), (240, 320))
SCENE_ENVS = ("smm_gym/FreeCamera6DoF-Scene-v0", "smm_gym/FreeCamera6DoF-Scene-Occluded-v0")
SCENES = ("clutter-0", "relief-0")
OBSERVATIONS = ("image", "rgbd")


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


def step_split(env_id: str, calls: int) -> dict[str, float]:
    """Microseconds per call of the parts of one step at 100x100 (default pixel model): the
    render, the pose integration, the visible fraction, the rest of the info, the whole step
    (with Gymnasium's wrappers)."""
    env = gym.make(env_id, terminate_on_success=False)
    env.reset(seed=0)
    base = env.unwrapped
    action = np.full(env.action_space.shape, 1e-3, np.float32)
    pose = base.camera_pose

    def integrate():
        base._advance(action.astype(np.float64))
        base._pose = pose.copy()

    parts = {
        "render": lambda: base._render_view(pose),
        "integration": integrate,
        "visibility": lambda: base._visible_fraction(pose),
        "info": lambda: base._info(action_clipped=False),
    }
    split = {name: 1e3 * _common.median_ms(fn, calls) for name, fn in parts.items()}
    split["info"] -= split["visibility"]  # the info computes the visible fraction once
    split["step"] = 1e3 * _common.median_ms(lambda: env.step(action * 0), calls)
    env.close()
    return {k: round(v, 1) for k, v in split.items()}


def vector_steps_per_second(env_id: str, num_envs: int, steps: int) -> dict[str, float]:
    """Env steps per second of the native vector env and of a SyncVectorEnv, same seeds and
    actions, alternated three times (best of each)."""
    envs = {
        mode: gym.make_vec(env_id, num_envs, vectorization_mode=mode, terminate_on_success=False)
        for mode in ("vector_entry_point", "sync")
    }
    rng = np.random.default_rng(0)
    space = envs["sync"].single_action_space
    actions = rng.uniform(space.low, space.high, (steps, num_envs, space.shape[0])) * 0.05
    best = dict.fromkeys(envs, 0.0)
    for env in envs.values():
        env.reset(seed=0)
        env.step(actions[0])
    for _ in range(3):
        for mode, env in envs.items():
            start = time.perf_counter()
            for action in actions:
                env.step(action)
            best[mode] = max(best[mode], steps * num_envs / (time.perf_counter() - start))
    for env in envs.values():
        env.close()
    return best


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
    parser.add_argument("--split-only", action="store_true", help="only the step split")
    parser.add_argument("--no-arm", action="store_true", help="leave the UR5 envs out")
    parser.add_argument("--no-scene", action="store_true", help="leave the 3-D scene envs out")
    args = parser.parse_args()
    _common.one_core()

    split = {env_id: step_split(env_id, 2000) for env_id in ENVS}
    print(f"{'env (100x100, default model)':<28} " + " ".join(f"{k:>12}" for k in split[ENVS[0]]))
    for env_id, parts in split.items():
        print(f"{env_id:<28} " + " ".join(f"{v:>10.1f}us" for v in parts.values()))
    if args.split_only:
        print(
            json.dumps(
                {"benchmark": "env_throughput", "versions": _common.versions(), "split_us": split}
            )
        )
        return

    rows = []
    for size in SIZES:
        warp = warp_calls_per_second(size, args.steps)
        runs = [(e, m) for e in ENVS for m in PIXEL_MODELS] + [
            (v, DEFAULT_PIXEL_MODEL) for v in VARIANTS
        ]
        for env_id, model in runs:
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

    vector_rows = []
    for env_id in ENVS:
        for n in VECTOR_SIZES:
            rates = vector_steps_per_second(env_id, n, max(20, args.steps // (4 * n)))
            vector_rows.append(
                {
                    "env": env_id,
                    "num_envs": n,
                    "native_steps_per_s": round(rates["vector_entry_point"], 1),
                    "sync_steps_per_s": round(rates["sync"], 1),
                    "native_over_sync": round(rates["vector_entry_point"] / rates["sync"], 2),
                }
            )

    arm_rows = []
    for size in () if args.no_arm else SIZES:
        for env_id in ARM_ENVS:
            arm_rows.append(
                {
                    "env": env_id,
                    "image_size": list(size),
                    "steps_per_s": round(env_steps_per_second(env_id, size, args.steps // 5), 1),
                    "split_ms": arm_time_split(env_id, size, 200),
                }
            )

    scene_rows = [
        {
            "env": env_id,
            "scene": scene,
            "observation": observation,
            "image_size": list(size),
            "steps_per_s": round(
                env_steps_per_second(
                    env_id, size, args.steps // 5, scene=scene, observation=observation
                ),
                1,
            ),
        }
        for size in (() if args.no_scene else SIZES)
        for env_id in SCENE_ENVS
        for scene in SCENES
        for observation in OBSERVATIONS
    ]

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
    area_100 = {
        r["env"]: r["steps_per_s"]
        for r in rows
        if r["image_size"] == [100, 100] and r["pixel_model"] == DEFAULT_PIXEL_MODEL
    }
    bilinear_100 = {
        r["env"]: r["steps_per_s"]
        for r in rows
        if r["image_size"] == [100, 100] and r["pixel_model"] == "bilinear"
    }
    for env_id, target in zip(ENVS, (8000, 5000), strict=True):
        print(
            f"{env_id} at 100x100, {DEFAULT_PIXEL_MODEL}: {area_100[env_id]:.0f} steps/s "
            f"(target >= {target}); {DEFAULT_PIXEL_MODEL} costs "
            f"{bilinear_100[env_id] / area_100[env_id]:.2f}x bilinear (target <= 1.5)"
        )
    print(f"\n{'native vector env':<28} {'N':>4} {'native/s':>10} {'sync/s':>10} {'ratio':>7}")
    for r in vector_rows:
        print(
            f"{r['env']:<28} {r['num_envs']:>4} {r['native_steps_per_s']:>10.0f} "
            f"{r['sync_steps_per_s']:>10.0f} {r['native_over_sync']:>6.2f}x"
        )
    print("target: native >= 4x SyncVectorEnv at N = 16 and 64")
    print(
        f"\n{'UR5 env':<32} {'size':>9} {'steps/s':>10}   split (ms): render, render "
        "unculled, Jacobian, integration, collision + visibility"
    )
    for r in arm_rows:
        h, w = r["image_size"]
        parts = ", ".join(f"{v:.3f}" for v in r["split_ms"].values())
        print(f"{r['env']:<32} {f'{h}x{w}':>9} {r['steps_per_s']:>10.0f}   {parts}")
    if arm_rows:
        arm_target = min(r["steps_per_s"] for r in arm_rows if r["image_size"] == [100, 100])
        print(f"slowest UR5 env at 100x100: {arm_target:.0f} steps/s (target >= 500, software EGL)")
    for r in arm_rows:
        arm = r["split_ms"]
        r["render_speedup_from_culling"] = round(arm["render_unculled"] / arm["render"], 2)
    print(
        "render time unculled / culled: "
        + ", ".join(f"{r['render_speedup_from_culling']:.2f}x" for r in arm_rows)
    )
    print(f"\n{'3-D scene env':<40} {'scene':<10} {'observation':<12} {'size':>9} {'steps/s':>10}")
    for r in scene_rows:
        h, w = r["image_size"]
        print(
            f"{r['env']:<40} {r['scene']:<10} {r['observation']:<12} {f'{h}x{w}':>9} "
            f"{r['steps_per_s']:>10.0f}"
        )
    if scene_rows:
        slowest = min(r["steps_per_s"] for r in scene_rows if r["image_size"] == [100, 100])
        print(f"slowest 3-D scene env at 100x100: {slowest:.0f} steps/s (target >= 500)")
    print(
        json.dumps(
            {
                "benchmark": "env_throughput",
                "versions": _common.versions(),
                "results": rows,
                "split_us": split,
                "vector": vector_rows,
                "ur5": arm_rows,
                "scenes": scene_rows,
            }
        )
    )


if __name__ == "__main__":
    main()
