"""Where Flow places its initial vehicles at reset: its "uniform" start, reproduced from
Flow's last commit (the facts of flow/core/kernel/network/base.py `gen_even_start_pos`,
flow/networks/figure_eight.py and flow/networks/merge.py), as (edge, position on it) per
vehicle.
"""

from __future__ import annotations

import math

from ..scenarios import FigureEight, Merge

#: Flow's figure-eight bookkeeping (flow/networks/figure_eight.py, as facts): the lengths
#: its position arithmetic assumes for the junction and the gaps between edges. They are not
#: SUMO's (the internal lanes are 9.4 m and 0.1 m), but Flow places vehicles with them.
FLOW_JUNCTION_LEN_M = 2.9 + 3.3  # one lane
FLOW_INNER_SPACE_M = 0.28
FLOW_VEHICLE_LENGTH_M = 5.0


def flow_even_start(sc: FigureEight) -> list[tuple[str, float]]:
    """Flow's "uniform" start for the figure eight, as Flow computes it
    (`gen_even_start_pos` with the default InitialConfig: x0 = 0, min_gap = 0, no
    perturbation): (edge, front position on it) for each vehicle in loop order.

    Flow spaces vehicles by the sum of its edge lengths (internal lanes excluded) divided
    by their number, walks its own edge starts (junctions counted as 6.2 m, 0.28 m between
    edges), and moves a vehicle that falls on a junction to the start of the next edge.
    Flow's last commit is reproduced with its quirks (see below), because they decide where
    the first vehicles meet at the crossing."""
    r, n = sc.radius_m, sc.num_vehicles
    straight, ring = r, sc.ring_length_m
    quarter = 0.5 * math.pi * r  # Flow's ring_edgelen attribute (a quarter circle)
    jl, gap = FLOW_JUNCTION_LEN_M, FLOW_INNER_SPACE_M
    inter = 2.0 * r
    edges = [("bottom", gap), ("top", inter / 2 + jl + gap),
             ("upper_ring", inter + jl + 2 * gap),
             ("right", inter + 3 * quarter + jl + 3 * gap),
             ("left", 1.5 * inter + 3 * quarter + 2 * jl + 3 * gap),
             ("lower_ring", 2 * inter + 3 * quarter + 2 * jl + 4 * gap)]
    # Flow's internal edge starts include two entries "for aimsun"; the second starts at
    # junction_len + 3 gaps (7.04 m, on the bottom edge), so every position from there to the
    # junction counts as internal, and a vehicle there moves on to the start of `top`.
    internal = [(":bottom", 0.0), (":center_1", inter / 2 + gap),
                (":top", inter + jl + gap), (":right", inter + 3 * quarter + jl + 2 * gap),
                (":center_0", 1.5 * inter + 3 * quarter + jl + 3 * gap),
                (":left", 2 * inter + 3 * quarter + 2 * jl + 3 * gap),
                ("bottom_to_top", inter / 2 + gap), ("right_to_left", jl + 3 * gap)]
    starts = sorted(edges + internal, key=lambda e: e[1])  # stable, as Flow's sort
    edge_len = {"bottom": straight, "top": straight, "right": straight, "left": straight,
                "upper_ring": ring, "lower_ring": ring}
    non_internal = sum(edge_len.values())
    return _even_walk(starts, {name for name, _ in internal}, n, non_internal)


def _even_walk(starts: list[tuple[str, float]], is_internal: set[str], n: int,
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
    return _even_walk(starts, {name for name, _ in internal}, n, non_internal)
