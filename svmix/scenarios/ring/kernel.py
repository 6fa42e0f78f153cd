"""Native kernel for the ring: M vehicles on a closed single-lane loop, no junction."""

from __future__ import annotations

import numpy as np

from ...sim.kernel import Kernel, StepEvents
from . import kernel_jit as jit
from .params import Ring
from .road import RingRoad


class RingKernel(Kernel):
    def __init__(self, sc: Ring, num_envs: int, seed: int | None = None):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: must be an integer >= 1")
        self.scenario = sc
        self.num_envs = B = int(num_envs)
        self.num_slots = M = sc.num_vehicles
        self.num_agents = N = sc.num_rl
        self.road = RingRoad(sc)
        self.half_extent = self.road.half_extent
        self.seed(seed)
        self.x = np.zeros((B, M))
        self.v = np.zeros((B, M))
        self.alive = np.ones((B, M), bool)
        rl = np.zeros(M, bool)
        rl[sc.rl_indices()] = True
        self.is_rl = np.broadcast_to(rl, (B, M)).copy()
        order = np.arange(M)
        self.leader = np.broadcast_to((order + 1) % M, (B, M)).copy()
        self.follower = np.broadcast_to((order - 1) % M, (B, M)).copy()
        self.gap = np.zeros((B, M))
        self.xy = np.zeros((B, M, 2))
        self.agent_vehicle = np.broadcast_to(np.flatnonzero(rl), (B, N)).copy()
        self.time_s = np.zeros(B)
        self._x_out = np.zeros((B, M))
        self._v_out = np.zeros((B, M))
        self._collided = np.zeros(B, bool)
        self.reset()

    def _derive(self) -> None:
        sc = self.scenario
        lead_x = np.take_along_axis(self.x, self.leader, axis=1)
        self.gap[:] = np.mod(lead_x - self.x, sc.length_m) - sc.vehicle_length_m
        self.xy[:] = self.road.xy(self.x)

    def reset(self, envs: np.ndarray | None = None) -> None:
        envs = np.ones(self.num_envs, bool) if envs is None else np.asarray(envs, bool)
        sc = self.scenario
        self.x[envs] = self.road.start_positions(sc)
        self.v[envs] = 0.0
        self.time_s[envs] = 0.0
        self._derive()
        for _ in range(sc.warmup_steps):  # Flow's warm-up: the RL car drives as the humans
            self._advance(None, envs)
        self.time_s[envs] = 0.0

    def _advance(self, rl_accel: np.ndarray | None, envs: np.ndarray) -> np.ndarray:
        sc, h = self.scenario, self.scenario.human
        B, M = self.x.shape
        cmd = np.zeros((B, M))
        has_cmd = np.zeros((B, M), bool)
        if rl_accel is not None:
            a = np.clip(np.asarray(rl_accel, float).reshape(B, self.num_agents),
                        sc.rl_accel_min_mps2, sc.rl_accel_max_mps2)
            np.put_along_axis(cmd, self.agent_vehicle, a, axis=1)
            np.put_along_axis(has_cmd, self.agent_vehicle, True, axis=1)
        # Flow's controller noise: N(0, noise) scaled by sqrt(dt), humans only
        noise = np.where(self.is_rl, 0.0, np.sqrt(sc.dt_s) * self.rng.normal(
            0.0, sc.human_noise_std, (B, M))) if sc.human_noise_std > 0 else np.zeros((B, M))
        jit.step_envs(self.x, self.v, self.is_rl, cmd, has_cmd, noise, sc.length_m, sc.dt_s,
                      h.v0_mps, h.time_headway_s, h.accel_mps2,
                      2.0 * np.sqrt(h.accel_mps2 * h.decel_mps2), h.delta, h.min_gap_m,
                      sc.vehicle_length_m, sc.speed_limit_mps, sc.emergency_decel_mps2,
                      self._x_out, self._v_out, self._collided)
        self.x[envs] = self._x_out[envs]
        self.v[envs] = self._v_out[envs]
        self.time_s[envs] += sc.dt_s
        self._derive()
        return self._collided & envs

    def step(self, rl_accel: np.ndarray | None) -> StepEvents:
        B = self.num_envs
        collided = self._advance(rl_accel, np.ones(B, bool)).copy()
        zeros = np.zeros(B, np.int64)
        return StepEvents(collided=collided, rear_end=collided.copy(),
                          conflict=np.zeros(B, bool), inserted=zeros, exited=zeros.copy(),
                          waiting=zeros.copy())
