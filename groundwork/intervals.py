"""The mean of repeated measurements (episode returns) with its Student-t confidence interval."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class MeanInterval:
    n: int
    mean: float
    low: float  # the interval's ends (NaN for a single value)
    high: float

    def describe(self) -> str:
        return f"{self.mean:.4g} (95% CI {self.low:.4g} to {self.high:.4g})"


def mean_interval(values: Sequence[float] | np.ndarray, level: float = 0.95) -> MeanInterval:
    """The mean of ``values`` and its ``level`` Student-t interval."""
    a = np.asarray(values, dtype=float)
    n, mean = len(a), float(np.mean(a))
    half = (
        float(stats.t.ppf(0.5 + level / 2, n - 1) * np.std(a, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    )
    return MeanInterval(n, mean, mean - half, mean + half)
