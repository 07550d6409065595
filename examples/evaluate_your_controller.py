"""Evaluate your own controller beside built-in ones, on test-split starts and scenes.

Usage: python examples/evaluate_your_controller.py [--episodes N] [--max-steps N]

A controller is any object with ``name``, ``diagnostics``, ``reset(observation, info)`` and
``act(observation, info) -> twist`` (m/s, rad/s, on the env's ``info["twist_axes"]``). The one
below is photometric visual servoing (Collewet and Marchand) in numpy alone: the error is the
grey-level difference, L its interaction matrix at the desired image and depth, and the law
Gauss-Newton ``v = -gain L^+ (I - I*)``.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from smm_gym.evaluation.leaderboard import headline
from smm_gym.evaluation.runner import evaluate

AXES = ("vx", "vy", "vz", "wx", "wy", "wz")


class MyPhotometricServo:
    """Grey levels as the feature, L at the desired image, Gauss-Newton at ``gain`` (1/s)."""

    name = "my-photometric"

    def __init__(self, gain: float = 20.0) -> None:
        self.gain = gain
        self.diagnostics: dict[str, Any] = {}

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        desired = observation["desired_image"][..., 0].astype(np.float64)
        camera, depth = info["camera"], float(info["desired_depth"])
        gv, gu = np.gradient(desired)  # grey levels per pixel, along rows (v) and columns (u)
        ix, iy = camera.fx * gu, camera.fy * gv  # per unit of normalised image coordinate
        v, u = np.mgrid[: camera.height, : camera.width]
        x, y = (u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy
        columns = {  # -grad I^T L_x, one column per camera twist component (eq. of L_I)
            "vx": ix / depth,
            "vy": iy / depth,
            "vz": -(x * ix + y * iy) / depth,
            "wx": -x * y * ix - (1 + y * y) * iy,
            "wy": (1 + x * x) * ix + x * y * iy,
            "wz": x * iy - y * ix,
        }
        interaction = np.stack([columns[a].ravel() for a in info["twist_axes"]], axis=1)
        self.pseudo_inverse = np.linalg.pinv(interaction)
        self.desired = desired.ravel()

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        error = observation["image"][..., 0].astype(np.float64).ravel() - self.desired
        self.diagnostics = {"feature_error_norm": float(np.linalg.norm(error))}
        return -self.gain * self.pseudo_inverse @ error


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--episodes", type=int, default=48, help="starts per controller (the cell has 48)"
    )
    parser.add_argument("--max-steps", type=int, default=400)
    args = parser.parse_args()
    options = {"episodes": args.episodes, "max_steps": args.max_steps, "trajectories": False}
    # the test split's shells on the planar env: scenes and starts no tuning saw
    cell = ("Planar3DoF-v0", "test-shells-motorcycle")
    records = evaluate(MyPhotometricServo, *cell, **options)
    for name in ("photometric@tuned", "smm@tuned", "pbvs"):
        records += evaluate(name, *cell, **options)
    print(headline(records)[0])


if __name__ == "__main__":
    main()
