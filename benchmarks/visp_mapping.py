"""DCT and PCA servoing on ViSP's ``photometricMappingVisualServoing`` start, beside ViSP's figures.

Usage: python benchmarks/visp_mapping.py [--texture PATH] [--textures camera,astronaut,...]

Runs ``dct`` (32 and 64 components) and ``pca`` on the ``visp-mapping`` scenario
(FreeCamera6DoF-v0, 320x240, px = py = 870; start 0.2 m farther and theta-u (15, -5, 5) deg
from the desired view 0.8 m in front of the plane) for 400 iterations, with the suite's
defaults and with ViSP's literal settings (``law="lm"``: mu 0.01 then 1e-4 after 50
iterations; PCA at ViSP's sampling spread 1/8). The texture is ViSP's own (Klimt, from Debian's
``visp-images-data``: ``apt-get install -y visp-images-data``) unless ``--texture`` names
another image; ``--textures`` repeats the defaults on the suite's textures. Per run: the
camera-centre error at the iteration where ViSP's example stops (its ``|e|^2 < 200`` rule), the
first iteration at or below ViSP's final error, the iterations to 1 mm / 0.1 deg and the final
error. Targets (issue 14): at or below ViSP's error in no more iterations.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import _common
import numpy as np

from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.scenarios import get_scenario

KLIMT = Path("/usr/share/visp-images-data/ViSP-images/Klimt/Klimt.ppm")
#: (label, controller, overrides, ViSP's final error (mm), ViSP's iterations)
RUNS = (
    ("dct-64", "dct", {"components": 64}, 3.5, 85),
    ("dct-32", "dct", {}, 5.7, 126),
    ("pca-32", "pca", {}, 2.4, 196),
    ("dct-64 visp law", "dct", {"components": 64, "law": "lm"}, 3.5, 85),
    ("dct-32 visp law", "dct", {"law": "lm"}, 5.7, 126),
    ("pca-32 visp law", "pca", {"law": "lm", "spread": 0.125}, 2.4, 196),
)


def run(controller: str, overrides: dict, texture: str, max_steps: int) -> dict:
    scenario = get_scenario("visp-mapping")
    env = make_env("FreeCamera6DoF-v0", max_steps, **scenario.env_kwargs, texture=texture)
    policy = make_controller(controller, **overrides)
    start = time.perf_counter()
    result = run_episode(env, policy, scenario.episodes()[0], scenario="visp-mapping")
    seconds = time.perf_counter() - start
    cameras = np.array(result.trajectory["camera"])[:, :3]
    errors = 1e3 * np.linalg.norm(
        cameras - np.array(result.trajectory["desired_camera"][:3]), axis=1
    )
    return {"errors_mm": errors, "result": result, "seconds": seconds}


def summarize(
    label: str, texture: str, outcome: dict, visp_mm: float, visp_iterations: int
) -> dict:
    errors, result = outcome["errors_mm"], outcome["result"]
    below = np.flatnonzero(errors <= visp_mm)
    at_visp = float(errors[min(visp_iterations, len(errors) - 1)])
    return {
        "run": label,
        "texture": texture,
        "visp_mm": visp_mm,
        "visp_iterations": visp_iterations,
        "mm_at_visp_iterations": round(at_visp, 3),
        "iterations_to_visp_error": int(below[0]) if below.size else None,
        "iterations_to_precise": result.steps_to_success,
        "final_mm": round(1e3 * result.final_translation_error, 4),
        "final_deg": round(result.final_rotation_error, 4),
        "meets_target": bool(at_visp <= visp_mm),
        "seconds": round(outcome["seconds"], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--texture", default=None, help="image file (default: ViSP's Klimt)")
    parser.add_argument("--textures", default="", help="also the defaults on these textures")
    parser.add_argument("--max-steps", type=int, default=400)
    args = parser.parse_args()
    texture = args.texture or str(KLIMT)
    if args.texture is None and not KLIMT.exists():
        sys.exit(f"ViSP's texture {KLIMT} is missing: apt-get install -y visp-images-data")
    _common.one_core()
    rows = [
        summarize(label, Path(texture).name, run(c, o, texture, args.max_steps), mm, it)
        for label, c, o, mm, it in RUNS
    ]
    for extra in filter(None, args.textures.split(",")):
        rows += [
            summarize(label, Path(extra).name, run(c, o, extra, args.max_steps), mm, it)
            for label, c, o, mm, it in RUNS[:3]
        ]
    print(
        f"{'run':<16} {'texture':<10} {'ViSP mm @ it':>13} {'ours mm @ it':>13} "
        f"{'it to ViSP mm':>13} {'it to 1 mm':>10} {'final mm':>9} {'s':>6}"
    )
    for r in rows:
        print(
            f"{r['run']:<16} {r['texture'][:10]:<10} "
            f"{r['visp_mm']:>6.1f} @ {r['visp_iterations']:<4} {r['mm_at_visp_iterations']:>13.3f} "
            f"{r['iterations_to_visp_error'] or '-':>13} "
            f"{r['iterations_to_precise'] or '-':>10} {r['final_mm']:>9.3f} {r['seconds']:>6.1f}"
        )
    print(json.dumps({"versions": _common.versions(), "runs": rows}))


if __name__ == "__main__":
    main()
