"""Native kernel for the on-ramp merge: an open single-lane road fed by inflows.

Ramp positions share the main road's axis (the ramp ends at the merge point), so finding
leaders is one sort per step: who is ahead of whom is the sorted order restricted to the
vehicles each one can see ("views"). The main view holds main-road vehicles plus ramp
vehicles already inside the merge conflict zone (foes inside the junction, which everybody
brakes for); the ramp view holds the ramp.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenarios import Merge
from .drivers import idm_free, idm_interaction, safe_speed, stopping_distance, time_to_cover
from .junction import brake_lookahead
from .kernel import Kernel, StepEvents
from .road import MergeRoad
from .traffic import InflowSchedule, assign_agents, insertion_clear

_FAR = 1e6  # sort key of empty slots: behind nothing, ahead of everything


def _view_neighbours(member_sorted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For sorted positions (B, M): sorted index of the next member strictly ahead and of the
    previous member strictly behind each position (M / -1 if none)."""
    B, M = member_sorted.shape
    idx = np.arange(M)
    ahead = np.where(member_sorted, idx, M)
    ahead = np.minimum.accumulate(ahead[:, ::-1], axis=1)[:, ::-1]
    nxt = np.concatenate([ahead[:, 1:], np.full((B, 1), M)], axis=1)
    behind = np.maximum.accumulate(np.where(member_sorted, idx, -1), axis=1)
    prv = np.concatenate([np.full((B, 1), -1), behind[:, :-1]], axis=1)
    return nxt, prv


class MergeKernel(Kernel):
    def __init__(self, sc: Merge, num_envs: int, seed: int | None = None):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: must be an integer >= 1")
        self.scenario = sc
        self.road = MergeRoad(sc)
        self.num_envs = B = num_envs
        self.num_slots = M = sc.vehicle_slots
        self.num_agents = N = sc.num_agents
        self.half_extent = self.road.half_extent
        self.seed(seed)
        self.inflow = InflowSchedule(sc.inflow_streams(), B)
        # Lanes overlap over the last lane_width / sin(angle) metres before the merge point.
        self.zone = sc.lane_width_m / math.sin(math.radians(sc.merge_angle_deg))
        self._zone_start = self.road.merge_x - self.zone
        self._zone_len = self.zone + sc.vehicle_length_m

        self.x = np.full((B, M), _FAR)
        self.v = np.zeros((B, M))
        self.alive = np.zeros((B, M), bool)
        self.on_ramp = np.zeros((B, M), bool)
        self.is_rl = np.zeros((B, M), bool)
        self.committed = np.zeros((B, M), bool)
        self.wait_s = np.zeros((B, M))
        self.entry = np.zeros((B, M), np.int64)
        self.agent_of = np.full((B, M), -1)
        self.agent_vehicle = np.full((B, N), -1)
        self.leader = np.full((B, M), -1)
        self.follower = np.full((B, M), -1)
        self.gap = np.full((B, M), np.inf)
        self.xy = np.zeros((B, M, 2))
        self.time_s = np.zeros(B)
        self.entered = np.zeros(B, np.int64)
        self._order = np.tile(np.arange(M), (B, 1))
        self._rows = np.arange(B)[:, None]
        self.reset()

    # -- Kernel API ----------------------------------------------------------------------
    def reset(self, envs: np.ndarray | None = None) -> None:
        e = np.ones(self.num_envs, bool) if envs is None else np.asarray(envs, bool)
        self.x[e] = _FAR
        self.v[e] = 0.0
        for arr in (self.alive, self.on_ramp, self.is_rl, self.committed):
            arr[e] = False
        self.agent_of[e] = -1
        self.agent_vehicle[e] = -1
        self.wait_s[e] = 0.0
        self.time_s[e] = 0.0
        self.entered[e] = 0
        self.inflow.reset(e)
        self._insert()  # vehicles due at t = 0
        self._refresh()

    def step(self, rl_accel: np.ndarray | None) -> StepEvents:
        sc = self.scenario
        B = self.num_envs
        cmd = None
        if rl_accel is not None:
            # Scatter the agents' commands onto the vehicles they control.
            cmd = np.full((B, self.num_slots), np.nan)
            a = np.clip(rl_accel, sc.rl_accel_min_mps2, sc.rl_accel_max_mps2)
            has = self.agent_vehicle >= 0
            b, j = np.nonzero(has)
            cmd[b, self.agent_vehicle[b, j]] = a[b, j]
        rear = np.zeros(B, bool)
        conflict = np.zeros(B, bool)
        inserted = np.zeros(B, np.int64)
        exited = np.zeros(B, np.int64)
        for _ in range(sc.sim_substeps):
            self._move(cmd)
            self.time_s += sc.sim_dt_s
            exited += self._exit()
            inserted += self._insert()
            r, c = self._refresh()
            rear |= r
            conflict |= c
        assign_agents(self.agent_vehicle, self.agent_of,
                      self.alive & self.is_rl & (self.agent_of < 0), self.entry)
        waiting = self.inflow.waiting(self.time_s).sum(axis=1)
        return StepEvents(collided=rear | conflict, rear_end=rear, conflict=conflict,
                          inserted=inserted, exited=exited, waiting=waiting)

    # -- neighbours ----------------------------------------------------------------------
    def _refresh(self) -> tuple[np.ndarray, np.ndarray]:
        """Recompute leaders, followers, gaps and positions, take the ramp drivers' merge
        decisions; report collisions."""
        sc = self.scenario
        x, rows = self.x, self._rows
        # The previous order is almost right, so sorting through it is cheap.
        key = np.where(self.alive, x, _FAR)
        perm = np.argsort(np.take_along_axis(key, self._order, 1), axis=1, kind="stable")
        order = np.take_along_axis(self._order, perm, 1)
        self._order = order
        ramp = self.alive & self.on_ramp
        in_zone = ramp & (x >= self._zone_start)
        M = self.num_slots
        padded = np.concatenate([order, np.full((self.num_envs, 1), -1)], axis=1)

        def back(sorted_idx: np.ndarray) -> np.ndarray:
            # sorted index of a neighbour, per sorted position -> slot, per slot
            out = np.empty_like(order)
            out[rows, order] = padded[rows, np.where(sorted_idx < 0, M, sorted_idx)]
            return out

        def main_view() -> tuple[np.ndarray, np.ndarray]:
            # Committed ramp vehicles have "registered" at the junction: main-road drivers
            # brake for them as for a leader at their axis position.
            main_m = self.alive & (~self.on_ramp | in_zone | self.committed)
            m_next, m_prev = _view_neighbours(main_m[rows, order])
            return back(m_next), back(m_prev)

        main_lead, main_follow = main_view()
        r_next, r_prev = _view_neighbours(ramp[rows, order])
        ramp_lead, ramp_follow = back(r_next), back(r_prev)
        if self._decide_merge(main_lead, main_follow, ramp_lead):
            # A driver who has just committed is a leader in the main view from this step
            # on, so the drivers behind it see it before they next choose a speed.
            main_lead, main_follow = main_view()
        self._main_lead, self._main_follow = main_lead, main_follow
        ramp_sees_main = self.on_ramp & (self.committed | in_zone)
        x_main = np.where(main_lead >= 0, x[rows, main_lead], np.inf)
        x_ramp = np.where(ramp_lead >= 0, x[rows, ramp_lead], np.inf)
        use_main = ~self.on_ramp | (ramp_sees_main & (x_main < x_ramp))
        lead = np.where(use_main, main_lead, ramp_lead)
        lead = np.where(self.alive, lead, -1)
        self.leader = lead
        self.follower = np.where(self.alive, np.where(self.on_ramp, ramp_follow, main_follow), -1)
        self.gap = np.where(lead >= 0, x[rows, lead] - sc.vehicle_length_m - x, np.inf)
        self.xy = self.road.xy(np.where(self.alive, x, 0.0), self.on_ramp)
        # Overlap with the leader: on one lane a rear-end collision; between a ramp vehicle
        # and a main-road one (a committed ramp vehicle is its main-road follower's leader)
        # only where both bodies are on the merged lane, i.e. the follower's front is past
        # the start of the zone where the lanes overlap — a side collision at the merge.
        li = np.maximum(lead, 0)
        overlap = self.gap < -1e-6
        cross = self.on_ramp != self.on_ramp[rows, li]
        conflict = (overlap & cross & (x > self._zone_start)).any(axis=1)
        rear = (overlap & ~cross).any(axis=1)
        return rear, conflict

    def _decide_merge(self, main_lead: np.ndarray, main_follow: np.ndarray,
                      ramp_lead: np.ndarray) -> bool:
        """Gap acceptance at the merge (SUMO's rule for links merging into one lane), taken
        once per ramp driver: from the moment it commits it is a leader in the main view at
        its axis position, until it has joined. A driver near the junction commits when

        - the vehicle ahead of it on the ramp has committed (or there is none): first come,
          first served on the ramp;
        - the main-view vehicle behind it can keep the failsafe behind it braking at most at
          the comfortable deceleration now (the one it would see it at), and could brake for
          it landing at the merge point comfortably;
        - it can itself keep the failsafe behind the main-view vehicle ahead braking at most
          comfortably, and that vehicle leaves room to land at the merge point.

        A driver who has waited `merge_patience_s` settles for emergency deceleration in
        both follower checks — without this, ramp drivers facing 1.8 s headways would wait
        forever (SUMO would teleport them); as the follower can still brake for it, this
        never causes a collision. A driver that can no longer stop before the zone goes
        (the only way a merge collision can happen). Returns whether anybody committed."""
        sc, p = self.scenario, self.scenario.human
        dt, be = sc.sim_dt_s, sc.emergency_decel_mps2
        x, v, rows = self.x, self.v, self._rows
        L = sc.vehicle_length_m
        mx = self.road.merge_x
        cand = self.alive & self.on_ramp & ~self.committed
        d_r = np.maximum(self._zone_start - x, 0.0)
        cand &= d_r < brake_lookahead(v, p, dt)
        if not cand.any():
            return False
        ramp_first = (ramp_lead < 0) | self.committed[rows, np.maximum(ramp_lead, 0)]
        decel = np.where(self.wait_s >= sc.merge_patience_s, be, p.decel_mps2)
        fol, ldr = main_follow, main_lead
        fi, li = np.maximum(fol, 0), np.maximum(ldr, 0)
        v_f, x_f = v[rows, fi], x[rows, fi]
        g_land = mx - L - x_f
        brake_ok = v_f * dt + stopping_distance(v_f, decel, dt) <= g_land + stopping_distance(
            v, decel, dt)
        now_ok = safe_speed(x - L - x_f, v, be, dt) >= v_f - decel * dt
        ok = (fol < 0) | ((g_land >= p.min_gap_m) & brake_ok & now_ok)
        t_reach = time_to_cover(mx - x, v, p.accel_mps2, sc.speed_limit_mps)
        v_l, x_l = v[rows, li], x[rows, li]
        land = x_l + v_l * t_reach - L - mx
        lead_ok = safe_speed(x_l - L - x, v_l, be, dt) >= v - decel * dt
        ok &= (ldr < 0) | ((land >= p.min_gap_m) & lead_ok)
        cannot_stop = safe_speed(d_r, 0.0, be, dt) < v - be * dt
        new = cand & ((ok & ramp_first) | cannot_stop)
        self.committed |= new
        return bool(new.any())

    # -- physics -------------------------------------------------------------------------
    def _move(self, cmd: np.ndarray | None) -> None:
        sc, p = self.scenario, self.scenario.human
        dt, be = sc.sim_dt_s, sc.emergency_decel_mps2
        x, v, rows = self.x, self.v, self._rows
        alive, ramp = self.alive, self.on_ramp
        lead = self.leader
        gap = self.gap
        v_lead = np.where(lead >= 0, v[rows, np.maximum(lead, 0)], 0.0)

        controlled = alive & (self.agent_of >= 0) if cmd is not None else np.zeros_like(alive)
        # Ramp drivers that have not committed (see _decide_merge) stop at the zone entry.
        d_r = np.maximum(self._zone_start - x, 0.0)
        must_stop = alive & ramp & ~self.committed & (x < self._zone_start) & (
            d_r < brake_lookahead(v, p, dt))
        self.wait_s = np.where(alive & ramp, self.wait_s + np.where(v < 0.1, dt, 0.0), 0.0)

        has_lead = lead >= 0
        inter = np.where(has_lead, idm_interaction(v, v_lead, gap, p), 0.0)
        inter = np.where(must_stop, np.maximum(inter, idm_interaction(v, 0.0, d_r, p)), inter)
        acc = p.accel_mps2 * (idm_free(v, p) - inter)
        if sc.human_noise_std > 0:
            acc += np.sqrt(dt) * sc.human_noise_std * self.rng.standard_normal(acc.shape)
        if cmd is not None:
            acc = np.where(controlled, cmd, acc)

        v_new = np.minimum(v + acc * dt, sc.speed_limit_mps)
        v_new = np.minimum(v_new, safe_speed(gap, v_lead, be, dt))
        v_new = np.where(must_stop, np.minimum(v_new, safe_speed(d_r, 0.0, be, dt)), v_new)
        v_new = np.maximum(v_new, np.maximum(v - be * dt, 0.0))
        self.v = np.where(alive, v_new, 0.0)
        self.x = np.where(alive, x + self.v * dt, _FAR)
        # Ramp vehicles whose front passes the merge point are on the main road from now on.
        joined = ramp & (self.x >= self.road.merge_x)
        self.on_ramp = ramp & ~joined
        self.committed &= ~joined

    def _exit(self) -> np.ndarray:
        gone = self.alive & ~self.on_ramp & (self.x >= self.road.length)
        if gone.any():
            self.alive &= ~gone
            self.x[gone] = _FAR
            self.v[gone] = 0.0
            b, m = np.nonzero(gone & (self.agent_of >= 0))
            self.agent_vehicle[b, self.agent_of[b, m]] = -1
            self.agent_of[gone] = -1
            self.is_rl[gone] = False
        return gone.sum(axis=1)

    def _insert(self) -> np.ndarray:
        sc = self.scenario
        p = sc.human
        count = np.zeros(self.num_envs, np.int64)
        free_slot = np.argmin(self.alive, axis=1)
        has_free = ~self.alive[np.arange(self.num_envs), free_slot]
        for ramp in (False, True):
            stream, waiting = self.inflow.next_on_road(self.time_s, ramp)
            if not waiting.any():
                continue
            entry_x = (self.road.ramp_start if ramp else 0.0) + sc.vehicle_length_m
            on_road = self.alive & (self.on_ramp == ramp)
            x_last = np.where(on_road, self.x, np.inf)
            last = np.argmin(x_last, axis=1)
            rows = np.arange(self.num_envs)
            gap = x_last[rows, last] - sc.vehicle_length_m - entry_x
            v_last = np.where(np.isfinite(gap), self.v[rows, last], 0.0)
            v_dep = self.inflow.depart_speed[stream]
            ok = waiting & has_free & insertion_clear(gap, v_last, v_dep, p.min_gap_m,
                                                     p.decel_mps2, sc.sim_dt_s)
            if not ok.any():
                continue
            b = np.flatnonzero(ok)
            m = free_slot[b]
            self.x[b, m] = entry_x
            self.v[b, m] = v_dep[b]
            self.alive[b, m] = True
            self.on_ramp[b, m] = ramp
            self.is_rl[b, m] = self.inflow.is_rl[stream[b]]
            self.committed[b, m] = False
            self.agent_of[b, m] = -1
            self.entry[b, m] = self.entered[b]
            self.entered[b] += 1
            self.inflow.inserted[b, stream[b]] += 1
            count[b] += 1
            # the slot is taken: the other entry must look for the next free one
            free_slot = np.argmin(self.alive, axis=1)
            has_free = ~self.alive[np.arange(self.num_envs), free_slot]
        return count
