"""Photometric features projected on a subspace (ViSP ``vpFeatureLuminanceMapping``).

``s(I) = B (I - m)`` with ``I`` the grey levels inside a border (row-major), ``B`` (k, n) a
basis with orthonormal rows and ``m`` (n,) a mean image; ``L_s = B L_I`` with ``L_I`` the
photometric interaction matrix (REFERENCES.md s. 2) of the same pixels. The DCT
(``controllers.dct``) and PCA (``controllers.pca``) features differ only in ``B`` and ``m``.
"""

from __future__ import annotations

import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.features.base import (
    dense_interaction,
    image_gradient,
    interior_mask,
    to_grey,
)


class ProjectedLuminance:
    """Grey levels inside a ``border`` (px, default as ``interior_mask``: 10 px for images of
    100 px and more) projected on ``basis`` (k, n) after subtracting ``mean`` (n,)."""

    def __init__(self, border: int | None = None) -> None:
        if border is not None and (
            isinstance(border, bool) or not isinstance(border, int) or border < 3
        ):
            raise ValueError(
                f"border must be an integer >= 3 px (the filter's reach), got {border!r}"
            )
        self.border = border
        self.basis: np.ndarray | None = None
        self.mean: np.ndarray | None = None

    def setup(self, camera: Camera) -> None:
        self.camera = camera
        self.mask = interior_mask(camera, self.border)
        rows, cols = np.flatnonzero(self.mask.any(1)), np.flatnonzero(self.mask.any(0))
        self.interior_shape = (len(rows), len(cols))

    def set_basis(self, basis: np.ndarray, mean: np.ndarray | None = None) -> None:
        """Use ``basis`` (k, n) and ``mean`` (n,) (zero when None) over the ``n`` interior
        pixels of the camera given to ``setup``."""
        n = int(self.mask.sum())
        basis = np.asarray(basis, dtype=np.float64)
        if basis.ndim != 2 or basis.shape[1] != n or basis.shape[0] < 1:
            raise ValueError(f"basis must have shape (k >= 1, {n}), got {basis.shape}")
        mean = np.zeros(n) if mean is None else np.asarray(mean, dtype=np.float64)
        if mean.shape != (n,):
            raise ValueError(f"mean must have shape ({n},), got {mean.shape}")
        self.basis, self.mean = basis, mean

    def pixels(self, image: np.ndarray) -> np.ndarray:
        """The interior grey levels (n,) of a uint8 image."""
        return to_grey(image)[self.mask].astype(np.float64)

    def compute(self, image: np.ndarray) -> np.ndarray:
        self._check_ready()
        return self.basis @ (self.pixels(image) - self.mean)

    def interaction(self, image: np.ndarray, depth: float) -> np.ndarray:
        self._check_ready()
        du, dv = image_gradient(to_grey(image))
        return self.basis @ dense_interaction(du, dv, self.camera, depth, self.mask)

    def reconstruct(self, features: np.ndarray) -> np.ndarray:
        """The interior image (h, w) that the features describe, ``B^T s + m`` (grey levels)."""
        self._check_ready()
        return (self.basis.T @ features + self.mean).reshape(self.interior_shape)

    def _check_ready(self) -> None:
        if self.basis is None:
            raise RuntimeError(f"{type(self).__name__}: no basis yet (setup and set_basis first)")
