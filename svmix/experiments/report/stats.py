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


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y): the chance that a run of X scores higher than a run of Y, ties counting 1/2
    (the Mann-Whitney U statistic over all len(x)·len(y) pairs, divided by that count), as
    rliable / marl-eval define it for one task. nan when either side has no runs."""
    a = np.asarray(x, dtype=float).ravel()
    b = np.asarray(y, dtype=float).ravel()
    if a.size == 0 or b.size == 0:
        return float("nan")
    diff = a[:, None] - b[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def two_sample_bootstrap_ci(
    x: Sequence[float], y: Sequence[float],
    statistic: Callable[[np.ndarray, np.ndarray], float],
    reps: int = 2000, confidence: float = 0.95, seed: int | None = 0,
) -> tuple[float, float, float]:
    """(point, low, high) of statistic(x, y) with a percentile CI from a bootstrap that is
    stratified by method: each replicate redraws len(x) runs of x and len(y) runs of y, with
    replacement, each from its own method. Seedable."""
    a = np.asarray(x, dtype=float).ravel()
    b = np.asarray(y, dtype=float).ravel()
    if a.size == 0 or b.size == 0:
        return float("nan"), float("nan"), float("nan")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} is invalid: must be in (0, 1)")
    rng = np.random.default_rng(seed)
    stats = np.array([statistic(a[rng.integers(0, a.size, a.size)],
                                b[rng.integers(0, b.size, b.size)]) for _ in range(reps)])
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return float(statistic(a, b)), float(lo), float(hi)


def probability_of_improvement_ci(x: Sequence[float], y: Sequence[float], reps: int = 2000,
                                  confidence: float = 0.95, seed: int | None = 0
                                  ) -> tuple[float, float, float]:
    """P(X > Y) and its stratified-bootstrap percentile CI (runs resampled per method)."""
    return two_sample_bootstrap_ci(x, y, probability_of_improvement, reps, confidence, seed)


def std_difference_ci(x: Sequence[float], y: Sequence[float], reps: int = 2000,
                      confidence: float = 0.95, seed: int | None = 0
                      ) -> tuple[float, float, float]:
    """std(X) - std(Y) across runs (ddof=1; negative: X has the smaller spread) and its
    stratified-bootstrap CI; nan when a side has fewer than two runs."""
    if min(np.size(x), np.size(y)) < 2:
        return float("nan"), float("nan"), float("nan")
    return two_sample_bootstrap_ci(x, y, lambda a, b: float(a.std(ddof=1) - b.std(ddof=1)),
                                   reps, confidence, seed)


def kruskal_wallis_h(groups: Sequence[Sequence[float]]) -> float:
    """The Kruskal-Wallis H statistic of k groups, with the usual correction for ties (mid
    ranks); 0 when every value is equal (nothing to tell the groups apart)."""
    gs = [np.asarray(g, dtype=float).ravel() for g in groups]
    allv = np.concatenate(gs)
    n = allv.size
    ranks = _mid_ranks(allv)
    h, start = 0.0, 0
    for g in gs:
        r = ranks[start:start + g.size]
        start += g.size
        h += r.sum() ** 2 / g.size
    h = 12.0 / (n * (n + 1)) * h - 3.0 * (n + 1)
    _, counts = np.unique(allv, return_counts=True)
    ties = 1.0 - float(np.sum(counts ** 3 - counts)) / (n ** 3 - n)
    return float(h / ties) if ties > 0 else 0.0


def _mid_ranks(a: np.ndarray) -> np.ndarray:
    order = np.argsort(a, kind="mergesort")
    ranks = np.empty(a.size)
    ranks[order] = np.arange(1, a.size + 1)
    for v in np.unique(a):  # tied values share the mean of their ranks
        m = a == v
        ranks[m] = ranks[m].mean()
    return ranks


def kruskal_wallis_permutation(groups: Sequence[Sequence[float]], reps: int = 2000,
                               seed: int | None = 0) -> tuple[float, float]:
    """(H, p): H and its permutation p-value, the share of random relabellings of the runs
    (group sizes kept) whose H is at least the observed one, counting the observed labelling
    ((1 + hits) / (1 + reps), never 0). Exact enough for 5 runs per group, where the
    chi-square approximation is poor, and needs no scipy."""
    gs = [np.asarray(g, dtype=float).ravel() for g in groups]
    gs = [g for g in gs if g.size]
    if len(gs) < 2:
        raise ValueError(f"a Kruskal-Wallis test needs at least 2 non-empty groups, got "
                         f"{len(gs)}")
    h = kruskal_wallis_h(gs)
    allv = np.concatenate(gs)
    cuts = np.cumsum([g.size for g in gs])[:-1]
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(reps):
        perm = np.split(rng.permutation(allv), cuts)
        hits += kruskal_wallis_h(perm) >= h - 1e-12
    return h, (1 + hits) / (1 + reps)
