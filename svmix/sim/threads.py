"""Large batches: one compiled step over disjoint env ranges on a few Python threads.

The kernels' compiled steps take an env range (lo, hi) and release the GIL (numba
`nogil=True`), so splitting a batch over threads runs them side by side with results
identical to one serial call (envs are independent). Python threads rather than numba's
`parallel=True`: under load numba's OpenMP layer spin-waits (a parallel region cost ~8 ms on
our 2 cores with another process busy, more than a whole serial figure-eight step at
B = 1024), and `parallel=True` adds seconds of compile time to the first use.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

# Vehicle slots in a batch (B x M) from which a step is split: below, handing work to a
# thread (~20 us) costs more than it saves.
MIN_SLOTS = 8192

_pool: tuple[int, ThreadPoolExecutor, int] | None = None  # (pid, pool, size), on first use


def num_threads() -> int:
    """Threads a split step uses: the cores this process may run on (SVMIX_THREADS caps it;
    1 turns splitting off)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        n = os.cpu_count() or 1
    cap = os.environ.get("SVMIX_THREADS")
    return max(1, min(n, int(cap))) if cap else n


def should_split(num_envs: int, num_slots: int) -> bool:
    return num_envs >= 2 and num_envs * num_slots >= MIN_SLOTS and num_threads() > 1


def _workers(n: int) -> ThreadPoolExecutor:
    """n worker threads, made again in a forked child (threads do not survive a fork)."""
    global _pool
    if _pool is None or _pool[0] != os.getpid() or _pool[2] != n:
        _pool = (os.getpid(), ThreadPoolExecutor(n, "svmix-step"), n)
    return _pool[1]


def run_split(fn: Callable, num_envs: int, *args) -> None:
    """fn(lo, hi, *args) over equal env ranges, the last one on the calling thread."""
    n = min(num_threads(), num_envs)
    if n < 2:
        fn(0, num_envs, *args)
        return
    cut = [num_envs * i // n for i in range(n + 1)]
    pool = _workers(n - 1)
    jobs = [pool.submit(fn, cut[i], cut[i + 1], *args) for i in range(n - 1)]
    fn(cut[n - 1], cut[n], *args)
    for job in jobs:
        job.result()
