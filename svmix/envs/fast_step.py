"""Compiled pieces of VecEnv.step shared by the fused fast paths (fast_figure_eight,
fast_merge): the episode bookkeeping (step counters, returns, done flags) and the action
check, with the element-wise operations of VecEnv's NumPy version but without its
half-dozen array calls per step (at B = 1 their dispatch cost more than the simulation)."""

from __future__ import annotations

import math

from numba import njit

from ..sim.jit_cache import cache_depends_on  # noqa: F401  (re-exported for the fused steps)


@njit(cache=True, inline="always")
def count_episode_ends(t, acc, horizon, reward, mean_speed, terminated, truncated):
    """t += 1; truncated = (t >= horizon) & ~terminated; acc[0] (return) += reward;
    acc[1] (speed sum) += mean_speed. Returns how many envs ended (terminated | truncated)."""
    n = 0
    for b in range(t.shape[0]):
        t[b] += 1
        tr = t[b] >= horizon and not terminated[b]
        truncated[b] = tr
        acc[0, b] += reward[b]
        acc[1, b] += mean_speed[b]
        if tr or terminated[b]:
            n += 1
    return n


@njit(cache=True)
def all_finite(a):
    """No NaN or infinity in the 2-D array a."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not math.isfinite(a[i, j]):
                return False
    return True
