"""A centralised view of a VecEnv, as Flow's benchmarks saw the scenarios: one observation
vector per env holding every RL slot's view, one action vector holding every RL slot's
acceleration.

Figure eight (Flow's AccelEnv): the speeds of all vehicles divided by the speed limit, then
their positions along the loop divided by the loop length (figureeight1: S = (28,), A = (7,)).
Merge (Flow's WaveAttenuationMergePOEnv): per RL slot the five relative features of the
env's ``obs_mode="relative"`` (own speed, the leader's speed difference and headway, the
follower's speed difference and headway; zeros for a missing neighbour or an empty slot),
concatenated (merge1: S = (65,), A = (13,)).

The underlying VecEnv keeps its default ("paper") observations, so that it keeps its
compiled fused step; the central observation is computed from the kernel's state arrays
(v, x, gap, leader, follower, agent_vehicle) by one compiled call. tests/test_flow_algos.py
checks it against the env's own relative observation. Reward, termination, truncation and
info are the VecEnv's, unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from ..scenarios.base import spec_of


@njit(cache=True)
def _relative(v, gap, leader, follower, agent, vmax, length, out):
    """out (B, N*5): the relative features of every agent slot (see mdp.observations)."""
    B, N = agent.shape
    for b in range(B):
        for i in range(N):
            o = 5 * i
            m = agent[b, i]
            if m < 0:
                for j in range(5):
                    out[b, o + j] = 0.0
                continue
            vm = v[b, m]
            la = leader[b, m]
            fo = follower[b, m]
            f0 = vm / vmax
            f1 = 0.0
            f2 = 0.0
            f3 = 0.0
            f4 = 0.0
            if la >= 0:
                f1 = (v[b, la] - vm) / vmax
                f2 = gap[b, m] / length
            if fo >= 0:
                f3 = (vm - v[b, fo]) / vmax
                f4 = gap[b, fo] / length
            out[b, o] = min(max(f0, -1.0), 1.0)
            out[b, o + 1] = min(max(f1, -1.0), 1.0)
            out[b, o + 2] = min(max(f2, -1.0), 1.0)
            out[b, o + 3] = min(max(f3, -1.0), 1.0)
            out[b, o + 4] = min(max(f4, -1.0), 1.0)


class CentralVecEnv:
    """B envs of one scenario with Flow's centralised observation and action.

    reset(seed) -> obs (B, S) float64
    step(actions (B, A)) -> obs, reward (B,), terminated (B,), truncated (B,), info

    ``auto_reset`` defaults to False here: the black-box learners run exactly one episode
    per env between resets (an env that collides keeps stepping; its numbers are masked by
    the caller)."""

    def __init__(self, scenario: str, num_envs: int, seed: int | None = None,
                 auto_reset: bool = False, **overrides: Any):
        from .vec import make_vec_env
        self.env = make_vec_env(scenario, num_envs=num_envs, seed=seed,
                                auto_reset=auto_reset, **overrides)
        self.scenario = self.env.scenario
        self.num_envs = self.env.num_envs
        self.horizon = self.env.horizon
        self.act_dim = self.env.num_agents
        sc = self.scenario
        # Flow's centralised env of the family: every vehicle's speed and position, or five
        # relative features of each RL slot (ScenarioSpec.central_observation)
        view = spec_of(sc).central_observation
        if view not in ("all_vehicles", "agents_relative"):
            raise ValueError(f"{sc.name} has no centralised view of Flow's (its spec's "
                             f"central_observation is {view!r})")
        self.relative = view == "agents_relative"
        k = self.env.kernel
        self._vmax = float(sc.speed_limit_mps)
        self._length = float(getattr(k.road, "length", 1.0))
        self.obs_dim = 5 * self.act_dim if self.relative else 2 * k.num_slots
        self.act_low = float(sc.rl_accel_min_mps2)
        self.act_high = float(sc.rl_accel_max_mps2)

    def observe(self) -> np.ndarray:
        k = self.env.kernel
        if self.relative:
            out = np.empty((self.num_envs, self.obs_dim))
            _relative(np.ascontiguousarray(k.v), np.ascontiguousarray(k.gap),
                      np.ascontiguousarray(k.leader), np.ascontiguousarray(k.follower),
                      np.ascontiguousarray(k.agent_vehicle), self._vmax, self._length, out)
            return out
        x = np.mod(k.x, self._length)
        return np.concatenate([k.v / self._vmax, x / self._length], axis=1)

    def reset(self, seed: int | None = None) -> np.ndarray:
        self.env.reset(seed)
        return self.observe()

    def step(self, actions: np.ndarray | None):
        _, _, reward, terminated, truncated, info = self.env.step(actions)
        return self.observe(), reward, terminated, truncated, info

    def close(self) -> None:
        self.env.close()
