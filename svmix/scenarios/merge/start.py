"""Flow's "uniform" start for the merge's initial humans, reproduced from Flow's last commit
(the facts of flow/core/kernel/network/base.py `gen_even_start_pos` and
flow/networks/merge.py), as (edge, position on it) per vehicle.
"""

from __future__ import annotations

from ...sim.flow_start import even_walk
from .params import Merge


def flow_merge_start(sc: Merge) -> list[tuple[str, float]]:
    """Flow's "uniform" start for the merge's `sc.initial_humans` vehicles (Flow's merge
    benchmarks: 5 humans at rest), as (edge, front position on it), in the order Flow places
    them.

    `gen_even_start_pos` with the default InitialConfig spreads them over every edge, the
    ramp's included (merge1: 900 m less five vehicle lengths, 175 m apart), walking Flow's
    own edge starts (flow/networks/merge.py: 0.1 m after the first edge, 22.6 m for the merge
    junction, 0.1 m before the ramp's second edge) and moving a vehicle that falls on a
    junction to the start of the next edge. On merge1 that is inflow_highway 0, left 79.9,
    259.9 and 439.9, and center 97.4: the first stands at the very entry, and the last is
    about to leave."""
    n = sc.initial_humans
    if n == 0:
        return []
    a, pre, post = sc.main_inflow_edge_m, sc.pre_merge_m, sc.post_merge_m
    ra = sc.ramp_inflow_edge_m
    edges = [("inflow_highway", 0.0), ("left", a + 0.1), ("center", a + pre + 22.6),
             ("inflow_merge", a + pre + post + 22.6), ("bottom", a + ra + pre + post + 22.7)]
    internal = [(":left", a), (":center", a + pre + 0.1), (":bottom", a + ra + pre + post + 22.6)]
    starts = sorted(edges + internal, key=lambda e: e[1])
    non_internal = a + pre + post + ra + sc.ramp_m  # room for n: Merge checks initial_humans
    return even_walk(starts, {name for name, _ in internal}, n, non_internal)
