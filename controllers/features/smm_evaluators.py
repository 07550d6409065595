"""Evaluators of a per-pixel Student's t mixture on the pixel grid: direct and low-rank FFT.

The mixture (seed paper eq:gen_smm) puts one bivariate t component (eq:mul_t_dist, d = 2) on
every pixel ``x_i``, with a scale matrix ``s_i I`` (px^2), ``nu_i`` degrees of freedom and an
unnormalized weight ``w_i``, all functions of the pixel's 8-bit grey level ``g_i`` only:

    S(x) = (1/Z) sum_i w_i phi(x; x_i, s_i I, nu_i),   Z = sum_i w_i,
    phi  = Gamma((nu+2)/2) / (Gamma(nu/2) pi nu s) * (1 + |x - x_i|^2 / (nu s))^(-(nu+2)/2).

``direct_mixture`` sums over every pair of pixels (O(n^2), chunked to bound memory): the
reference. ``LowRankMixture`` uses the fact that a component's shape depends on its grey level
only: the bank ``K[g, rho] = w_g phi_g(rho)`` (rho = squared distance) is numerically low rank,
``K ~= sum_k a_k(g) b_k(rho)``, so ``S = (1/Z) sum_k (a_k[I] * b_k)`` is a handful of FFT
convolutions with kernels spanning the whole image (exact linear convolution, no truncation).
The rank is chosen so that the bank is reproduced to ``tolerance`` relative to the largest
value of each column, and ``error_bound`` turns that into a rigorous per-pixel bound on the
relative error of ``S``. Gradients use the analytic kernel slope, factorized on the same
grey-level basis so that they reuse the value's forward transforms.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
import scipy.fft
from numpy.typing import NDArray
from scipy.special import gammaln

from smm_gym.controllers.features.ccs_products import kernel_scales, scale_accumulate, turn_by_i

LEVELS = 256  # 8-bit grey levels


@dataclass(frozen=True)
class ComponentBank:
    """Per-grey-level component parameters: weight ``w_g``, scale ``s_g`` (px^2), dof ``nu_g``."""

    weight: NDArray[np.float64]
    scale: NDArray[np.float64]
    dof: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("weight", "scale", "dof"):
            value = getattr(self, name)
            if value.shape != (LEVELS,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be {LEVELS} finite values, one per grey level")
        if np.any(self.weight < 0) or not np.any(self.weight > 0):
            raise ValueError("component weights must be >= 0 and not all zero")
        if np.any(self.scale <= 0) or np.any(self.dof <= 0):
            raise ValueError("component scales and degrees of freedom must be positive")

    @cached_property
    def log_norm(self) -> NDArray[np.float64]:
        """log of ``w_g Gamma((nu+2)/2) / (Gamma(nu/2) pi nu s)`` (-inf for zero weights)."""
        with np.errstate(divide="ignore"):
            log_w = np.log(self.weight)
        nu, s = self.dof, self.scale
        return log_w + gammaln((nu + 2) / 2) - gammaln(nu / 2) - np.log(np.pi * nu * s)

    def kernel(self, rho: NDArray[np.float64]) -> NDArray[np.float64]:
        """``w_g phi_g(rho)``, shape (256, len(rho)), for squared distances ``rho`` (px^2)."""
        a, e = self._shape_terms()
        return np.exp(self.log_norm[:, None] - e[:, None] * np.log1p(rho[None, :] * a[:, None]))

    def slope(self, rho: NDArray[np.float64]) -> NDArray[np.float64]:
        """``d(w_g phi_g)/d rho``, shape (256, len(rho)); the gradient is ``2 (x - x_i) slope``."""
        a, e = self._shape_terms()
        t = np.log1p(rho[None, :] * a[:, None])
        return -np.exp(self.log_norm[:, None] - (e[:, None] + 1) * t) * (e * a)[:, None]

    def _shape_terms(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return 1.0 / (self.dof * self.scale), (self.dof + 2) / 2


def _scales(kernel: NDArray[np.float64], odd: bool, dtype: type) -> NDArray[np.floating]:
    """The product factors of an even (odd) real kernel's CCS-packed spectrum, in ``dtype``."""
    return kernel_scales(cv2.dft(kernel), odd).astype(dtype)


def direct_mixture(
    image: NDArray[np.uint8],
    bank: ComponentBank,
    gradient: bool = False,
    support_radius: float | None = None,
    chunk: int = 256,
) -> tuple[NDArray[np.float64], ...]:
    """``S`` (H, W) and, with ``gradient``, ``(dS/du, dS/dv)`` by the direct sum over pixel
    pairs (those within ``support_radius`` px if given); memory stays at ``chunk x n``."""
    reach2 = np.inf if support_radius is None else float(support_radius) ** 2
    h, w = image.shape
    grey = image.ravel()
    v_idx, u_idx = np.divmod(np.arange(h * w), w)
    sources = bank.weight[grey] > 0
    su, sv, sg = u_idx[sources].astype(np.float64), v_idx[sources].astype(np.float64), grey[sources]
    log_c = bank.log_norm[sg]
    a = 1.0 / (bank.dof * bank.scale)[sg]
    e = (bank.dof[sg] + 2) / 2
    total = bank.weight[grey].sum()
    out = [np.empty(h * w) for _ in range(3 if gradient else 1)]
    for start in range(0, h * w, chunk):
        tu = u_idx[start : start + chunk, None].astype(np.float64)
        tv = v_idx[start : start + chunk, None].astype(np.float64)
        du, dv = tu - su, tv - sv
        rho = du * du + dv * dv
        t = np.log1p(rho * a)
        k = np.where(rho <= reach2, np.exp(log_c - e * t), 0.0)
        out[0][start : start + chunk] = k.sum(axis=1) / total
        if gradient:
            slope2 = -2.0 * k * (e * a) * np.exp(-t)  # 2 d(w phi)/d rho
            out[1][start : start + chunk] = (slope2 * du).sum(axis=1) / total
            out[2][start : start + chunk] = (slope2 * dv).sum(axis=1) / total
    return tuple(o.reshape(h, w) for o in out)


#: A term runs in float32 when its estimated rounding there, ``u32 log2(N)`` of its worst-case
#: magnitude (``max |a_k| sum |b_k|``) relative to the leading term's, is at most this share of
#: the bank tolerance: the share leaves room for ``S``'s range over an image (its least value
#: is 1-2 % of its largest on photographs). At the default tolerance 1e-7 the leading 4-5 of
#: 14-15 terms stay in float64, and the largest error against the direct sum is unchanged on
#: camera, astronaut and coffee at 2, 1 and 0.5 px (docs/controllers.md).
ROUNDING_SHARE = 0.03
#: float32's unit roundoff
U32 = float(np.finfo(np.float32).eps) / 2


@dataclass(frozen=True)
class _Terms:
    """Terms of one precision: grey-level factors ``a`` (r, 256) as look-up tables, and the
    factors (``kernel_scales``) of the CCS-packed spectra of their value kernels (r, 1, ny,
    nx; even: real spectra) and gradient kernels (r, 2, ny, nx: u then v; odd: imaginary)."""

    levels: NDArray[np.floating]
    value: NDArray[np.floating]
    gradient: NDArray[np.floating]


@dataclass(frozen=True)
class _Factors:
    """The terms in float64 and in float32 (either may be empty), the residuals (value, slope)
    of the bank relative to each column's maximum, and the estimated float32 rounding of the
    unnormalised value (``U32 log2(N)`` times the float32 terms' worst-case magnitudes)."""

    terms: tuple[_Terms, _Terms]
    residual: tuple[float, float]
    rounding: float

    @property
    def rank(self) -> int:
        return sum(len(t.levels) for t in self.terms)


class LowRankMixture:
    """Fast exact evaluator of the mixture for images of one shape (H, W).

    ``tolerance`` bounds, for every grey level and squared distance, the bank's truncation error
    relative to the largest component value at that distance; ``max_rank`` caps the rank.
    ``support_radius`` (px) cuts the components off beyond that distance (a variant of the
    model, evaluated exactly; the direct sum takes the same argument): the FFTs shrink from
    ``(2H - 1) x (2W - 1)`` to ``(H + R) x (W + R)``. With ``dtype=np.float64`` the terms
    whose float32 rounding is negligible (``ROUNDING_SHARE``) are transformed in float32;
    ``dtype=np.float32`` transforms every term in float32 (about 1e-6 of the largest value).
    Products are summed and inverted in float64.
    """

    def __init__(
        self,
        bank: ComponentBank,
        shape: tuple[int, int],
        tolerance: float = 1e-7,
        max_rank: int = 40,
        dtype: type = np.float64,
        support_radius: float | None = None,
    ) -> None:
        if not 0 < tolerance < 1:
            raise ValueError(f"tolerance must be in (0, 1), got {tolerance!r}")
        if dtype not in (np.float64, np.float32):
            raise ValueError(f"dtype must be np.float64 or np.float32, got {dtype!r}")
        if support_radius is not None and not support_radius >= 1:
            raise ValueError(f"support_radius must be >= 1 px or None, got {support_radius!r}")
        self.bank, self.shape, self.tolerance, self.dtype = bank, shape, tolerance, dtype
        h, w = shape
        reach = (
            (h - 1, w - 1)
            if support_radius is None
            else (min(h - 1, int(support_radius)), min(w - 1, int(support_radius)))
        )
        # circular size N >= H + reach: offsets |d| <= reach never alias with |x - i| < H
        self._fft_shape = (
            cv2.getOptimalDFTSize(h + reach[0]),
            cv2.getOptimalDFTSize(w + reach[1]),
        )
        ny, nx = self._fft_shape
        dy = np.arange(ny)
        dy = np.where(dy <= reach[0], dy, dy - ny)
        dx = np.arange(nx)
        dx = np.where(dx <= reach[1], dx, dx - nx)
        self._dx, self._dy = np.meshgrid(dx.astype(np.float64), dy.astype(np.float64))
        rho = self._dx**2 + self._dy**2
        outside = (np.abs(self._dx) > reach[1]) | (np.abs(self._dy) > reach[0])
        if support_radius is not None:
            outside |= rho > float(support_radius) ** 2
        rho_unique, self._rho_index = np.unique(rho[~outside], return_inverse=True)
        self._inside = ~outside
        self.factors = self._factorize(bank.kernel(rho_unique), bank.slope(rho_unique), max_rank)
        self._padded = tuple(np.zeros(self._fft_shape, d) for d in (np.float64, np.float32))
        #: the last image, its level images' DFTs and its convolutions so far (by kernel set)
        self._last: tuple[NDArray[np.uint8], list, dict[str, NDArray[np.float64]]] | None = None

    @property
    def rank(self) -> int:
        """Rank of the factorization (one forward DFT per level image)."""
        return self.factors.rank

    @property
    def single_terms(self) -> int:
        """How many of the terms are transformed in float32."""
        return len(self.factors.terms[1].levels)

    def _factorize(
        self, value: NDArray[np.float64], slope: NDArray[np.float64], max_rank: int
    ) -> _Factors:
        """Rank-r factors with ``max |bank - a b| / column max <= tolerance`` for the value
        bank and the slope bank with the same grey-level factors ``a`` (so that the gradient
        reuses the value's forward DFTs): ``a`` comes from the SVD of a sample of both banks'
        columns (dense near zero distance, log-spaced beyond), the kernels by projecting every
        column, and the residual is checked on all."""
        relatives, maxima = [], []
        for bank in (value, slope):
            # distances where every component underflows to 0 (light tails, nu ~ 1e6) stay 0
            column_max = np.abs(bank).max(axis=0)
            maxima.append(np.where(column_max > 0, column_max, 1.0))
            relatives.append(bank / maxima[-1])
        n = value.shape[1]
        sample = np.unique(
            np.concatenate([np.arange(min(n, 400)), np.geomspace(1, n - 1, 2000).astype(int)])
        )
        sampled = np.hstack([r[:, sample] for r in relatives])
        u = np.linalg.svd(sampled, full_matrices=False)[0]
        top = min(max_rank, u.shape[1])
        first = 1  # the smallest rank that meets the tolerance on the sample, then on all columns
        while first < top:
            levels = u[:, :first]
            if np.abs(sampled - levels @ (levels.T @ sampled)).max() <= self.tolerance:
                break
            first += 1
        residual = (np.inf, np.inf)
        for rank in range(first, top + 1):
            levels = u[:, :rank]
            coefficients = [levels.T @ r for r in relatives]
            residual = tuple(
                float(np.abs(r - levels @ c).max())
                for r, c in zip(relatives, coefficients, strict=True)
            )
            if max(residual) <= self.tolerance:
                break
        else:
            raise ValueError(
                f"the component bank needs more than rank {max_rank} for "
                f"tolerance {self.tolerance:g} (residual {max(residual):.2e})"
            )
        value_basis, slope_basis = (c * m for c, m in zip(coefficients, maxima, strict=True))
        levels = u[:, :rank].T
        value_grids = np.array([self._on_grid(b) for b in value_basis])[:, None]
        gradient_grids = np.array(  # gradient kernels 2 dx b(rho) and 2 dy b(rho)
            [[2 * d * self._on_grid(b) for d in (self._dx, self._dy)] for b in slope_basis]
        )
        # worst-case magnitudes max |a_k| sum |b_k| of each term, relative to the leading one's
        magnitude = np.abs(levels).max(axis=1)[:, None] * np.stack(
            [np.abs(value_grids).sum(axis=(1, 2, 3)), np.abs(gradient_grids).sum(axis=(1, 2, 3))],
            axis=1,
        )
        rounding = U32 * np.log2(value_grids[0, 0].size)
        single = (rounding * (magnitude / magnitude[0]).max(axis=1)) <= (
            ROUNDING_SHARE * self.tolerance
        )
        if self.dtype == np.float32:
            single[:] = True
        terms = tuple(
            _Terms(
                np.ascontiguousarray(levels[chosen], dtype=dtype),
                np.array([[_scales(k, False, dtype) for k in ks] for ks in value_grids[chosen]]),
                np.array([[_scales(k, True, dtype) for k in ks] for ks in gradient_grids[chosen]]),
            )
            for chosen, dtype in ((~single, np.float64), (single, np.float32))
        )
        return _Factors(terms, residual, float(rounding * magnitude[single, 0].sum()))

    def _on_grid(self, kernel: NDArray[np.float64]) -> NDArray[np.float64]:
        """A radial kernel given per unique squared distance, on the circular DFT grid."""
        grid = np.zeros(self._fft_shape)
        grid[self._inside] = kernel[self._rho_index]
        return grid

    def _forward(
        self, image: NDArray[np.uint8]
    ) -> tuple[list[NDArray[np.floating]], dict[str, NDArray[np.float64]]]:
        """DFTs of the level images ``a_k[I]`` of each precision (skipping the zero rows) and
        the convolutions done so far, kept for the last image: the gradient of the image just
        evaluated costs its products only, and the same value asked twice costs nothing."""
        if self._last is not None and np.array_equal(self._last[0], image):
            return self._last[1], self._last[2]
        h, w = self.shape
        spectra = []
        for terms, padded in zip(self.factors.terms, self._padded, strict=True):
            out = np.empty((len(terms.levels), *self._fft_shape), padded.dtype)
            for lut, spectrum in zip(terms.levels, out, strict=True):
                padded[:h, :w] = cv2.LUT(image, lut)
                cv2.dft(padded, dst=spectrum, nonzeroRows=h)
            spectra.append(out)
        self._last = (image.copy(), spectra, {})
        return spectra, self._last[2]

    def _convolve(self, image: NDArray[np.uint8], kind: str) -> NDArray[np.float64]:
        """Linear convolutions of the level images with their ``kind`` kernels (``"value"``:
        one output, ``"gradient"``: two), the products summed in the frequency domain in
        float64 (``scale_accumulate``), one inverse per output over the image's rows only.
        The result is kept for the last image (read only: callers divide it into a new
        array)."""
        spectra, done = self._forward(image)
        if kind in done:
            return done[kind]
        h, w = self.shape
        outputs = 1 if kind == "value" else 2
        total = np.zeros((outputs, *self._fft_shape))
        for terms, spectrum in zip(self.factors.terms, spectra, strict=True):
            if len(spectrum):
                scale_accumulate(spectrum, getattr(terms, kind), total)
        if kind == "gradient":  # the odd kernels' spectra are imaginary
            total = np.array([turn_by_i(t) for t in total])
        flags = cv2.DFT_INVERSE | cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE
        inverse = [cv2.dft(t, flags=flags, nonzeroRows=h)[:h, :w] for t in total]
        done[kind] = result = np.stack(inverse)
        return result

    def _check(self, image: NDArray[np.uint8]) -> float:
        if image.shape != self.shape or image.dtype != np.uint8:
            raise ValueError(
                f"image must be uint8 of shape {self.shape}, got {image.dtype} {image.shape}"
            )
        total = float(self.bank.weight[image].sum())
        if total <= 0:
            raise ValueError("the image has no pixel of non-zero mixture weight (all black?)")
        return total

    def evaluate(self, image: NDArray[np.uint8], total: float | None = None) -> NDArray[np.float64]:
        """``S`` (H, W) of a uint8 grey image, divided by ``total`` if given (else by the
        image's own total weight ``Z``, eq:gen_smm)."""
        total = self._normaliser(image, total)
        return self._convolve(image, "value")[0] / total

    def gradient(
        self, image: NDArray[np.uint8], total: float | None = None
    ) -> tuple[NDArray[np.float64], ...]:
        """``(dS/du, dS/dv)`` (each H, W) of a uint8 grey image, normalised as ``evaluate``."""
        total = self._normaliser(image, total)
        grad = self._convolve(image, "gradient") / total
        return grad[0], grad[1]

    def _normaliser(self, image: NDArray[np.uint8], total: float | None) -> float:
        own = self._check(image)
        if total is None:
            return own
        if not (np.isfinite(total) and total > 0):
            raise ValueError(f"total must be a positive total weight, got {total!r}")
        return float(total)

    def error_bound(self, image: NDArray[np.uint8]) -> NDArray[np.float64]:
        """Per-pixel bound on ``|S_fast - S| / S`` from the bank truncation, plus the estimated
        rounding of the float32 terms (float64 FFT rounding, about 1e-15 of the largest value,
        aside)."""
        values = self.evaluate(image)
        h, w = self.shape
        bank = self.bank.kernel(
            np.unique(self._dx[self._inside] ** 2 + self._dy[self._inside] ** 2)
        )
        column_max = np.abs(bank).max(axis=0)
        kernel = np.zeros(self._fft_shape)
        kernel[self._inside] = column_max[self._rho_index]
        mask = np.zeros(self._fft_shape)
        mask[:h, :w] = self.bank.weight[image] > 0
        envelope = scipy.fft.irfft2(
            scipy.fft.rfft2(mask) * scipy.fft.rfft2(kernel), s=self._fft_shape
        )[:h, :w]
        total = float(self.bank.weight[image].sum())
        truncation = self.factors.residual[0] * envelope
        return (truncation + self.factors.rounding) / (total * values)
