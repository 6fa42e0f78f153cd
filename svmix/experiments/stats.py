"""Aggregate statistics for the report: interquartile mean and stratified-bootstrap CIs.

Following Agarwal et al. (2021, "Deep RL at the edge of the statistical precipice"): the IQM
is the mean of the middle 50 % of runs (robust to an outlier seed, less wasteful than the
median), and its uncertainty is a percentile bootstrap that resamples runs *within* each task
(stratified), so that a task with more seeds does not dominate the resamples. Written with
NumPy here rather than pulling in rliable for two functions.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


def iqm(x: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean of a flat sample: the mean of the middle 50 %, with fractional
    weights on the boundary points so that it is defined for any n (e.g. n = 10 keeps
    elements 3..7 fully and half of elements 2 and 8, sorted ascending and 0-based: 2.5 of
    10 trimmed from each end).

    For n divisible by 4 this is the plain mean of the sorted elements n/4 .. 3n/4 - 1,
    which is scipy.stats.trim_mean(x, 0.25).
    """
    a = np.sort(np.asarray(x, dtype=float).ravel())
    n = a.size
    if n == 0:
        return float("nan")
    lo, hi = 0.25 * n, 0.75 * n
    # Weight of element i is the length of [i, i+1) inside [lo, hi).
    idx = np.arange(n)
    w = np.clip(np.minimum(idx + 1, hi) - np.maximum(idx, lo), 0.0, 1.0)
    return float(np.sum(w * a) / np.sum(w))


def stratified_bootstrap_ci(
    groups: Sequence[Sequence[float]],
    statistic: Callable[[np.ndarray], float] = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> tuple[float, float, float]:
    """(point, low, high): `statistic` of all runs pooled, and its percentile CI.

    `groups` holds one 1-D array of run scores per task (stratum). Each bootstrap replicate
    draws len(g) runs with replacement from every group g and applies `statistic` to the
    pooled draw. Seedable: the same seed gives the same interval.
    """
    gs = [np.asarray(g, dtype=float).ravel() for g in groups]
    gs = [g for g in gs if g.size]
    if not gs:
        return float("nan"), float("nan"), float("nan")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} is invalid: must be in (0, 1)")
    point = statistic(np.concatenate(gs))
    rng = np.random.default_rng(seed)
    stats = np.empty(reps)
    for r in range(reps):
        draw = [g[rng.integers(0, g.size, g.size)] for g in gs]
        stats[r] = statistic(np.concatenate(draw))
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return float(point), float(lo), float(hi)


def mean_std(x: Sequence[float]) -> tuple[float, float, int]:
    """(mean, sample std with ddof=1, n); std is nan for a single value (no spread known)."""
    a = np.asarray([v for v in x if v is not None and np.isfinite(v)], dtype=float)
    if a.size == 0:
        return float("nan"), float("nan"), 0
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else float("nan"), int(a.size)
