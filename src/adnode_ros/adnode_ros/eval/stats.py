"""Summary statistics of episode results: mean ± std and the paired bootstrap.

Runs are paired by seed (every model meets the same start, field and warm-up actions for a
seed), so the difference between two models is estimated from per-seed differences:
resample the seeds with replacement, take the mean difference of each resample, and report
the percentile interval.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

BOOTSTRAP_RESAMPLES = 10_000
CONFIDENCE = 0.95
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class Summary:
    """mean, std (population, ddof 0) and count n of a list of values."""

    mean: float
    std: float
    n: int


def summarize(values: Sequence[float]) -> Summary:
    """Mean ± std of ``values``; NaN mean and std when empty."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return Summary(float("nan"), float("nan"), 0)
    return Summary(float(v.mean()), float(v.std()), int(v.size))


@dataclass(frozen=True)
class PairedDifference:
    """Mean of a − b over the n shared seeds and its bootstrap interval [low, high]."""

    mean: float
    low: float
    high: float
    n: int

    @property
    def excludes_zero(self) -> bool:
        return self.low > 0.0 or self.high < 0.0


def paired_bootstrap(a: Mapping[int, float], b: Mapping[int, float],
                     resamples: int = BOOTSTRAP_RESAMPLES, confidence: float = CONFIDENCE,
                     seed: int = BOOTSTRAP_SEED) -> PairedDifference | None:
    """Bootstrap interval of mean(a − b) over the seeds both hold ({seed: value}); None
    when they share no seed. NaN values drop their pair."""
    seeds = sorted(s for s in set(a) & set(b) if np.isfinite(a[s]) and np.isfinite(b[s]))
    if not seeds:
        return None
    diff = np.array([a[s] - b[s] for s in seeds], dtype=float)
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), size=(resamples, len(diff)))].mean(axis=1)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return PairedDifference(float(diff.mean()), float(low), float(high), len(diff))
