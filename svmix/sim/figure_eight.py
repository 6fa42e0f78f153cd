"""Native kernel for the figure eight: M vehicles on a closed loop with one crossing.

Vehicles never overtake on the single-lane loop, so each vehicle's leader is fixed: the next
slot in loop order. That keeps the step free of sorting.

Layout: the state is stored vehicle-major, (M, B), and exposed as (B, M) views (`x`, `v`,
`committed`, `gap`, `xy`). With B large and M = 14, reductions over the vehicles of an env
(is anybody inside the crossing? the earliest foe arrival) then run across long contiguous
rows instead of along 14-element ones, which NumPy does several times faster; writing into
the views (as tests do) writes the state. After writing x or v from outside, call
`_refresh()`: the step keeps gaps and crossing geometry from the end of the previous step.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenarios import FigureEight
from .kernel import Kernel, StepEvents
from .road import FigureEightRoad

# Angle table for cos/sin of the ring positions: NumPy's float64 cos and sin are scalar loops
# on this CPU (no AVX-512), ~30x slower than an add; a table lookup plus a short Taylor
# correction around the nearest knot is exact to a few ulps (|delta| < 1e-3 rad, the first
# dropped terms are below 1e-20).
_TH_MIN, _TH_MAX, _TH_N = -0.5 * math.pi - 0.01, 2.0 * math.pi + 0.01, 4096
_any, _max, _min = np.logical_or.reduce, np.maximum.reduce, np.minimum.reduce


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
        self._constants()

        self._x = np.zeros((M, B))
        self._v = np.zeros((M, B))
        self._c = np.zeros((M, B), dtype=bool)
        self._gap = np.zeros((M, B))
        self._xy = np.zeros((2, M, B))
        self._rel = np.zeros((2, M, B))  # position relative to each zone's entry, in [0, L)
        self._ins = np.zeros((2, M, B), dtype=bool)  # inside each zone
        self._occ = np.zeros((2, B), dtype=bool)  # each zone occupied
        self.time_s = np.zeros(B)
        self.reset()

    def _constants(self) -> None:
        """Scalars and per-slot columns of the step, computed once (same values, and the
        same operation order, as the plain formulas in drivers.py and junction.py)."""
        sc, p = self.scenario, self.scenario.human
        dt = sc.sim_dt_s
        col = lambda a: np.asarray(a, float)[:, None]  # noqa: E731 - (M,) -> (M, 1)
        self._amax = col(self._accel_max)
        self._half_amax = col(0.5 * self._accel_max)
        self._two_amax = col(2.0 * self._accel_max)
        self._yield_col = self._yields[:, None]
        self._starts = np.array([self._maj_start, self._min_start])[:, None, None]
        self._sqrt_ab2 = 2.0 * np.sqrt(p.accel_mps2 * p.decel_mps2)
        self._two_b = 2.0 * p.decel_mps2
        self._noise = np.sqrt(dt) * sc.human_noise_std
        be = sc.emergency_decel_mps2
        self._u = be * dt
        self._be_dt = be * dt
        self._dtu = dt * self._u
        th = _TH_MIN + (_TH_MAX - _TH_MIN) * np.arange(_TH_N + 1) / _TH_N
        self._th_tab = th
        self._cos_tab = np.cos(th)
        self._sin_tab = np.sin(th)
        self._th_inv_h = _TH_N / (_TH_MAX - _TH_MIN)

    # -- (B, M) views of the state --------------------------------------------------------
    x = property(lambda self: self._x.T, lambda self, a: self._x.T.__setitem__(..., a))
    v = property(lambda self: self._v.T, lambda self, a: self._v.T.__setitem__(..., a))
    committed = property(lambda self: self._c.T,
                         lambda self, a: self._c.T.__setitem__(..., a))
    gap = property(lambda self: self._gap.T)
    xy = property(lambda self: self._xy.transpose(2, 1, 0))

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
        self._x[:, idx] = self._start[:, None]
        self._v[:, idx] = 0.0
        self.time_s[idx] = 0.0
        self._c[:, idx] = False
        self._refresh()

    def _refresh(self) -> None:
        """Recompute everything derived from x: gaps, crossing geometry, positions."""
        self._x %= self.road.length  # positions written from outside may be unwrapped
        self._geometry()
        self._positions()

    def _geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """Gaps, zone-relative positions and occupancy from x; returns (rear-end overlap,
        crossing conflict), each (B,)."""
        sc, X, L = self.scenario, self._x, self.road.length
        # x is in [0, L), so a difference is in (-L, L): wrapping it is one conditional add
        # (bit-identical to np.mod here, and several times cheaper).
        g = X[self._lead_cols] - X
        g += L * (g < 0.0)
        g -= sc.vehicle_length_m
        if self.num_slots == 1:
            g[:] = np.inf
        self._gap = g
        rel = X - self._starts
        rel += L * (rel < 0.0)
        self._rel = rel
        self._ins = ins = rel < self._zone_len
        # (ufunc reductions directly: ndarray.any/max/min add Python-level wrappers, a
        # visible cost at B = 1)
        rear = _any(g < -1e-6, axis=0)
        occ = _any(ins, axis=1)
        conflict = occ[0] & occ[1]
        self._occ = occ
        return rear, conflict

    def _positions(self) -> None:
        """xy of every front bumper into self._xy (2, M, B)."""
        road, s = self.road, self._x
        r = road.r
        e1, e2, e3 = road.edges[1], road.edges[2], road.edges[3]
        a = s < e1
        lower_half = s >= e2  # right->left straight or lower ring
        c = lower_half & (s < e3)
        arc = ~(a | c)
        # angle on either ring (garbage, but inside the table, on the straights)
        th = np.where(lower_half, 0.5 * math.pi + (s - e3) / r, math.pi - (s - e1) / r)
        if s.size <= 256:
            cos, sin = np.cos(th), np.sin(th)
        else:
            k = ((th - _TH_MIN) * self._th_inv_h + 0.5).astype(np.intp)
            d = th - self._th_tab.take(k)
            d2 = d * d
            cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
            sd = d * (1.0 - d2 * ((1.0 / 6.0) - d2 * (1.0 / 120.0)))
            ck, sk = self._cos_tab.take(k), self._sin_tab.take(k)
            cos = ck * cd - sk * sd
            sin = sk * cd + ck * sd
        cx = r - (2.0 * r) * lower_half  # ring centres (r, r) and (-r, -r)
        out = self._xy
        out[0] = np.where(arc, cx + r * cos, np.where(c, r - (s - e2), 0.0))
        out[1] = np.where(arc, cx + r * sin, np.where(a, s - r, 0.0))

    def step(self, rl_accel: np.ndarray) -> StepEvents:
        sc = self.scenario
        B = self.num_envs
        # rl_accel=None drives the RL vehicles as humans (the IDM baseline).
        cmd = None if rl_accel is None else np.clip(
            rl_accel, sc.rl_accel_min_mps2, sc.rl_accel_max_mps2).T
        rear, conflict = self._substep(cmd)
        for _ in range(sc.sim_substeps - 1):
            r, c = self._substep(cmd)
            rear |= r
            conflict |= c
        self.time_s += sc.dt_s
        self._positions()
        zeros = np.zeros(B, dtype=np.int64)
        return StepEvents(collided=rear | conflict, rear_end=rear, conflict=conflict,
                          inserted=zeros, exited=zeros, waiting=zeros)

    # -- physics -------------------------------------------------------------------------
    def _safe_speed(self, budget: np.ndarray) -> np.ndarray:
        """drivers.safe_speed with the leader's stopping distance already in `budget`."""
        sc = self.scenario
        dt, u = sc.sim_dt_s, self._u
        budget = np.minimum(budget, 1e7)
        n = np.floor((np.sqrt(1.0 + 8.0 * budget / self._dtu) - 1.0) * 0.5)
        v = (budget / dt + u * n * (n + 1.0) * 0.5) / (n + 1.0)
        v -= 1e-9
        return np.maximum(v, 0.0, out=v)

    def _substep(self, cmd: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """One simulation step; the rules and formulas are those of drivers.py (IDM,
        failsafe) and junction.py (zones, gap acceptance, commitment)."""
        sc, p = self.scenario, self.scenario.human
        dt, L = sc.sim_dt_s, self.road.length
        X, V = self._x, self._v
        gap, rel, ins = self._gap, self._rel, self._ins
        vmax = sc.speed_limit_mps
        v_lead = V[self._lead_cols]

        # Crossing, per approach (0 major, 1 minor): distance to the zone entry (0 inside).
        out = ~ins
        d = (L - rel) * out
        look = V * V / self._two_b + V * dt + p.min_gap_m + 5.0  # junction.brake_lookahead
        # Clearing time of each zone's occupants (per env), for the foes of the other one.
        t_clear = _max((self._zone_len - rel) / np.maximum(V, 0.5) * ins, axis=1)
        occ = self._occ
        # Earliest arrival of a major-approach vehicle at its zone (junction.arrival_time).
        foe_t = _min(self._time_to_cover(d[0], V, self._amax, self._half_amax, self._two_amax)
                     * out[0], axis=0)
        # Only vehicles within their lookahead of a zone entry (or inside) can meet a stop
        # line or a gap decision; with many envs the junction rules run on just those
        # (gathered, then scattered back: the same operations on the same numbers).
        near_any = (d[0] < look) | (d[1] < look)
        if X.size > 2048:
            j = np.flatnonzero(near_any)
            m, b = np.divmod(j, self.num_envs)
            flat = lambda a: a.reshape(a.shape[:-2] + (-1,))[..., j]  # noqa: E731
            col = lambda a: a[m, 0]  # noqa: E731 - per-vehicle column (M, 1)
            c_j, lim_j, ratio_j = self._junction(
                flat(V), flat(d), flat(rel), flat(ins), flat(look), flat(self._c),
                col(self._amax), col(self._half_amax), col(self._two_amax),
                col(self._yield_col), foe_t[b], t_clear[:, b], occ[:, b], cmd is not None)
            committed = np.zeros_like(self._c)
            committed.reshape(-1)[j] = c_j
            obs_lim = np.full_like(V, np.inf)
            obs_lim.reshape(-1)[j] = lim_j
            obs_ratio = np.zeros_like(V)
            obs_ratio.reshape(-1)[j] = ratio_j
        else:
            committed, obs_lim, obs_ratio = self._junction(
                V, d, rel, ins, look, self._c & near_any, self._amax, self._half_amax,
                self._two_amax, self._yield_col, foe_t, t_clear[:, None, :],
                occ[:, None, :], cmd is not None)
            committed &= near_any
        self._c = committed

        # Human drivers: IDM against the nearer constraint (leader or stop line) plus noise.
        ratio = self._idm_ratio(V, V - v_lead, gap)
        q = V / p.v0_mps
        if p.delta == 4.0:
            q *= q
            free = 1.0 - q * q
        else:
            free = 1.0 - np.power(np.abs(q), p.delta)
        acc = p.accel_mps2 * (free - np.maximum(ratio, obs_ratio))
        if sc.human_noise_std > 0:
            acc += self._noise * self.rng.standard_normal((self.num_envs, self.num_slots)).T
        if cmd is not None:
            acc[self._rl_cols] = cmd

        # Failsafe: never faster than what allows stopping behind the leader / stop line;
        # never braking harder than the emergency deceleration.
        v_new = np.minimum(V + acc * dt, vmax)
        np.minimum(v_new, self._safe_speed(np.maximum(gap, 0.0)
                                           + self._stopping_distance(v_lead)), out=v_new)
        np.minimum(v_new, obs_lim, out=v_new)
        np.maximum(v_new, np.maximum(V - self._be_dt, 0.0), out=v_new)
        x_new = X + v_new * dt
        x_new -= L * (x_new >= L)
        self._x[...] = x_new
        self._v[...] = v_new
        return self._geometry()

    def _junction(self, V, d, rel, ins, look, committed, amax, half_amax, two_amax, yields,
                  foe_t, t_clear, occ, rl_cmd):
        """The crossing rules for a set of vehicles (full (M, B) arrays, or gathered 1-D
        ones; d, rel, ins carry a leading axis: 0 major approach, 1 minor approach):
        braking for a foe inside the crossing, gap acceptance and commitment on the minor
        approach. Returns (committed, failsafe speed limit of the stop line or inf, IDM
        interaction term of the stop line or 0)."""
        sc, p = self.scenario, self.scenario.human
        s0 = p.min_gap_m
        out = ~ins
        # Everyone brakes for a foe already inside the crossing if it would get there before
        # the foe has cleared it.
        tc = t_clear[::-1]
        reach = d < V * tc + half_amax * (tc * tc) + s0
        # A driver heeds only the zone it reaches next: at high speed the look-ahead spans
        # both, and the far one (passed after this one) must not make it brake now.
        nxt = d <= d[::-1]
        stop = occ[::-1] & out & reach & (d < look) & nxt
        # Gap acceptance (junction.yield_decision): go if every major vehicle arrives later
        # than this one has cleared the zone plus the margin, or if it can no longer stop.
        safe_d = self._safe_speed(np.maximum(d, 0.0))
        near = (d[1] < look) & nxt[1]
        t_clear_own = self._time_to_cover(d[1] + self._zone_len, V, amax, half_amax, two_amax)
        accept = foe_t > t_clear_own + sc.gap_acceptance_s
        cannot_stop = safe_d[1] < V - self._be_dt
        committed = committed | (near & (accept | cannot_stop))
        must_stop = near & ~committed & out[1]
        if rl_cmd:
            must_stop &= yields
        # Commitment lasts until the vehicle has left the crossing.
        committed = committed & (ins[1] | near)
        stop_maj, stop_min = stop[0], stop[1] | must_stop
        d_obs = np.where(stop_maj, d[0], np.where(stop_min, d[1], np.inf))
        lim = np.where(stop_maj, safe_d[0], np.where(stop_min, safe_d[1], np.inf))
        return committed, lim, self._idm_ratio(V, V, d_obs)

    def _idm_ratio(self, v, dv, gap):
        """drivers.idm_interaction: (s*/s)^2."""
        p = self.scenario.human
        r = (p.min_gap_m + np.maximum(0.0, v * p.time_headway_s + v * dv / self._sqrt_ab2)) / \
            np.maximum(gap, 1e-3)
        r *= r
        return r

    def _time_to_cover(self, dist, v, amax, half_amax, two_amax):
        """drivers.time_to_cover up to the speed limit."""
        vmax = self.scenario.speed_limit_mps
        vm = np.minimum(v, vmax)
        t_acc = (vmax - vm) / amax
        d_acc = vm * t_acc + half_amax * t_acc * t_acc
        t_in = (np.sqrt(vm * vm + two_amax * np.maximum(dist, 0.0)) - vm) / amax
        return np.where(dist <= d_acc, t_in, t_acc + (dist - d_acc) / vmax)

    def _stopping_distance(self, v: np.ndarray) -> np.ndarray:
        """drivers.stopping_distance at the emergency deceleration."""
        u, dt = self._u, self.scenario.sim_dt_s
        n = np.floor(v / u)
        return dt * (n * v - u * n * (n + 1.0) * 0.5)

    def _remaining(self, x: np.ndarray, zone_start: float) -> np.ndarray:
        """Distance a vehicle inside a zone still has to travel until its rear has left."""
        return self._zone_len - np.mod(x - zone_start, self.road.length)
