"""Native kernel for the figure eight: M vehicles on a closed loop with one crossing.

Vehicles never overtake on the single-lane loop, so each vehicle's leader is fixed: the next
slot in loop order. That keeps the step free of sorting. The step itself is compiled
(figure_eight_jit.py); this class holds the state, (B, M) arrays, and the constants.
After writing x or v from outside, call `_refresh()`: gaps and positions are derived from x.
"""

from __future__ import annotations

import numpy as np

from .params import FigureEight
from . import kernel_jit as jit
from . import rules
from ...sim import threads
from ...sim.kernel import Kernel, StepEvents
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
        # whose speed the junction holds while the agents command: humans, and RL vehicles
        # when protected (their command is capped like a human's speed)
        self._protect = np.ones(M, bool) if sc.rl_protected else self._human.copy()

        hw = 0.5 * sc.lane_width_m
        self._zone_len = 2 * hw + sc.vehicle_length_m
        self._maj_start = self.road.major_conflict - hw
        self._min_start = self.road.minor_conflict - hw
        # each internal lane starts this far before its conflict zone (the junction region
        # whose time time_in_junction counts)
        self._lane_pre = -(0.5 * sc.lane_width_m - 0.5 * sc.junction_length_m)
        self._params = self._constants()
        self._start = self.road.start_positions(sc)

        self.x = np.zeros((B, M))
        self.v = np.zeros((B, M))
        self.time_in_junction = np.zeros((B, M))  # since the front entered an internal lane
        self.gap = np.zeros((B, M))
        self.xy = np.zeros((B, M, 2))
        self.time_s = np.zeros(B)
        self._scratch = np.zeros((4, B, M))  # lane_j, lane_n, acc, lim of the step
        self._rear = np.zeros(B, dtype=bool)
        self._conflict = np.zeros(B, dtype=bool)
        self._no_cmd = np.zeros((B, N))
        self._no_noise = np.zeros((1, B, M))
        self._no_events = np.zeros(B, dtype=np.int64)
        self._no_events.setflags(write=False)  # shared by every step's StepEvents
        self._split = threads.should_split(B, M)
        self.reset()

    def _constants(self) -> np.ndarray:
        """The scalars of the step, in the order figure_eight_rules' P_* indices name them."""
        sc, p, road = self.scenario, self.scenario.human, self.road
        dt = sc.sim_dt_s
        be = sc.emergency_decel_mps2
        P = np.zeros(rules.NUM_PARAMS)
        P[rules.P_DT], P[rules.P_L], P[rules.P_LEN] = dt, road.length, sc.vehicle_length_m
        P[rules.P_VMAX], P[rules.P_S0], P[rules.P_T] = sc.speed_limit_mps, p.min_gap_m, \
            p.time_headway_s
        P[rules.P_A], P[rules.P_TWO_B] = p.accel_mps2, 2.0 * p.decel_mps2
        P[rules.P_SQRT_AB2] = 2.0 * np.sqrt(p.accel_mps2 * p.decel_mps2)
        P[rules.P_V0], P[rules.P_DELTA] = p.v0_mps, p.delta
        P[rules.P_NOISE] = np.sqrt(dt) * sc.human_noise_std  # Flow: sqrt(dt) N(0, std^2)
        P[rules.P_BE], P[rules.P_BE_DT] = be, be * dt
        P[rules.P_ZONE], P[rules.P_MAJ], P[rules.P_MIN] = self._zone_len, self._maj_start, \
            self._min_start
        P[rules.P_CMD_MIN], P[rules.P_CMD_MAX] = sc.rl_accel_min_mps2, sc.rl_accel_max_mps2
        P[rules.P_R] = road.r
        P[rules.P_E1], P[rules.P_E2], P[rules.P_E3] = road.edges[1], road.edges[2], road.edges[3]
        P[rules.P_KS], P[rules.P_KR] = road.straight_scale, road.ring_scale
        P[rules.P_ILEN] = sc.junction_length_m
        q = sc.junction_human
        P[rules.P_JA], P[rules.P_JS0], P[rules.P_JT] = q.accel_mps2, q.min_gap_m, q.time_headway_s
        P[rules.P_JSQ] = 2.0 * np.sqrt(q.accel_mps2 * q.decel_mps2)
        P[rules.P_RL_STOP] = 1.0 if sc.rl_stops_dead_on_junction else 0.0
        return P

    # -- Kernel API ----------------------------------------------------------------------
    def reset(self, envs: np.ndarray | None = None) -> None:
        idx = slice(None) if envs is None else np.asarray(envs, dtype=bool)
        self.x[idx] = self._start
        self.v[idx] = 0.0
        self.time_s[idx] = 0.0
        self.time_in_junction[idx] = 0.0
        self._refresh()

    def _region_progress(self) -> np.ndarray:
        """(B, M): how far the front is along the internal lane it is on, in metres; -1 off
        both."""
        L = self.road.length
        pre, span = self._lane_pre, self.scenario.junction_length_m
        rel_maj = np.mod(self.x - (self._maj_start - pre), L)
        rel_min = np.mod(self.x - (self._min_start - pre), L)
        return np.where(rel_maj < span, rel_maj, np.where(rel_min < span, rel_min, -1.0))

    def in_junction(self) -> np.ndarray:
        """(B, M) bool: the front is on a crossing's internal lane."""
        return self._region_progress() >= 0.0

    def _refresh(self) -> None:
        """Recompute everything derived from x: gaps and positions. A vehicle written onto an
        internal lane (unless it was on it) counts as having entered it one to two steps ago,
        the deeper in the earlier: two vehicles that start on them are then first come,
        first served instead of a same-step tie."""
        self.x %= self.road.length  # positions written from outside may be unwrapped
        progress = self._region_progress()
        span = self.scenario.junction_length_m
        placed = self.scenario.sim_dt_s * (1.0 + progress / span)
        self.time_in_junction[:] = np.where(
            progress >= 0.0, np.where(self.time_in_junction > 0, self.time_in_junction,
                                      placed), 0.0)
        jit.geometry(self.x, self._lead_cols, self.gap, self.xy, self._rear, self._conflict,
                     self._params)

    def step(self, rl_accel: np.ndarray | None) -> StepEvents:
        sc = self.scenario
        # rl_accel=None drives the RL vehicles as humans (the IDM baseline).
        use_cmd = rl_accel is not None
        cmd = np.ascontiguousarray(rl_accel, dtype=np.float64) if use_cmd else self._no_cmd
        if cmd.shape != self._no_cmd.shape:  # the compiled step does not check its bounds
            raise ValueError(f"rl_accel has shape {cmd.shape}: expected (num_envs, num_agents)"
                             f" = {self._no_cmd.shape}")
        use_noise = sc.human_noise_std > 0
        # one (B, M) draw per simulation step, in order: the stream of the reference tests
        noise = self.rng.standard_normal((sc.sim_substeps, self.num_envs, self.num_slots)) \
            if use_noise else self._no_noise
        rear = np.empty(self.num_envs, dtype=bool)
        conflict = np.empty(self.num_envs, dtype=bool)
        lane_j, lane_n, acc, lim = self._scratch
        args = (self.x, self.v, self.time_in_junction, cmd, use_cmd, noise, use_noise,
                sc.sim_substeps, self._params, self._lead_cols, self._rl_cols, self._protect,
                lane_j, lane_n, acc, lim, self.gap, self.xy, rear, conflict)
        if self._split:
            threads.run_split(jit.step_envs, self.num_envs, *args)
        else:
            jit.step_envs(0, self.num_envs, *args)
        self.time_s += sc.dt_s
        none = self._no_events
        return StepEvents(collided=rear | conflict, rear_end=rear, conflict=conflict,
                          inserted=none, exited=none, waiting=none)
