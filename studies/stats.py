"""Aggregate statistics across seeds, following rliable's conventions (Agarwal et al., 2021).

Scores come grouped by task (one array of per-seed scores per env).  Confidence
intervals are percentile intervals of a *stratified* bootstrap: each replicate resamples
seeds with replacement within every task separately, so each task keeps its weight.
With one task this is the ordinary bootstrap over seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats

REPLICATES = 2000


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the scores."""
    return float(stats.trim_mean(np.asarray(scores, dtype=float), 0.25))


def stratified_bootstrap(
    tasks: Sequence[np.ndarray],
    statistic: Callable,
    *,
    replicates: int = REPLICATES,
    seed: int = 0,
    level: float = 0.95,
    pooled: bool = True,
) -> tuple[float, float]:
    """The ``level`` percentile interval of ``statistic`` over the pooled scores of ``tasks``
    (``pooled=False``: ``statistic`` takes the list of resampled tasks, each kept apart)."""
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(t, dtype=float) for t in tasks if len(t)]
    if not arrays:
        return float("nan"), float("nan")
    values = np.empty(replicates)
    for r in range(replicates):
        picked = [a[rng.integers(0, len(a), len(a))] for a in arrays]
        values[r] = statistic(np.concatenate(picked) if pooled else picked)
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(values, [tail, 100 - tail])
    return float(low), float(high)


def bootstrap_mean_band(
    curves: np.ndarray, *, replicates: int = REPLICATES, seed: int = 0, level: float = 0.95
) -> tuple[np.ndarray, np.ndarray]:
    """Pointwise interval of the mean of ``curves [S, T]`` (seeds x points), for curve bands."""
    rng = np.random.default_rng(seed)
    s = curves.shape[0]
    picks = rng.integers(0, s, (replicates, s))  # [R, S]
    means = curves[picks].mean(1)  # [R, T]
    tail = (1 - level) / 2 * 100
    return np.percentile(means, tail, axis=0), np.percentile(means, 100 - tail, axis=0)


def probability_of_improvement(x: Sequence[np.ndarray], y: Sequence[np.ndarray]) -> float:
    """P(X > Y): for each task the chance a random run of X scores above one of Y (ties
    count half; the Mann-Whitney U statistic over n*m), averaged over tasks."""
    per_task = []
    for a, b in zip(x, y):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if len(a) and len(b):
            per_task.append(float(((a[:, None] > b[None, :]) + 0.5 * (a[:, None] == b[None, :])).mean()))
    return float(np.mean(per_task)) if per_task else float("nan")


def probability_of_improvement_interval(
    x: Sequence[np.ndarray],
    y: Sequence[np.ndarray],
    *,
    replicates: int = REPLICATES,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float, float]:
    """The ``level`` percentile interval of P(X > Y), as rliable gives it: each replicate
    resamples X's and Y's runs with replacement, separately within every task."""
    rng = np.random.default_rng(seed)
    pairs = [
        (np.asarray(a, dtype=float), np.asarray(b, dtype=float)) for a, b in zip(x, y) if len(a) and len(b)
    ]
    if not pairs:
        return float("nan"), float("nan")
    values = np.empty(replicates)
    for r in range(replicates):
        values[r] = probability_of_improvement(
            [a[rng.integers(0, len(a), len(a))] for a, _ in pairs],
            [b[rng.integers(0, len(b), len(b))] for _, b in pairs],
        )
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(values, [tail, 100 - tail])
    return float(low), float(high)


def improvement_percent(new: float, base: float) -> float:
    """The paper's headline measure: how much higher ``new`` is than ``base``, in percent of |base|."""
    if base == 0:
        return float("nan")
    return 100.0 * (new - base) / abs(base)
