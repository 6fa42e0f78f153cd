"""A slow, obvious reference of the figure-eight step: one environment, plain Python loops over
the vehicles, scalar `math`. Written from the rules documented in svmix/sim/figure_eight_jit.py
and formulas.py, and deliberately sharing no code with them, so that the compiled kernel can
be checked against it (tests/test_reference.py).

State: lists x (loop position of the front bumper), v (speed), committed (a yielding driver
has accepted a gap; crossing="priority"), t_in (time since entering a junction region, 0
outside; crossing="fcfs"). Vehicle i's leader is vehicle i+1 (mod M): nobody overtakes.
"""

from __future__ import annotations

import math


class ReferenceFigureEight:
    def __init__(self, sc, x, v, committed=None, t_in=None):
        self.sc = sc
        r = sc.radius_m
        self.r = r
        straight = 2 * r + sc.junction_length_m  # each straight holds an internal lane
        ring = 1.5 * math.pi * r + 2 * sc.joint_length_m
        self.L = 2 * straight + 2 * ring
        self.M = sc.num_vehicles
        self.len = sc.vehicle_length_m
        hw = sc.lane_width_m / 2
        # conflict zones: the centre +- half a lane on each approach; a vehicle is inside
        # from the moment its front enters until its rear leaves
        self.zone_len = 2 * hw + self.len
        self.maj_start = straight / 2 - hw  # bottom->top crosses the centre half-way
        self.min_start = straight + ring + straight / 2 - hw  # right->left likewise
        # fcfs: a junction region starts junction_entry_m before the centre and ends with
        # the conflict zone; the internal lane is junction_length_m long, centred on it
        self.pre = sc.junction_entry_m - hw
        self.reg_len = self.pre + self.zone_len  # ... and ends when the rear leaves the zone
        self.t_in = [0.0] * self.M if t_in is None else [float(t) for t in t_in]
        rl = set(sc.rl_indices())
        self.is_rl = [i in rl for i in range(self.M)]
        self.rl_order = sorted(rl)  # agent j drives vehicle rl_order[j]
        self.x = [float(a) for a in x]
        self.v = [float(a) for a in v]
        self.committed = [False] * self.M if committed is None else [bool(c) for c in committed]
        self.n_foe_brake = 0  # vehicles that braked for a foe inside the crossing
        self.n_yield = 0  # vehicles stopping at the minor approach (gap acceptance)

    # -- scalar building blocks ---------------------------------------------------------------
    def idm_s_star_ratio_sq(self, v, v_lead, gap):
        p = self.sc.human
        s_star = p.min_gap_m + max(0.0, v * p.time_headway_s
                                   + v * (v - v_lead) / (2 * math.sqrt(p.accel_mps2 * p.decel_mps2)))
        return (s_star / max(gap, 1e-3)) ** 2

    def idm_free(self, v):
        p = self.sc.human
        if p.delta == 4.0:  # the kernel's operations (formulas.idm_free), to the last bit
            q = v / p.v0_mps
            q = q * q
            return 1.0 - q * q
        return 1.0 - (v / p.v0_mps) ** p.delta

    def stop_dist(self, v, decel, dt):
        """dt * sum_{k>=1} max(v - k u, 0), u = decel dt (speed first, then position)."""
        u = decel * dt
        n = math.floor(v / u)
        return dt * (n * v - u * n * (n + 1) / 2)

    def safe_speed(self, gap, v_lead, decel, dt):
        """Largest v with v dt + D(v) <= gap + D(v_lead), minus 1e-9, at least 0.
        F(v) = v dt + D(v) is piecewise linear between the kinks v = n u."""
        u = decel * dt
        budget = min(max(gap, 0.0) + self.stop_dist(v_lead, decel, dt), 1e7)
        # find the segment [n u, (n+1) u) holding the solution: F(n u) = dt u n (n+1) / 2
        n = int(math.floor((math.sqrt(1 + 8 * budget / (dt * u)) - 1) / 2))
        while n > 0 and dt * u * n * (n + 1) / 2 > budget:
            n -= 1
        while dt * u * (n + 1) * (n + 2) / 2 <= budget:
            n += 1
        v = (budget / dt + u * n * (n + 1) / 2) / (n + 1)
        return max(v - 1e-9, 0.0)

    def commanded_speed(self, i, acc, cmd, gap, v_lead, dt):
        """Vehicle i's next speed from its acceleration (an RL command replaces it), the speed
        limit, the failsafe behind the leader and at most the emergency braking."""
        sc, be = self.sc, self.sc.emergency_decel_mps2
        v = self.v[i]
        if cmd is not None and self.is_rl[i]:
            acc = cmd[self.rl_order.index(i)]
        w = min(v + acc * dt, sc.speed_limit_mps)
        if self.M > 1:
            w = min(w, self.safe_speed(gap, v_lead, be, dt))
        return max(w, v - be * dt, 0.0)

    def rl_idm_cap(self, v, v_lead, gap, dt):
        """SUMO's safe speed, the RL vType's own IDM speed behind the
        leader (junction_human's parameters), braking at most at b_e."""
        q, be = self.sc.junction_human, self.sc.emergency_decel_mps2
        r_j = 0.0
        if self.M > 1:
            s_j = q.min_gap_m + max(0.0, v * q.time_headway_s
                                    + v * (v - v_lead) / (2 * math.sqrt(q.accel_mps2
                                                                        * q.decel_mps2)))
            r_j = (s_j / max(gap, 1e-3)) ** 2
        a_j = q.accel_mps2 * (self.idm_free(v) - r_j)
        return max(v + a_j * dt, max(v - be * dt, 0.0))

    def idm_stop_speed(self, v, gap, dt):
        """SUMO's MSCFModel_IDM::stopSpeed with the vType junction_human (no jam gap; from
        rest, the Euler maximumSafeStopSpeed with a one-step headway; at most gap / dt)."""
        q = self.sc.junction_human
        if gap < 0.01:
            return 0.0
        s = max(0.0, v * q.time_headway_s + v * v / (2 * math.sqrt(q.accel_mps2 * q.decel_mps2)))
        r = max(0.0, v + dt * q.accel_mps2 * (self.idm_free(v) - (s / gap) ** 2))
        if v < 1e-3 and r < 1e-3:
            g = gap - 1e-3
            if g < 0:
                return 0.0
            b = q.decel_mps2 * dt
            n = math.floor(0.5 - (dt - 0.5 * math.sqrt(dt * dt + 4 * (dt * (2 * g / b - dt)
                                                                     + dt * dt))) / dt)
            h = 0.5 * n * (n - 1) * b * dt + n * b * dt
            r = n * b + (g - h) / (n * dt + dt)
        return min(r, gap / dt)

    def time_to_cover(self, dist, v, accel, vmax):
        v = min(v, vmax)
        t_acc = (vmax - v) / accel
        d_acc = v * t_acc + accel * t_acc * t_acc / 2
        if dist <= d_acc:
            return (math.sqrt(v * v + 2 * accel * max(dist, 0.0)) - v) / accel
        return t_acc + (dist - d_acc) / vmax

    def zone(self, x, start):
        """(inside, distance from the front to the zone entry, 0 inside)."""
        rel = (x - start) % self.L
        inside = 0.0 <= rel < self.zone_len
        return inside, (0.0 if inside else self.L - rel)

    def region(self, x, zone_start):
        """Progress of the front into the fcfs junction region of a zone, or None outside."""
        rel = (x - (zone_start - self.pre)) % self.L
        return rel if rel < self.reg_len else None

    def on_internal_lane(self, x, zone_start):
        centre = zone_start + self.sc.lane_width_m / 2
        return (x - (centre - self.sc.junction_length_m / 2)) % self.L \
            < self.sc.junction_length_m

    # -- the step -----------------------------------------------------------------------------
    def step(self, rl_accel, noise=None):
        """One MDP step. rl_accel: list of N commands (agent order) or None (all human);
        noise: per substep a list of M standard normals for the human drivers' acceleration
        noise (or None: no noise). Returns (rear_end, conflict)."""
        sc = self.sc
        cmd = None
        if rl_accel is not None:
            cmd = [min(max(a, sc.rl_accel_min_mps2), sc.rl_accel_max_mps2) for a in rl_accel]
        rear = conflict = False
        for k in range(sc.sim_substeps):
            r, c = self.substep(cmd, None if noise is None else noise[k])
            rear, conflict = rear or r, conflict or c
        return rear, conflict

    def substep(self, cmd, noise=None):
        if self.sc.crossing == "fcfs":
            return self.substep_fcfs(cmd, noise)
        if self.sc.crossing == "link_leader":
            return self.substep_link(cmd, noise)
        return self.substep_priority(cmd, noise)

    def substep_link(self, cmd, noise=None):
        """SUMO's link leaders (crossing="link_leader"). Each crossing point is half a lane
        before the centre, where the two lanes' edges meet. A foe with any part on the foe
        internal lane, its rear not yet a lane width past its crossing point, is a leader at
        gap g = (ego to its crossing point) - minGap - (foe rear to its crossing point) -
        lane width: followed when g >= 0, else ego stops at its stop line (before the
        junction, no deceleration limit) or brakes as hard as it may (on it). Ego may also
        drive up to minGap before its crossing point, at the IDM stop speed, timed by the
        foe's clearing time. On its internal lane ego ignores foes that entered later (a
        same-step pair: the slower yields, the lower index on equal speeds) unless their
        front has reached the crossing point, and brakes at most at b_e."""
        sc, p, M, L = self.sc, self.sc.human, self.M, self.L
        q = sc.junction_human
        dt = sc.dt_s / sc.sim_substeps
        be = sc.emergency_decel_mps2
        hw = sc.lane_width_m / 2
        half = sc.junction_length_m / 2
        ilen = sc.junction_length_m
        width = 2 * hw
        centres = (self.maj_start + hw, self.min_start + hw)
        x, v = self.x, self.v
        lane_pos = [[(x[i] - (c - half)) % L for c in centres] for i in range(M)]
        sq_j = 2 * math.sqrt(q.accel_mps2 * q.decel_mps2)
        v_new = []
        for i in range(M):
            dists = [(c - x[i]) % L for c in centres]
            k = 0 if dists[0] <= dists[1] else 1  # the centre reached next
            dc = dists[k]
            internal = lane_pos[i][0] < ilen or lane_pos[i][1] < ilen
            on_junction = dc <= half
            drv = q if internal else p
            sq = 2 * math.sqrt(drv.accel_mps2 * drv.decel_mps2)
            j = (i + 1) % M
            gap = math.inf if M == 1 else (x[j] - x[i]) % L - self.len

            def inter(vv, vl, g, drv=drv, sq=sq):
                s_star = drv.min_gap_m + max(0.0, vv * drv.time_headway_s + vv * (vv - vl) / sq)
                return (s_star / max(g, 1e-3)) ** 2
            ratio = 0.0 if M == 1 else inter(v[i], v[j], gap)
            cap = math.inf
            look = v[i] * dt + (v[i] + sc.rl_accel_max_mps2 * dt) ** 2 / (2 * p.decel_mps2) \
                + half + 5.0
            d_edge = dc - hw
            if dc < look and d_edge > -width:
                for f in range(M):
                    if f == i:
                        continue
                    pf = lane_pos[f][1 - k]
                    if pf >= ilen + self.len:
                        continue
                    back = half - hw + self.len - pf
                    if back + width < 0:
                        continue
                    in_way = back < self.len
                    earlier = self.t_in[f] > self.t_in[i] or (
                        self.t_in[f] == self.t_in[i]
                        and (v[f] > v[i] or (v[f] == v[i] and f > i)))
                    if on_junction and not in_way and not earlier:
                        continue
                    g = d_edge - q.min_gap_m - back - width
                    if g >= 0 and sc.junction_speeds == "idm":
                        s_j = q.min_gap_m + max(0.0, v[i] * q.time_headway_s
                                                + v[i] * (v[i] - v[f]) / sq_j)
                        r = max(0.0, v[i] + dt * q.accel_mps2 * (
                            self.idm_free(v[i]) - (s_j / max(g + q.min_gap_m, 1e-3)) ** 2))
                    elif g >= 0:
                        r = self.safe_speed(g, v[f], be, dt)
                    elif not on_junction and sc.junction_speeds == "idm":
                        r = self.idm_stop_speed(v[i], dc - half - 0.1, dt)  # POSITION_EPS
                    elif not on_junction:
                        r = self.safe_speed(dc - half, 0.0, be, dt)
                    else:
                        r = max(v[i] - be * dt, 0.0)
                    dd = d_edge - q.min_gap_m
                    if dd > 0:
                        if sc.junction_speeds == "idm":
                            v_stop = self.idm_stop_speed(v[i], dd, dt)
                        else:
                            s_stop = max(0.0, v[i] * q.time_headway_s + v[i] * v[i] / sq_j)
                            v_stop = max(0.0, v[i] + dt * q.accel_mps2 * (
                                self.idm_free(v[i]) - (s_stop / dd) ** 2))
                        t_clear = (d_edge - g) / max(v[f], 0.1)
                        v_final = max(v[i], 2 * dd / t_clear - v[i])
                        r = max(r, min(v[i] + (v_final - v[i]) / t_clear * dt, v_stop))
                    cap = min(cap, r)
                    self.n_foe_brake += 1
            acc = drv.accel_mps2 * (self.idm_free(v[i]) - ratio)
            if noise is not None and not internal:
                acc += math.sqrt(dt) * sc.human_noise_std * noise[i]
            w = self.commanded_speed(i, acc, cmd, gap, v[j], dt)
            capped = (not self.is_rl[i]) or sc.rl_protected or cmd is None
            if cap < math.inf and capped:
                w = min(w, max(cap, max(v[i] - be * dt, 0.0)) if on_junction else cap)
            if cmd is not None and self.is_rl[i] and sc.crossing != "priority":
                w = min(w, self.rl_idm_cap(v[i], v[j], gap, dt))
            v_new.append(w)
        self.v = v_new
        self.x = [(x[i] + v_new[i] * dt) % L for i in range(M)]
        for i in range(M):
            on_lane = any((self.x[i] - (c - half)) % L < ilen for c in centres)
            self.t_in[i] = self.t_in[i] + dt if on_lane else 0.0
        return self.collisions()

    def substep_fcfs(self, cmd, noise=None):
        """First come, first served (Flow's speed mode 1): a vehicle approaching a conflict
        zone (within its brake look-ahead, or inside the region already) brakes, with no
        deceleration limit, to stop before the zone while a foe that entered its region
        earlier has not left the zone. Humans on an internal lane drive
        sc.junction_human's IDM, without noise. RL commands are capped the same way when
        rl_protected (or when every vehicle is human-driven)."""
        sc, p, M, L = self.sc, self.sc.human, self.M, self.L
        q = sc.junction_human
        dt = sc.dt_s / sc.sim_substeps
        be = sc.emergency_decel_mps2
        x, v = self.x, self.v
        reg, d_next, foe_of = [], [], []
        for i in range(M):
            if self.region(x[i], self.maj_start) is not None:
                reg.append(0)
            elif self.region(x[i], self.min_start) is not None:
                reg.append(1)
            else:
                reg.append(-1)
            dj = self.zone(x[i], self.maj_start)[1]
            dn = self.zone(x[i], self.min_start)[1]
            d_next.append(min(dj, dn))
            foe_of.append(1 if dj <= dn else 0)
        v_new = []
        for i in range(M):
            d = d_next[i]
            look = v[i] ** 2 / (2 * p.decel_mps2) + v[i] * dt + p.min_gap_m + 5.0
            earlier = any(reg[f] == foe_of[i] and self.t_in[f] > self.t_in[i] for f in range(M))
            if sc.occupied_zone_blocks:  # a foe on the crossing blocks, tie or not
                foe_start = self.min_start if foe_of[i] else self.maj_start
                earlier |= any(self.zone(x[f], foe_start)[1] == 0.0 for f in range(M))
            stop = d != 0.0 and (d < look or d <= self.pre) and earlier
            tie_yield = False
            if sc.tie_break != "none" and not stop and d != 0.0 and self.t_in[i] > 0:
                # a same-step pair. nearer_first: the farther one waits (the minor approach
                # on a draw); sumo: the slower one waits (the lower index on a draw)
                to_major = foe_of[i] == 1
                foe_start = self.min_start if to_major else self.maj_start
                for f in range(M):
                    if reg[f] != foe_of[i] or self.t_in[f] != self.t_in[i]:
                        continue
                    if sc.tie_break == "nearer_first":
                        df = self.zone(x[f], foe_start)[1]
                        tie_yield |= df < d if to_major else df <= d
                    else:
                        tie_yield |= v[f] > v[i] or (v[f] == v[i] and f > i)
                stop = tie_yield
            self.n_foe_brake += stop
            internal = self.on_internal_lane(x[i], self.maj_start) or \
                self.on_internal_lane(x[i], self.min_start)
            drv = q if internal else p
            sq = 2 * math.sqrt(drv.accel_mps2 * drv.decel_mps2)

            def inter(vv, vl, g):
                s_star = drv.min_gap_m + max(0.0, vv * drv.time_headway_s + vv * (vv - vl) / sq)
                return (s_star / max(g, 1e-3)) ** 2
            j = (i + 1) % M
            gap = math.inf if M == 1 else (x[j] - x[i]) % L - self.len
            ratio = 0.0 if M == 1 else inter(v[i], v[j], gap)
            if stop:
                ratio = max(ratio, inter(v[i], 0.0, d))
            acc = drv.accel_mps2 * (self.idm_free(v[i]) - ratio)
            if noise is not None and not internal:
                acc += math.sqrt(dt) * sc.human_noise_std * noise[i]
            w = self.commanded_speed(i, acc, cmd, gap, v[j], dt)
            capped = (not self.is_rl[i]) or sc.rl_protected or cmd is None
            if stop and capped:  # no deceleration limit for a foe inside the junction
                cap = self.safe_speed(d, 0.0, be, dt)
                if internal and sc.tie_break == "sumo":  # SUMO, on the junction: be
                    cap = max(cap, max(v[i] - be * dt, 0.0))
                w = min(w, cap)
            if cmd is not None and self.is_rl[i] and sc.crossing != "priority":
                w = min(w, self.rl_idm_cap(v[i], v[j], gap, dt))
            v_new.append(w)
        self.v = v_new
        self.x = [(x[i] + v_new[i] * dt) % L for i in range(M)]
        for i in range(M):
            inside = self.region(self.x[i], self.maj_start) is not None or \
                self.region(self.x[i], self.min_start) is not None
            self.t_in[i] = self.t_in[i] + dt if inside else 0.0
        return self.collisions()

    def collisions(self):
        M, L = self.M, self.L
        rear = False
        if M > 1:
            for i in range(M):
                if (self.x[(i + 1) % M] - self.x[i]) % L - self.len < -1e-6:
                    rear = True
        any_maj = any(self.zone(xi, self.maj_start)[0] for xi in self.x)
        any_min = any(self.zone(xi, self.min_start)[0] for xi in self.x)
        return rear, any_maj and any_min

    def substep_priority(self, cmd, noise=None):
        sc, p, M, L = self.sc, self.sc.human, self.M, self.L
        dt = sc.dt_s / sc.sim_substeps
        be = sc.emergency_decel_mps2
        vmax = sc.speed_limit_mps
        x, v = self.x, self.v

        gap, v_lead = [], []
        for i in range(M):
            j = (i + 1) % M
            gap.append(math.inf if M == 1 else (x[j] - x[i]) % L - self.len)
            v_lead.append(v[j])
        a_max = [sc.rl_accel_max_mps2 if self.is_rl[i] else p.accel_mps2 for i in range(M)]

        in_maj, d_maj, in_min, d_min, look = [], [], [], [], []
        for i in range(M):
            a, b = self.zone(x[i], self.maj_start)
            c, d = self.zone(x[i], self.min_start)
            in_maj.append(a); d_maj.append(b); in_min.append(c); d_min.append(d)
            look.append(v[i] ** 2 / (2 * p.decel_mps2) + v[i] * dt + p.min_gap_m + 5.0)
        occ_maj, occ_min = any(in_maj), any(in_min)

        # time until the last foe inside each zone has its rear out (at >= 0.5 m/s)
        t_clear_maj = t_clear_min = 0.0
        for i in range(M):
            if in_maj[i]:
                rem = self.zone_len - (x[i] - self.maj_start) % L
                t_clear_maj = max(t_clear_maj, rem / max(v[i], 0.5))
            if in_min[i]:
                rem = self.zone_len - (x[i] - self.min_start) % L
                t_clear_min = max(t_clear_min, rem / max(v[i], 0.5))

        # earliest arrival of a major-approach vehicle (accelerating flat out)
        foe_t = math.inf
        for i in range(M):
            t = 0.0 if in_maj[i] else self.time_to_cover(d_maj[i], v[i], a_max[i], vmax)
            foe_t = min(foe_t, t)

        d_obs, has_obs, new_committed = [], [], []
        for i in range(M):
            # brake for a foe inside the crossing that would still be there on arrival
            reach_maj = d_maj[i] < v[i] * t_clear_min + 0.5 * a_max[i] * t_clear_min ** 2 \
                + p.min_gap_m
            reach_min = d_min[i] < v[i] * t_clear_maj + 0.5 * a_max[i] * t_clear_maj ** 2 \
                + p.min_gap_m
            # only the zone reached next counts (the look-ahead may span both at speed)
            stop_maj = (occ_min and not in_maj[i] and reach_maj and d_maj[i] < look[i]
                        and d_maj[i] <= d_min[i])
            stop_min = (occ_maj and not in_min[i] and reach_min and d_min[i] < look[i]
                        and d_min[i] <= d_maj[i])
            # gap acceptance on the minor approach
            near = d_min[i] < look[i] and d_min[i] <= d_maj[i]
            t_cl = self.time_to_cover(d_min[i] + self.zone_len, v[i], a_max[i], vmax)
            accept = foe_t > t_cl + sc.gap_acceptance_s
            cannot_stop = self.safe_speed(d_min[i], 0.0, be, dt) < v[i] - be * dt
            committed = self.committed[i] or (near and (accept or cannot_stop))
            must_stop = near and not committed
            yields = (not self.is_rl[i]) or sc.rl_protected or cmd is None
            must_stop = must_stop and yields and not in_min[i]
            new_committed.append(committed and (in_min[i] or near))
            self.n_foe_brake += stop_maj or stop_min
            self.n_yield += must_stop
            stop_min = stop_min or must_stop
            if stop_maj:
                d_obs.append(d_maj[i])
            elif stop_min:
                d_obs.append(d_min[i])
            else:
                d_obs.append(math.inf)
            has_obs.append(stop_maj or stop_min)
        self.committed = new_committed

        v_new = []
        for i in range(M):
            inter = 0.0 if M == 1 else self.idm_s_star_ratio_sq(v[i], v_lead[i], gap[i])
            if has_obs[i]:
                inter = max(inter, self.idm_s_star_ratio_sq(v[i], 0.0, d_obs[i]))
            acc = p.accel_mps2 * (self.idm_free(v[i]) - inter)
            if noise is not None:  # Flow: sqrt(dt) * N(0, std^2)
                acc += math.sqrt(dt) * sc.human_noise_std * noise[i]
            if cmd is not None and self.is_rl[i]:
                acc = cmd[self.rl_order.index(i)]
            w = min(v[i] + acc * dt, vmax)
            w = min(w, self.safe_speed(gap[i], v_lead[i], be, dt))
            if has_obs[i]:
                w = min(w, self.safe_speed(d_obs[i], 0.0, be, dt))
            w = max(w, v[i] - be * dt, 0.0)
            v_new.append(w)

        self.v = v_new
        self.x = [(x[i] + v_new[i] * dt) % L for i in range(M)]
        return self.collisions()
