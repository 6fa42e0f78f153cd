"""Shared helpers for the simulator / environment tests."""

from __future__ import annotations

import numpy as np


def crossing_layout(kernel) -> tuple[np.ndarray, int, int]:
    """Loop positions for the 14 figure-eight slots (loop order kept) with slot 0 ten metres
    before the major conflict zone and slot 7 ten metres before the minor one, the other
    vehicles parked on the rings, far from the crossing. Returns (x (14,), major, minor)."""
    road = kernel.road
    hw = 0.5 * kernel.scenario.lane_width_m
    maj = road.major_conflict - hw - 10.0
    mnr = road.minor_conflict - hw - 10.0
    x = np.array([maj, 70, 90, 110, 130, 150, 170, mnr, 300, 320, 340, 360, 380, 395.0])
    assert np.all(np.diff(x) > 10.0) and road.length + x[0] - x[-1] > 10.0
    return x, 0, 7


def place_crossing_pair(kernel, v_major: float = 10.0, v_minor: float = 10.0) -> None:
    """Put every env of a figureeight2 kernel into the crossing_layout, the two approaching
    vehicles at the given speeds, the parked ones at rest."""
    x, a, b = crossing_layout(kernel)
    kernel.x[:] = x
    kernel.v[:] = 0.0
    kernel.v[:, a] = v_major
    kernel.v[:, b] = v_minor
    kernel._refresh()


def crossing_actions(num_envs: int, num_agents: int, move=(0, 7)) -> np.ndarray:
    """Max acceleration for the vehicles in `move`, full braking for the rest (all-RL)."""
    a = np.full((num_envs, num_agents), -3.0)
    a[:, list(move)] = 3.0
    return a
