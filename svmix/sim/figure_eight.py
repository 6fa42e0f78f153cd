"""Native kernel for the figure eight: M vehicles on a closed loop with one crossing.

Vehicles never overtake on the single-lane loop, so each vehicle's leader is fixed: the next
slot in loop order. That keeps the step free of sorting.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import FigureEight
from .drivers import idm_free, idm_interaction, safe_speed
from .junction import arrival_time, brake_lookahead, yield_decision, zone_relation
from .kernel import Kernel, StepEvents
from .road import FigureEightRoad


class FigureEightKernel(Kernel):
    def __init__(self, sc: FigureEight, num_envs: int, seed: int | None = None):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: must be an integer >= 1")
        self.scenario = sc
        self.road = FigureEightRoad(sc)
        self.num_envs = B = num_envs
        self.num_slots = M = sc.num_vehicles
        self.num_agents = N = sc.num_agents
        self.half_extent = self.road.half_extent
        self.seed(seed)

        rl = np.zeros(M, dtype=bool)
        rl[sc.rl_indices()] = True
        self._rl_cols = np.flatnonzero(rl)
        self._human = ~rl
        self.is_rl = np.broadcast_to(rl, (B, M))
        self.alive = np.ones((B, M), dtype=bool)
        order = np.arange(M)
        self.leader = np.broadcast_to((order + 1) % M, (B, M)) if M > 1 else \
            np.full((B, M), -1)
        self.follower = np.broadcast_to((order - 1) % M, (B, M)) if M > 1 else \
            np.full((B, M), -1)
        self._lead_cols = (order + 1) % M
        self.agent_vehicle = np.broadcast_to(self._rl_cols, (B, N)).copy()
        self._accel_max = np.where(rl, sc.rl_accel_max_mps2, sc.human.accel_mps2)
        self._yields = np.ones(M, bool) if sc.rl_yields else self._human.copy()

        hw = 0.5 * sc.lane_width_m
        self._zone_len = 2 * hw + sc.vehicle_length_m
        self._maj_start = self.road.major_conflict - hw
        self._min_start = self.road.minor_conflict - hw
        self._start = self._start_positions()

        self.x = np.zeros((B, M))
        self.v = np.zeros((B, M))
        self.gap = np.zeros((B, M))
        self.xy = np.zeros((B, M, 2))
        self.time_s = np.zeros(B)
        self.committed = np.zeros((B, M), dtype=bool)
        self.reset()

    # -- setup ---------------------------------------------------------------------------
    def _start_positions(self) -> np.ndarray:
        """Evenly spaced along the loop (Flow's 'uniform' start), shifted so that no vehicle
        starts inside or right at the crossing."""
        sc, L = self.scenario, self.road.length
        M = sc.num_vehicles
        spacing = L / M
        best, best_clear = 0.0, -np.inf
        for offset in np.linspace(0.0, spacing, 64, endpoint=False):
            s = offset + spacing * np.arange(M)
            clear = np.inf
            for start in (self._maj_start, self._min_start):
                # distance of each body [s-len, s] from the zone [start, start+2hw]
                rel = np.mod(s - start, L)
                outside_after = rel - self._zone_len  # rear past the zone end
                outside_before = L - rel  # front before the zone entry
                clear = min(clear, np.min(np.maximum(np.minimum(outside_after,
                                                                outside_before), -1.0)))
            if clear > best_clear + 1e-9:
                best, best_clear = offset, clear
        return np.mod(best + spacing * np.arange(M), L)

    # -- Kernel API ----------------------------------------------------------------------
    def reset(self, envs: np.ndarray | None = None) -> None:
        idx = slice(None) if envs is None else np.asarray(envs, dtype=bool)
        self.x[idx] = self._start
        self.v[idx] = 0.0
        self.time_s[idx] = 0.0
        self.committed[idx] = False
        self._refresh()

    def _refresh(self) -> None:
        L = self.road.length
        self.gap = np.mod(self.x[:, self._lead_cols] - self.x, L) - self.scenario.vehicle_length_m
        if self.num_slots == 1:
            self.gap[:] = np.inf
        self.xy = self.road.xy(self.x)

    def step(self, rl_accel: np.ndarray) -> StepEvents:
        sc = self.scenario
        B = self.num_envs
        rear = np.zeros(B, bool)
        conflict = np.zeros(B, bool)
        # rl_accel=None drives the RL vehicles as humans (the IDM baseline).
        cmd = None if rl_accel is None else np.clip(
            rl_accel, sc.rl_accel_min_mps2, sc.rl_accel_max_mps2)
        for _ in range(sc.sim_substeps):
            r, c = self._substep(cmd)
            rear |= r
            conflict |= c
        self.time_s += sc.dt_s
        self._refresh()
        zeros = np.zeros(B, dtype=np.int64)
        return StepEvents(collided=rear | conflict, rear_end=rear, conflict=conflict,
                          inserted=zeros, exited=zeros, waiting=zeros)

    # -- physics -------------------------------------------------------------------------
    def _substep(self, cmd: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        sc, p = self.scenario, self.scenario.human
        dt, L = sc.sim_dt_s, self.road.length
        be = sc.emergency_decel_mps2
        x, v = self.x, self.v
        single = self.num_slots == 1

        gap = np.mod(x[:, self._lead_cols] - x, L) - sc.vehicle_length_m
        v_lead = v[:, self._lead_cols]
        if single:
            gap = np.full_like(x, np.inf)

        # Crossing: who is inside which approach's zone, how far the others are from it.
        in_maj, d_maj = zone_relation(x, self._maj_start, self._zone_len, L)
        in_min, d_min = zone_relation(x, self._min_start, self._zone_len, L)
        occ_maj = in_maj.any(axis=1, keepdims=True)
        occ_min = in_min.any(axis=1, keepdims=True)
        look = brake_lookahead(v, p, dt)
        # Everyone brakes for a foe already inside the crossing if it would get there before
        # the foe has cleared it.
        vc = np.maximum(v, 0.5)
        t_clear_maj = np.max(np.where(in_maj, self._remaining(x, self._maj_start) / vc, 0.0),
                             axis=1, keepdims=True)
        t_clear_min = np.max(np.where(in_min, self._remaining(x, self._min_start) / vc, 0.0),
                             axis=1, keepdims=True)
        reach_maj = d_maj < v * t_clear_min + 0.5 * self._accel_max * t_clear_min ** 2 + p.min_gap_m
        reach_min = d_min < v * t_clear_maj + 0.5 * self._accel_max * t_clear_maj ** 2 + p.min_gap_m
        stop_maj = occ_min & ~in_maj & reach_maj & (d_maj < look)
        stop_min = occ_maj & ~in_min & reach_min & (d_min < look)

        # Gap acceptance on the minor approach.
        foe_t = np.min(arrival_time(d_maj, v, in_maj, self._accel_max, sc.speed_limit_mps),
                       axis=1, keepdims=True)
        must_stop, committed = yield_decision(
            d_min, v, self._zone_len, self._accel_max, sc.speed_limit_mps, foe_t,
            sc.gap_acceptance_s, self.committed, be, dt, look)
        must_stop &= (self._yields if cmd is not None else True) & ~in_min
        # Commitment lasts until the vehicle has left the crossing.
        self.committed = committed & (in_min | (d_min < look))
        stop_min |= must_stop

        d_obs = np.where(stop_maj, d_maj, np.where(stop_min, d_min, np.inf))
        has_obs = stop_maj | stop_min

        # Human drivers: IDM against the nearer constraint, plus Flow's noise.
        inter = idm_interaction(v, v_lead, gap, p)
        if single:
            inter = np.zeros_like(v)
        inter = np.where(has_obs, np.maximum(inter, idm_interaction(v, 0.0, d_obs, p)), inter)
        acc = p.accel_mps2 * (idm_free(v, p) - inter)
        if sc.human_noise_std > 0:
            acc += np.sqrt(dt) * sc.human_noise_std * self.rng.standard_normal(acc.shape)
        if cmd is not None:
            acc[:, self._rl_cols] = cmd

        # Failsafe: never faster than what allows stopping behind the leader / obstacle.
        v_new = np.minimum(v + acc * dt, sc.speed_limit_mps)
        v_new = np.minimum(v_new, safe_speed(gap, v_lead, be, dt))
        v_new = np.where(has_obs, np.minimum(v_new, safe_speed(d_obs, 0.0, be, dt)), v_new)
        v_new = np.maximum(v_new, np.maximum(v - be * dt, 0.0))

        x_new = np.mod(x + v_new * dt, L)
        self.x[:] = x_new
        self.v[:] = v_new

        gap_new = np.mod(x_new[:, self._lead_cols] - x_new, L) - sc.vehicle_length_m
        rear = np.zeros(self.num_envs, bool) if single else (gap_new < -1e-6).any(axis=1)
        in_maj, _ = zone_relation(x_new, self._maj_start, self._zone_len, L)
        in_min, _ = zone_relation(x_new, self._min_start, self._zone_len, L)
        conflict = in_maj.any(axis=1) & in_min.any(axis=1)
        return rear, conflict

    def _remaining(self, x: np.ndarray, zone_start: float) -> np.ndarray:
        """Distance a vehicle inside a zone still has to travel until its rear has left."""
        return self._zone_len - np.mod(x - zone_start, self.road.length)
