"""Flow's "uniform" start for the figure eight, reproduced from Flow's last commit (the facts
of flow/core/kernel/network/base.py `gen_even_start_pos` and flow/networks/figure_eight.py), as
(edge, position on it) per vehicle.
"""

from __future__ import annotations

import math

from ...sim.flow_start import even_walk
from .params import FigureEight

#: Flow's figure-eight bookkeeping (flow/networks/figure_eight.py, as facts): the lengths
#: its position arithmetic assumes for the junction and the gaps between edges. They are not
#: SUMO's (the internal lanes are 9.4 m and 0.1 m), but Flow places vehicles with them.
FLOW_JUNCTION_LEN_M = 2.9 + 3.3  # one lane
FLOW_INNER_SPACE_M = 0.28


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
    return even_walk(starts, {name for name, _ in internal}, n, non_internal)
