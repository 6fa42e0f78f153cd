"""Where Flow places its initial vehicles at reset: the walk of its "uniform" start,
reproduced from Flow's last commit (the facts of flow/core/kernel/network/base.py
`gen_even_start_pos`). Each family lays out its own edge starts for it
(svmix.scenarios.figure_eight.start, svmix.scenarios.merge.start).
"""

from __future__ import annotations

FLOW_VEHICLE_LENGTH_M = 5.0


def even_walk(starts: list[tuple[str, float]], is_internal: set[str], n: int,
               non_internal: float) -> list[tuple[str, float]]:
    """`gen_even_start_pos`'s walk: n vehicles, (length - n vehicle lengths) / n apart plus a
    vehicle length, from 0 over Flow's sorted edge starts; one that falls on a junction
    (an internal edge) moves to the start of the next entry."""
    increment = (non_internal - n * FLOW_VEHICLE_LENGTH_M) / n
    out, x = [], 0.0
    for _ in range(n):
        k = max(i for i, (_, s0) in enumerate(starts) if s0 <= x + 1e-12)
        pos = x - starts[k][1]
        while starts[k][0] in is_internal:  # on a junction: the next entry's start
            k = (k + 1) % len(starts)
            x, pos = starts[k][1], 0.0
        out.append((starts[k][0], pos))
        x = (x + increment + FLOW_VEHICLE_LENGTH_M) % non_internal
    return out
