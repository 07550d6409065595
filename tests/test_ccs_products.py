"""Products of CCS-packed spectra with even and odd kernels' factors, against OpenCV's
mulSpectrums, on every packing case (even and odd sizes, one row, one column)."""

import cv2
import numpy as np
import pytest

from smm_gym.controllers.features.ccs_products import kernel_scales, scale_accumulate, turn_by_i

SHAPES = [(200, 200), (45, 75), (44, 75), (45, 76), (1, 8), (8, 1), (2, 2), (3, 3)]


def symmetric_kernel(shape, rng, odd):
    """A random kernel on the circular grid, even (k(-d) = k(d)) or odd (k(-d) = -k(d))."""
    k = rng.random(shape)
    flipped = np.roll(k[::-1, ::-1], (1, 1), axis=(0, 1))  # k(-d) on the circular grid
    return k - flipped if odd else k + flipped


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_scaled_sums_equal_sums_of_mulspectrums(shape, dtype):
    rng = np.random.default_rng(0)
    spectra = np.array([cv2.dft(rng.random(shape)).astype(dtype) for _ in range(3)])
    for odd in (False, True):
        kernels = [cv2.dft(symmetric_kernel(shape, rng, odd)) for _ in range(3)]
        expected = np.zeros(shape)
        for spectrum, kernel in zip(spectra, kernels, strict=True):
            expected += cv2.mulSpectrums(spectrum.astype(np.float64), kernel, 0)
        scales = np.array([[kernel_scales(k, odd).astype(dtype)] for k in kernels])
        total = np.zeros((1, *shape))
        scale_accumulate(spectra, scales, total)
        result = turn_by_i(total[0]) if odd else total[0]
        # float32 factors round the kernel's spectrum: compare at their precision
        tolerance = 1e-12 if dtype == np.float64 else 1e-6
        assert np.abs(result - expected).max() <= tolerance * np.abs(expected).max()


def test_a_kernel_neither_even_nor_odd_is_refused():
    spectrum = cv2.dft(np.random.default_rng(1).random((8, 8)))
    for odd in (False, True):
        with pytest.raises(ValueError, match="not odd" if odd else "not even"):
            kernel_scales(spectrum, odd)
