"""SMM features: direct O(n^2) sum against the low-rank FFT evaluator, and one SMM servo iteration.

Usage: python benchmarks/smm_speed.py [--repeats N]

The evaluator's own checkout is timed: run the script from an earlier checkout for a before
figure (``f32`` counts the terms transformed in float32, 0 before they existed). Images are
desired views of FreeCamera6DoF-v0 (scikit-image's camera and astronaut textures) at
50x50, 100x100 (direct and fast) and 320x240 (fast only), at the default 2 px; at 100x100 the fine
stage's bandwidths (1 and 0.5 px) are checked against the direct sum too (camera, astronaut,
coffee), with the pixels whose relative difference exceeds 1e-6. The full iteration (render,
features, control law) runs the SMM controller on the ViSP scene (320x240, px = 870) from ViSP's
start, next to ViSP's measured photometric iteration (8.4 ms, one core, C++ -O3), and at 100x100
from the third start of the paper's Table 2 next to PGM's (the issue's 1.5x target).
"""

from __future__ import annotations

import argparse
import functools
import itertools
import json
import time

import _common
import gymnasium as gym
import numpy as np

from smm_gym.controllers.features.base import to_grey_u8
from smm_gym.controllers.features.smm import FINE_FLOOR, SMMModel
from smm_gym.controllers.features.smm_evaluators import LowRankMixture, direct_mixture
from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation.harness import make_env
from smm_gym.evaluation.scenarios import get_scenario

VISP_MS = 8.4


@functools.cache
def desired_image(texture: str, shape: tuple[int, int]) -> np.ndarray:
    """The env's desired view in grey, rendered once per texture and shape (read only)."""
    env = gym.make("smm_gym/FreeCamera6DoF-v0", image_size=shape, texture=texture)
    obs, _ = env.reset(seed=0)
    image = to_grey_u8(obs["desired_image"]).copy()
    image.flags.writeable = False
    return image


SCENES = {"100x100": ("paper-table2", 2), "320x240": ("visp", 0)}


def servo_iteration_ms(controller: str, scene: str, steps: int) -> float:
    """Mean ms of a servo iteration (render, features, law) from the scene's start."""
    scenario_name, index = SCENES[scene]
    scenario = get_scenario(scenario_name)
    env = make_env("FreeCamera6DoF-v0", steps + 1, **scenario.env_kwargs)
    spec = scenario.episodes()[index]
    obs, info = env.reset(seed=0, options=spec.reset_options(env.unwrapped.default_desired_pose))
    policy = make_controller(controller)
    policy.reset(obs, info)
    start = time.perf_counter()
    for _ in range(steps):
        obs, _, _, _, info = env.step(policy.act(obs, info))
    return 1e3 * (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    _common.one_core()
    bank = SMMModel().bank()
    rows = []
    for shape in ((50, 50), (100, 100), (240, 320)):
        for texture in ("camera", "astronaut"):
            image = desired_image(texture, shape)
            tic = time.perf_counter()
            fast = LowRankMixture(bank, shape)
            setup_s = time.perf_counter() - tic
            # two images in turn: the evaluator keeps the last image's DFTs for its gradient
            other = image.copy()
            other[0, 0] ^= 1
            images = itertools.cycle((image, other))
            fast_ms = _common.median_ms(lambda f=fast, c=images: f.evaluate(next(c)), args.repeats)
            row = {
                "shape": list(shape),
                "texture": texture,
                "rank": fast.rank,
                "float32_terms": getattr(fast, "single_terms", 0),  # 0 before they existed
                "setup_s": round(setup_s, 3),
                "fast_ms": round(fast_ms, 3),
            }
            if shape[0] <= 100:
                tic = time.perf_counter()
                (direct,) = direct_mixture(image, bank)
                direct_ms = 1e3 * (time.perf_counter() - tic)
                values = fast.evaluate(image)
                row.update(
                    direct_ms=round(direct_ms, 1),
                    speedup=round(direct_ms / fast_ms, 1),
                    max_rel_diff=float(np.max(np.abs(values - direct) / direct)),
                    error_bound=float(fast.error_bound(image).max()),
                )
            rows.append(row)

    print(
        f"{'size':>8} {'texture':>10} {'rank':>5} {'f32':>4} {'direct ms':>10} {'fast ms':>9} "
        f"{'speed-up':>9} {'max rel diff':>13} {'bound':>9}"
    )
    for r in rows:
        h, w = r["shape"]
        direct = f"{r['direct_ms']:.0f}" if "direct_ms" in r else "-"
        speedup = f"{r['speedup']:.0f}x" if "speedup" in r else "-"
        diff = f"{r['max_rel_diff']:.1e}" if "max_rel_diff" in r else "-"
        bound = f"{r['error_bound']:.1e}" if "error_bound" in r else "-"
        print(
            f"{f'{w}x{h}':>8} {r['texture']:>10} {r['rank']:>5} {r['float32_terms']:>4} "
            f"{direct:>10} {r['fast_ms']:>9.2f} {speedup:>9} {diff:>13} {bound:>9}"
        )

    # the fine stage's bandwidths (FinerOnNoise halves 2 px down to FINE_FLOOR)
    fine = []
    for bandwidth in (1.0, FINE_FLOOR):
        fine_bank = SMMModel(bandwidth=bandwidth).bank()
        for texture in ("camera", "astronaut", "coffee"):
            image = desired_image(texture, (100, 100))
            fast = LowRankMixture(fine_bank, (100, 100))
            (direct,) = direct_mixture(image, fine_bank)
            relative = np.abs(fast.evaluate(image) - direct) / direct
            fine.append(
                {
                    "bandwidth": bandwidth,
                    "texture": texture,
                    "rank": fast.rank,
                    "max_rel_diff": float(relative.max()),
                    "pixels_over_1e-6": int((relative > 1e-6).sum()),
                    "error_bound": float(fast.error_bound(image).max()),
                }
            )
    print("\nthe fine stage's bandwidths, 100x100, default tolerance:")
    print(
        f"{'h px':>5} {'texture':>10} {'rank':>5} {'max rel diff':>13} {'> 1e-6':>7} {'bound':>9}"
    )
    for r in fine:
        print(
            f"{r['bandwidth']:>5g} {r['texture']:>10} {r['rank']:>5} {r['max_rel_diff']:>13.1e} "
            f"{r['pixels_over_1e-6']:>7} {r['error_bound']:>9.1e}"
        )

    iterations: dict[str, dict[str, float]] = {}
    for scene in SCENES:
        for name in ("smm", "smm@fast", "pgm", "photometric"):
            # the same 60 steps first: they build every evaluator the run meets (the fine
            # stage factorizes a bank per halving, mid-episode), cached per process
            servo_iteration_ms(name, scene, 60)
            iterations.setdefault(scene, {})[name] = round(servo_iteration_ms(name, scene, 60), 2)
    print("\nfull servo iteration (render + features + law), one core, ms:")
    print(f"{'controller':>12} {'100x100':>9} {'/ pgm':>7} {'320x240':>9} {'/ ViSP':>7}")
    small, large = iterations["100x100"], iterations["320x240"]
    for name in small:
        print(
            f"{name:>12} {small[name]:>9.2f} {small[name] / small['pgm']:>6.1f}x "
            f"{large[name]:>9.2f} {large[name] / VISP_MS:>6.1f}x"
        )
    print(f"(ViSP's photometric iteration at 320x240: {VISP_MS} ms, one core, C++ -O3)")
    print(
        json.dumps(
            {
                "benchmark": "smm_speed",
                "versions": _common.versions(),
                "features": rows,
                "fine_stage": fine,
                "iteration_ms": iterations,
                "smm_over_pgm_100x100": round(small["smm"] / small["pgm"], 2),
                "visp_photometric_ms": VISP_MS,
            }
        )
    )


if __name__ == "__main__":
    main()
