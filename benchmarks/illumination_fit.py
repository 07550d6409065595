"""The illumination field's weighted fit: the split design (dense interaction columns, sparse
tent columns) against the dense least squares it replaces, side by side on one core.

Usage: python benchmarks/illumination_fit.py [--repeats N]

Each fit solves ``(X^T W X + prior) s = X^T W r`` and forms the residual ``r - X s`` for the
desired view of FreeCamera6DoF-v0 (textures camera and brick) at 100x100 and 240x320, with the
photometric interaction (6 columns), a global gain and 7x7 bias nodes (56 columns), then the
refined field's 19x19 (368 columns), and random robust weights; a ``-robust`` servo runs four such
fits per step once the field is engaged (eight on the step it refines).
The dense reference is checked to give the same solution.
"""

from __future__ import annotations

import argparse
import itertools
import json
from functools import partial

import _common
import gymnasium as gym
import numpy as np

from smm_gym.controllers.features.base import (
    dense_interaction,
    image_gradient,
    interior_mask,
    to_grey,
)
from smm_gym.controllers.robustness.illumination import IlluminationField


def desired_view(texture: str, shape: tuple[int, int]):
    """Mask, desired grey levels (n,) and photometric interaction (n, 6) of a desired view."""
    env = gym.make("smm_gym/FreeCamera6DoF-v0", texture=texture, image_size=shape).unwrapped
    obs, info = env.reset(seed=0)
    mask = interior_mask(info["camera"], None)
    grey = to_grey(obs["desired_image"])
    du, dv = image_gradient(grey)
    L = dense_interaction(du, dv, info["camera"], info["desired_depth"], mask)
    return mask, grey[mask].astype(np.float64), L


def dense_fit(field: IlluminationField, X: np.ndarray, difference, weights):
    """The same fit on the dense design ``X`` (n, 56) (the implementation before the split)."""
    normal = X.T @ (X * weights[:, None]) + field._prior
    solution = np.linalg.solve(normal, X.T @ (weights * difference))
    return solution, difference - X @ solution


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    _common.one_core()
    rng = np.random.default_rng(0)
    rows = []
    print(
        f"{'texture':<8} {'image':>8} {'pixels':>7} {'nodes':>5} {'dense ms':>9} {'split ms':>9}"
        f" {'speed-up':>9}"
    )
    for texture, shape, nodes in itertools.product(
        ("camera", "brick"), ((100, 100), (240, 320)), (7, 19)
    ):
        mask, desired, L = desired_view(texture, shape)
        field = IlluminationField(bias_nodes=nodes, fine_bias_nodes=0)
        field.setup(mask, desired, L)
        difference = rng.normal(0.0, 10.0, desired.size)
        weights = rng.uniform(0.0, 1.0, desired.size)
        split_residual = field.fit(difference, weights)
        X = np.hstack([field._design.dense, field._design.sparse.toarray()])
        _, dense_residual = dense_fit(field, X, difference, weights)
        error = float(np.abs(split_residual - dense_residual).max())
        assert error < 1e-8, f"split and dense fits differ by {error}"
        dense = _common.median_ms(partial(dense_fit, field, X, difference, weights), args.repeats)
        split = _common.median_ms(partial(field.fit, difference, weights), args.repeats)
        rows.append(
            {
                "texture": texture,
                "image": f"{shape[0]}x{shape[1]}",
                "pixels": int(desired.size),
                "bias_nodes": nodes,
                "dense_ms": round(dense, 3),
                "split_ms": round(split, 3),
                "speedup": round(dense / split, 2),
                "max_residual_difference": error,
            }
        )
        r = rows[-1]
        print(
            f"{texture:<8} {r['image']:>8} {r['pixels']:>7} {nodes:>5} {dense:9.2f} {split:9.2f}"
            f" {dense / split:8.2f}x"
        )
    print(json.dumps({"benchmark": "illumination_fit", "rows": rows, **_common.versions()}))


if __name__ == "__main__":
    main()
