"""Per-episode and aggregate metrics, with the literature's success definitions.

- Inria (latent-space direct VS papers, REFERENCES.md s. 5): converged when both the final
  translation and rotation errors fall below 10 % of the initial ones, or when they are below
  1 cm and 1 deg.
- CNS benchmark: final translation below 10 % of the initial one and rotation below 10 deg.
- Precise (this suite): below 1 mm and 0.1 deg.
- Within 1 cm and 1 deg (this suite): the natural precision of a learned image policy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats


def _ratio(final: float, initial: float) -> float:
    if initial > 0:
        return final / initial
    return 0.0 if final == 0 else math.inf


def success_inria(t0: float, r0: float, t: float, r: float) -> bool:
    """Errors in m and deg: ratios below 0.1 for both, or below 1 cm and 1 deg."""
    return (_ratio(t, t0) < 0.1 and _ratio(r, r0) < 0.1) or (t < 0.01 and r < 1.0)


def success_cns(t0: float, t: float, r: float) -> bool:
    """Final translation below 10 % of the initial one and rotation below 10 deg."""
    return _ratio(t, t0) < 0.1 and r < 10.0


def success_precise(t: float, r: float) -> bool:
    """Below 1 mm and 0.1 deg."""
    return t < 1e-3 and r < 0.1


def success_1cm(t: float, r: float) -> bool:
    """Below 1 cm and 1 deg."""
    return t < 0.01 and r < 1.0


def path_length(positions: np.ndarray) -> float:
    """Length (m) of the polyline through the camera centres (N, 3)."""
    p = np.asarray(positions, dtype=np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def velocity_smoothness(velocities: np.ndarray, dt: float) -> float:
    """RMS norm of the twist's change per second, ``sqrt(mean |v_k+1 - v_k|^2) / dt``
    (units of the twist per second; 0 for a constant command)."""
    v = np.asarray(velocities, dtype=np.float64)
    if len(v) < 2:
        return 0.0
    return float(np.sqrt(np.mean(np.sum(np.diff(v, axis=0) ** 2, axis=1))) / dt)


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its Student-t confidence interval (nan width for n < 2)."""
    x = np.asarray(values, dtype=np.float64)
    if len(x) == 0:
        return (math.nan, math.nan)
    if len(x) == 1:
        return (float(x[0]), math.nan)
    half = stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return (float(x.mean()), float(half))
