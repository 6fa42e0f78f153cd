"""A slow, obvious reference of the figure-eight step: one environment, plain Python loops over
the vehicles, scalar `math`. Written from the rules documented in
svmix/sim/figure_eight_link_jit.py, figure_eight_rules.py and formulas.py, and deliberately
sharing no code with them, so that the compiled kernel can be checked against it
(tests/test_reference.py).

State: lists x (loop position of the front bumper), v (speed), t_in (time since the front
entered an internal lane, 0 off it). Vehicle i's leader is vehicle i+1 (mod M): nobody
overtakes.
"""

from __future__ import annotations

import math


class ReferenceFigureEight:
    def __init__(self, sc, x, v, t_in=None):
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
        self.t_in = [0.0] * self.M if t_in is None else [float(t) for t in t_in]
        rl = set(sc.rl_indices())
        self.is_rl = [i in rl for i in range(self.M)]
        self.rl_order = sorted(rl)  # agent j drives vehicle rl_order[j]
        self.x = [float(a) for a in x]
        self.v = [float(a) for a in v]
        self.n_foe_brake = 0  # junction foes a vehicle heeded

    # -- scalar building blocks ---------------------------------------------------------------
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
        """SUMO's safe speed capping an RL command: the RL vType's own IDM speed behind the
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

    def zone(self, x, start):
        """(inside, distance from the front to the zone entry, 0 inside)."""
        rel = (x - start) % self.L
        inside = 0.0 <= rel < self.zone_len
        return inside, (0.0 if inside else self.L - rel)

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
        """SUMO's link leaders under Flow's speed mode 1. Each crossing point is half a lane
        before the centre, where the two lanes' edges meet. A foe with any part on the foe
        internal lane, its rear not yet a lane width past its crossing point, is a leader at
        gap g = (ego to its crossing point) - minGap - (foe rear to its crossing point) -
        lane width: followed when g >= 0, else ego stops at its stop line (before the
        junction, no deceleration limit) or brakes as hard as it may (on it). Ego may also
        drive up to minGap before its crossing point, at the IDM stop speed, timed by the
        foe's clearing time. On its internal lane ego ignores foes that entered later (a
        same-step pair: the slower yields, the lower index on equal speeds) unless their
        front has reached the crossing point, and brakes at most at b_e (an RL car under
        commands with rl_stops_dead_on_junction: without a limit). A driver held by a foe
        keeps its vType's IDM speeds."""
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
            # v2: an RL car under commands stops dead on its internal lane if it must
            stop_dead = sc.rl_stops_dead_on_junction and cmd is not None and self.is_rl[i]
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
                    if g >= 0:  # follow it at the IDM speed
                        s_j = q.min_gap_m + max(0.0, v[i] * q.time_headway_s
                                                + v[i] * (v[i] - v[f]) / sq_j)
                        r = max(0.0, v[i] + dt * q.accel_mps2 * (
                            self.idm_free(v[i]) - (s_j / max(g + q.min_gap_m, 1e-3)) ** 2))
                    elif not on_junction:
                        r = self.idm_stop_speed(v[i], dc - half - 0.1, dt)  # POSITION_EPS
                    elif stop_dead:
                        r = 0.0
                    else:
                        r = max(v[i] - be * dt, 0.0)
                    dd = d_edge - q.min_gap_m
                    if dd > 0:
                        v_stop = self.idm_stop_speed(v[i], dd, dt)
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
                w = min(w, max(cap, max(v[i] - be * dt, 0.0))
                        if on_junction and not stop_dead else cap)
            if cmd is not None and self.is_rl[i]:
                w = min(w, self.rl_idm_cap(v[i], v[j], gap, dt))
            v_new.append(w)
        self.v = v_new
        self.x = [(x[i] + v_new[i] * dt) % L for i in range(M)]
        for i in range(M):
            on_lane = any((self.x[i] - (c - half)) % L < ilen for c in centres)
            self.t_in[i] = self.t_in[i] + dt if on_lane else 0.0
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
