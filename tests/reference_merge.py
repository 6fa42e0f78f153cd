"""A slow, obvious reference of the merge kernel's step: one environment, plain Python loops
over a list of vehicles, scalar `math`. Written from the rules of svmix/sim/merge.py (and the
driver / junction / inflow rules it uses), deliberately sharing no code with svmix/sim, so
that the vectorised kernel can be checked against it (tests/test_reference_merge.py).

Each vehicle is a `Vehicle` record that knows the slot the kernel gives it (the lowest free
one when it enters), so the two can be compared slot by slot. Who follows whom is kept as
two ordered Python lists, back first:

- the main view: main-road vehicles and committed ramp vehicles (at their axis positions);
- the ramp view: every vehicle still on the ramp, committed or not.

Nobody overtakes inside a view, so a view's order changes only when a vehicle enters it (an
insertion goes to the back, a committing ramp vehicle goes between the main-view vehicles
around it) or leaves it (exits at the front of the main view, joins at the front of the
ramp). A vehicle's leader is the next one in its view: main-road and committed ramp vehicles
follow the main view, uncommitted ramp vehicles the ramp view.

One simulation substep: move (every vehicle from the same old state), time += dt, exits,
insertions (main entry, then ramp entry, at most one each), the merge decision of the
front-most uncommitted ramp vehicle, then collisions (each vehicle against its leader).
After the substeps of an MDP step, free agent slots take waiting RL vehicles first in, first
out.

Each vehicle drives towards its own desired speed (SUMO's speedFactor: the limit times its
factor, at most the IDM v0, and never faster); the factors of an episode's vehicles are
given in order of entry. The road has Flow's junction lanes: the main road runs
`main_junction_m` from its yield line to the merge point, the ramp ends in
`ramp_junction_m` of lane limited to `ramp_junction_speed_mps` (times the driver's speed
factor), which ramp drivers slow down for as SUMO's IDM does for a lower limit ahead. The
ramp has the right of way: a ramp driver commits unless the main-road vehicle it would pass
can no longer stop for it braking at the emergency deceleration, and a main-road driver
within its brake look-ahead of its yield line stops there for the ramp vehicle nearest the
merge when that one could reach the merge point before the main-road driver has cleared it
plus main_yield_gap_s, unless it can no longer stop comfortably. The ramp driver is then
linked into the main view ahead of the main-road driver it passes. An entry is clear where
IDM would not brake from the depart speed; an RL command is capped at the IDM speed (the
yield stop and the lane limit included).
"""

from __future__ import annotations

import math


class Vehicle:
    __slots__ = ("slot", "x", "v", "ramp", "rl", "c", "wait", "entry", "agent", "vdes")

    def __init__(self, slot, x, v, ramp, rl, c=False, wait=0.0, entry=0, agent=-1,
                 vdes=30.0):
        self.slot, self.x, self.v = int(slot), float(x), float(v)
        self.ramp, self.rl, self.c = bool(ramp), bool(rl), bool(c)
        self.wait, self.entry, self.agent = float(wait), int(entry), int(agent)
        self.vdes = float(vdes)

    def __repr__(self):
        return (f"Vehicle(slot={self.slot}, x={self.x:.3f}, v={self.v:.3f}, ramp={self.ramp}, "
                f"c={self.c}, rl={self.rl}, agent={self.agent})")


class ReferenceMerge:
    def __init__(self, sc, vehicles, agent_vehicle, inserted, time_s, entered,
                 speed_factors=(), main_order=None):
        """vehicles: list of Vehicle; agent_vehicle: N slots (-1 free); inserted: per inflow
        stream, vehicles inserted so far; time_s, entered: as the kernel's; speed_factors:
        the factor of the k-th vehicle to enter (1 beyond the list); main_order: the main
        view's slots, back first (default: by position)."""
        self.sc = sc
        self.factors = [float(f) for f in speed_factors]
        self.n_main_yield = 0  # main-road drivers stopping for a ramp vehicle
        self.p = sc.human
        self.dt = sc.dt_s / sc.sim_substeps
        self.L = sc.vehicle_length_m
        self.M = sc.vehicle_slots
        self.N = sc.agents
        self.junction_m = sc.main_junction_m
        self.ramp_lane_m = sc.ramp_junction_m
        self.ramp_lane_speed = sc.ramp_junction_speed_mps
        self.merge_x = sc.main_inflow_edge_m + sc.pre_merge_m + self.junction_m
        self.length = self.merge_x + sc.post_merge_m
        self.ramp_start = self.merge_x - (sc.ramp_inflow_edge_m + sc.ramp_m + self.ramp_lane_m)
        # a yielding main-road driver's front stays behind the junction's start
        self.line = self.merge_x - max(self.L, self.junction_m)
        # the lanes overlap over the last lane_width / sin(angle) metres before the merge
        zone = sc.lane_width_m / math.sin(math.radians(sc.merge_angle_deg))
        self.zone_start = self.merge_x - zone
        # inflow streams: (on ramp, period, is_rl, depart speed), SUMO-like equally spaced
        rl_vph = sc.main_inflow_vph * sc.rl_fraction
        streams = [(False, sc.main_inflow_vph - rl_vph, False, sc.main_depart_speed_mps),
                   (False, rl_vph, True, sc.main_depart_speed_mps),
                   (True, sc.ramp_inflow_vph, False, sc.ramp_depart_speed_mps)]
        self.streams = [(r, 3600.0 / vph, rl, vd) for r, vph, rl, vd in streams if vph > 0]
        assert len(inserted) == len(self.streams)
        self.inserted = [int(n) for n in inserted]
        self.time = float(time_s)
        self.entered = int(entered)
        self.agents = [int(s) for s in agent_vehicle]
        self.vehicles = {veh.slot: veh for veh in vehicles}
        # views, back first, from the positions (ties: lower slot behind, a stable sort)
        order = sorted(vehicles, key=lambda veh: (veh.x, veh.slot))
        self.main = [veh for veh in order if not veh.ramp or veh.c]
        if main_order is not None:
            self.main = [self.vehicles[m] for m in main_order]
        self.ramp = [veh for veh in order if veh.ramp]
        # counters of what happened (for the tests' "was it exercised" checks)
        self.n_commit = self.n_cannot_stop = self.n_joined = 0
        self.n_ramp_stop = 0  # ramp drivers braking for the zone entry
        self.n_lead_refused = 0

    @classmethod
    def from_kernel(cls, k, b):
        """The state of env b of a MergeKernel (read through its public (B, M) views)."""
        vehicles = []
        for m in range(k.num_slots):
            if k.alive[b, m]:
                vehicles.append(Vehicle(m, k.x[b, m], k.v[b, m], k.on_ramp[b, m], k.is_rl[b, m],
                                        k.committed[b, m], k.wait_s[b, m], k.entry[b, m],
                                        k.agent_of[b, m], k.desired_speed[b, m]))
        # the main view as the kernel links it (a committed ramp vehicle can be linked ahead
        # of a main-road driver waiting at its line though still behind it on the axis)
        main = {veh.slot for veh in vehicles if not veh.ramp or veh.c}
        led = {int(k.leader[b, m]) for m in main}
        order = [m for m in main if m not in led]
        while order and int(k.leader[b, order[-1]]) >= 0:
            order.append(int(k.leader[b, order[-1]]))
        return cls(k.scenario, vehicles, k.agent_vehicle[b].tolist(), k.inflow.inserted[b].tolist(),
                   k.time_s[b], k.entered[b],
                   k._SF[b].tolist() if k.scenario.speed_dev > 0 else (),
                   order if len(order) == len(main) else None)

    # -- scalar building blocks ---------------------------------------------------------------
    def idm_inter(self, v, v_lead, gap):
        """(s*/s)^2, gap floored at 1 mm."""
        p = self.p
        b = 2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2)
        s_star = p.min_gap_m + max(0.0, v * p.time_headway_s + v * (v - v_lead) / b)
        ratio = s_star / max(gap, 1e-3)
        return ratio * ratio

    def idm_free(self, v, vdes):
        q = v / vdes
        if self.p.delta == 4.0:  # squared twice, as the kernel (so that rounding agrees)
            q = q * q
            return 1.0 - q * q
        return 1.0 - q ** self.p.delta

    @staticmethod
    def stop_dist(v, decel, dt):
        """dt * sum_{k>=1} max(v - k u, 0), u = decel dt."""
        u = decel * dt
        n = math.floor(v / u)
        return dt * (n * v - u * n * (n + 1.0) * 0.5)

    def safe_speed(self, gap, v_lead, decel, dt):
        """Largest v with v dt + D(v) <= gap + D(v_lead) (budget capped at 1e7 m), minus
        1e-9, at least 0."""
        u = decel * dt
        budget = min(max(gap, 0.0) + self.stop_dist(v_lead, decel, dt), 1e7)
        n = int(math.floor((math.sqrt(1.0 + 8.0 * budget / (dt * u)) - 1.0) * 0.5))
        while n > 0 and dt * u * n * (n + 1) / 2 > budget:  # F(n u) = dt u n (n+1) / 2
            n -= 1
        while dt * u * (n + 1) * (n + 2) / 2 <= budget:
            n += 1
        v = (budget / dt + u * n * (n + 1.0) * 0.5) / (n + 1.0)
        return max(v - 1e-9, 0.0)

    @staticmethod
    def time_to_cover(dist, v, accel, vmax):
        v = min(v, vmax)
        t_acc = (vmax - v) / accel
        d_acc = v * t_acc + 0.5 * accel * t_acc * t_acc
        if dist <= d_acc:
            return (math.sqrt(v * v + 2.0 * accel * max(dist, 0.0)) - v) / accel
        return t_acc + (dist - d_acc) / vmax

    def factor(self, veh):
        return self.factors[veh.entry] if veh.entry < len(self.factors) else 1.0

    def lane_limit(self, veh):
        """A ramp driver's speed on the junction's ramp lane: the lane's limit times its
        speed factor, at most IDM's v0."""
        return min(self.p.v0_mps, self.ramp_lane_speed * self.factor(veh))

    def slow_for_limit(self, v, vlim, seen, vdes):
        """SUMO's IDM with a lower limit `seen` metres ahead: above it, IDM against a
        standing obstacle (no jam gap) at `seen` or at the limit's secure gap if farther;
        within the secure gap at most the limit; at or below it no bound."""
        p = self.p
        sq = 2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2)
        secure = vlim * p.time_headway_s + vlim * vlim / sq
        out = math.inf
        if v > vlim:
            r = (v * p.time_headway_s + v * v / sq) / max(seen, secure)
            out = v + p.accel_mps2 * (self.idm_free(v, vdes) - r * r) * self.dt
        return min(out, vlim) if seen < secure else out

    def lookahead(self, v):
        p = self.p
        return v * v / (2.0 * p.decel_mps2) + v * self.dt + p.min_gap_m + 5.0

    def leader(self, veh):
        """The next vehicle ahead in veh's view, or None."""
        view = self.main if (not veh.ramp or veh.c) else self.ramp
        i = view.index(veh)
        return view[i + 1] if i + 1 < len(view) else None

    def gap_to(self, veh, lead):
        return math.inf if lead is None else lead.x - self.L - veh.x

    # -- the step -------------------------------------------------------------------------------
    def step(self, rl_accel, noise=None):
        """One MDP step. rl_accel: N commands (agent order) or None (everybody IDM); noise:
        per substep a list of M standard normals (slot order) or None. Returns a dict of
        rear_end, conflict, inserted, exited, waiting."""
        sc = self.sc
        cmd = None
        if rl_accel is not None:
            cmd = [min(max(float(a), sc.rl_accel_min_mps2), sc.rl_accel_max_mps2)
                   for a in rl_accel]
        out = dict(rear_end=False, conflict=False, inserted=0, exited=0)
        for k in range(sc.sim_substeps):
            self.move(cmd, None if noise is None else noise[k])
            self.time += self.dt
            out["exited"] += self.exits()
            out["inserted"] += self.insert()
            self.decide()
            rear, conflict = self.collisions()
            out["rear_end"] |= rear
            out["conflict"] |= conflict
        self.assign_agents()
        out["waiting"] = sum(self.due(s) - self.inserted[s] for s in range(len(self.streams)))
        return out

    def move(self, cmd, noise):
        sc, p, dt, be = self.sc, self.p, self.dt, self.sc.emergency_decel_mps2
        new_v = {}
        # the ramp vehicle nearest the merge (ramp's right of way) and its earliest arrival
        # (no faster than the ramp lane's limit)
        front = None
        for veh in self.vehicles.values():
            if veh.ramp and (front is None or veh.x > front.x):
                front = veh
        t_front = math.inf if front is None else self.time_to_cover(
            self.merge_x - front.x, front.v, p.accel_mps2,
            min(front.vdes, self.lane_limit(front)))
        lane0 = self.merge_x - self.ramp_lane_m
        for veh in self.vehicles.values():
            lead = self.leader(veh)
            gap = self.gap_to(veh, lead)
            v_lead = 0.0 if lead is None else lead.v
            v = veh.v
            inter = self.idm_inter(v, v_lead, gap)
            # an uncommitted ramp driver close to the zone entry stops there (a standing
            # obstacle at the entry); a main-road driver may have to stop at its yield line
            stop = False
            if veh.ramp and not veh.c and veh.x < self.zone_start:
                d_r = max(self.zone_start - veh.x, 0.0)
                stop = d_r < self.lookahead(v)
                if stop:
                    self.n_ramp_stop += 1
            elif front is not None and not veh.ramp and veh.x < self.line:
                d_r = self.line - veh.x
                if d_r < self.lookahead(v):
                    t_own = self.time_to_cover(self.merge_x - veh.x + self.L, v, p.accel_mps2,
                                               veh.vdes)
                    can_stop = self.safe_speed(d_r, 0.0, p.decel_mps2, dt) >= v - p.decel_mps2 * dt
                    stop = t_front < t_own + sc.main_yield_gap_s and can_stop
                    self.n_main_yield += stop
            # the ramp's junction lane: its limit on it, slowing for it before
            vd, v_lane = veh.vdes, math.inf
            if veh.ramp:
                vlim = self.lane_limit(veh)
                if veh.x >= lane0:
                    vd = min(vd, vlim)
                else:
                    v_lane = self.slow_for_limit(v, vlim, lane0 - veh.x, veh.vdes)
            if stop:
                inter = max(inter, self.idm_inter(v, 0.0, d_r))
            # SUMO's safe speed: the vType's IDM speed, the stop and the lane limit included
            v_idm = min(v + p.accel_mps2 * (self.idm_free(v, vd) - inter) * dt, vd)
            acc = p.accel_mps2 * (self.idm_free(v, vd) - inter)
            if noise is not None and sc.human_noise_std > 0:
                acc += math.sqrt(dt) * sc.human_noise_std * noise[veh.slot]
            if cmd is not None and veh.agent >= 0:
                acc = cmd[veh.agent]
            w = min(v + acc * dt, vd)
            if cmd is not None and veh.agent >= 0:
                w = min(w, v_idm)
            w = min(w, v_lane)
            w = min(w, self.safe_speed(gap, v_lead, be, dt))
            if stop:
                w = min(w, self.safe_speed(d_r, 0.0, be, dt))
            w = max(w, v - be * dt, 0.0)
            new_v[veh.slot] = w
        for veh in self.vehicles.values():
            # waiting time on the ramp counts while (nearly) stopped; off the ramp it is 0
            veh.wait = (veh.wait + (dt if veh.v < 0.1 else 0.0)) if veh.ramp else 0.0
            veh.v = new_v[veh.slot]
            veh.x = veh.x + veh.v * dt
        for veh in list(self.ramp):
            if veh.x >= self.merge_x:  # on the main road from now on (in the main view already)
                assert veh.c, f"uncommitted ramp vehicle reached the merge point: {veh}"
                veh.ramp = veh.c = False
                self.ramp.remove(veh)
                self.n_joined += 1

    def exits(self):
        gone = [veh for veh in self.vehicles.values() if not veh.ramp and veh.x >= self.length]
        for veh in gone:
            self.main.remove(veh)
            del self.vehicles[veh.slot]
            if veh.agent >= 0:
                self.agents[veh.agent] = -1
        return len(gone)

    def due(self, s):
        return math.floor(self.time / self.streams[s][1] + 1e-9) + 1

    def insert(self):
        sc, p = self.sc, self.p
        count = 0
        for on_ramp in (False, True):
            # the waiting vehicle that has been due longest (first stream on a tie)
            best, best_t = None, math.inf
            for s, (r, period, rl, vd) in enumerate(self.streams):
                if r == on_ramp and self.due(s) - self.inserted[s] > 0:
                    if self.inserted[s] * period < best_t:
                        best, best_t = s, self.inserted[s] * period
            if best is None:
                continue
            _, _, rl, v_dep = self.streams[best]
            entry_x = (self.ramp_start if on_ramp else 0.0) + self.L
            view = self.ramp if on_ramp else self.main
            last = view[0] if view else None
            gap = self.gap_to(Vehicle(-1, entry_x, 0.0, on_ramp, False), last)
            v_last = 0.0 if last is None else last.v
            # clear where IDM would not brake from the depart speed (SUMO's insertion rule)
            s_star = max(0.0, v_dep * p.time_headway_s + v_dep * (v_dep - v_last)
                         / (2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2)))
            if gap < math.inf and gap - p.min_gap_m < s_star:
                continue
            free = [m for m in range(self.M) if m not in self.vehicles]
            if not free:
                continue
            f = self.factors[self.entered] if self.entered < len(self.factors) else 1.0
            vmax, v0 = sc.speed_limit_mps, p.v0_mps
            vdes = min(v0, vmax * f) if f < 1.0 else min(v0, vmax)
            veh = Vehicle(free[0], entry_x, v_dep, on_ramp, rl, entry=self.entered, vdes=vdes)
            self.entered += 1
            self.inserted[best] += 1
            self.vehicles[veh.slot] = veh
            view.insert(0, veh)
            count += 1
        return count

    def decide(self):
        """The merge decision of the front-most uncommitted ramp driver (first come first
        served), once it is within its brake lookahead of the zone entry."""
        cand = None
        for veh in reversed(self.ramp):  # front first
            if not veh.c:
                cand = veh
                break
        if cand is None:
            return
        if max(self.zone_start - cand.x, 0.0) < self.lookahead(cand.v):
            self.decide_ramp_priority(cand)

    def decide_ramp_priority(self, cand):
        """The ramp's right of way: `cand` (within its look-ahead) commits unless the
        main-road driver it would pass (the front-most one behind its line) can no longer stop
        there at the emergency deceleration, or it cannot keep the failsafe behind (and land
        behind) the main-view vehicle it would follow; it goes if it cannot stop. It is
        linked in ahead of that main-road driver."""
        sc, p, dt, be = self.sc, self.p, self.dt, self.sc.emergency_decel_mps2
        x_c, v_c = cand.x, cand.v
        d_r = max(self.zone_start - x_c, 0.0)
        L, mx, line = self.L, self.merge_x, self.line
        f = None
        for m in sorted(self.vehicles):
            veh = self.vehicles[m]
            if not veh.ramp and veh.x < line and (f is None or veh.x > f.x):
                f = veh
        if f is not None:
            i = self.main.index(f)
            ldr = self.main[i + 1] if i + 1 < len(self.main) else None
        else:
            ldr = self.main[0] if self.main else None  # behind everybody
        ok = f is None or self.safe_speed(line - f.x, 0.0, be, dt) >= f.v - be * dt
        if ldr is not None:
            t_reach = self.time_to_cover(mx - x_c, v_c, p.accel_mps2, sc.speed_limit_mps)
            land = ldr.x + ldr.v * t_reach - L - mx
            lead_ok = self.safe_speed(ldr.x - L - x_c, ldr.v, be, dt) >= v_c - be * dt
            # (counted: the checks on the leader alone refused this driver)
            self.n_lead_refused += ok and not (land >= p.min_gap_m and lead_ok) and not (
                self.safe_speed(d_r, 0.0, be, dt) < v_c - be * dt)
            ok = ok and land >= p.min_gap_m and lead_ok
        cannot_stop = self.safe_speed(d_r, 0.0, be, dt) < v_c - be * dt
        if not (ok or cannot_stop):
            return
        cand.c = True
        self.n_commit += 1
        self.n_cannot_stop += cannot_stop and not ok
        if f is not None:
            self.main.insert(self.main.index(f) + 1, cand)
        else:
            self.main.insert(0, cand)

    def collisions(self):
        """Each vehicle against its leader: overlap on one road is a rear-end collision;
        between a ramp and a main-road vehicle it is a merge conflict only once the
        follower's front is past the start of the zone where the lanes overlap."""
        rear = conflict = False
        for veh in self.vehicles.values():
            lead = self.leader(veh)
            if lead is None or not self.gap_to(veh, lead) < -1e-6:
                continue
            if veh.ramp != lead.ramp:
                conflict = conflict or veh.x > self.zone_start
            else:
                rear = True
        return rear, conflict

    def assign_agents(self):
        """Free agent slots (lowest first) take the waiting RL vehicles, earliest entry first."""
        waiting = sorted((veh for veh in self.vehicles.values() if veh.rl and veh.agent < 0),
                         key=lambda veh: veh.entry)
        for j in range(self.N):
            if self.agents[j] < 0 and waiting:
                veh = waiting.pop(0)
                veh.agent = j
                self.agents[j] = veh.slot

    # -- what the tests compare ---------------------------------------------------------------
    def slot_arrays(self):
        """Per slot (M): alive, x, v, on_ramp, is_rl, committed, wait, entry, agent_of,
        leader slot (-1 none), gap — for the vehicles present."""
        M = self.M
        out = dict(alive=[False] * M, x={}, v={}, on_ramp={}, is_rl={}, committed={},
                   wait_s={}, entry={}, agent_of={}, leader={}, gap={})
        for m, veh in self.vehicles.items():
            out["alive"][m] = True
            lead = self.leader(veh)
            for key, val in (("x", veh.x), ("v", veh.v), ("on_ramp", veh.ramp),
                             ("is_rl", veh.rl), ("committed", veh.c), ("wait_s", veh.wait),
                             ("entry", veh.entry), ("agent_of", veh.agent),
                             ("leader", -1 if lead is None else lead.slot),
                             ("gap", self.gap_to(veh, lead))):
                out[key][m] = val
        return out
