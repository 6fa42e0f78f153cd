"""The ring's geometry: the loop coordinate s in [0, length) -> (x, y) on a circle (the front
bumper, as in SUMO), counter-clockwise from the bottom."""

from __future__ import annotations

import math

import numpy as np

from .params import Ring


class RingRoad:
    def __init__(self, sc: Ring):
        self.length = sc.length_m
        self.r = sc.radius_m
        self.half_extent = self.r  # |x|, |y| <= r

    def xy(self, s: np.ndarray) -> np.ndarray:
        th = 2.0 * math.pi * np.mod(s, self.length) / self.length - 0.5 * math.pi
        return np.stack([self.r * np.cos(th), self.r * np.sin(th)], axis=-1)

    def start_positions(self, sc: Ring) -> np.ndarray:
        """Flow's uniform start on a ring: the fronts evenly spaced from 0."""
        return np.arange(sc.num_vehicles) * (self.length / sc.num_vehicles)
