"""Parity with ViSP: its own renderer and photometric servo beside the suite's, in one run.

Usage: python benchmarks/visp_parity.py [--textures camera,astronaut,brick] [--max-iter 400]

Needs ViSP's development package, installed once with
``apt-get install -y libvisp-dev g++ pkg-config`` (Debian; ViSP 3.5). The script compiles
``benchmarks/visp/visp_helper.cpp`` against it (cached under the system's temp directory) and
says plainly when ViSP or a compiler is missing. CI does not run it.

1. Images: ViSP's photometric scene (320 x 240, px = py = 870, principal point (160, 120), the
   0.6 x 0.43 m plane of REFERENCES.md s. 4) rendered by ViSP's ``vpImageSimulator`` (bilinear)
   and by the suite in every pixel model, at 12 camera poses (near, far, tilted, rotated, partly
   off the plane) on each texture. Differences in grey levels over every pixel but the last row
   and column, which ViSP leaves black, twice: as rendered, and with ViSP's pixel loop applied
   to the suite's image (``vpImageSimulator`` visits the pixels in ``[int(min), int(max))`` of
   the projected corners' bounding box, so it drops the silhouette's last column and row when
   the plane's right or bottom edge is in view; the suite keeps every pixel whose centre's ray
   meets the plane). Target: ``bilinear`` <= 0.5 mean at every pose.
2. Servo: ViSP's photometric law (``vpFeatureLuminance``, the Levenberg-Marquardt of
   ``photometricVisualServoingWithoutVpServo``) on ViSP's images and the suite's
   ``photometric`` on the suite's, from the ``visp`` start for ``--max-iter`` iterations:
   iterations to the sum of squared errors <= 1e4 (ViSP's stop rule, over the image inside
   ViSP's 10-pixel border) and to 1 mm / 0.1 deg, and the error curves. Target: iterations
   within 10 % in ``bilinear``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common
import cv2
import gymnasium as gym
import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.geometry import invert_pose, make_pose, pose_error
from smm_gym.pixel_models import PIXEL_MODELS
from smm_gym.rendering import PlaneRenderer, TexturedPlane
from smm_gym.textures import load_texture

HELPER_SOURCE = Path(__file__).with_name("visp") / "visp_helper.cpp"
INSTALL_HINT = "apt-get install -y libvisp-dev g++ pkg-config"
CAMERA = Camera(fx=870.0, fy=870.0, cx=160.0, cy=120.0, width=320, height=240)
PLANE_SIZE = (0.6, 0.43)
SSE_STOP = 1e4  # ViSP's stop rule: sum of squared grey-level errors
BORDER = 10  # vpFeatureLuminance's border (px)

#: cMo poses (object in camera): translation (m) and theta-u (deg), with what each tests.
POSES: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
    ("desired, 1 m", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)),
    ("visp start", (0.0, 0.0, 1.2), (15.0, -5.0, 20.0)),
    ("near 0.5 m (2x magnified)", (0.02, -0.01, 0.5), (0.0, 0.0, 5.0)),
    ("near 0.3 m, rotated", (0.0, 0.01, 0.3), (0.0, 0.0, 10.0)),
    ("far 2 m (2x minified)", (0.0, 0.0, 2.0), (0.0, 0.0, 0.0)),
    ("far 3 m, plane all in view", (0.05, 0.03, 3.0), (0.0, 0.0, -30.0)),
    ("tilted 25 deg", (0.1, 0.0, 1.0), (0.0, 25.0, 0.0)),
    ("tilted 35 deg", (0.0, -0.2, 0.9), (-35.0, 0.0, 5.0)),
    ("rotated 90 deg", (0.0, 0.0, 1.0), (0.0, 0.0, 90.0)),
    ("partly off the plane", (0.25, 0.15, 0.8), (5.0, 5.0, 0.0)),
    ("off, tilted and rolled", (-0.2, 0.1, 1.5), (10.0, -20.0, 45.0)),
    ("grazing 50 deg", (0.0, 0.0, 1.0), (50.0, 0.0, 0.0)),
)


def cMo(t: tuple[float, float, float], tu_deg: tuple[float, float, float]) -> np.ndarray:
    return make_pose(t, np.radians(tu_deg))


def pose_lines(poses: list[np.ndarray]) -> str:
    return "\n".join(" ".join(f"{x:.17g}" for x in p[:3].ravel()) for p in poses) + "\n"


def build_helper() -> Path:
    """Compile the ViSP helper once per source version; SystemExit with the install hint."""
    if shutil.which("pkg-config") is None or shutil.which("g++") is None:
        sys.exit(f"visp_parity: g++ and pkg-config are needed; install them with: {INSTALL_HINT}")
    if subprocess.run(["pkg-config", "--exists", "visp"]).returncode != 0:
        sys.exit(f"visp_parity: ViSP is not installed (pkg-config knows no 'visp'): {INSTALL_HINT}")
    digest = hashlib.sha256(HELPER_SOURCE.read_bytes()).hexdigest()[:12]
    binary = Path(tempfile.gettempdir()) / f"smm_gym_visp_helper_{digest}"
    if not binary.exists():
        flags = subprocess.run(
            ["pkg-config", "--cflags", "--libs", "visp"], capture_output=True, text=True, check=True
        ).stdout.split()
        partial = binary.with_suffix(".partial")
        subprocess.run(["g++", "-O2", "-o", str(partial), str(HELPER_SOURCE), *flags], check=True)
        partial.replace(binary)  # atomic: a killed build leaves no half-written helper
    return binary


def helper_args(texture_file: Path) -> list[str]:
    """The scene as the helper's arguments: texture, image size, intrinsics, plane half-sizes."""
    c = CAMERA
    scene = (c.width, c.height, c.fx, c.fy, c.cx, c.cy, PLANE_SIZE[0] / 2, PLANE_SIZE[1] / 2)
    return [str(texture_file), *map(str, scene)]


def image_parity(helper: Path, texture: np.ndarray, workdir: Path) -> list[dict]:
    texture_file = workdir / "texture.pgm"
    cv2.imwrite(str(texture_file), texture)
    poses = [cMo(t, tu) for _, t, tu in POSES]
    subprocess.run(
        [str(helper), "render", *helper_args(texture_file), str(workdir)],
        input=pose_lines(poses),
        text=True,
        check=True,
    )
    plane = TexturedPlane(texture, PLANE_SIZE)
    renderers = {m: PlaneRenderer(plane, CAMERA, pixel_model=m) for m in PIXEL_MODELS}
    rows = []
    for k, ((label, _, _), pose) in enumerate(zip(POSES, poses, strict=True)):
        visp = cv2.imread(str(workdir / f"view_{k:03d}.pgm"), cv2.IMREAD_GRAYSCALE)
        visp = visp[:-1, :-1].astype(np.float64)  # ViSP leaves the last row and column at 0
        visited = visp_pixel_loop(plane, pose)[:-1, :-1]
        row = {"pose": label}
        for model, renderer in renderers.items():
            ours = renderer.render(invert_pose(pose))[:-1, :-1].astype(np.float64)
            diff = np.abs(ours - visp)
            loop_diff = np.abs(np.where(visited, ours, 0.0) - visp)
            row[model] = {
                "mean": float(diff.mean()),
                "p95": float(np.percentile(diff, 95)),
                "mean_visp_loop": float(loop_diff.mean()),
            }
        rows.append(row)
    return rows


def visp_pixel_loop(plane: TexturedPlane, pose: np.ndarray) -> np.ndarray:
    """The pixels ``vpImageSimulator`` visits: ``u < int(max u)``, ``v < int(max v)`` of the
    projected plane corners (pixels left of and above the corners fail its triangle test as
    they fail the suite's ray test)."""
    th, tw = plane.texture.shape[:2]
    corners = plane.plane_points([(0, 0), (tw - 1, 0), (tw - 1, th - 1), (0, th - 1)])
    in_camera = (pose @ np.c_[corners, np.ones(4)].T)[:3]
    uv = (CAMERA.K @ in_camera)[:2] / in_camera[2]
    visited = np.zeros(CAMERA.shape, bool)
    visited[: max(int(uv[1].max()), 0), : max(int(uv[0].max()), 0)] = True
    return visited


def visp_servo(helper: Path, texture: np.ndarray, workdir: Path, max_iter: int) -> dict:
    texture_file = workdir / "texture.pgm"
    cv2.imwrite(str(texture_file), texture)
    wTc, wTd = get_scenario("visp").absolute[0]
    out = subprocess.run(
        [str(helper), "servo", *helper_args(texture_file), str(max_iter), "0"],
        input=pose_lines([invert_pose(wTc), invert_pose(wTd)]),
        text=True,
        capture_output=True,
        check=True,
    ).stdout
    values = np.array([[float(x) for x in line.split()] for line in out.splitlines()])
    sse, t, tu, ms = values[:, 1], values[:, 2:5], values[:, 5:8], values[:, 8]
    return summary(sse, np.linalg.norm(t, axis=1), np.degrees(np.linalg.norm(tu, axis=1)), ms)


def suite_servo(texture: np.ndarray, model: str, max_iter: int) -> dict:
    scenario = get_scenario("visp")
    env = gym.make(
        "smm_gym/FreeCamera6DoF-v0",
        **scenario.env_kwargs,
        texture=texture,
        pixel_model=model,
        terminate_on_success=False,
        max_episode_steps=max_iter,
    )
    wTc, wTd = scenario.absolute[0]
    obs, info = env.reset(seed=0, options={"start_pose": wTc, "desired_pose": wTd})
    policy = make_controller("photometric")
    policy.reset(obs, info)
    inner = np.s_[BORDER:-BORDER, BORDER:-BORDER]
    desired = obs["desired_image"][..., 0][inner].astype(np.float64)
    sse, t_err, r_err, ms = [], [], [], []
    for _ in range(max_iter):
        sse.append(float(((obs["image"][..., 0][inner] - desired) ** 2).sum()))
        err = pose_error(info["camera_pose"], wTd)
        t_err.append(float(np.linalg.norm(err[:3])))
        r_err.append(math.degrees(float(np.linalg.norm(err[3:]))))
        start = time.perf_counter()
        action = policy.act(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        ms.append(1e3 * (time.perf_counter() - start))
        if terminated or truncated:
            break
    return summary(np.array(sse), np.array(t_err), np.array(r_err), np.array(ms))


def summary(sse: np.ndarray, t: np.ndarray, r: np.ndarray, ms: np.ndarray) -> dict:
    """Iterations to ViSP's stop rule and to 1 mm / 0.1 deg, final errors and the curve."""
    below = np.nonzero(sse <= SSE_STOP)[0]
    precise = np.nonzero((t <= 1e-3) & (r <= 0.1))[0]
    return {
        "iterations_to_sse_stop": int(below[0]) if len(below) else None,
        "iterations_to_1mm_0.1deg": int(precise[0]) if len(precise) else None,
        "final_translation_mm": float(1e3 * t[-1]),
        "final_rotation_deg": float(r[-1]),
        "ms_per_iteration": float(np.median(ms)) if len(ms) else None,
        "sse_curve": [float(x) for x in sse],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--textures", default="camera,astronaut,brick")
    parser.add_argument("--max-iter", type=int, default=400)
    args = parser.parse_args()
    _common.one_core()
    helper = build_helper()
    textures = args.textures.split(",")
    images, servo = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in textures:
            workdir = Path(tmp) / name
            workdir.mkdir()
            texture = load_texture(name)
            images[name] = image_parity(helper, texture, workdir)
            servo[name] = {"visp": visp_servo(helper, texture, workdir, args.max_iter)}
            for model in PIXEL_MODELS:
                servo[name][model] = suite_servo(texture, model, args.max_iter)

    print("Images: |suite - ViSP vpImageSimulator| in grey levels: mean / 95th percentile as")
    print("rendered, and [mean] with ViSP's pixel loop applied to the suite's image")
    print(f"{'texture':<10} {'pose':<27}" + "".join(f"{m:>22}" for m in PIXEL_MODELS))
    worst = {m: {"mean": 0.0, "mean_visp_loop": 0.0} for m in PIXEL_MODELS}
    for name, rows in images.items():
        for row in rows:
            cells = "".join(
                f"{row[m]['mean']:>8.2f} / {row[m]['p95']:>4.1f} [{row[m]['mean_visp_loop']:.2f}]"
                for m in PIXEL_MODELS
            )
            print(f"{name:<10} {row['pose']:<27}{cells}")
            for m in PIXEL_MODELS:
                for key in worst[m]:
                    worst[m][key] = max(worst[m][key], row[m][key])
    for key, text in (("mean", "as rendered"), ("mean_visp_loop", "with ViSP's pixel loop")):
        values = ", ".join(f"{m} {worst[m][key]:.2f}" for m in PIXEL_MODELS)
        verdict = "met" if worst["bilinear"][key] <= 0.5 else "missed"
        print(f"worst mean, {text}: {values} (bilinear <= 0.5: {verdict})")

    print("\nServo from the visp start: photometric LM, ViSP on its images, the suite on its own")
    print(
        f"{'texture':<10} {'renderer':<10} {'to SSE<=1e4':>12} {'to 1mm/0.1deg':>14} "
        f"{'final mm':>9} {'final deg':>10} {'ms/iter':>8}"
    )
    ratios = {}
    for name, runs in servo.items():
        for who, run in runs.items():
            ms = run["ms_per_iteration"]
            print(
                f"{name:<10} {who:<10} {run['iterations_to_sse_stop']!s:>12} "
                f"{run['iterations_to_1mm_0.1deg']!s:>14} {run['final_translation_mm']:>9.3f} "
                f"{run['final_rotation_deg']:>10.4f} {ms if ms is None else round(ms, 2)!s:>8}"
            )
        ratios[name] = {
            key: None if v is None or b is None else b / v
            for key in ("iterations_to_sse_stop", "iterations_to_1mm_0.1deg")
            for v, b in [(runs["visp"][key], runs["bilinear"][key])]
        }
    print("\nSum of squared errors every 20 iterations (ViSP | suite bilinear | suite area)")
    for name, runs in servo.items():
        curves = [runs[who]["sse_curve"][::20] for who in ("visp", "bilinear", "area")]
        cells = " ".join(f"{a:.2e}|{b:.2e}|{c:.2e}" for a, b, c in zip(*curves, strict=False))
        print(f"{name:<10} {cells}")
    print("\nsuite bilinear / ViSP iterations (target 0.9-1.1)")
    for name, ratio in ratios.items():
        text = ", ".join(
            f"{key.removeprefix('iterations_to_')}: "
            + (
                "both never"
                if r is None and servo[name]["visp"][key] is None
                else f"{r:.3f}"
                if r is not None
                else "one never"
            )
            for key, r in ratio.items()
        )
        print(f"{name:<10} {text}")
    print(
        json.dumps(
            {
                "benchmark": "visp_parity",
                "versions": _common.versions(),
                "images": images,
                "worst_mean": worst,
                "servo": servo,
                "bilinear_over_visp_iterations": ratios,
            }
        )
    )


if __name__ == "__main__":
    main()
