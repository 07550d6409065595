"""Dead-leaves textures: a seeded family of scenes with natural images' statistics.

The dead-leaves model (Matheron 1968; Lee, Mumford and Huang, IJCV 2001) stacks opaque discs
of random position and grey level (or colour) until they cover the plane. With radii drawn from
``p(r) ~ r^-3`` on ``[r_min, r_max]`` the image is scale invariant between those radii, with the
power spectrum ``~ 1 / f^2`` and the sharp occlusion edges of photographs; ISO 19567-2 uses it
as its texture target. ``dead_leaves(seed)`` draws an exact sample of the covered plane (discs
drawn from the top down, each showing where no disc above covers it, until every pixel is
covered: Kendall and Thoennes' perfect simulation), so one seed is one scene, and fresh seeds
never run out.
"""

from __future__ import annotations

import re
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

#: ``dead-leaves-SEED`` (grey) and ``dead-leaves-colour-SEED`` (RGB) name a scene of the family.
NAME_PATTERN = re.compile(r"dead-leaves(-colour)?-(\d+)")
#: Disc radii (texels) of the family's scenes: from about a pixel of a 100x100 view of the
#: 512-texel texture to a quarter of it.
RADII = (2.0, 128.0)
SIZE = 512  # texels
_BATCH = 4096  # discs drawn per coverage check


def radii(rng: np.random.Generator, count: int, r_min: float, r_max: float) -> NDArray:
    """``count`` radii from ``p(r) ~ r^-3`` on ``[r_min, r_max]`` (inverse CDF)."""
    u = rng.random(count)
    return (r_min**-2 - u * (r_min**-2 - r_max**-2)) ** -0.5


@lru_cache(maxsize=32)
def dead_leaves(
    seed: int,
    colour: bool = False,
    size: int = SIZE,
    r_min: float = RADII[0],
    r_max: float = RADII[1],
) -> NDArray[np.uint8]:
    """The dead-leaves scene of ``seed``: uint8 (size, size) grey, or (size, size, 3) RGB, grey
    levels (channels) uniform on 0..255 per disc. Read only (cached)."""
    if not (isinstance(seed, int | np.integer) and seed >= 0):
        raise ValueError(f"dead-leaves seed must be an integer >= 0, got {seed!r}")
    if not 0 < r_min < r_max:
        raise ValueError(f"dead-leaves radii must satisfy 0 < r_min < r_max, got {r_min}, {r_max}")
    rng = np.random.default_rng([int(seed), 19567])
    channels = 3 if colour else 1
    covered = np.zeros((size, size), np.uint8)
    discs: list[tuple[NDArray, NDArray, NDArray]] = []
    while cv2.countNonZero(covered) < size * size:
        # discs whose centres fall within r of the image can cover it: centres on a margin
        centres = rng.uniform(-r_max, size + r_max, (_BATCH, 2))
        r = radii(rng, _BATCH, r_min, r_max)
        levels = rng.integers(0, 256, (_BATCH, channels))
        near = np.all((centres > -r[:, None]) & (centres < size + r[:, None]), axis=1)
        batch = (centres[near], r[near], levels[near])
        for (x, y), radius in zip(batch[0], batch[1], strict=True):
            cv2.circle(covered, (round(x), round(y)), round(radius), 255, -1)
        discs.append(batch)
    image = np.zeros((size, size, channels), np.uint8)
    for centres, r, levels in reversed(discs):  # the bottom disc first, the top one last
        for (x, y), radius, level in zip(centres[::-1], r[::-1], levels[::-1], strict=True):
            cv2.circle(image, (round(x), round(y)), round(radius), level.tolist(), -1)
    out = image if colour else image[:, :, 0]
    out.flags.writeable = False
    return out


def from_name(name: str) -> NDArray[np.uint8] | None:
    """The scene a ``NAME_PATTERN`` name gives (a writable copy), or None for any other name."""
    match = NAME_PATTERN.fullmatch(name)
    if match is None:
        return None
    return dead_leaves(int(match.group(2)), colour=match.group(1) is not None).copy()
