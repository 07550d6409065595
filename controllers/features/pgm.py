"""Photometric Gaussian mixture (PGM) visual servoing (Crombez, Mouaddib, Caron, Chaumette).

Every pixel ``u`` is a Gaussian of weight ``I(u)`` and extension ``lambda_g`` (px); the feature
is the mixture on the pixel grid, ``G(u_g) = sum_u I(u) exp(-|u - u_g|^2 / (2 lambda_g^2))``
(REFERENCES.md s. 3): an unnormalized Gaussian filter of the image with zero padding, computed
separably (``cv2.sepFilter2D``, kernel truncated at ``truncate * lambda_g``). Its gradient is
analytic, ``dG/du_g = sum_u I(u) E (u - u_g) / lambda_g^2`` (a derivative-of-Gaussian filter),
and ``L_G = -grad G^T L_x``. ``lambda_g`` follows the authors' coarse-to-fine schedule: start
large, halve when the cost stalls, end small.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.direct_servo import DirectServo, Interaction
from smm_gym.controllers.features.base import dense_interaction, interior_mask, to_grey
from smm_gym.controllers.laws.control_laws import make_law
from smm_gym.controllers.laws.schedules import CoarseToFine


class PGMFeature:
    """``G`` over the pixels inside ``border`` for extension ``lambda_g`` (px)."""

    def __init__(
        self,
        lambda_g: float = 1.0,
        border: int | None = None,
        truncate: float = 4.0,
        border_lambdas: float = 3.0,
    ) -> None:
        if not truncate >= 3.0:
            raise ValueError(f"truncate must be >= 3 (kernel radius in lambda_g), got {truncate!r}")
        if not border_lambdas >= 0:
            raise ValueError(f"border_lambdas must be >= 0, got {border_lambdas!r}")
        self.border, self.truncate, self.border_lambdas = border, float(truncate), border_lambdas
        self.lambda_g = self._check(lambda_g)

    @staticmethod
    def _check(lambda_g: float) -> float:
        if not (math.isfinite(lambda_g) and lambda_g > 0):
            raise ValueError(f"lambda_g must be a positive extension (px), got {lambda_g!r}")
        return float(lambda_g)

    def setup(self, camera: Camera) -> None:
        self.camera = camera
        self.set_scale(self.lambda_g)

    def set_scale(self, lambda_g: float) -> None:
        """Change ``lambda_g``; the feature keeps the pixels at least ``border_lambdas *
        lambda_g`` from the edge, where the zero padding outside the image does not pull ``G``
        down (that fall-off does not move with the scene and would corrupt ``L_G``)."""
        self.lambda_g = self._check(lambda_g)
        base = interior_mask(self.camera, self.border)
        margin = math.ceil(self.border_lambdas * self.lambda_g)
        inner = interior_mask(self.camera, min(margin, (min(self.camera.shape) - 1) // 2))
        self.mask = base & inner

    def _kernels(self) -> tuple[np.ndarray, np.ndarray]:
        radius = max(1, math.ceil(self.truncate * self.lambda_g))
        j = np.arange(-radius, radius + 1, dtype=np.float64)
        gauss = np.exp(-(j * j) / (2.0 * self.lambda_g**2))
        return gauss.astype(np.float32), (gauss * j / self.lambda_g**2).astype(np.float32)

    def _filter(self, grey: np.ndarray, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
        return cv2.sepFilter2D(grey, cv2.CV_32F, kx, ky, borderType=cv2.BORDER_CONSTANT)

    def compute(self, image: np.ndarray) -> np.ndarray:
        gauss, _ = self._kernels()
        return self._filter(to_grey(image), gauss, gauss)[self.mask].astype(np.float64)

    def interaction(self, image: np.ndarray, depth: float) -> np.ndarray:
        gauss, slope = self._kernels()
        grey = to_grey(image)
        du = self._filter(grey, slope, gauss)  # d/du_g: the derivative kernel along x
        dv = self._filter(grey, gauss, slope)
        return dense_interaction(du, dv, self.camera, depth, self.mask)


def pgm(
    gain: float = 30.0,
    lambda_start: float = 4.0,
    lambda_final: float = 1.0,
    min_iterations: int = 60,
    stall: float = 0.01,
    patience: int = 10,
    interaction: str = "desired",
    current_depth: str = "desired",
    depth_prior: bool = False,
    law: str = "lm",
    mu: float = 0.01,
    border: int | None = None,
    border_lambdas: float = 3.0,
    depth: str = "constant",
    name: str = "pgm",
) -> DirectServo:
    """PGM with the coarse-to-fine ``lambda_g`` schedule (start ``lambda_start`` px, halve
    after at least ``min_iterations`` iterations once the best cost has not dropped by
    ``stall`` in ``patience`` iterations, down to ``lambda_final``; ``CoarseToFine``).

    The default law is the one every direct controller of the suite shares, Levenberg-Marquardt
    with L at the desired image and ViSP's schedule (gain 30/s, mu 0.01 then 1e-4), so that the
    leaderboard compares features, not laws. The authors' law is
    ``pgm(law="gn", interaction="current", gain=4.0)`` (Gauss-Newton, gain 0.16 per 0.04 s
    iteration, L at the current image). ``interaction``, ``current_depth``, ``depth_prior`` and
    ``depth`` (``"constant"`` Z* or ``"map"``) as ``DirectServo``'s.
    """
    control = make_law(law, gain, mu)
    schedule = CoarseToFine("lambda_g", lambda_start, lambda_final, min_iterations, stall, patience)
    return DirectServo(
        name=name,
        feature=PGMFeature(lambda_final, border, border_lambdas=border_lambdas),
        law=control,
        interaction=Interaction(interaction, current_depth, depth, depth_prior),
        schedule=schedule,
    )
