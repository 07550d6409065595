"""Textures for planar scenes: scikit-image's bundled photographs, procedural patterns, user images.

``load_texture(spec, channels)`` accepts a texture name from ``TEXTURE_NAMES``, a dead-leaves
scene ``dead-leaves-SEED`` or ``dead-leaves-colour-SEED`` (``smm_gym.dead_leaves``), a path to an
image file, or an image array, and returns a ``uint8`` array of shape (H, W) for ``channels=1``
or (H, W, 3) RGB for ``channels=3``. Nothing is downloaded: the photographs ship inside the
scikit-image wheel and the procedural patterns come from fixed seeds.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import skimage.data
from numpy.typing import NDArray

from smm_gym import dead_leaves

Texture = NDArray[np.uint8]

#: Photographs bundled with scikit-image, by the suite's name for them (the benchmark's tune
#: and test splits: ``smm_gym.evaluation.splits``).
SKIMAGE_TEXTURES: dict[str, str] = {
    "camera": "camera",
    "astronaut": "astronaut",
    "coffee": "coffee",
    "brick": "brick",
    "grass": "grass",
    "gravel": "gravel",
    "moon": "moon",
    "chelsea": "chelsea",
    "rocket": "rocket",
    "coins": "coins",
    "immunohistochemistry": "immunohistochemistry",
    "motorcycle": "stereo_motorcycle",  # the left view of the stereo pair
    "text": "text",
}


def _checkerboard(size: int = 512, squares: int = 8) -> NDArray[np.uint8]:
    cell = size // squares
    idx = np.arange(size) // cell
    return np.where((idx[:, None] + idx[None, :]) % 2 == 0, 230, 25).astype(np.uint8)


def _smooth_noise(size: int = 512, sigma_px: float = 6.0, seed: int = 7) -> NDArray[np.uint8]:
    noise = np.random.default_rng(seed).standard_normal((size, size)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), sigma_px)
    smooth = (smooth - smooth.min()) / (smooth.max() - smooth.min())
    return np.round(20 + 215 * smooth).astype(np.uint8)


def _low_texture(size: int = 512, seed: int = 11) -> NDArray[np.uint8]:
    """Mostly flat grey with a faint gradient and a few soft blobs: a hard case for direct VS."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, size, dtype=np.float32)
    img = 120.0 + 20.0 * u[None, :] + 10.0 * u[:, None]
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    for cx, cy, s, a in zip(
        rng.uniform(0, size, 5),
        rng.uniform(0, size, 5),
        rng.uniform(20, 60, 5),
        rng.uniform(-15, 15, 5),
        strict=True,
    ):
        img += a * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * s * s))
    return np.round(np.clip(img, 0, 255)).astype(np.uint8)


PROCEDURAL_TEXTURES: dict[str, Callable[[], NDArray[np.uint8]]] = {
    "checkerboard": _checkerboard,
    "smooth-noise": _smooth_noise,
    "low-texture": _low_texture,
}

TEXTURE_NAMES: tuple[str, ...] = (*SKIMAGE_TEXTURES, *PROCEDURAL_TEXTURES)


def _to_channels(image: NDArray[np.uint8], channels: int) -> Texture:
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[:, :, :3]
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if channels == 1:
        return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(np.dstack([image] * 3) if image.ndim == 2 else image)


def _from_array(array: np.ndarray) -> NDArray[np.uint8]:
    if array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] not in (1, 3, 4)):
        raise ValueError(
            f"texture array must have shape (H, W), (H, W, 3) or (H, W, 4), got {array.shape}"
        )
    if min(array.shape[:2]) < 2:
        raise ValueError(f"texture must be at least 2x2 pixels, got {array.shape[:2]}")
    if array.dtype == np.uint8:
        return array
    if array.dtype == bool:
        return array.astype(np.uint8) * 255
    if np.issubdtype(array.dtype, np.floating):
        if not np.all(np.isfinite(array)) or array.min() < 0.0 or array.max() > 1.0:
            raise ValueError("a floating-point texture must hold finite values in [0, 1]")
        return np.round(array * 255.0).astype(np.uint8)
    raise ValueError(
        f"texture array dtype must be uint8, bool or float in [0, 1], got {array.dtype}"
    )


def load_texture(spec: str | Path | np.ndarray, channels: int = 1) -> Texture:
    """Load a texture as uint8 (H, W) grey (``channels=1``) or (H, W, 3) RGB (``channels=3``).

    ``spec`` is one of ``TEXTURE_NAMES``, a dead-leaves name (``dead_leaves.NAME_PATTERN``), a
    path to an image file readable by OpenCV, or an array (uint8, bool, or float in [0, 1];
    grey, RGB or RGBA).
    """
    if channels not in (1, 3):
        raise ValueError(f"channels must be 1 (grey) or 3 (RGB), got {channels!r}")
    if isinstance(spec, np.ndarray):
        image = _from_array(spec)
    elif isinstance(spec, str) and spec in SKIMAGE_TEXTURES:
        data = getattr(skimage.data, SKIMAGE_TEXTURES[spec])()
        image = _from_array(np.asarray(data[0] if isinstance(data, tuple) else data))
    elif isinstance(spec, str) and spec in PROCEDURAL_TEXTURES:
        image = PROCEDURAL_TEXTURES[spec]()
    elif isinstance(spec, str) and dead_leaves.NAME_PATTERN.fullmatch(spec):
        image = dead_leaves.from_name(spec)
    elif isinstance(spec, Path) or (isinstance(spec, str) and Path(spec).suffix):
        path = Path(spec)
        if not path.is_file():
            raise FileNotFoundError(f"texture file {str(path)!r} does not exist")
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ValueError(f"texture file {str(path)!r} is not an image OpenCV can read")
        if raw.dtype != np.uint8:
            raw = cv2.convertScaleAbs(raw, alpha=255.0 / max(float(raw.max()), 1.0))
        if raw.ndim == 3:
            raw = cv2.cvtColor(raw, cv2.COLOR_BGRA2RGBA if raw.shape[2] == 4 else cv2.COLOR_BGR2RGB)
        image = _from_array(raw)
    else:
        raise ValueError(
            f"unknown texture {spec!r}: expected one of {', '.join(TEXTURE_NAMES)}, "
            "dead-leaves-SEED, dead-leaves-colour-SEED, an image file path or an image array"
        )
    return _to_channels(image, channels)
