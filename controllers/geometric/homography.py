"""Homography servo: the desired image registered in the current one, then IBVS on the warp.

A large-motion strategy that needs only the images, the intrinsics and the desired depth (no
privileged state), in the manner of Benhimane and Malis's homography-based tracking and servoing
(IJRR 2007), with OpenCV's ECC registration (Evangelidis and Psarakis, PAMI 2008) in place of
ESM:

1. at reset, a coarse registration: the desired image scaled by ``s`` on a geometric ladder
   ``min_scale .. 1`` is matched in the current image by normalised cross-correlation
   (``cv2.matchTemplate``); the best similarity of each scale and the identity are refined by
   ECC (affine at half resolution, then a homography at full resolution) and the one of
   highest correlation gives ``W`` (a current view closer than the desired
   one starts from ``s = 1`` and ECC takes the scale up);
2. every step ``W`` is refined by ECC with a homography model from the last estimate
   (``cv2.findTransformECC``): ``I(W(p)) ~ I*(p)`` for the desired pixels ``p``;
3. the points of a ``grid x grid`` lattice of the desired image (15 % to 85 % of its sides),
   ``s* = p``, are tracked as ``s = W(p)``; the law is IBVS, ``v = -gain L^+ (s - s*)`` on
   normalised coordinates with ``L`` the mean of the point interaction matrices at ``s*``
   (depth ``Z*``) and at ``s`` (depth ``Z* / scale``, ``scale = sqrt|det W_2x2|``).

At the goal ``W`` is the identity, whatever the scene's relief, so the servo converges to the
desired pose; away from it the plane-induced warp is an approximation that the tracking follows.
When ECC cannot register the images (no overlap left), the servo commands zero twist and says so
in its diagnostics.
"""

from __future__ import annotations

import math
import time
from typing import Any

import cv2
import numpy as np

from smm_gym.camera import point_interaction_matrix
from smm_gym.controllers.direct_servo import read_reset_info
from smm_gym.controllers.features.base import to_grey
from smm_gym.controllers.laws.control_laws import saturate


class HomographyServo:
    """IBVS on the lattice of the desired image tracked by a homography (module docstring)."""

    privileged = False

    def __init__(
        self,
        gain: float = 1.0,
        grid: int = 3,
        min_scale: float = 0.25,
        scale_levels: int = 13,
        ecc_iterations: int = 50,
        ecc_epsilon: float = 1e-5,
        ecc_blur: int = 5,
    ) -> None:
        if not (isinstance(gain, int | float) and math.isfinite(gain) and gain > 0):
            raise ValueError(f"gain must be a positive number (1/s), got {gain!r}")
        for name, value, low in (
            ("grid", grid, 2),
            ("scale_levels", scale_levels, 1),
            ("ecc_iterations", ecc_iterations, 1),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if not (isinstance(min_scale, int | float) and 0 < min_scale <= 1):
            raise ValueError(f"min_scale must be in (0, 1] (image scale), got {min_scale!r}")
        if not (isinstance(ecc_epsilon, int | float) and ecc_epsilon > 0):
            raise ValueError(f"ecc_epsilon must be positive, got {ecc_epsilon!r}")
        if isinstance(ecc_blur, bool) or not isinstance(ecc_blur, int) or ecc_blur < 0:
            raise ValueError(f"ecc_blur must be a non-negative integer (px), got {ecc_blur!r}")
        if ecc_blur and ecc_blur % 2 == 0:
            raise ValueError(f"ecc_blur must be odd (a Gaussian kernel size, px), got {ecc_blur}")
        self.name = "homography"
        self.gain, self.grid = float(gain), grid
        self.min_scale, self.scale_levels = float(min_scale), scale_levels
        self.ecc_iterations, self.ecc_epsilon, self.ecc_blur = (
            ecc_iterations,
            float(ecc_epsilon),
            ecc_blur,
        )
        self.diagnostics: dict[str, Any] = {}
        self._desired: np.ndarray | None = None

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.camera, self.depth, self.columns, self.limits = read_reset_info(self.name, info)
        self._desired = to_grey(observation["desired_image"])
        current = to_grey(observation["image"])
        self._warp, score = self._coarse_registration(current)
        h, w = self._desired.shape
        fractions = np.linspace(0.15, 0.85, self.grid)
        u, v = np.meshgrid(fractions * (w - 1), fractions * (h - 1))
        self._points = np.column_stack([u.ravel(), v.ravel()])
        self._s_desired = self._normalised(self._points)
        self._L_desired = self._stack(self._s_desired, self.depth)
        self.diagnostics = {"coarse_match": score}

    def _coarse_registration(self, current: np.ndarray) -> tuple[np.ndarray, float]:
        """Homography (3x3, desired pixels to current pixels) of the best registration: the
        identity and the best similarity of each scale, each refined by ECC, ranked by ECC's
        correlation (a small template's best match alone is often spurious on fine texture)."""
        candidates = [np.eye(3, dtype=np.float32)]
        for s in np.geomspace(self.min_scale, 1.0, self.scale_levels):
            small = cv2.resize(self._desired, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
            scores = cv2.matchTemplate(current, small, cv2.TM_CCOEFF_NORMED)
            _, _, _, (x0, y0) = cv2.minMaxLoc(scores)
            # desired pixel i lands on current pixel x0 + s (i + 0.5) - 0.5
            sx = small.shape[1] / self._desired.shape[1]
            sy = small.shape[0] / self._desired.shape[0]
            candidates.append(
                np.array(
                    [[sx, 0, x0 + 0.5 * sx - 0.5], [0, sy, y0 + 0.5 * sy - 0.5], [0, 0, 1]],
                    dtype=np.float32,
                )
            )
        # each candidate: an affine ECC at half resolution, then the homography at full
        half = np.diag([0.5, 0.5, 1.0]).astype(np.float32)
        desired_half, current_half = cv2.pyrDown(self._desired), cv2.pyrDown(current)
        best_score, best_warp = -math.inf, candidates[0]
        for warp in candidates:
            affine = self._register(
                desired_half, current_half, (half @ warp @ np.linalg.inv(half))[:2], 3
            )
            if affine is None:
                continue
            start = np.linalg.inv(half) @ np.vstack([affine[1], [0.0, 0.0, 1.0]]) @ half
            refined = self._register(self._desired, current, start.astype(np.float32))
            if refined is not None and refined[0] > best_score:
                best_score, best_warp = refined
        return best_warp, float(best_score)

    def _register(
        self, desired: np.ndarray, current: np.ndarray, warp: np.ndarray, blur: int | None = None
    ) -> tuple[float, np.ndarray] | None:
        """ECC's (correlation, warp) from ``warp`` (2x3: affine, 3x3: homography), or None if
        it does not converge."""
        criteria = (
            cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT,
            self.ecc_iterations,
            self.ecc_epsilon,
        )
        motion = cv2.MOTION_AFFINE if warp.shape == (2, 3) else cv2.MOTION_HOMOGRAPHY
        try:
            return cv2.findTransformECC(
                desired,
                current,
                warp.astype(np.float32),
                motion,
                criteria,
                None,
                self.ecc_blur if blur is None else blur,
            )
        except cv2.error:  # no convergence: the images do not overlap enough
            return None

    def _normalised(self, pixels: np.ndarray) -> np.ndarray:
        c = self.camera
        return np.column_stack([(pixels[:, 0] - c.cx) / c.fx, (pixels[:, 1] - c.cy) / c.fy])

    def _stack(self, s: np.ndarray, depth: float) -> np.ndarray:
        return point_interaction_matrix(s[:, 0], s[:, 1], depth).reshape(-1, 6)[:, self.columns]

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any] | None = None):
        if self._desired is None:
            raise RuntimeError(f"{self.name}: call reset() before act()")
        start = time.perf_counter()
        current = to_grey(observation["image"])
        registered = self._register(self._desired, current, self._warp)
        if registered is None:
            self.diagnostics = {"registered": False, "compute_ms": _ms(start)}
            return np.zeros(len(self.columns))
        correlation, warp = registered
        self._warp = warp
        mapped = cv2.perspectiveTransform(self._points[None].astype(np.float32), warp)[0]
        s = self._normalised(mapped.astype(np.float64))
        scale = math.sqrt(abs(float(np.linalg.det(warp[:2, :2]))))
        L = 0.5 * (self._stack(s, self.depth / max(scale, 1e-3)) + self._L_desired)
        error = (s - self._s_desired).ravel()
        velocity = -self.gain * np.linalg.lstsq(L, error, rcond=None)[0]
        self.diagnostics = {
            "registered": True,
            "feature_error_norm": float(np.linalg.norm(error)),
            "correlation": float(correlation),
            "pixel_error_max": float(np.abs(mapped - self._points).max()),
            "scale": scale,
            "compute_ms": _ms(start),
        }
        return saturate(velocity, self.limits)


def _ms(start: float) -> float:
    return 1e3 * (time.perf_counter() - start)
