"""Compiled pieces of VecEnv.step shared by the fused fast paths (fast_figure_eight,
fast_merge): the episode bookkeeping (step counters, returns, done flags) and the action
check, with the element-wise operations of VecEnv's NumPy version but without its
half-dozen array calls per step (at B = 1 their dispatch cost more than the simulation)."""

from __future__ import annotations

import math
import os

from numba import njit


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


def cache_depends_on(dispatcher, *modules) -> None:
    """Make numba's on-disk cache of `dispatcher` also go stale when `modules` change.

    numba keys a cached function on its own source file only, but a fused step compiles the
    kernel's step (other files) into itself: without this, editing the kernel would leave
    the fused VecEnv step running the old dynamics from the cache. Call before the first
    call. (numba's private cache attributes; if they change, the cache keeps numba's own
    key, as for every other compiled function here.)"""
    stamps = tuple((os.path.basename(m.__file__), os.stat(m.__file__).st_mtime,
                    os.stat(m.__file__).st_size) for m in modules)
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is not None and hasattr(cache_file, "_source_stamp"):
        cache_file._source_stamp = (cache_file._source_stamp, stamps)
