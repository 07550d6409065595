"""Photometric visual servoing (Collewet and Marchand): the grey levels are the features.

``s(I) = I(u)`` over the pixels inside a border; ``L_I = -grad I^T L_x`` (REFERENCES.md s. 2)
with ``grad I = (fx dI/du, fy dI/dv)`` from ViSP's 7-tap derivative filter
``(2047, 913, 112) / 8418`` on the differences at distance 1, 2, 3, and a constant depth.
"""

from __future__ import annotations

import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.direct_servo import DirectServo, Interaction
from smm_gym.controllers.features.base import (
    dense_interaction,
    image_gradient,
    to_grey,
)
from smm_gym.controllers.laws.control_laws import make_law


class PhotometricFeature:
    """Grey levels inside a border of ``border`` pixels (default: 10, at most a tenth of the
    smaller image side)."""

    def __init__(self, border: int | None = None) -> None:
        if border is not None and (not isinstance(border, int) or border < 3):
            raise ValueError(
                f"border must be an integer >= 3 px (the filter's reach), got {border!r}"
            )
        self.border = border

    def setup(self, camera: Camera) -> None:
        b = self.border if self.border is not None else min(10, min(camera.shape) // 10)
        b = max(b, 3)
        if 2 * b >= min(camera.shape):
            raise ValueError(
                f"border {b} px leaves no pixel in a {camera.width}x{camera.height} image"
            )
        self.camera = camera
        self.mask = np.zeros(camera.shape, bool)
        self.mask[b:-b, b:-b] = True

    def compute(self, image: np.ndarray) -> np.ndarray:
        return to_grey(image)[self.mask].astype(np.float64)

    def interaction(self, image: np.ndarray, depth: float) -> np.ndarray:
        du, dv = image_gradient(to_grey(image))
        return dense_interaction(du, dv, self.camera, depth, self.mask)


def photometric(
    gain: float = 30.0,
    mu: float = 0.01,
    mu_final: float = 1e-4,
    mu_switch_iteration: int = 90,
    interaction: str = "desired",
    current_depth: str = "desired",
    depth_prior: bool = False,
    border: int | None = None,
    law: str = "lm",
    depth: str = "constant",
    name: str = "photometric",
) -> DirectServo:
    """Photometric VS with ViSP's Levenberg-Marquardt schedule (gain 30/s, mu 0.01 then 1e-4
    after 90 iterations, L at the desired image); ``law`` as ``controllers.laws.make_law``,
    ``interaction``, ``current_depth``, ``depth_prior`` and ``depth`` (``"constant"`` Z* or
    ``"map"``, the desired view's depth map) as ``DirectServo``'s."""
    return DirectServo(
        name=name,
        feature=PhotometricFeature(border),
        law=make_law(law, gain, mu, mu_final, mu_switch_iteration),
        interaction=Interaction(interaction, current_depth, depth, depth_prior),
    )
