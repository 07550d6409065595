"""A smooth illumination field estimated jointly with the motion, removed from the current image
before any feature sees it.

Model (Silveira and Malis 2007 use a piecewise-affine one inside ESM): the current image is the
registered desired image under a smooth gain and bias,

    I(u) = (1 + a(u)) I*(u) + b(u) + L_I(u) v,

with ``a`` and ``b`` on grids of tent (bilinear) functions over the feature's pixels
(``gain_nodes`` and ``bias_nodes`` per side; 1 is a global constant) and ``L_I`` the
photometric interaction matrix of the desired image (REFERENCES.md s. 2). ``fit`` solves the
weighted least squares for ``(v, a, b)`` together, so that the bias does not absorb the
misregistration (a gain and bias fitted alone take the image difference of a misregistered pair
for a lighting change); ``a`` and ``b`` correct the image, ``correct`` returning
``(I - b) / (1 + a)``. A membrane prior (``smoothness``: the squared differences between
neighbouring nodes, per pixel of support) lets nodes without data, under an occluder, follow
their neighbours; a small ``ridge`` keeps the system regular. Coarse to fine: 7 bias nodes per
side from the moment the images are aligned, 19 once the fit's own motion estimate is a few
millimetres (``IlluminationField``). Any feature then sees an image
under the desired image's lighting: the photometric residual, the PGM and SMM mixtures alike.
With robust weights the fit starts from Tukey's weights of the image relit by the last
estimate and is reweighted three times per image (IRLS with Tukey's weights on its own
residual: it is engaged only near the goal), so an occluder is not taken for lighting.
Clipped pixels (0 or 255) say nothing of the lighting: the fit leaves them out (the servo then
treats them as bounds, ``normalization.censor``). ``estimate`` fits on the mask (the interior,
where ``L_I`` holds); ``correct`` applies the field to the mask's pixels, ``correct_image`` to
every pixel of the image, the field beyond the mask extrapolating its edge cells linearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from scipy.linalg import block_diag, solveh_banded

from smm_gym.controllers.robustness.normalization import AffineNormalization, unclipped
from smm_gym.controllers.robustness.offset_tracker import OffsetTracker

if TYPE_CHECKING:
    from smm_gym.controllers.robustness.robust_weights import RobustWeights


#: What an ``IlluminationField`` does until it engages: a global gain and bias matched to the
#: desired image, an offset tracked from frame to frame (``OffsetTracker``), or nothing.
FAR_NORMALIZATIONS = {"affine": AffineNormalization, "track": OffsetTracker, "none": None}


def tent_basis(mask: np.ndarray, nodes: int, grid: np.ndarray | None = None) -> np.ndarray:
    """(n, nodes^2) bilinear interpolation weights of the ``mask``'s pixels on a ``nodes`` x
    ``nodes`` grid spanning the bounding box of ``grid`` (default: the mask itself); one column
    of ones for ``nodes`` = 1. Pixels beyond the box extrapolate the edge cells linearly (a
    light spot whose slope crosses the box's edge keeps its slope into the border ring). The
    rows sum to 1."""
    if isinstance(nodes, bool) or not isinstance(nodes, int) or nodes < 1:
        raise ValueError(f"nodes must be a positive integer (grid nodes per side), got {nodes!r}")
    rows, cols = np.nonzero(mask)
    if nodes == 1:
        return np.ones((rows.size, 1))
    box_rows, box_cols = np.nonzero(mask if grid is None else grid)

    def hats(coord: np.ndarray, box: np.ndarray) -> np.ndarray:
        lo, hi = box.min(), box.max()
        t = (coord - lo) / max(hi - lo, 1) * (nodes - 1)
        weights = np.maximum(
            0.0, 1.0 - np.abs(np.clip(t, 0, nodes - 1)[:, None] - np.arange(nodes))
        )
        below, above = t < 0, t > nodes - 1
        weights[below, 0], weights[below, 1] = 1.0 - t[below], t[below]
        beyond = t[above] - (nodes - 1)
        weights[above, -1], weights[above, -2] = 1.0 + beyond, -beyond
        return weights

    hv, hu = hats(rows.astype(np.float64), box_rows), hats(cols.astype(np.float64), box_cols)
    return (hv[:, :, None] * hu[:, None, :]).reshape(rows.size, nodes * nodes)


def correlation(current: np.ndarray, desired: np.ndarray) -> float:
    """Zero-mean normalised cross-correlation of two grey-level vectors (0 if one is flat)."""
    c, d = current - current.mean(), desired - desired.mean()
    norm = math.sqrt(float(c @ c) * float(d @ d))
    return float(c @ d) / norm if norm > 0 else 0.0


def membrane(nodes: int) -> np.ndarray:
    """``D^T D / nodes^2`` (nodes^2, nodes^2), ``D`` the differences between neighbouring nodes
    of a ``nodes`` x ``nodes`` grid: times the pixel count, a membrane prior per pixel of a
    node's support that lets a node without data (under an occluder) follow its neighbours."""
    step = np.diff(np.eye(nodes), axis=0)  # (nodes - 1, nodes) first differences
    line = step.T @ step
    eye = np.eye(nodes)
    return (np.kron(eye, line) + np.kron(line, eye)) / (nodes * nodes)


def solve_bordered_banded(
    matrix: np.ndarray, rhs: np.ndarray, start: int, bandwidth: int
) -> np.ndarray:
    """``matrix^-1 rhs`` for a symmetric positive definite ``matrix`` (N, N) whose trailing
    block from ``start`` is banded (``|i - j| <= bandwidth``): the bias nodes of a tent grid
    in row-major order couple only with their 8 neighbours, ``bandwidth`` = nodes + 1. By the
    Schur complement of that block, factorised by banded Cholesky (``solveh_banded``): about
    N bandwidth^2 operations instead of N^3 / 3 (19 x 19 nodes, 368 unknowns: 0.6 ms against
    5 ms on this suite's machine)."""
    size = matrix.shape[0] - start
    band = np.zeros((bandwidth + 1, size))  # upper form: band[u - d, j] = B[j - d, j]
    trailing = matrix[start:, start:]
    for d in range(bandwidth + 1):
        band[bandwidth - d, d:] = np.diagonal(trailing, d)
    border = matrix[start:, :start]
    solved = solveh_banded(band, np.column_stack([border, rhs[start:]]), check_finite=False)
    inverse_border, inverse_rhs = solved[:, :start], solved[:, start]
    schur = matrix[:start, :start] - border.T @ inverse_border
    head = np.linalg.solve(schur, rhs[:start] - border.T @ inverse_rhs)
    return np.concatenate([head, inverse_rhs - inverse_border @ head])


class SplitDesign:
    """A design matrix ``X = [D | S]`` (n, k + m), ``D`` dense (n, k) and ``S`` sparse with a
    few nonzeros per row (tent bases: 4 per bilinear tent, 1 per global column), its columns
    scaled to unit norm (``scale``). ``X v``, ``X^T r`` and the weighted Gram ``X^T diag(w) X``
    without forming ``X``: on 240x320 images with 7x7 bias nodes the dense ``X`` is 34 MB, and
    passes over it were most of the field's time. The Gram's sparse block is one product
    ``P w``, ``P`` holding each row's pairwise products over its nonzero columns, one row of
    ``P`` per pair of columns that share a pixel (a tent meets its 8 neighbours: about 9 m
    rows, not m^2)."""

    def __init__(self, dense: np.ndarray, sparse: sp.csr_matrix) -> None:
        norms = np.concatenate(
            [np.linalg.norm(dense, axis=0), np.sqrt(np.asarray(sparse.power(2).sum(axis=0)))[0]]
        )
        self.scale = 1.0 / np.maximum(norms, 1e-12)
        self.k, self.m = dense.shape[1], sparse.shape[1]
        self.dense = dense * self.scale[: self.k]
        self.sparse = (sparse @ sp.diags(self.scale[self.k :])).tocsr()
        self.sparse_t = self.sparse.T.tocsr()
        n = dense.shape[0]
        counts = np.diff(self.sparse.indptr)
        rows = np.repeat(np.arange(n), counts)
        slots = np.arange(self.sparse.nnz) - self.sparse.indptr[rows]
        c = int(counts.max(initial=1))
        columns, values = np.zeros((n, c), np.int64), np.zeros((n, c))
        columns[rows, slots], values[rows, slots] = self.sparse.indices, self.sparse.data
        pairs = columns[:, :, None] * self.m + columns[:, None, :]
        products = values[:, :, None] * values[:, None, :]
        pixels = np.repeat(np.arange(n), c * c)
        self._pair_index, rows_of_pairs = np.unique(pairs.ravel(), return_inverse=True)
        self._pairs = sp.csr_matrix(
            (products.ravel(), (rows_of_pairs, pixels)), shape=(self._pair_index.size, n)
        )

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """``X x`` (n,)."""
        return self.dense @ x[: self.k] + self.sparse @ x[self.k :]

    def rmatvec(self, r: np.ndarray) -> np.ndarray:
        """``X^T r`` (k + m,)."""
        return np.concatenate([self.dense.T @ r, self.sparse_t @ r])

    def gram(self, weights: np.ndarray | None) -> np.ndarray:
        """``X^T diag(w) X`` (k + m, k + m); ``None``: all weights 1."""
        w = np.ones(self.dense.shape[0]) if weights is None else weights
        weighted = self.dense * w[:, None]
        cross = self.sparse_t @ weighted  # (m, k)
        tent = np.zeros(self.m * self.m)
        tent[self._pair_index] = self._pairs @ w
        tent = tent.reshape(self.m, self.m)
        return np.block([[weighted.T @ self.dense, cross.T], [cross, tent]])


@dataclass
class IlluminationField:
    """Smooth gain and bias of the current image relative to the desired one (module docstring).
    ``max_gain_change`` bounds ``|a|`` so that ``correct`` never divides by a value near 0.

    Far from the goal the linearised model explains little of ``I - I*`` and a smooth bias
    would absorb the low frequencies of the misregistration that drive the servo from afar, so
    each episode starts with a global gain and bias (``far="affine"``, ``AffineNormalization``),
    with the global offset since its first frame tracked from frame to frame (``far="track"``,
    ``OffsetTracker``: the photometric servo's choice, for which the moments of a far view, with
    an occluder in it, are no lighting: a gain of 1.8) or with the image as it is
    (``far="none"``) and engages
    the field once the images are aligned: their zero-mean normalised cross-correlation over the
    mask (blind to a global gain and bias) has reached ``engage_correlation`` and, with robust
    weights, these have switched to their redescending estimator (the guard's own sign that
    the misregistration is no longer large) or the correlation has reached ``sure_correlation``
    (a servo started at the goal under a lighting change, whose cost need not fall); then it
    keeps it (-1 without weights engages at once). A correlation of 0.7 alone is reached
    46 cm from the goal along the optical axis on ``paper-occlusion``, where the field takes
    the misregistration for lighting. The field then refines once the motion that the joint
    fit estimates, the norm of its twist ``(t, w)`` (m, rad), is below ``refine_motion``: the
    bias moves to ``fine_bias_nodes`` per side (0: never), fine enough to follow light spots to
    a tenth of a grey level, which a coarse field cannot and a fine one from the start would
    not survive (it takes misregistration for lighting)."""

    gain_nodes: int = 1
    bias_nodes: int = 7
    fine_bias_nodes: int = 19
    refine_motion: float = 3e-3
    smoothness: float = 0.01
    ridge: float = 1e-3
    max_gain_change: float = 0.75
    engage_correlation: float = 0.7
    sure_correlation: float = 0.9
    far: str = "affine"
    engaged: bool = field(default=False, init=False, repr=False)
    refined: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("gain_nodes", "bias_nodes", "fine_bias_nodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if self.gain_nodes == 0 and self.bias_nodes == 0:
            raise ValueError("an illumination field needs gain_nodes or bias_nodes above 0")
        if self.fine_bias_nodes and self.fine_bias_nodes <= self.bias_nodes:
            raise ValueError(
                f"fine_bias_nodes must be 0 (never refine) or above bias_nodes "
                f"({self.bias_nodes}), got {self.fine_bias_nodes!r}"
            )
        for name in ("smoothness", "ridge"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        value = self.refine_motion
        if isinstance(value, bool) or not (
            isinstance(value, int | float) and math.isfinite(value) and value > 0
        ):
            raise ValueError(f"refine_motion must be a positive number (m, rad), got {value!r}")
        if not 0 < self.max_gain_change < 1:
            raise ValueError(f"max_gain_change must be in (0, 1), got {self.max_gain_change!r}")
        value = self.engage_correlation
        if isinstance(value, bool) or not (isinstance(value, int | float) and -1 <= value <= 1):
            raise ValueError(f"engage_correlation must be in [-1, 1], got {value!r}")
        value = self.sure_correlation
        if isinstance(value, bool) or not (
            isinstance(value, int | float) and self.engage_correlation <= value <= 1
        ):
            raise ValueError(
                f"sure_correlation must be in [engage_correlation, 1] = "
                f"[{self.engage_correlation}, 1], got {value!r}"
            )
        if self.far not in FAR_NORMALIZATIONS:
            raise ValueError(
                f"far must be one of {', '.join(map(repr, FAR_NORMALIZATIONS))} (the "
                f"normalisation until the field engages), got {self.far!r}"
            )
        far = FAR_NORMALIZATIONS[self.far]
        self._far = far() if far is not None else None

    def setup(self, mask: np.ndarray, desired: np.ndarray, interaction: np.ndarray) -> None:
        """Bases over ``mask`` for the desired grey levels ``desired`` (n,) and the photometric
        interaction ``interaction`` (n, k) of the desired image; a new episode starts global."""
        self._problem = (mask, desired, interaction)
        self._build(self.bias_nodes)
        self.engaged = self.refined = False
        if self._far is not None:
            self._far.setup(mask, desired, interaction)

    def _build(self, bias_nodes: int) -> None:
        """The design, prior and zero node values for ``bias_nodes`` bias nodes per side."""
        mask, desired, interaction = self._problem
        whole = np.ones(mask.shape, bool)
        #: name -> (basis over the mask, basis over every pixel); gain first, as in the design
        self._bases = {
            name: (
                sp.csr_matrix(tent_basis(mask, nodes)),
                sp.csr_matrix(tent_basis(whole, nodes, mask)),
            )
            for name, nodes in (("gain", self.gain_nodes), ("bias", bias_nodes))
            if nodes
        }
        blocks = []
        if "gain" in self._bases:
            blocks.append(sp.diags(desired) @ self._bases["gain"][0])
        if "bias" in self._bases:
            blocks.append(self._bases["bias"][0])
        self._design = SplitDesign(interaction, sp.hstack(blocks, format="csr"))
        self._scale = self._design.scale
        self._k = interaction.shape[1]
        n = desired.size
        blocks = [np.zeros((self._k, self._k))]
        if "gain" in self._bases:
            blocks.append(membrane(self.gain_nodes) * float(np.mean(desired**2)))
        if "bias" in self._bases:
            blocks.append(membrane(bias_nodes))
        prior = self.smoothness * n * block_diag(*blocks)
        prior[self._k :, self._k :] += self.ridge * np.eye(self._design.m)
        self._prior = prior * np.outer(self._scale, self._scale)
        self._nodes = {name: np.zeros(b[0].shape[1]) for name, b in self._bases.items()}
        # the bias nodes come last: a banded block, solved as such once the grid is large
        # enough to gain by it (at 7 x 7 the dense solve is faster)
        self._bandwidth = bias_nodes + 1 if bias_nodes >= 12 else 0
        self._banded_from = self._k + self._design.m - bias_nodes**2

    def fit(self, difference: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """Estimate ``a`` and ``b`` (and the motion, kept for the refinement rule) from
        ``I - I*`` (n,) over the mask, with pixel ``weights``; returns the joint model's
        residual (n,)."""
        rhs = self._design.rmatvec(difference if weights is None else weights * difference)
        normal = self._design.gram(weights) + self._prior
        solution = (
            solve_bordered_banded(normal, rhs, self._banded_from, self._bandwidth)
            if self._bandwidth
            else np.linalg.solve(normal, rhs)
        )
        residual = difference - self._design.matvec(solution)
        unscaled = solution * self._scale
        self._motion, theta = unscaled[: self._k], unscaled[self._k :]
        for name, (basis, _) in self._bases.items():  # gain nodes first, then bias
            self._nodes[name], theta = theta[: basis.shape[1]], theta[basis.shape[1] :]
        return residual

    def estimate(
        self, current: np.ndarray, desired: np.ndarray, robust: RobustWeights | None
    ) -> dict[str, float]:
        """Estimate the lighting of the current grey levels (n, over the mask) relative to the
        desired ones: the global gain and bias until the images are aligned, the field after
        (refined once its motion estimate is small); returns diagnostics."""
        if not self.engaged:
            ncc = correlation(current, desired)
            trusted = robust is None or robust.switched or ncc >= self.sure_correlation
            if not (trusted and ncc >= self.engage_correlation):
                far = {}
                if self._far is not None:
                    far = self._far.estimate(current, desired, robust)
                return {**far, "illumination_field": 0.0, "illumination_refined": 0.0}
        relit = self.correct(current) - desired  # the last estimate: global on engaging
        self.engaged = True
        self._fit_field(current, desired, robust, relit)
        if (
            self.fine_bias_nodes
            and not self.refined
            and np.linalg.norm(self._motion) < self.refine_motion
        ):
            self.refined = True
            relit = self.correct(current) - desired
            self._build(self.fine_bias_nodes)
            self._fit_field(current, desired, robust, relit)
        return self.state()

    def _fit_field(
        self,
        current: np.ndarray,
        desired: np.ndarray,
        robust: RobustWeights | None,
        relit: np.ndarray,
    ) -> None:
        """The joint fit on the unclipped pixels; with ``robust``, started from Tukey's weights
        of ``relit`` (the image relit by the last estimate, minus the desired one, less its
        median) and reweighted three times with Tukey's weights on its own residual. A start
        from least squares would let the bias nodes under a large occluder absorb its mean,
        after which the occluder's residual is no outlier to Tukey (on the Occluded variant's
        25 % patch 0.2's ``pgm-illum`` ended 3.5-45 mm off on the four starts that reached the
        field)."""
        valid = unclipped(current)  # a clipped pixel says nothing of the lighting
        if robust is None:
            start = valid
        else:  # centred: a lighting change since the last estimate shifts every pixel alike
            centred = relit - np.median(relit[valid > 0]) if valid.any() else relit
            start = valid * robust(centred, update=False, estimator="tukey")
        residual = self.fit(current - desired, start)
        if robust is not None:
            for _ in range(3):
                weights = robust(residual, update=False, estimator="tukey")
                residual = self.fit(current - desired, weights * valid)

    def correct(self, current: np.ndarray) -> np.ndarray:
        """``(I - b) / (1 + a)`` of the current grey levels over the mask (n,)."""
        return self._apply(current, 0)

    def correct_image(self, grey: np.ndarray) -> np.ndarray:
        """The last estimate applied to every pixel of a grey image (H, W), the field beyond
        the mask extrapolated linearly from its edge cells."""
        return self._apply(grey.ravel(), 1).reshape(grey.shape)

    def _apply(self, values: np.ndarray, where: int) -> np.ndarray:
        """``(I - b) / (1 + a)`` with the bases over the mask (``where`` 0) or the image (1);
        the global normalisation before the field is engaged."""
        if not self.engaged:
            return self._far.correct(values) if self._far is not None else values
        fields = self._fields(where)
        out = values - fields["bias"] if "bias" in fields else values
        return out / (1.0 + fields["gain"]) if "gain" in fields else out

    def _fields(self, where: int) -> dict[str, np.ndarray]:
        """The gain ``a`` (clipped to ``max_gain_change``) and bias ``b`` at the mask's pixels
        (``where`` 0) or the image's (1)."""
        fields = {name: bases[where] @ self._nodes[name] for name, bases in self._bases.items()}
        if "gain" in fields:
            fields["gain"] = np.clip(fields["gain"], -self.max_gain_change, self.max_gain_change)
        return fields

    def state(self) -> dict[str, float]:
        fields = self._fields(0)
        return {
            "illumination_field": 1.0,
            "illumination_refined": float(self.refined),
            "illumination_gain": float(np.mean(fields["gain"])) if "gain" in fields else 0.0,
            "illumination_bias": float(np.mean(fields["bias"])) if "bias" in fields else 0.0,
        }
