"""Open-network bookkeeping on fixed slots: inflow schedules, insertion, exits, agent slots.

Vehicles enter and leave by flipping the alive mask of a slot; arrays never change shape.
"""

from __future__ import annotations

import numpy as np


class InflowSchedule:
    """Streams equally spaced in time, like SUMO's `vehsPerHour` flows: stream s has a
    departure due at t = 0, P_s, 2 P_s, ... A due vehicle that cannot enter waits, and every
    waiting vehicle enters as soon as the entry is clear (first due, first served)."""

    def __init__(self, streams: list[tuple[str, float, bool, float]], num_envs: int):
        self.road = np.array([s[0] == "ramp" for s in streams])  # True: ramp entry
        self.period = np.array([3600.0 / s[1] for s in streams])
        self.is_rl = np.array([s[2] for s in streams])
        self.depart_speed = np.array([s[3] for s in streams])
        self.inserted = np.zeros((num_envs, len(streams)), dtype=np.int64)

    def reset(self, envs) -> None:
        self.inserted[envs] = 0

    def due(self, time_s: np.ndarray) -> np.ndarray:
        """(B, S) vehicles scheduled up to and including time_s."""
        return np.floor(time_s[:, None] / self.period + 1e-9).astype(np.int64) + 1

    def waiting(self, time_s: np.ndarray) -> np.ndarray:
        return self.due(time_s) - self.inserted

    def next_on_road(self, time_s: np.ndarray, ramp: bool) -> tuple[np.ndarray, np.ndarray]:
        """For one entry: (stream index (B,), has_waiting (B,)) of the waiting vehicle that has
        been due longest."""
        waiting = self.waiting(time_s)
        on_road = self.road == ramp
        next_due = np.where((waiting > 0) & on_road, self.inserted * self.period, np.inf)
        s = np.argmin(next_due, axis=1)
        return s, np.isfinite(next_due[np.arange(len(s)), s])


def assign_agents(agent_vehicle: np.ndarray, agent_of: np.ndarray, candidate: np.ndarray,
                  entry: np.ndarray) -> None:
    """Fill free agent slots with waiting RL vehicles, first in first out (in place).

    agent_vehicle (B, N) vehicle slot per agent (-1 free); agent_of (B, M) agent per vehicle
    (-1 none); candidate (B, M) RL vehicles present but not controlled; entry (B, M) order of
    entry into the network."""
    free = agent_vehicle < 0
    rows = candidate.any(axis=1) & free.any(axis=1)
    if not rows.any():
        return
    B, N = agent_vehicle.shape
    key = np.where(candidate, entry, np.iinfo(np.int64).max)
    order = np.argsort(key, axis=1, kind="stable")[:, :N]  # earliest waiting first
    n_cand = candidate.sum(axis=1, keepdims=True)
    rank = np.cumsum(free, axis=1) - 1  # j-th free agent slot takes the j-th candidate
    take = free & (rank < n_cand) & rows[:, None]
    veh = np.take_along_axis(order, np.clip(rank, 0, N - 1), axis=1)
    agent_vehicle[take] = veh[take]
    b, j = np.nonzero(take)
    agent_of[b, veh[take]] = j
