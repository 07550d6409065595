"""DCT photometric servoing (Marchand, RA-L 2020; ViSP ``vpLuminanceDCT``).

The interior image (inside a border) is represented by its 2-D orthonormal DCT-II
``D_h I D_w^T``; the features are its first ``components`` coefficients in zigzag order
(JPEG's: anti-diagonals ``r + c = d`` of increasing ``d``, rows ascending on odd ``d``), the
lowest spatial frequencies. ``L_s = B L_I`` (``controllers.luminance_mapping``) with ``B`` the
matching 2-D DCT basis images. ViSP's example: 32 components, gain 5, mu 0.01 then 1e-4 after
an eighth of the iterations, ``L`` at the current image.
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from smm_gym.camera import Camera
from smm_gym.controllers.direct_servo import DirectServo, Interaction
from smm_gym.controllers.features.luminance_mapping import ProjectedLuminance
from smm_gym.controllers.laws.control_laws import make_law


def zigzag_indices(rows: int, cols: int, count: int) -> list[tuple[int, int]]:
    """The first ``count`` (row, col) entries of a ``rows x cols`` matrix in JPEG zigzag order:
    ``(0, 0), (0, 1), (1, 0), (2, 0), (1, 1), (0, 2), ...``."""
    if not 1 <= count <= rows * cols:
        raise ValueError(f"components must be in [1, {rows * cols}], got {count!r}")
    order: list[tuple[int, int]] = []
    for d in range(rows + cols - 1):
        diagonal = range(d + 1) if d % 2 else range(d, -1, -1)
        order += [(r, d - r) for r in diagonal if r < rows and d - r < cols]
        if len(order) >= count:
            break
    return order[:count]


def dct_basis(rows: int, cols: int, components: int) -> np.ndarray:
    """Basis images (components, rows * cols) of the lowest zigzag DCT-II coefficients,
    orthonormal rows, so that ``B I.ravel()`` are the coefficients of ``D_rows I D_cols^T``."""
    d_rows = scipy.fft.dct(np.eye(rows), norm="ortho", axis=0)
    d_cols = scipy.fft.dct(np.eye(cols), norm="ortho", axis=0)
    return np.stack(
        [np.outer(d_rows[r], d_cols[c]).ravel() for r, c in zigzag_indices(rows, cols, components)]
    )


class DCTFeature(ProjectedLuminance):
    """The first ``components`` zigzag DCT coefficients of the grey levels inside ``border``."""

    def __init__(self, components: int = 32, border: int | None = None) -> None:
        if isinstance(components, bool) or not isinstance(components, int) or components < 1:
            raise ValueError(f"components must be a positive integer, got {components!r}")
        super().__init__(border)
        self.components = components

    def setup(self, camera: Camera) -> None:
        super().setup(camera)
        self.set_basis(dct_basis(*self.interior_shape, self.components))


def dct(
    components: int = 32,
    gain: float = 5.0,
    mu: float = 0.01,
    mu_final: float = 1e-4,
    mu_switch_iteration: int = 50,
    interaction: str = "current",
    border: int | None = None,
    law: str = "adaptive-lm",
    depth: str = "constant",
    name: str = "dct",
) -> DirectServo:
    """DCT VS with ViSP's ``photometricMappingVisualServoing`` features and gain (32
    components, gain 5/s, ``L`` at the current image) under the suite's adaptive
    Levenberg-Marquardt law from mu 0.01; ``law="lm"`` gives ViSP's schedule (mu 0.01, then
    1e-4 after 50 iterations, an eighth of its 400). ``law`` as ``controllers.laws.make_law``,
    ``depth`` (``"constant"`` Z* or ``"map"``) as ``DirectServo``'s."""
    return DirectServo(
        name=name,
        feature=DCTFeature(components, border),
        law=make_law(law, gain, mu, mu_final, mu_switch_iteration),
        interaction=Interaction(interaction, depth=depth),
    )
