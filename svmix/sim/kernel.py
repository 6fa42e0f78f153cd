"""The kernel interface shared by the native simulator and the SUMO backend.

A kernel owns the traffic state of B environments as arrays over M vehicle slots, and steps
them together. The MDP layer (svmix.envs) reads only the attributes declared on `Kernel`.
Which kernel runs which backend is svmix.backends' business; nothing here imports a kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenarios.base import Scenario


@dataclass
class StepEvents:
    """What happened during one MDP step, per environment (all shapes (B,))."""

    collided: np.ndarray  #: bool, a rear-end overlap or two foes in a conflict zone
    rear_end: np.ndarray  #: bool
    conflict: np.ndarray  #: bool, crossing / merge-zone collision
    inserted: np.ndarray  #: int, vehicles that entered the network
    exited: np.ndarray  #: int, vehicles that left it
    waiting: np.ndarray  #: int, scheduled vehicles not yet inserted (entry blocked)


class Kernel:
    """State arrays, each (B, M) unless noted; `reset`/`step` mutate them in place.

    x         longitudinal coordinate of the front bumper (m)
    v         speed (m/s)
    alive     slot holds a vehicle in the network
    is_rl     vehicle is an RL (autonomous) vehicle
    leader    slot index of the vehicle ahead, -1 if none
    follower  slot index of the vehicle behind, -1 if none
    gap       bumper-to-bumper gap to the leader (m), inf if none
    xy        (B, M, 2) position of the front bumper (m)
    agent_vehicle  (B, N) slot index of the vehicle each agent controls, -1 if empty
    time_s    (B,) simulated seconds since reset
    """

    scenario: Scenario
    num_envs: int
    num_slots: int
    num_agents: int
    half_extent: float  # positions divided by this are in [-1, 1]

    x: np.ndarray
    v: np.ndarray
    alive: np.ndarray
    is_rl: np.ndarray
    leader: np.ndarray
    follower: np.ndarray
    gap: np.ndarray
    xy: np.ndarray
    agent_vehicle: np.ndarray
    time_s: np.ndarray

    def seed(self, seed: int | None) -> None:
        """Reseed the kernel's random stream (human-driver noise)."""
        self.rng = np.random.default_rng(seed)

    def reset(self, envs: np.ndarray | None = None) -> None:
        """Reset the environments where `envs` (B,) is True (all if None)."""
        raise NotImplementedError

    def step(self, rl_accel: np.ndarray) -> StepEvents:
        """Advance one MDP step with the agents' acceleration commands (B, N) in m/s^2;
        entries of empty agent slots are ignored."""
        raise NotImplementedError

    def close(self) -> None:
        """Release resources (nothing for the native kernel)."""
