"""The merge's road geometry: the main-road coordinate -> (x, y), the ramp mapped onto the
same axis so that its end meets the main road at the merge point. Positions are those of the
front bumper, as in SUMO.
"""

from __future__ import annotations

import math

import numpy as np

from .params import Merge


class MergeRoad:
    """Main road along y = 0 from x = 0 to its end; the ramp comes up from below at the merge
    angle and ends at the merge point. A ramp vehicle's coordinate is its main-road-aligned
    position: ramp start = merge_x - ramp_length, ramp end = merge_x.

    `junction_m`, `ramp_junction_m`: road the main road and the ramp run through inside the
    merge junction, on top of the scenario's edge lengths (its internal lanes; natively the
    scenario's `main_junction_m` and `ramp_junction_m`, on SUMO read from the net file)."""

    def __init__(self, sc: Merge, junction_m: float | None = None,
                 ramp_junction_m: float | None = None):
        junction_m = sc.main_junction_m if junction_m is None else junction_m
        ramp_junction_m = sc.ramp_junction_m if ramp_junction_m is None else ramp_junction_m
        self.junction_m = junction_m
        self.merge_x = sc.merge_x_m + junction_m
        self.length = sc.main_length_m + junction_m
        self.ramp_length = sc.ramp_length_m + ramp_junction_m
        self.ramp_start = self.merge_x - self.ramp_length
        ang = math.radians(sc.merge_angle_deg)
        self.cos, self.sin = math.cos(ang), math.sin(ang)
        # positions are normalised by the road's length as the scenario gives it (Flow's
        # junction included), the same on every backend
        self.half_extent = sc.main_length_m + sc.main_junction_m
        self.sections = (("main_inflow", 0.0, sc.main_inflow_edge_m),
                         ("pre_merge", sc.main_inflow_edge_m, self.merge_x),
                         ("post_merge", self.merge_x, self.length),
                         ("ramp_inflow", self.ramp_start, self.ramp_start + sc.ramp_inflow_edge_m),
                         ("ramp", self.ramp_start + sc.ramp_inflow_edge_m, self.merge_x))

    def edge_position(self, edge: str, pos: float) -> tuple[float, bool]:
        """(coordinate, on the ramp) of a front `pos` metres along one of Flow's merge edges."""
        starts = {"inflow_highway": (0.0, False), "left": (self.sections[1][1], False),
                  "center": (self.merge_x, False), "inflow_merge": (self.ramp_start, True),
                  "bottom": (self.sections[4][1], True)}
        if edge not in starts:
            raise ValueError(f"edge {edge!r} is not one of the merge's: {', '.join(starts)}")
        x0, ramp = starts[edge]
        return x0 + pos, ramp

    def xy(self, x: np.ndarray, on_ramp: np.ndarray) -> np.ndarray:
        """(...,) coordinate and ramp flag -> (..., 2) position."""
        to_merge = self.merge_x - x
        px = np.where(on_ramp, self.merge_x - to_merge * self.cos, x)
        py = np.where(on_ramp, -to_merge * self.sin, 0.0)
        return np.stack([px, py], axis=-1)
