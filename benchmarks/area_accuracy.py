"""How close each pixel model is to the light a sensor pixel collects, and what the footprint
cap costs near the horizon.

Usage: python benchmarks/area_accuracy.py [--samples 16] [--horizon-samples 48]

Reference: the bilinear texture averaged over ``samples^2`` points of each pixel's square
(brute force, independent of every pixel model's code). Scenes: six photographs on the default
3.2 m plane and 100 x 100 camera, at a fronto-parallel view, a tilted one (widths straddling 3
texels) and a grazing one (70 deg from the normal: footprints from 2 to past the cap of
``MAX_FOOTPRINT`` = 15 texels towards the horizon). Mean absolute error in grey levels over the
image inside a 5-pixel border; at the grazing view also over the pixels whose footprint is
beyond the cap (where ``area`` averages a 15-texel box instead of the whole footprint),
against a reference of ``horizon-samples^2`` points.
"""

from __future__ import annotations

import argparse
import json

import _common
import numpy as np

from smm_gym.camera import Camera
from smm_gym.geometry import make_pose_euler
from smm_gym.pixel_models import MAX_FOOTPRINT, PIXEL_MODELS, footprint_widths, pixel_integral
from smm_gym.rendering import PlaneRenderer, TexturedPlane
from smm_gym.textures import load_texture

TEXTURES = ("camera", "astronaut", "coffee", "brick", "grass", "gravel")
CAMERA = Camera.from_fov(100, 100, 46.0)
POSES = {
    "frontal": make_pose_euler((0.1, 0.05, -2.0), (0.0, 0.0, 17.0)),
    "tilted": make_pose_euler((0.1, 0.05, -2.4), (8.0, -6.0, 15.0)),
    "grazing": make_pose_euler((0.0, -1.9, -0.75), (-70.0, 0.0, 5.0)),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--horizon-samples", type=int, default=48)
    args = parser.parse_args()
    _common.one_core()
    rows = []
    u, v = np.meshgrid(np.arange(CAMERA.width, dtype=np.float64), np.arange(CAMERA.height))
    for name in TEXTURES:
        plane = TexturedPlane(load_texture(name), (3.2, 3.2))
        renderers = {m: PlaneRenderer(plane, CAMERA, pixel_model=m) for m in PIXEL_MODELS}
        for pose_name, pose in POSES.items():
            samples = args.horizon_samples if pose_name == "grazing" else args.samples
            M = renderers["area"].texture_from_image(pose)
            reference = pixel_integral(plane.texture, M, (CAMERA.width, CAMERA.height), samples)[
                5:-5, 5:-5
            ]
            wx, wy = footprint_widths(renderers["area"].texture_from_image(pose), u, v)
            beyond = (np.maximum(wx, wy) > MAX_FOOTPRINT)[5:-5, 5:-5]
            for model, renderer in renderers.items():
                error = np.abs(renderer.render(pose, np.float32)[5:-5, 5:-5] - reference)
                rows.append(
                    {
                        "texture": name,
                        "pose": pose_name,
                        "model": model,
                        "mean_error": round(float(error.mean()), 3),
                        "beyond_cap_pixels": int(beyond.sum()),
                        "beyond_cap_error": (
                            round(float(error[beyond].mean()), 3) if beyond.any() else None
                        ),
                    }
                )
    print(f"{'texture':<10} {'pose':<8} " + " ".join(f"{m:>9}" for m in PIXEL_MODELS))
    for name in TEXTURES:
        for pose_name in POSES:
            cells = {r["model"]: r for r in rows if r["texture"] == name and r["pose"] == pose_name}
            line = " ".join(f"{cells[m]['mean_error']:>9.3f}" for m in PIXEL_MODELS)
            print(f"{name:<10} {pose_name:<8} {line}")
    grazing = [r for r in rows if r["pose"] == "grazing" and r["model"] == "area"]
    print(
        "grazing view, area, pixels beyond the 15-texel cap: "
        + ", ".join(
            f"{r['texture']} {r['beyond_cap_error']} ({r['beyond_cap_pixels']} px)" for r in grazing
        )
    )
    print(
        json.dumps(
            {
                "benchmark": "area_accuracy",
                "versions": _common.versions(),
                "samples": args.samples,
                "horizon_samples": args.horizon_samples,
                "max_footprint": MAX_FOOTPRINT,
                "results": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
