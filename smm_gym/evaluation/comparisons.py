"""Comparing controllers over many cells: aggregate rates with stratified-bootstrap intervals,
the probability of improvement (Agarwal et al., NeurIPS 2021), and exact paired tests.

A cell is one (env, scenario) of a suite; its episodes are Bernoulli outcomes (a success
definition). The aggregate of a controller is the mean over cells of its per-cell rates, each
cell weighing the same. Its interval resamples each cell's episodes independently
(``scipy.stats.bootstrap`` with one sample per cell: the stratified bootstrap). rliable
implements the same method for a (runs x tasks) score matrix; cells here hold different
numbers of episodes (24 shells, 10 table starts), which its matrix cannot hold.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np
from scipy import stats

Cell = tuple[str, str]
#: Bootstrap resamples and the interval's confidence.
RESAMPLES, CONFIDENCE = 2000, 0.95


def by_cell(records: list[dict[str, Any]], key: str) -> dict[Cell, np.ndarray]:
    """Outcomes (0/1) of ``key`` per (env, scenario) cell, in episode order."""
    cells: dict[Cell, list[tuple[int, bool]]] = defaultdict(list)
    for r in records:
        cells[(r["env"], r["scenario"])].append((r["episode"], bool(r[key])))
    return {c: np.array([v for _, v in sorted(rows)], float) for c, rows in sorted(cells.items())}


def aggregate(cells: dict[Cell, np.ndarray], seed: int = 0) -> tuple[float, float, float]:
    """(mean over cells of the per-cell rate, low, high): the stratified-bootstrap percentile
    interval."""
    samples = tuple(cells.values())
    if not samples or any(len(s) == 0 for s in samples):
        raise ValueError("aggregate needs at least one cell and one episode per cell")
    return _interval(samples, lambda means: sum(means) / len(means), seed)


def probability_of_improvement(
    a: dict[Cell, np.ndarray], b: dict[Cell, np.ndarray], seed: int = 0
) -> tuple[float, float, float]:
    """P(a's episode beats b's on the same cell), ties counted half, averaged over the cells both
    hold, with its stratified-bootstrap interval: per cell ``p_a (1 - p_b) + (p_a p_b +
    (1 - p_a)(1 - p_b)) / 2``, the Mann-Whitney statistic of two Bernoulli samples."""
    common = sorted(set(a) & set(b))
    if not common:
        raise ValueError("the two controllers share no cell")
    samples = tuple(x for c in common for x in (a[c], b[c]))

    def combine(means: list) -> Any:
        pairs = zip(means[0::2], means[1::2], strict=True)
        return sum(pa * (1 - pb) + 0.5 * (pa * pb + (1 - pa) * (1 - pb)) for pa, pb in pairs) / (
            len(common)
        )

    return _interval(samples, combine, seed)


def _interval(samples: tuple[np.ndarray, ...], combine, seed: int) -> tuple[float, float, float]:
    """(``combine`` of the samples' means, low, high): the percentile interval of
    ``scipy.stats.bootstrap`` resampling each sample on its own. A sample of one outcome
    repeated (a one-episode cell, a cell all solved) has no spread and is held fixed."""
    point = float(combine([s.mean() for s in samples]))
    varied = [i for i, s in enumerate(samples) if not np.all(s == s[0])]
    if not varied:
        return point, point, point

    def statistic(*resampled: np.ndarray, axis: int = -1) -> np.ndarray:
        means: list = [float(s.mean()) for s in samples]
        for i, cell in zip(varied, resampled, strict=True):
            means[i] = cell.mean(axis=axis)
        return combine(means)

    result = stats.bootstrap(
        [samples[i] for i in varied],
        statistic,
        n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)


def mcnemar(a: np.ndarray, b: np.ndarray) -> tuple[int, int, float]:
    """Exact McNemar test of two controllers on the same episodes (paired 0/1 outcomes): the
    discordant counts (a only, b only) and the two-sided binomial p-value."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes must have one shape, got {a.shape} and {b.shape}")
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    if only_a + only_b == 0:
        return 0, 0, 1.0
    return only_a, only_b, float(stats.binomtest(only_a, only_a + only_b, 0.5).pvalue)
