"""The figure eight's road geometry: the loop coordinate s in [0, length) -> (x, y), its
conflict points and its start positions. Positions are those of the front bumper, as in SUMO.
"""

from __future__ import annotations

import math

import numpy as np

from .params import FigureEight


#: start="clear" keeps every front this far before a conflict point (Flow's internal-lane
#: length) or the rear past the conflict zone, so that no pair starts in the junction
CLEAR_START_M = 9.4


class FigureEightRoad:
    """The closed figure-eight loop, coordinate s in [0, length).

    s = 0 at the bottom point (0, -r), heading north through the centre (the major approach),
    then the upper 3/4 ring around (r, r), the right point (r, 0), west through the centre
    (the minor approach), the lower 3/4 ring around (-r, -r), and back to the bottom.
    """

    def __init__(self, sc: FigureEight):
        r = sc.radius_m
        self.r = r
        self.ring = sc.ring_length_m
        self.length = sc.loop_length_m
        straight, ring_edge = sc.straight_length_m, sc.ring_edge_length_m
        # Starts of the four edges: bottom->top, upper ring, right->left, lower ring. Each
        # straight holds the crossing's internal lane and each ring the joints at its ends
        # (Flow's SUMO lengths); (x, y) spreads that extra length evenly over the edge.
        self.edges = np.array([0.0, straight, straight + ring_edge,
                               2 * straight + ring_edge])
        self.edge_names = ("bottom_top", "upper_ring", "right_left", "lower_ring")
        self.straight_scale = 2 * r / straight  # loop metres -> metres of the drawn edge
        self.ring_scale = self.ring / ring_edge
        self.major_conflict = 0.5 * straight  # centre crossed northbound
        self.minor_conflict = self.edges[2] + 0.5 * straight  # centre crossed westbound
        self.half_extent = 2 * r  # |x|, |y| <= 2r

    def xy(self, s: np.ndarray) -> np.ndarray:
        """(...,) loop coordinate -> (..., 2) position."""
        r = self.r
        ks, kr = self.straight_scale, self.ring_scale
        s = np.mod(s, self.length)
        x = np.empty_like(s)
        y = np.empty_like(s)
        e1, e2, e3 = self.edges[1], self.edges[2], self.edges[3]
        a = s < e1
        x[a] = 0.0
        y[a] = s[a] * ks - r
        b = (s >= e1) & (s < e2)
        th = math.pi - (s[b] - e1) * kr / r
        x[b] = r + r * np.cos(th)
        y[b] = r + r * np.sin(th)
        c = (s >= e2) & (s < e3)
        x[c] = r - (s[c] - e2) * ks
        y[c] = 0.0
        d = s >= e3
        th = 0.5 * math.pi + (s[d] - e3) * kr / r
        x[d] = -r + r * np.cos(th)
        y[d] = -r + r * np.sin(th)
        return np.stack([x, y], axis=-1)

    def edge_of(self, s: np.ndarray) -> np.ndarray:
        """Index into `edge_names` of each coordinate."""
        return np.searchsorted(self.edges, np.mod(s, self.length), side="right") - 1

    def crossing_zone(self, sc: FigureEight) -> tuple[float, float, float]:
        """(zone length, major start, minor start): a body overlaps the crossing while its
        coordinate is within [start, start + zone length) of either approach."""
        hw = 0.5 * sc.lane_width_m
        return (2 * hw + sc.vehicle_length_m, self.major_conflict - hw,
                self.minor_conflict - hw)

    def edge_start(self, edge: str, sc: FigureEight) -> float:
        """Loop coordinate of the start of one of Flow's edges (SUMO's lane starts: the
        crossing's internal lane lies between bottom and top and between right and left, a
        joint before and after each ring)."""
        r, j, joint = sc.radius_m, sc.junction_length_m, sc.joint_length_m
        e = self.edges
        starts = {"bottom": 0.0, "top": r + j, "upper_ring": e[1] + joint, "right": e[2],
                  "left": e[2] + r + j, "lower_ring": e[3] + joint}
        if edge not in starts:
            raise ValueError(f"edge={edge!r} is not an edge of the figure eight: must be one "
                             f"of {', '.join(starts)}")
        return starts[edge]

    def start_positions(self, sc: FigureEight) -> np.ndarray:
        """(M,) front-bumper coordinates at reset, for both backends. start="clear": evenly
        spaced along the loop, shifted so that vehicles start as far as they can from the
        stretch from CLEAR_START_M before each conflict point until the rear has left its
        zone. start="flow": where Flow places them."""
        if sc.start == "flow":
            from .start import flow_even_start
            return np.array([self.edge_start(edge, sc) + pos
                             for edge, pos in flow_even_start(sc)])
        L, M = self.length, sc.num_vehicles
        zone_len, maj_start, min_start = self.crossing_zone(sc)
        spacing = L / M
        pre = CLEAR_START_M - 0.5 * sc.lane_width_m
        span = pre + zone_len
        best, best_clear = 0.0, -np.inf
        for offset in np.linspace(0.0, spacing, 64, endpoint=False):
            s = offset + spacing * np.arange(M)
            clear = np.inf
            for start in (maj_start - pre, min_start - pre):
                # distance of each body [s-len, s] from the zone [start, start+span]
                rel = np.mod(s - start, L)
                outside_after = rel - span  # rear past the zone's end
                outside_before = L - rel  # front before the zone entry
                clear = min(clear, np.min(np.maximum(np.minimum(outside_after,
                                                                outside_before), -1.0)))
            if clear > best_clear + 1e-9:
                best, best_clear = offset, clear
        return np.mod(best + spacing * np.arange(M), L)
