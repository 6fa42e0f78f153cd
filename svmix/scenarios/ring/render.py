"""How the ring is drawn (svmix render): the circle, a square view."""

from __future__ import annotations

import numpy as np

from ..base import RoadPicture


def geometry(kernel) -> RoadPicture:
    road, lane = kernel.road, kernel.scenario.lane_width_m
    e = road.r + 8.0
    return RoadPicture(xlim=(-e, e), ylim=(-e, e), figsize=(6.4, 7.0),
                       axes=(0.02, 0.07, 0.96, 0.85), vehicle_width_m=0.75 * lane,
                       roads=[road.xy(np.linspace(0.0, road.length, 400))])
