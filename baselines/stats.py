"""Confidence intervals over seeded draws, one implementation for every report."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

BOOTSTRAP_RESAMPLES = 10_000


def bootstrap_ci(values: ArrayLike, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap CI of the mean of ``values`` (seeded, so reproducible)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return float(values.mean()), float(values.mean())
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(BOOTSTRAP_RESAMPLES, values.size), replace=True).mean(axis=1)
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(means, [tail, 100 - tail])
    return float(low), float(high)


def t_half_width(values: ArrayLike, level: float = 0.95) -> float:
    """Half-width of the Student-t confidence interval of the mean (0 for one value)."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return 0.0
    return float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
