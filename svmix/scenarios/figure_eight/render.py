"""How the figure eight is drawn (svmix.render): the loop, its crossing zone, a square view."""

from __future__ import annotations

import numpy as np

from ..base import RoadPicture


def geometry(kernel) -> RoadPicture:
    road, lane = kernel.road, kernel.scenario.lane_width_m
    e = 2 * road.r + 8.0
    hw = 0.5 * lane
    return RoadPicture(xlim=(-e, e), ylim=(-e, e), figsize=(6.4, 7.0),
                       axes=(0.02, 0.07, 0.96, 0.85), vehicle_width_m=0.75 * lane,
                       roads=[road.xy(np.linspace(0.0, road.length, 1200))],
                       # the crossing conflict zone, where two vehicles at once collide
                       zones=[((-hw, -hw, 2 * hw, 2 * hw), "#f3d36b")])


def track(kernel, env: int):
    return kernel.road.xy
