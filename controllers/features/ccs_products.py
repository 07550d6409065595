"""Products of OpenCV's CCS-packed 2-D spectra with the spectra of even and odd real kernels.

``cv2.dft`` of a real ``ny x nx`` array returns its spectrum CCS-packed in a real array of the
same shape: columns ``2j + 1, 2j + 2`` hold the real and imaginary parts of frequency column
``j + 1``; column 0, and column ``nx - 1`` when ``nx`` is even, hold the two real frequency
columns, packed down the rows the same way (row 0 real, rows ``2j + 1, 2j + 2`` a pair, row
``ny - 1`` real when ``ny`` is even). The spectrum of a kernel even on the circular grid
(``k(-d) = k(d)``) is real, that of an odd one imaginary: a product with it scales both parts
of every pair by one number (the odd one's then turned by ``i``, once, after the sum). So
``sum_k A_k B_k`` is an elementwise sum of products of the CCS arrays with ``kernel_scales``
(``scale_accumulate``), streamed once, with no complex arithmetic.
"""

from __future__ import annotations

from functools import cache

import numba
import numpy as np
from numpy.typing import NDArray


@cache
def ccs_places(shape: tuple[int, int]) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray]:
    """Flat indices of the real parts and of the imaginary parts of the CCS pairs, and of the
    places holding a real frequency's (real) value, for spectra of ``shape``."""
    ny, nx = shape
    index = np.arange(ny * nx).reshape(ny, nx)
    columns = (0, nx - 1) if nx % 2 == 0 else (0,)
    row_pairs = (ny - 1) // 2
    real_parts = [index[:, 1 : 2 * ((nx - 1) // 2) : 2].ravel()]
    imaginary_parts = [index[:, 2 : 2 * ((nx - 1) // 2) + 1 : 2].ravel()]
    real_values = []
    for c in columns:
        real_parts.append(index[1 : 2 * row_pairs : 2, c])
        imaginary_parts.append(index[2 : 2 * row_pairs + 1 : 2, c])
        real_values.append(index[[0, ny - 1] if ny % 2 == 0 and ny > 1 else [0], c])
    return tuple(np.concatenate(p) for p in (real_parts, imaginary_parts, real_values))


def kernel_scales(spectrum: NDArray[np.floating], odd: bool) -> NDArray[np.floating]:
    """The per-place factors of a product with the CCS ``spectrum`` of an even (``odd=False``:
    real spectrum) or odd (imaginary spectrum) real kernel: its real (imaginary) part at both
    places of each pair, its value (zero) at the real frequencies' places. The parts dropped
    must be rounding (1e-12 of the largest), else the kernel is not even (odd): an error."""
    flat = spectrum.ravel()
    real, imaginary, values = ccs_places(spectrum.shape)
    factor, dropped = (flat[imaginary], flat[real]) if odd else (flat[real], flat[imaginary])
    rest = flat[values] if odd else np.zeros(0)
    largest = np.abs(flat).max()
    if max(np.abs(dropped).max(initial=0), np.abs(rest).max(initial=0)) > 1e-12 * largest:
        raise ValueError(f"the kernel is not {'odd' if odd else 'even'} on the circular grid")
    scales = np.zeros_like(flat)
    scales[real] = scales[imaginary] = factor
    if not odd:
        scales[values] = flat[values]
    return scales.reshape(spectrum.shape)


def turn_by_i(total: NDArray[np.float64]) -> NDArray[np.float64]:
    """``i`` times a CCS spectrum (the sum of products with odd kernels' factors): each pair
    ``(re, im)`` becomes ``(-im, re)``; the real frequencies' values (zero for odd kernels)
    become 0."""
    ny, nx = total.shape
    out = np.zeros_like(total)
    end = 2 * ((nx - 1) // 2) + 1  # the interior pairs' last column + 1
    out[:, 1:end:2], out[:, 2:end:2] = -total[:, 2:end:2], total[:, 1:end:2]
    rows = 2 * ((ny - 1) // 2) + 1
    for c in (0, nx - 1) if nx % 2 == 0 else (0,):
        out[1:rows:2, c], out[2:rows:2, c] = -total[2:rows:2, c], total[1:rows:2, c]
    return out


@numba.njit(cache=True, nogil=True)
def scale_accumulate(spectra: np.ndarray, scales: np.ndarray, out: np.ndarray) -> None:
    """``out[o] += sum_k spectra[k] * scales[k, o]`` elementwise, for spectra (r, ny, nx) and
    scales (r, m, ny, nx) of either float dtype, into ``out`` (m, ny, nx) float64 (products
    in float64)."""
    rank, ny, nx = spectra.shape
    for o in range(scales.shape[1]):
        for y in range(ny):
            acc = out[o, y]
            for k in range(rank):
                a, s = spectra[k, y], scales[k, o, y]
                for x in range(nx):
                    acc[x] += np.float64(a[x]) * np.float64(s[x])
