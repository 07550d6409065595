"""Perturbations of the current view: an occluding patch, lighting changes, sensor noise.

They act on current views only, never on the desired image, and draw only from the generator
handed to ``reset`` (the env's perturbation stream, seeded apart from ``np_random``), so a clean
and a perturbed variant of the same seed start from the same poses.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

import cv2
import numpy as np

from smm_gym.geometry import make_pose
from smm_gym.pixel_models import DEFAULT_PIXEL_MODEL
from smm_gym.rendering import PlaneRenderer, TexturedPlane
from smm_gym.textures import load_texture

if TYPE_CHECKING:
    from smm_gym.envs.servo_env import ServoEnv


class Perturbation(Protocol):
    """Changes the current image; ``reset`` draws the episode's parameters from ``rng``."""

    def reset(self, rng: np.random.Generator, env: ServoEnv) -> None: ...

    def apply(self, image: np.ndarray, wTc: np.ndarray, step: int) -> np.ndarray: ...


class PlanarOccluder:
    """A textured square patch fixed in the scene, ``standoff`` metres in front of the plane.

    At reset it is placed, at a random spot and in-plane angle, inside the desired view, its area
    ``coverage`` of that view's footprint on the plane; it is absent from the desired image. It is
    rendered with the env's pixel model (``env.renderer.pixel_model``, ``"area"`` by default).
    """

    def __init__(self, coverage: float = 0.25, texture: str = "brick", standoff: float = 0.02):
        if not 0.0 < coverage < 1.0:
            raise ValueError(f"occluder coverage must be in (0, 1), got {coverage!r}")
        if standoff < 0:
            raise ValueError(f"occluder standoff must be >= 0 (m), got {standoff!r}")
        self.coverage, self.texture, self.standoff = float(coverage), texture, float(standoff)
        self._renderers: tuple[PlaneRenderer, PlaneRenderer] | None = None

    def reset(self, rng: np.random.Generator, env: ServoEnv) -> None:
        cam, wTd = env.camera, env.desired_pose
        depth = env.desired_depth(wTd)
        footprint = (cam.width * depth / cam.fx, cam.height * depth / cam.fy)
        side = math.sqrt(self.coverage * footprint[0] * footprint[1])
        free = [max(f - side, 0.0) / 2 for f in footprint]
        offset = (rng.uniform(-free[0], free[0]), rng.uniform(-free[1], free[1]))
        # the point of the target plane (z = 0) under the desired view's centre, shifted
        centre = wTd[:3, 3] + depth * wTd[:3, 2] + offset[0] * wTd[:3, 0] + offset[1] * wTd[:3, 1]
        centre[2] = -self.standoff
        pose = make_pose(centre, (0.0, 0.0, rng.uniform(-math.pi, math.pi)))
        texture = load_texture(self.texture, env.channels)
        alpha = np.full(texture.shape[:2], 255, np.uint8)
        model = getattr(getattr(env, "renderer", None), "pixel_model", DEFAULT_PIXEL_MODEL)
        self._renderers = (
            PlaneRenderer(TexturedPlane(texture, (side, side), pose), cam, pixel_model=model),
            PlaneRenderer(TexturedPlane(alpha, (side, side), pose), cam, 0.0, model),
        )

    def apply(self, image: np.ndarray, wTc: np.ndarray, step: int) -> np.ndarray:
        patch, mask = self._renderers
        alpha = mask.render(wTc, np.float32) / np.float32(255.0)
        if not alpha.any():
            return image
        blended = cv2.blendLinear(
            patch.render(wTc).reshape(image.shape), image, alpha, np.float32(1.0) - alpha
        )
        return blended.reshape(image.shape)


class LightingChange:
    """Global gain and bias drifting as slow sinusoids, plus moving Gaussian light spots.

    ``I' = clip(g(t) I + b(t) + sum_k a_k exp(-|u - c_k(t)|^2 / (2 s_k^2)))`` with
    ``g`` in ``1 +- gain_amplitude``, ``b`` in ``+- bias_amplitude`` grey levels and ``spots``
    spots of peak ``a_k <= spot_amplitude`` grey levels drifting across the image.
    """

    def __init__(
        self,
        gain_amplitude: float = 0.2,
        bias_amplitude: float = 20.0,
        spots: int = 2,
        spot_amplitude: float = 60.0,
    ) -> None:
        if not 0.0 <= gain_amplitude < 1.0:
            raise ValueError(f"gain_amplitude must be in [0, 1), got {gain_amplitude!r}")
        if bias_amplitude < 0 or spot_amplitude < 0 or spots < 0:
            raise ValueError("bias_amplitude, spots and spot_amplitude must be >= 0")
        self.gain_amplitude, self.bias_amplitude = float(gain_amplitude), float(bias_amplitude)
        self.spots, self.spot_amplitude = int(spots), float(spot_amplitude)

    def reset(self, rng: np.random.Generator, env: ServoEnv) -> None:
        h, w = env.camera.height, env.camera.width
        self._shape = (h, w)
        self._periods = rng.uniform(80.0, 200.0, 2)  # steps
        self._phases = rng.uniform(0.0, 2 * math.pi, 2)
        self._spot_start = rng.uniform((0, 0), (w, h), (self.spots, 2))
        self._spot_velocity = rng.uniform(-0.3, 0.3, (self.spots, 2)) * (w, h) / 100.0  # px/step
        self._spot_sigma = rng.uniform(0.1, 0.25, self.spots) * min(h, w)
        self._spot_peak = rng.uniform(0.3, 1.0, self.spots) * self.spot_amplitude
        self._u = np.arange(w, dtype=np.float32)
        self._v = np.arange(h, dtype=np.float32)

    def apply(self, image: np.ndarray, wTc: np.ndarray, step: int) -> np.ndarray:
        phase = 2 * math.pi * step / self._periods + self._phases
        gain = 1.0 + self.gain_amplitude * math.sin(phase[0])
        bias = self.bias_amplitude * math.sin(phase[1])
        light = np.full(self._shape, bias, np.float32)
        w, h = self._shape[1], self._shape[0]
        for c0, vel, s, a in zip(
            self._spot_start, self._spot_velocity, self._spot_sigma, self._spot_peak, strict=True
        ):
            cu = _bounce(c0[0] + vel[0] * step, w)
            cv = _bounce(c0[1] + vel[1] * step, h)
            gu = np.exp(-((self._u - cu) ** 2) / (2 * s * s))
            gv = np.exp(-((self._v - cv) ** 2) / (2 * s * s))
            light += np.float32(a) * np.outer(gv, gu)
        if image.ndim == 3:
            light = light[..., None]
        out = image.astype(np.float32) * np.float32(gain) + light
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)


class SensorNoise:
    """Additive white Gaussian noise of ``std`` grey levels, drawn anew every frame."""

    def __init__(self, std: float = 4.0) -> None:
        if not std > 0:
            raise ValueError(f"noise std must be positive (grey levels), got {std!r}")
        self.std = float(std)

    def reset(self, rng: np.random.Generator, env: ServoEnv) -> None:
        self._rng = rng

    def apply(self, image: np.ndarray, wTc: np.ndarray, step: int) -> np.ndarray:
        noise = self._rng.standard_normal(image.shape, dtype=np.float32) * np.float32(self.std)
        return np.clip(np.rint(image + noise), 0, 255).astype(np.uint8)


def _bounce(x: float, size: float) -> float:
    """Position reflected back into [0, size] (a spot bouncing off the image border)."""
    period = 2.0 * size
    x = x % period
    return period - x if x > size else x
