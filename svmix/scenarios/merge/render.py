"""How the merge is drawn (svmix.render): the main road and the ramp, a wide view."""

from __future__ import annotations

import numpy as np

from ..base import RoadPicture


def geometry(kernel) -> RoadPicture:
    road, sc = kernel.road, kernel.scenario
    ramp_start_xy = road.xy(np.array([road.ramp_start]), np.array([True]))[0]
    xlim = (-10.0, road.length + 10.0)
    ylim = (ramp_start_xy[1] - 15.0, 25.0)
    size = (14.0, 14.0 * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0]) + 0.9)
    ramp = road.xy(np.array([road.ramp_start, road.merge_x]), np.array([True, True]))
    main = np.array([[0.0, 0.0], [road.length, 0.0]])
    marks = [(np.array([[road.merge_x, -6.0], [road.merge_x, 6.0]]), "k", 0.8, ":"),
             (np.array([[sc.main_inflow_edge_m, -4.0], [sc.main_inflow_edge_m, 4.0]]), "w",
              0.8, "-")]
    # Real proportions would make 5 m cars specks on a 700 m road; widen the bodies (not
    # their length, so queues still look like queues) to keep them visible.
    return RoadPicture(xlim=xlim, ylim=ylim, figsize=size, axes=(0.02, 0.12, 0.96, 0.76),
                       vehicle_width_m=6.0, roads=[ramp, main], marks=marks,
                       uncontrolled_rl=True)


def track(kernel, env: int):
    road = kernel.road
    ramp = np.asarray(kernel.on_ramp[env], bool)
    alive = np.asarray(kernel.alive[env], bool)

    def xy(x):  # absent slots are parked at the ramp's start, on the road
        return road.xy(np.where(alive, x, road.ramp_start), ramp)
    return xy
