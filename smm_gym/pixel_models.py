"""Pixel models: how one camera pixel samples a texture through the plane-to-image homography.

Every model receives ``M``, the 3x3 homography from image pixels ``(u, v, 1)`` (centres at
integer coordinates) to level-0 texture pixels ``(x, y)`` (texel centres at integers), and
returns the float32 image. ``PlaneRenderer`` handles the camera-behind-plane cases.

``"bilinear"``
    Point sampling: the texture is interpolated bilinearly at the point where the pixel centre's
    ray meets the plane; a centre whose ray misses the rectangle ``[0, W-1] x [0, H-1]`` shows
    the background. This is ViSP's ``vpImageSimulator`` with ``BILINEAR_INTERPOLATION``. Under
    minification it aliases (a pixel reads one point of a footprint of many texels).
``"area"`` (default)
    Each pixel averages the texture over its own footprint, as a sensor pixel integrates the
    light that falls on it. The footprint of pixel ``p`` is the texture-aligned rectangle with
    the pixel's extent along each texture axis, ``w_x = |d x / d(u, v)|`` and
    ``w_y = |d y / d(u, v)|`` texels (the rows of the homography's Jacobian; the same second
    moments as the true parallelogram footprint, and the same area when the view is fronto-
    parallel at any roll), each at least one texel. The model: the mean of the texels over a
    ``w_x x w_y`` box centred on each texel (texels as unit squares, boundary texels counted by
    the fraction the box covers; background beyond the rectangle), interpolated bilinearly to
    the pixel's point. At 1:1 scale and under magnification (``w <= 1``) it is exactly
    ``"bilinear"`` inside the plane; under ``k``-fold minification it is a ``k x k`` box.
    Computed exactly: the unnormalised box sum is linear in the width between odd integers, so
    the image is ``sum_{g, h} l_g(w_x) l_h(w_y) B_gh(M p) / (w_x w_y)`` with ``B_gh`` the
    ``g x h`` box sums of the texture (odd ``g, h``; ``cv2.boxFilter``, cached) and ``l`` the
    hat functions of half-width 2 on the odd integers: each pixel reads the four box sums of its
    cell of odd widths, stacked as the 4 channels of one image and read by ``cv2.remap`` (pixels
    grouped by cell in ``smm_gym.area_kernel``). Views with one footprint for every pixel
    (fronto-parallel: an affine homography) read one cached prefiltered texture. Footprints are
    capped at ``MAX_FOOTPRINT`` (15) texels: pixels that minify more (near the plane's horizon)
    average a 15-texel box (0.2-1.1 grey levels from the brute-force integral at a 70 deg view,
    ``benchmarks/area_accuracy.py``, about what the uncapped pixels there show).
``"mipmap"``
    The rendering of smm-gym 0.1 (kept to reproduce its results): trilinear mip-mapping of a
    Gaussian pyramid, level ``log2(sqrt(|det J|)) + 0.5``. It averages each pixel over about
    twice its footprint even at 1:1 scale (the 0.5 bias and the pyramid's Gaussian), so its
    images are softer than a camera's.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Protocol

import cv2
import numpy as np

from smm_gym import area_kernel

#: Accepted values of ``pixel_model``, the default first.
PIXEL_MODELS: tuple[str, ...] = ("area", "bilinear", "mipmap")
DEFAULT_PIXEL_MODEL = "area"

#: Widest footprint (texels, odd): pixels that minify the texture more average a box of this
#: width (views beyond 15:1, near the plane's horizon, alias there).
MAX_FOOTPRINT = 15
#: Cells of odd footprint widths ``[g, g + 2]`` per axis (``g = 1, 3, ..., 13``).
_CELLS = MAX_FOOTPRINT // 2
#: Background texels around a stack of box sums: more than half the widest box.
_STACK_PAD = MAX_FOOTPRINT // 2 + 1
#: Pixels one ``cv2.remap`` call reads: its maps must be narrower than 2^15, and a few
#: 100 x 100 views at a time keep the maps and the output in cache.
_REMAP_COLUMNS = 16384
_REMAP_PIXELS = 40000
#: Memory (bytes) the box-sum images of one renderer may keep.
_BOX_SUM_CACHE_BYTES = 256 * 2**20
#: Homographies whose projective row changes the homogeneous coordinate by less than this
#: fraction over the image are affine: one footprint (and one prefilter) for every pixel.
_AFFINE_TOLERANCE = 1e-9
#: Level-of-detail bias of the ``"mipmap"`` model (smm-gym 0.1).
MIPMAP_LOD_BIAS = 0.5
_MIPMAP_FRONTO_PARALLEL_LOD_SPREAD = 1e-3


def check_pixel_model(name: object) -> str:
    """``name`` if it is a known pixel model, else a ValueError naming the accepted ones."""
    if not isinstance(name, str) or name not in PIXEL_MODELS:
        raise ValueError(
            f"unknown pixel_model {name!r}: expected one of {', '.join(map(repr, PIXEL_MODELS))}"
        )
    return name


class PixelModel(Protocol):
    """Samples a texture for every pixel of an image through a homography."""

    def sample(self, M: np.ndarray) -> np.ndarray:
        """float32 image (H, W) or (H, W, C) of the texture seen through ``M``."""
        ...

    def sample_batch(self, homographies: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """float32 images (N, H, W[, C]), each equal to ``sample`` of its homography."""
        ...

    def batch_array(self, views: int, out: np.ndarray | None = None) -> np.ndarray:
        """``out`` checked for ``views`` images, or a new float32 array for them."""
        ...


def make_pixel_model(
    name: str, texture: np.ndarray, size: tuple[int, int], background: float
) -> PixelModel:
    """The pixel model ``name`` for a uint8 texture, an image ``size = (width, height)``."""
    models = {"area": AreaModel, "bilinear": BilinearModel, "mipmap": MipmapModel}
    return models[check_pixel_model(name)](texture, size, background)


class _Sampler:
    """Shared state: the float32 texture, the image grid and the background."""

    def __init__(self, texture: np.ndarray, size: tuple[int, int], background: float) -> None:
        self.texture = texture.astype(np.float32)
        self.size = size
        self.background = float(background)
        self.channels = 1 if texture.ndim == 2 else texture.shape[2]
        w, h = size
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        self._u, self._v = u, v
        self._corners = np.array([[0, w - 1, 0, w - 1], [0, 0, h - 1, h - 1], [1, 1, 1, 1.0]])

    def sample_batch(self, homographies: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """float32 images (N, H, W[, C]) of a batch of homographies (N, 3, 3), one ``sample``
        each, in ``out`` if given."""
        images = self.batch_array(len(homographies), out)
        for n, M in enumerate(homographies):
            images[n] = self.sample(M)
        return images

    def batch_array(self, views: int, out: np.ndarray | None = None) -> np.ndarray:
        """``out`` checked for ``views`` float32 images of this model, or a new array."""
        w, h = self.size
        shape = (views, h, w) if self.channels == 1 else (views, h, w, self.channels)
        if out is None:
            return np.empty(shape, np.float32)
        if out.shape != shape or out.dtype != np.float32:
            raise ValueError(f"out must be a float32 array of shape {shape}, got {out.shape}")
        return out

    def _warp(
        self,
        image: np.ndarray,
        M: np.ndarray,
        border_value: float | tuple[float, ...],
        border: int = cv2.BORDER_CONSTANT,
        size: tuple[int, int] | None = None,
    ) -> np.ndarray:
        """Bilinear inverse warp to ``size`` (default: the image); ``border_value`` is one
        value or one per channel."""
        if not isinstance(border_value, tuple):
            border_value = (border_value,) * 4
        return cv2.warpPerspective(
            image,
            M,
            self.size if size is None else size,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=border,
            borderValue=border_value + (0.0,) * (4 - len(border_value)),
        )

    def _texture_points(self, M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-pixel homogeneous denominator ``w`` and texture coordinates ``x, y``."""
        m = M.astype(np.float32)
        w = m[2, 0] * self._u + m[2, 1] * self._v + m[2, 2]
        inv = np.float32(1.0) / np.where(w > 0, w, np.float32(1.0))
        x = (m[0, 0] * self._u + m[0, 1] * self._v + m[0, 2]) * inv
        y = (m[1, 0] * self._u + m[1, 1] * self._v + m[1, 2]) * inv
        return w, x, y


class BilinearModel(_Sampler):
    """Point sampling with bilinear interpolation (ViSP's ``vpImageSimulator``)."""

    def sample(self, M: np.ndarray) -> np.ndarray:
        image = self._warp(self.texture, M, 0.0, cv2.BORDER_REPLICATE)
        th, tw = self.texture.shape[:2]
        corners = M @ self._corners
        if (corners[2] > 0).all():
            x, y = corners[0] / corners[2], corners[1] / corners[2]
            if (x >= 0).all() and (x <= tw - 1).all() and (y >= 0).all() and (y <= th - 1).all():
                return image  # the image is convex: all of it lies inside the rectangle
        _, x, y = self._texture_points(M)
        outside = (x < 0) | (x > tw - 1) | (y < 0) | (y > th - 1)
        image[outside] = self.background
        return image


class AreaModel(_Sampler):
    """Box average over each pixel's footprint (see the module docstring for the model)."""

    def __init__(self, texture: np.ndarray, size: tuple[int, int], background: float) -> None:
        super().__init__(texture, size, background)
        self._box_sums: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray]]
        self._box_sums = OrderedDict()
        self._prefiltered: OrderedDict[tuple[float, float], tuple[np.ndarray, np.ndarray]]
        self._prefiltered = OrderedDict()
        self._stacks: OrderedDict[int, tuple[np.ndarray, tuple[float, ...]]]
        self._stacks = OrderedDict()
        self._buffers: tuple[np.ndarray, ...] | None = None
        self._maps: tuple[np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------------ box sums
    def _box_sum(self, gx: int, gy: int) -> tuple[np.ndarray, np.ndarray]:
        """``gx x gy`` box sums (odd widths) of the background-padded texture (cached) and the
        homography shift of its pad."""
        key = (gx, gy)
        if key not in self._box_sums:
            px, py = gx // 2 + 1, gy // 2 + 1
            padded = cv2.copyMakeBorder(
                self.texture, py, py, px, px, cv2.BORDER_CONSTANT, value=(self.background,) * 4
            )
            sums = cv2.boxFilter(
                padded, cv2.CV_32F, key, normalize=False, borderType=cv2.BORDER_REPLICATE
            )
            shift = np.array([[1.0, 0.0, px], [0.0, 1.0, py], [0.0, 0.0, 1.0]])
            self._box_sums[key] = (sums, shift)
            while len(self._box_sums) > max(4, _BOX_SUM_CACHE_BYTES // sums.nbytes):
                self._box_sums.popitem(last=False)
        self._box_sums.move_to_end(key)
        return self._box_sums[key]

    # ------------------------------------------------------------------ sampling
    def sample(self, M: np.ndarray) -> np.ndarray:
        return self.sample_batch(np.asarray(M, np.float64)[None])[0]

    def sample_batch(self, homographies: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """float32 images (N, H, W[, C]) of a batch of homographies (N, 3, 3), each equal to
        ``sample`` of its own, in ``out`` if given. Affine views (fronto-parallel) with the
        same footprint are read from their prefiltered texture by ``cv2.remap`` together; other
        views per pixel."""
        images = self.batch_array(len(homographies), out)
        groups: dict[tuple[float, float], list[int]] = {}
        w, hgt = self.size
        for n, M in enumerate(homographies):
            (a, b, _), (d, e, _), (g, h, i) = M.tolist()
            if abs(g) * (w - 1) + abs(h) * (hgt - 1) <= _AFFINE_TOLERANCE * abs(i):
                # an affine view: one footprint for every pixel
                wx = min(max(math.hypot(a, b) / abs(i), 1.0), MAX_FOOTPRINT)
                wy = min(max(math.hypot(d, e) / abs(i), 1.0), MAX_FOOTPRINT)
                groups.setdefault((round(wx, 9), round(wy, 9)), []).append(n)
            else:
                images[n] = self._sample_varying(M)
        for (wx, wy), members in groups.items():
            self._sample_uniform(wx, wy, homographies, members, images)
        return images

    def _sample_uniform(
        self, wx: float, wy: float, homographies: np.ndarray, views: list[int], out: np.ndarray
    ) -> None:
        """One footprint for every pixel of the views ``views``: the texture prefiltered for it
        (built on the footprint's first sight and cached, so that a view's image never depends
        on the views rendered before it) read at each pixel's texture point by ``cv2.remap``, a
        few views per call; written to ``out[views]``. A first sight costs one prefilter
        (1.4 ms for a 512 x 512 texture), so a fronto-parallel camera moving along its axis
        prefilters at every step. ``wx, wy`` are rounded to 1e-9 texel (the cache's key)."""
        key = (wx, wy)
        if key not in self._prefiltered:
            weights = {
                (gx, gy): lx * ly / (wx * wy)
                for gx, lx in _odd_neighbours(wx).items()
                for gy, ly in _odd_neighbours(wy).items()
            }
            self._prefiltered[key] = self._combine(weights)
            if len(self._prefiltered) > 4:
                self._prefiltered.popitem(last=False)
        self._prefiltered.move_to_end(key)
        image, shift = self._prefiltered[key]
        w, h = self.size
        border = (self.background,) * 4
        chunk = max(1, _REMAP_PIXELS // (h * w))  # a few views per call: they stay in cache
        if self._maps is None or len(self._maps[0]) < min(chunk, len(views)) * h:
            rows = min(chunk, len(views)) * h
            self._maps = (np.empty((rows, w), np.float32), np.empty((rows, w), np.float32))
        map_x, map_y = self._maps
        every = len(views) == len(homographies)  # all views: slices instead of fancy indexing
        for a in range(0, len(views), chunk):
            b = min(a + chunk, len(views))
            rows = (b - a) * h
            Ms = homographies[a:b] if every else homographies[views[a:b]]
            area_kernel.texture_maps(
                np.ascontiguousarray(Ms, np.float64), shift[0, 2], shift[1, 2],
                map_x[:rows], map_y[:rows],
            )  # fmt: skip
            target = out[a:b] if every else np.empty((b - a, *out.shape[1:]), np.float32)
            cv2.remap(
                image, map_x[:rows], map_y[:rows], cv2.INTER_LINEAR,
                dst=target.reshape(rows, *target.shape[2:]),
                borderMode=cv2.BORDER_CONSTANT, borderValue=border,
            )  # fmt: skip
            if not every:
                out[views[a:b]] = target

    def _combine(self, weights: dict[tuple[int, int], float]) -> tuple[np.ndarray, np.ndarray]:
        """The texture box-averaged over one footprint at every texel centre (padded with the
        background as the widest box sum) and the homography shift of its pad."""
        px = max(gx for gx, _ in weights) // 2 + 1
        py = max(gy for _, gy in weights) // 2 + 1
        total = None
        for (gx, gy), weight in weights.items():
            sums, shift = self._box_sum(gx, gy)
            dx, dy = px - int(shift[0, 2]), py - int(shift[1, 2])  # widen to the largest pad
            term = cv2.copyMakeBorder(
                sums, dy, dy, dx, dx, cv2.BORDER_CONSTANT, value=(self.background * gx * gy,) * 4
            )
            term *= np.float32(weight)
            total = term if total is None else np.add(total, term, out=total)
        return total, np.array([[1.0, 0.0, px], [0.0, 1.0, py], [0.0, 0.0, 1.0]])

    def _cell_stack(self, cell: int) -> tuple[np.ndarray, tuple[float, ...]]:
        """Box sums ``B(g, h), B(g, h + 2), B(g + 2, h), B(g + 2, h + 2)`` of cell
        ``kx _CELLS + ky`` (``g = 2 kx + 1``, ``h = 2 ky + 1``) as one (C, Hp, Wp, 4) float32
        array padded by ``_STACK_PAD`` texels of background, and the four sums of background
        beyond the pad; cached."""
        if cell not in self._stacks:
            g, h = 2 * (cell // _CELLS) + 1, 2 * (cell % _CELLS) + 1
            th, tw = self.texture.shape[:2]
            shape = (th + 2 * _STACK_PAD, tw + 2 * _STACK_PAD)
            stack = np.empty((self.channels, *shape, 4), np.float32)
            widths = ((g, h), (g, h + 2), (g + 2, h), (g + 2, h + 2))
            for q, (gx, gy) in enumerate(widths):
                box, shift = self._box_sum(gx, gy)
                dx, dy = _STACK_PAD - int(shift[0, 2]), _STACK_PAD - int(shift[1, 2])
                value = (self.background * gx * gy,) * 4
                box = cv2.copyMakeBorder(box, dy, dy, dx, dx, cv2.BORDER_CONSTANT, value=value)
                stack[..., q] = np.moveaxis(box.reshape(*shape, self.channels), -1, 0)
            border = tuple(self.background * gx * gy for gx, gy in widths)
            self._stacks[cell] = (stack, border)
            while len(self._stacks) > max(4, _BOX_SUM_CACHE_BYTES // stack.nbytes):
                self._stacks.popitem(last=False)
        self._stacks.move_to_end(cell)
        return self._stacks[cell]

    def _sample_varying(self, M: np.ndarray) -> np.ndarray:
        """Per-pixel footprints: ``sum_{g, h} l_g(w_x) l_h(w_y) B_gh(M p) / (w_x w_y)``. The
        pixels are grouped by their cell of odd widths (``smm_gym.area_kernel``); each cell's
        four box sums are read by one 4-channel ``cv2.remap`` over its pixels."""
        w, h = self.size
        if self._buffers is None:  # scratch arrays, reused render after render
            size = w * h
            self._buffers = (
                np.empty(size, np.int64),
                np.empty(size, np.float32),
                np.empty(size, np.float32),
                np.empty((3, size), np.float32),
                np.empty(_CELLS * _CELLS, np.int64),
                np.empty((size, 4), np.float32),
            )
        order, map_x, map_y, weights, counts, samples = self._buffers
        area_kernel.sort_by_cell(
            np.asarray(M, np.float64), w, float(_STACK_PAD), float(MAX_FOOTPRINT), _CELLS,
            order, map_x, map_y, weights, counts,
        )  # fmt: skip
        image = np.empty((w * h, self.channels), np.float32)
        cells = [(cell, n) for cell, n in enumerate(counts.tolist()) if n]
        for c in range(self.channels):
            start = 0
            for cell, n in cells:
                end = start + n
                stack, border = self._cell_stack(cell)
                for a in range(start, end, _REMAP_COLUMNS):  # remap's maps are < 2^15 wide
                    b = min(a + _REMAP_COLUMNS, end)
                    cv2.remap(
                        stack[c], map_x[None, a:b], map_y[None, a:b], cv2.INTER_LINEAR,
                        dst=samples[None, a:b], borderMode=cv2.BORDER_CONSTANT,
                        borderValue=border,
                    )  # fmt: skip
                start = end
            area_kernel.scatter(samples, order, weights, image, c)
        return image.reshape(h, w) if self.channels == 1 else image.reshape(h, w, self.channels)


def pixel_integral(
    texture: np.ndarray, M: np.ndarray, size: tuple[int, int], samples: int = 16
) -> np.ndarray:
    """Brute-force reference of every model: the bilinear texture (float64 image (H, W) of a
    grey texture) averaged over ``samples^2`` points of each pixel's square, the light a sensor
    pixel collects, through homography ``M``; ``size = (width, height)``. Independent of the
    models' code: one plain bilinear warp per sample point."""
    offsets = (np.arange(samples) + 0.5) / samples - 0.5
    source = texture.astype(np.float32)
    total = np.zeros((size[1], size[0]))
    for dy in offsets:
        for dx in offsets:
            shift = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]])
            total += cv2.warpPerspective(
                source, M @ shift, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
            )
    return total / samples**2


def footprint_widths(M: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Footprint widths ``(|dx/d(u, v)|, |dy/d(u, v)|)`` in texels of the pixels at ``(u, v)``
    (broadcast, in the dtype of ``M``; pixels looking away from the plane get meaningless
    widths). For ``x = m0.p / w``,
    ``w^2 dx/du = (m00 m21 - m01 m20) v + m00 m22 - m02 m20`` depends on ``v`` only and
    ``w^2 dx/dv`` on ``u`` only (likewise for ``y``)."""
    (a, b, c), (d, e, f), (g, h, i) = M.tolist()
    w2 = np.maximum(g * u + h * v + i, np.asarray(1e-12, M.dtype)) ** 2
    k = a * h - b * g
    xu, xv = k * v + (a * i - c * g), -k * u + (b * i - c * h)
    k = d * h - e * g
    yu, yv = k * v + (d * i - f * g), -k * u + (e * i - f * h)
    return np.sqrt(xu * xu + xv * xv) / w2, np.sqrt(yu * yu + yv * yv) / w2


def _odd_neighbours(w: float) -> dict[int, float]:
    """The odd widths bracketing ``w >= 1`` and their interpolation weights."""
    low = 2 * math.floor((w - 1.0) / 2.0) + 1
    frac = (w - low) / 2.0
    if frac <= 0.0:
        return {low: 1.0}
    return {low: 1.0 - frac, low + 2: frac}


class MipmapModel(_Sampler):
    """smm-gym 0.1's trilinear mip-mapping of a Gaussian pyramid (bias 0.5 levels)."""

    def __init__(self, texture: np.ndarray, size: tuple[int, int], background: float) -> None:
        super().__init__(texture, size, background)
        levels = [self.texture]
        while min(levels[-1].shape[:2]) >= 4:
            levels.append(cv2.pyrDown(levels[-1]))
        self.pyramid = levels

    def _warp_level(self, M: np.ndarray, level: int) -> np.ndarray:
        scale = np.array([[0.5**level], [0.5**level], [1.0]])
        return self._warp(self.pyramid[level], scale * M, self.background)

    def sample(self, M: np.ndarray) -> np.ndarray:
        log_det = 0.5 * math.log2(abs(np.linalg.det(M))) + MIPMAP_LOD_BIAS
        w_corners = M[2] @ self._corners
        if (w_corners > 0).all():
            lods = log_det - 1.5 * np.log2(w_corners)
            if lods.max() - lods.min() < _MIPMAP_FRONTO_PARALLEL_LOD_SPREAD:
                return self._blend_uniform(float(lods.mean()), M)
            return self._blend_per_pixel(M, log_det, lods)
        return self._blend_per_pixel(M, log_det, None)

    def _blend_uniform(self, lod: float, M: np.ndarray) -> np.ndarray:
        top = len(self.pyramid) - 1
        lod = min(max(lod, 0.0), float(top))
        low = min(int(lod), max(top - 1, 0))
        frac = lod - low
        first = self._warp_level(M, low)
        if frac <= 0.0:
            return first
        return cv2.addWeighted(first, 1.0 - frac, self._warp_level(M, low + 1), frac, 0.0)

    def _blend_per_pixel(
        self, M: np.ndarray, log_det: float, corner_lods: np.ndarray | None
    ) -> np.ndarray:
        """Each pixel blends levels floor(lod) and floor(lod) + 1."""
        top = len(self.pyramid) - 1
        if top == 0:
            return self._warp_level(M, 0)
        a, b, c = (float(x) for x in M[2])
        lod = cv2.log(cv2.max(cv2.addWeighted(self._u, a, self._v, b, c), 1e-12))
        np.multiply(lod, np.float32(-1.5 / math.log(2.0)), out=lod)
        np.add(lod, np.float32(log_det), out=lod)
        np.clip(lod, 0.0, np.float32(top) - np.float32(1e-6), out=lod)
        lower_level = np.floor(lod)
        frac = np.subtract(lod, lower_level, out=lod)
        if corner_lods is None:
            first, last = 0, top
        else:
            clipped = np.clip(corner_lods, 0.0, top - 1e-6)
            first, last = int(clipped.min()), int(clipped.max()) + 1
        levels = [self._warp_level(M, i) for i in range(first, last + 1)]
        lower, upper = levels[0], levels[1]
        for offset in range(1, len(levels) - 1):  # views crossing more than one level
            above = lower_level >= first + offset
            if self.channels > 1:
                above = above[..., None]
            lower = np.where(above, levels[offset], lower)
            upper = np.where(above, levels[offset + 1], upper)
        if self.channels > 1:
            frac = frac[..., None]
        return lower + frac * (upper - lower)
