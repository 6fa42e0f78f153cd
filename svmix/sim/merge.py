"""Native kernel for the on-ramp merge: an open single-lane road fed by inflows.

Ramp positions share the main road's axis (the ramp ends at the merge point). Who is ahead
of whom is the order along that axis restricted to the vehicles each one can see ("views"):
the main view holds the main-road vehicles plus the ramp vehicles that have committed to
merging (they have "registered" at the junction, and main-road drivers brake for them as for
a leader at their axis position); the ramp view holds the ramp.

Nobody overtakes inside a view (everybody keeps the failsafe behind its leader), so the order
of a view changes only when a vehicle enters it (an insertion at the back, a ramp vehicle
committing between the two main-view vehicles around it) or leaves it (an exit at the front,
a ramp vehicle joining the main road). The kernel keeps each view as a doubly linked list over
the slots and updates it at those events, instead of sorting every step; `_refresh()`
rebuilds the lists from the positions by sorting (for state written from outside), and gives
the same lists.

Layout: arrays are vehicle-major, (M + 1, B), with row M a sentinel "no vehicle" (x = inf,
v = 0, features 0) that every missing link points to, and exposed as (B, M) views. Work
runs on the first K rows only, K = 1 + the highest slot in use in any env (slots are taken
lowest first), so empty slots cost nothing.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenarios import Merge
from .drivers import idm_free, idm_interaction, safe_speed, stopping_distance, time_to_cover
from .junction import brake_lookahead
from .kernel import Kernel, StepEvents
from .road import MergeRoad
from .traffic import InflowSchedule, assign_agents_vm, insertion_clear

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


def _put(a: np.ndarray, idx: np.ndarray, values) -> None:
    """a.flat[idx] = values; ndarray.put is several times slower than this assignment."""
    a.reshape(-1)[idx] = values


def _view(name: str) -> property:
    """A (B, M) view of a vehicle-major (M + 1, B) array, without the sentinel row."""
    return property(lambda self: getattr(self, name)[:self.num_slots].T)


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

        S = (M + 1, B)
        self._x = np.full(S, _FAR)
        self._x[M] = np.inf
        self._v = np.zeros(S)
        self._alive = np.zeros(S, bool)
        self._ramp = np.zeros(S, bool)
        self._rl = np.zeros(S, bool)
        self._c = np.zeros(S, bool)
        self._wait = np.zeros(S)
        self._entry = np.zeros(S, np.int64)
        self._agent_of = np.full(S, -1)
        # links (slot index, M = none): main view, ramp view, and the resulting leader
        self._mlead = np.full(S, M)
        self._mfol = np.full(S, M)
        self._rlead = np.full(S, M)
        self._rfol = np.full(S, M)
        self._lead = np.full(S, M)
        self._fol = np.full(S, M)
        self._gap = np.full(S, np.inf)
        self._xy = np.zeros((2, M + 1, B))
        self._cols = np.arange(B)
        self._K = 1
        self._j = np.zeros(0, np.intp)
        self._cj = ()
        self._stale = False
        # per env: back of the main view, back of the ramp, front-most uncommitted ramp driver
        self._tail_m = np.full(B, M)
        self._tail_r = np.full(B, M)
        self._next = np.full(B, M)
        self.agent_vehicle = np.full((B, N), -1)
        self.time_s = np.zeros(B)
        self.entered = np.zeros(B, np.int64)
        self.reset()

    # -- (B, M) views of the state --------------------------------------------------------
    x = _view("_x")
    v = _view("_v")
    alive = _view("_alive")
    on_ramp = _view("_ramp")
    is_rl = _view("_rl")
    committed = _view("_c")
    wait_s = _view("_wait")
    entry = _view("_entry")
    agent_of = _view("_agent_of")
    gap = _view("_gap")

    @property
    def leader(self) -> np.ndarray:
        lead = self._lead[:self.num_slots]
        return np.where(lead >= self.num_slots, -1, lead).T

    @property
    def follower(self) -> np.ndarray:
        fol = self._fol[:self.num_slots]
        return np.where(fol >= self.num_slots, -1, fol).T

    @property
    def xy(self) -> np.ndarray:
        return self._xy[:, :self.num_slots].transpose(2, 1, 0)

    # -- Kernel API ----------------------------------------------------------------------
    def reset(self, envs: np.ndarray | None = None) -> None:
        e = np.ones(self.num_envs, bool) if envs is None else np.asarray(envs, bool)
        M = self.num_slots
        self._x[:M, e] = _FAR
        self._v[:, e] = 0.0
        for arr in (self._alive, self._ramp, self._rl, self._c):
            arr[:, e] = False
        for arr in (self._mlead, self._mfol, self._rlead, self._rfol, self._lead, self._fol):
            arr[:, e] = M
        self._gap[:, e] = np.inf
        self._xy[:, :, e] = 0.0
        for ptr in (self._tail_m, self._tail_r, self._next):
            ptr[e] = M
        self._agent_of[:, e] = -1
        self.agent_vehicle[e] = -1
        self._wait[:, e] = 0.0
        self.time_s[e] = 0.0
        self.entered[e] = 0
        self.inflow.reset(e)
        self._insert()  # vehicles due at t = 0
        self._update()
        self._publish()
        self._positions()

    def step(self, rl_accel: np.ndarray | None) -> StepEvents:
        sc = self.scenario
        B = self.num_envs
        cmd = None
        if rl_accel is not None:
            # Scatter the agents' commands onto the vehicles they control.
            cmd = np.full(self._x.shape, np.nan)
            a = np.clip(rl_accel, sc.rl_accel_min_mps2, sc.rl_accel_max_mps2)
            b, j = np.nonzero(self.agent_vehicle >= 0)
            cmd[self.agent_vehicle[b, j], b] = a[b, j]
        rear = np.zeros(B, bool)
        conflict = np.zeros(B, bool)
        inserted = np.zeros(B, np.int64)
        exited = np.zeros(B, np.int64)
        for _ in range(sc.sim_substeps):
            self._move(cmd)
            self.time_s += sc.sim_dt_s
            exited += self._exit()
            inserted += self._insert()
            r, c = self._update()
            rear |= r
            conflict |= c
        self._publish()
        self._positions()
        K = self._K
        assign_agents_vm(self.agent_vehicle, self._agent_of,
                         self._alive[:K] & self._rl[:K] & (self._agent_of[:K] < 0), self._entry)
        waiting = self.inflow.waiting(self.time_s).sum(axis=1)
        return StepEvents(collided=rear | conflict, rear_end=rear, conflict=conflict,
                          inserted=inserted, exited=exited, waiting=waiting)

    # -- views -----------------------------------------------------------------------------
    def _refresh(self) -> tuple[np.ndarray, np.ndarray]:
        """Rebuild the view lists from the positions (state written from outside), then
        recompute leaders, gaps and positions; report collisions."""
        self._rebuild_links()
        res = self._update(decide=False)
        self._publish()
        self._positions()
        return res

    def _rebuild_links(self) -> None:
        """The view lists from a sort of the positions."""
        self._stale = False
        M, B = self.num_slots, self.num_envs
        rows = np.arange(B)[:, None]
        x = self._x[:M].T
        alive, ramp = self._alive[:M].T, self._ramp[:M].T
        order = np.argsort(np.where(alive, x, _FAR), axis=1, kind="stable")
        padded = np.concatenate([order, np.full((B, 1), M)], axis=1)
        for member, lead, fol in ((alive & (~ramp | self._c[:M].T), self._mlead, self._mfol),
                                  (alive & ramp, self._rlead, self._rfol)):
            nxt, prv = _view_neighbours(member[rows, order])
            for link, idx in ((lead, nxt), (fol, prv)):
                out = np.full((B, M), M)
                out[rows, order] = padded[rows, np.where(idx < 0, M, idx)]
                link[:M] = np.where(member, out, M).T
        used = self._alive[:M].any(axis=1)
        self._K = int(np.flatnonzero(used)[-1]) + 1 if used.any() else 1
        cols = self._cols
        for ptr, member, key in (
                (self._tail_m, alive & (~ramp | self._c[:M].T), x),
                (self._tail_r, alive & ramp, x),
                (self._next, alive & ramp & ~self._c[:M].T, -x)):
            k = np.where(member, key, np.inf)
            i = k.argmin(axis=1)
            ptr[:] = np.where(np.isfinite(k[cols, i]), i, M)

    def _update(self, decide: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Take the ramp drivers' merge decisions, then recompute leaders, followers and gaps
        from the view lists; report (rear-end, merge-conflict) collisions per env."""
        if self._stale:
            self._rebuild_links()
        if decide:
            self._decide_merge()
        K, B = self._K, self.num_envs
        L = self.scenario.vehicle_length_m
        # Only the vehicles present (a quarter of the slots in use, typically) are worked
        # on: flat indices into the (M + 1, B) arrays; empty slots keep leader M, gap inf.
        self._j = j = np.flatnonzero(self._alive[:K])
        x, ramp, c = self._x.take(j), self._ramp.take(j), self._c.take(j)
        mlead, rlead = self._mlead.take(j), self._rlead.take(j)
        lead = np.where(~ramp | c, mlead, rlead)
        lidx = lead * B + j % B
        gap = self._x.take(lidx) - L - x  # the sentinel is at x = inf
        # what the next _move (and the MDP) read of the vehicles present, gathered once;
        # the (B, M) arrays are written once per MDP step (_publish)
        self._cj = (x, self._v.take(j), ramp, c, gap, lidx, lead)
        # Overlap with the leader: on one lane a rear-end collision; between a ramp vehicle
        # and a main-road one (a committed ramp vehicle is its main-road follower's leader)
        # only where both bodies are on the merged lane, i.e. the follower's front is past
        # the start of the zone where the lanes overlap — a side collision at the merge.
        rear = np.zeros(B, bool)
        conflict = np.zeros(B, bool)
        overlap = gap < -1e-6
        if overlap.any():
            cross = ramp != self._ramp.take(lidx)
            env = j % B
            conflict[env[overlap & cross & (x > self._zone_start)]] = True
            rear[env[overlap & ~cross]] = True
        return rear, conflict

    def _publish(self) -> None:
        """Write leaders, followers and gaps of the vehicles present into the slot arrays
        (empty slots hold M / inf since they emptied)."""
        j = self._j
        _, _, ramp, _, gap, lidx, lead = self._cj
        _put(self._lead, j, lead)
        _put(self._fol, j, np.where(ramp, self._rfol.take(j), self._mfol.take(j)))
        _put(self._gap, j, gap)

    def _decide_merge(self) -> None:
        """Gap acceptance at the merge (SUMO's rule for links merging into one lane), taken
        once per ramp driver, first come first served on the ramp: the front-most ramp driver
        that has not committed yet, once it is within its brake lookahead of the zone,
        commits when

        - the main-view vehicle behind it can keep the failsafe behind it braking at most at
          the comfortable deceleration now (from now on it is that vehicle's leader, at its
          axis position), and could brake for it landing at the merge point comfortably;
        - it can itself keep the failsafe behind the main-view vehicle ahead braking at most
          comfortably, and that vehicle leaves room to land at the merge point.

        A driver who has waited `merge_patience_s` settles for emergency deceleration in
        these checks — without this, ramp drivers facing 1.8 s headways would wait forever
        (SUMO would teleport them); as the follower can still brake for it, this never
        causes a collision. A driver that can no longer stop before the zone goes (the only
        way a merge collision can happen). A committed driver is linked into the main view
        between the two vehicles around it and stays committed until it has joined."""
        sc, p = self.scenario, self.scenario.human
        dt, be = sc.sim_dt_s, sc.emergency_decel_mps2
        K, B, M = self._K, self.num_envs, self.num_slots
        c = self._next
        ci = c * B + self._cols
        x_c = self._x.take(ci)  # inf: no candidate
        v_c = self._v.take(ci)
        d_r = np.maximum(self._zone_start - x_c, 0.0)
        near = (c < M) & (d_r < brake_lookahead(v_c, p, dt))
        if not near.any():
            return
        b = np.flatnonzero(near)
        c, x_c, v_c, d_r = c[b], x_c[b], v_c[b], d_r[b]
        nb = b.size
        # the main-view vehicles around it: the nearest behind (or beside) and ahead
        x = self._x[:K, b]
        in_main = self._alive[:K, b] & (~self._ramp[:K, b] | self._c[:K, b])
        xb = np.where(in_main & (x <= x_c), x, -np.inf)
        f = xb.argmax(axis=0)
        xa = np.where(in_main & (x > x_c), x, np.inf)
        ldr = xa.argmin(axis=0)
        r = np.arange(nb)
        x_f, x_l = xb[f, r], xa[ldr, r]
        has_f, has_l = x_f > -np.inf, x_l < np.inf
        f, ldr = np.where(has_f, f, M), np.where(has_l, ldr, M)
        L = sc.vehicle_length_m
        mx = self.road.merge_x
        decel = np.where(self._wait[c, b] >= sc.merge_patience_s, be, p.decel_mps2)
        v_f, v_l = self._v[f, b], self._v[ldr, b]
        x_f = np.where(has_f, x_f, 0.0)  # (keep the maths finite where there is none)
        x_l = np.where(has_l, x_l, 0.0)
        g_land = mx - L - x_f
        brake_ok = v_f * dt + stopping_distance(v_f, decel, dt) <= g_land + stopping_distance(
            v_c, decel, dt)
        now_ok = safe_speed(x_c - L - x_f, v_c, be, dt) >= v_f - decel * dt
        ok = ~has_f | ((g_land >= p.min_gap_m) & brake_ok & now_ok)
        t_reach = time_to_cover(mx - x_c, v_c, p.accel_mps2, sc.speed_limit_mps)
        land = x_l + v_l * t_reach - L - mx
        lead_ok = safe_speed(x_l - L - x_c, v_l, be, dt) >= v_c - decel * dt
        ok &= ~has_l | ((land >= p.min_gap_m) & lead_ok)
        cannot_stop = safe_speed(d_r, 0.0, be, dt) < v_c - be * dt
        new = ok | cannot_stop
        if not new.any():
            return
        b, c, f, ldr = b[new], c[new], f[new], ldr[new]
        self._c[c, b] = True
        # link it in between (writes to the sentinel row M of the view lists are harmless:
        # nothing reads them; its _lead / _fol stay M)
        self._mlead[c, b] = ldr
        self._mfol[c, b] = f
        self._mfol[ldr, b] = c
        self._mlead[f, b] = c
        self._tail_m[b] = np.where(f == M, c, self._tail_m[b])
        self._next[b] = self._rfol[c, b]

    def _positions(self) -> None:
        """xy of the vehicles present (empty slots stay at (0, 0), as road.xy(0) gives)."""
        j = self._j
        x, _, ramp = self._cj[:3]
        xy = self.road.xy(x, ramp)
        flat = self._xy.reshape(2, -1)
        flat[0, j] = xy[:, 0]
        flat[1, j] = xy[:, 1]

    # -- physics -------------------------------------------------------------------------
    def _move(self, cmd: np.ndarray | None) -> None:
        sc, p = self.scenario, self.scenario.human
        dt, be = sc.sim_dt_s, sc.emergency_decel_mps2
        K, B, M = self._K, self.num_envs, self.num_slots
        # The vehicles present (from _update; nothing entered or left since): flat indices.
        j = self._j
        x, v, ramp, c, gap, lidx, _ = self._cj
        v_lead = self._v.take(lidx)  # the sentinel's speed is 0
        _put(self._wait, j, np.where(ramp, self._wait.take(j) + np.where(v < 0.1, dt, 0.0), 0.0))

        # IDM against the leader (none: gap = inf, no interaction).
        inter = idm_interaction(v, v_lead, gap, p)
        acc = p.accel_mps2 * (idm_free(v, p) - inter)
        # Ramp drivers that have not committed (see _decide_merge) stop at the zone entry:
        # the same formulas, on just those (few) vehicles.
        w = np.flatnonzero(ramp & ~c)
        if w.size:
            xw, vw = x[w], v[w]
            d_r = np.maximum(self._zone_start - xw, 0.0)
            stop = (xw < self._zone_start) & (d_r < brake_lookahead(vw, p, dt))
            w, vw, d_r = w[stop], vw[stop], d_r[stop]
            inter_w = np.maximum(inter[w], idm_interaction(vw, 0.0, d_r, p))
            acc[w] = p.accel_mps2 * (idm_free(vw, p) - inter_w)
        if sc.human_noise_std > 0:
            noise = self.rng.standard_normal((B, M))  # the same draws as over all slots
            acc += np.sqrt(dt) * sc.human_noise_std * noise.take((j % B) * M + j // B)
        if cmd is not None:
            acc = np.where(self._agent_of.take(j) >= 0, cmd.take(j), acc)

        v_new = np.minimum(v + acc * dt, sc.speed_limit_mps)
        np.minimum(v_new, safe_speed(gap, v_lead, be, dt), out=v_new)
        if w.size:
            v_new[w] = np.minimum(v_new[w], safe_speed(d_r, 0.0, be, dt))
        np.maximum(v_new, np.maximum(v - be * dt, 0.0), out=v_new)
        _put(self._v, j, v_new)
        x_new = x + v_new * dt
        _put(self._x, j, x_new)
        # Ramp vehicles whose front passes the merge point are on the main road from now on
        # (they are committed, so in the main view already): they leave the ramp view.
        joined = ramp & (x_new >= self.road.merge_x)
        if joined.any():
            jj = j[joined]
            m, b = np.divmod(jj, B)
            if not self._c[m, b].all():
                # Not in the main view yet (cannot happen while committing is sticky):
                # rebuild the views from the positions after this substep.
                self._stale = True
            self._ramp[m, b] = False
            self._c[m, b] = False
            self._rlead[self._rfol[m, b], b] = M
            self._rfol[m, b] = M
            self._rlead[m, b] = M
            t = self._tail_r
            t[:] = np.where(self._ramp.take(t * B + self._cols), t, M)

    def _exit(self) -> np.ndarray:
        K, M = self._K, self.num_slots
        gone = self._alive[:K] & ~self._ramp[:K] & (self._x[:K] >= self.road.length)
        if not gone.any():
            return np.zeros(self.num_envs, np.int64)
        m, b = np.nonzero(gone)
        self._alive[m, b] = False
        self._x[m, b] = _FAR
        self._v[m, b] = 0.0
        # the leaving vehicles are the front of the main view
        self._mlead[self._mfol[m, b], b] = M
        for link in (self._mlead, self._mfol, self._lead, self._fol):
            link[m, b] = M
        self._gap[m, b] = np.inf
        self._xy[:, m, b] = 0.0
        ag = self._agent_of[m, b]
        has = ag >= 0
        self.agent_vehicle[b[has], ag[has]] = -1
        self._agent_of[m, b] = -1
        self._rl[m, b] = False
        t = self._tail_m
        t[:] = np.where(self._alive.take(t * self.num_envs + self._cols), t, M)
        return gone.sum(axis=0)

    def _insert(self) -> np.ndarray:
        sc = self.scenario
        p = sc.human
        B, M, cols = self.num_envs, self.num_slots, self._cols
        count = np.zeros(B, np.int64)
        for ramp in (False, True):
            stream, waiting = self.inflow.next_on_road(self.time_s, ramp)
            if not waiting.any():
                continue
            entry_x = (self.road.ramp_start if ramp else 0.0) + sc.vehicle_length_m
            # The newcomer is the back of its view: behind the last vehicle of the ramp, or
            # of the main view (main-road vehicles and committed ramp vehicles; these are
            # at the ramp's axis positions, far beyond the main entry).
            tail = self._tail_r if ramp else self._tail_m
            ti = tail * B + cols
            gap = self._x.take(ti) - sc.vehicle_length_m - entry_x  # inf: empty road
            v_last = self._v.take(ti)
            v_dep = self.inflow.depart_speed[stream]
            ok = waiting & insertion_clear(gap, v_last, v_dep, p.min_gap_m, p.decel_mps2,
                                           sc.sim_dt_s)
            if not ok.any():
                continue
            b = np.flatnonzero(ok)
            used = self._alive[:M, b]
            m = np.argmin(used, axis=0)  # lowest free slot
            has_free = ~used[m, np.arange(b.size)]
            b, m = b[has_free], m[has_free]
            if b.size == 0:
                continue
            t = tail[b]
            if ramp:
                self._rlead[m, b] = t
                self._rfol[m, b] = M
                self._rfol[t, b] = m
                self._next[b] = np.where(self._next[b] == M, m, self._next[b])
            else:
                self._mlead[m, b] = t
                self._mfol[m, b] = M
                self._mfol[t, b] = m
            tail[b] = m
            self._x[m, b] = entry_x
            self._v[m, b] = v_dep[b]
            self._alive[m, b] = True
            self._ramp[m, b] = ramp
            self._rl[m, b] = self.inflow.is_rl[stream[b]]
            self._c[m, b] = False
            self._wait[m, b] = 0.0
            self._agent_of[m, b] = -1
            self._entry[m, b] = self.entered[b]
            self.entered[b] += 1
            self.inflow.inserted[b, stream[b]] += 1
            count[b] += 1
            self._K = max(self._K, int(m.max()) + 1)
        return count
