"""The per-pixel passes of the ``"area"`` pixel model, compiled with numba.

The model (``smm_gym.pixel_models``): pixel ``p`` with footprint widths ``w_x, w_y`` (texels,
in ``[1, MAX_FOOTPRINT]``) in the cell of odd widths ``[g, g + 2] x [h, h + 2]`` reads the four
box sums ``B(g, h), B(g, h + 2), B(g + 2, h), B(g + 2, h + 2)`` at its texture point ``M p``
and weighs them by the hats ``1 - t_x, t_x`` and ``1 - t_y, t_y`` (``t_x = (w_x - g) / 2``),
divided by ``w_x w_y``. ``sort_by_cell`` maps the pixels and groups them by cell, so that each
cell's stack of four box sums is read once, by one ``cv2.remap`` over its own pixels;
``scatter`` weighs the samples and writes them back in image order. ``texture_maps`` gives
the texture points of views with one footprint for every pixel, read from one prefiltered
texture.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sort_by_cell(
    M: np.ndarray,
    columns: int,
    offset: float,
    max_width: float,
    cells: int,
    order: np.ndarray,
    map_x: np.ndarray,
    map_y: np.ndarray,
    weights: np.ndarray,
    counts: np.ndarray,
) -> None:
    """For the image of homography ``M`` (image pixels to texels), ``columns`` pixels wide and
    P = ``len(order)`` pixels in all: ``counts[c]`` the number of pixels in cell
    ``c = kx cells + ky``; ``order`` (P,) the pixel indices (row-major) grouped by cell, each
    group in image order; ``map_x, map_y`` (P,) float32 their texture points plus ``offset``
    texels, in that order; ``weights`` (3, P) per pixel (image order): ``t_x``, ``t_y`` and
    ``1 / (w_x w_y)``. Pixels whose ray meets the plane behind the camera read the point
    ``(-1e6, -1e6)`` (the background border) in cell 0 with weights ``(0, 0, 1)``."""
    f = np.float32
    m00, m01, m02 = M[0, 0], M[0, 1], M[0, 2]
    m10, m11, m12 = M[1, 0], M[1, 1], M[1, 2]
    m20, m21, m22 = M[2, 0], M[2, 1], M[2, 2]
    n00, n01, n10, n11, n20, n21 = f(m00), f(m01), f(m10), f(m11), f(m20), f(m21)
    one, half, two = f(1.0), f(0.5), f(2.0)
    widest, last = f(max_width), f(cells - 1)
    pixels = order.shape[0]
    rows = pixels // columns
    xs = np.empty(pixels, np.float32)
    ys = np.empty(pixels, np.float32)
    cell = np.empty(pixels, np.int32)
    for v in range(rows):  # branch-free: vectorised; texture points in float64, widths float32
        for u in range(columns):
            p = v * columns + u
            den = m20 * u + m21 * v + m22
            front = den > 0.0
            inv = 1.0 / den if front else 0.0
            x = (m00 * u + m01 * v + m02) * inv
            y = (m10 * u + m11 * v + m12) * inv
            xs[p] = x + offset if front else -1e6
            ys[p] = y + offset if front else -1e6
            i, x32, y32 = f(inv), f(x), f(y)
            xu, xv = (n00 - x32 * n20) * i, (n01 - x32 * n21) * i
            yu, yv = (n10 - y32 * n20) * i, (n11 - y32 * n21) * i
            wx = min(max(np.sqrt(xu * xu + xv * xv), one), widest)
            wy = min(max(np.sqrt(yu * yu + yv * yv), one), widest)
            kx = min(np.floor((wx - one) * half), last)
            ky = min(np.floor((wy - one) * half), last)
            cell[p] = np.int32(kx * f(cells) + ky)
            weights[0, p] = (wx - (two * kx + one)) * half
            weights[1, p] = (wy - (two * ky + one)) * half
            weights[2, p] = one / (wx * wy)
    counts[:] = 0
    for p in range(pixels):
        counts[cell[p]] += 1
    start = np.empty(counts.shape[0], np.int32)
    total = 0
    for c in range(counts.shape[0]):
        start[c] = total
        total += counts[c]
    for p in range(pixels):
        i = start[cell[p]]
        start[cell[p]] += 1
        order[i], map_x[i], map_y[i] = p, xs[p], ys[p]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def scatter(
    samples: np.ndarray, order: np.ndarray, weights: np.ndarray, out: np.ndarray, channel: int
) -> None:
    """``out[p, channel] = (1/(w_x w_y)) sum`` of the four box sums ``samples[i]`` (P, 4) read
    for pixel ``p = order[i]``, weighed ``(1 - t_x)(1 - t_y), (1 - t_x) t_y, t_x (1 - t_y),
    t_x t_y`` (``weights[:, p]``: ``t_x, t_y, 1 / (w_x w_y)``)."""
    for i in range(order.shape[0]):
        p = order[i]
        tx, ty = weights[0, p], weights[1, p]
        low = (1.0 - ty) * samples[i, 0] + ty * samples[i, 1]
        high = (1.0 - ty) * samples[i, 2] + ty * samples[i, 3]
        out[p, channel] = ((1.0 - tx) * low + tx * high) * weights[2, p]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def texture_maps(
    homographies: np.ndarray, ox: float, oy: float, map_x: np.ndarray, map_y: np.ndarray
) -> None:
    """Texture points of every pixel of a batch of images, stacked row-wise: rows
    ``n H .. (n + 1) H - 1`` of the (N H, W) float32 maps hold ``M_n (u, v, 1)`` plus
    ``(ox, oy)`` texels; pixels whose ray meets the plane behind the camera read
    ``(-1e6, -1e6)`` (the border)."""
    height = map_x.shape[0] // homographies.shape[0]
    for n in range(homographies.shape[0]):
        M = homographies[n]
        m00, m01, m02 = M[0, 0], M[0, 1], M[0, 2]
        m10, m11, m12 = M[1, 0], M[1, 1], M[1, 2]
        m20, m21, m22 = M[2, 0], M[2, 1], M[2, 2]
        for v in range(height):
            row = n * height + v
            for u in range(map_x.shape[1]):
                den = m20 * u + m21 * v + m22
                front = den > 0.0
                inv = 1.0 / den if front else 0.0
                x = (m00 * u + m01 * v + m02) * inv + ox
                y = (m10 * u + m11 * v + m12) * inv + oy
                map_x[row, u] = x if front else -1e6
                map_y[row, u] = y if front else -1e6
