"""The compiled figure-eight step: one loop over the environments, one over the vehicles.

NumPy spends 2–3 µs per array call however small the array, and a figure-eight step is a
few hundred such calls: at B = 1 that, not the arithmetic, was the whole cost. Compiled with
numba, the rules (formulas.py: IDM, the exact discrete failsafe; here: conflict zones and
one of three crossings: first come, first served (the default, Flow's SUMO), SUMO's own
link-leader model (crossing="link_leader"), or the priority model with gap acceptance and
commitment) run as scalar code.
No fastmath: every operation is the IEEE operation the per-vehicle reference
(tests/reference_sim.py) performs, so trajectories agree with it to rounding.

Environments are independent: `step_envs` steps a range of them, so that large batches can
be split over threads (threads.py) with the results of one serial call.

Scalars travel in one float64 array `P` (one argument to unbox instead of thirty, which
matters at B = 1); the `_P_*` indices below name its entries.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .formulas import idm_free, idm_inter, safe_speed, time_to_cover

(P_DT, P_L, P_LEN, P_VMAX, P_S0, P_T, P_A, P_TWO_B, P_SQRT_AB2, P_V0, P_DELTA, P_NOISE,
 P_BE, P_BE_DT, P_ZONE, P_MAJ, P_MIN, P_GAP_ACC, P_CMD_MIN, P_CMD_MAX, P_R, P_E1,
 P_E2, P_E3, P_KS, P_KR, P_FCFS, P_PRE, P_ILO, P_ILEN, P_JA, P_JS0, P_JT, P_JSQ,
 P_OCC, P_TIE, P_RLCAP) = range(37)
NUM_PARAMS = 37


@njit(cache=True, inline="always")
def _to_zone(x, start, P):
    """Distance from the front bumper to a zone's entry; 0 inside (front in, rear not out)."""
    rel = x - start
    if rel < 0.0:
        rel += P[P_L]
    return 0.0 if rel < P[P_ZONE] else P[P_L] - rel


@njit(cache=True, inline="always")
def _clearing_time(x, w, start, P):
    """Time until a vehicle inside a zone has its rear out (at 0.5 m/s at least)."""
    rel = x - start
    if rel < 0.0:
        rel += P[P_L]
    return (P[P_ZONE] - rel) / max(w, 0.5)


@njit(cache=True)
def _env_geometry(b, x, lead, gap, xy, P):
    """Gaps and front-bumper positions of env b from x; returns (rear-end, conflict)."""
    M = x.shape[1]
    L, r = P[P_L], P[P_R]
    e1, e2, e3 = P[P_E1], P[P_E2], P[P_E3]
    rear = False
    in_maj = False
    in_min = False
    for m in range(M):
        s = x[b, m]
        if M > 1:
            g = x[b, lead[m]] - s
            if g < 0.0:
                g += L
            g -= P[P_LEN]
            rear |= g < -1e-6
        else:
            g = math.inf
        gap[b, m] = g
        in_maj |= _to_zone(s, P[P_MAJ], P) == 0.0
        in_min |= _to_zone(s, P[P_MIN], P) == 0.0
        # edges: bottom->top straight [0, e1), upper ring, right->left straight [e2, e3),
        # lower ring; the straights cross at the origin, the rings are centred at (+-r, +-r)
        if s < e1:
            xy[b, m, 0] = 0.0
            xy[b, m, 1] = s * P[P_KS] - r
        elif s >= e2 and s < e3:
            xy[b, m, 0] = r - (s - e2) * P[P_KS]
            xy[b, m, 1] = 0.0
        elif s >= e2:
            th = 0.5 * math.pi + (s - e3) * P[P_KR] / r
            xy[b, m, 0] = -r + r * math.cos(th)
            xy[b, m, 1] = -r + r * math.sin(th)
        else:
            th = math.pi - (s - e1) * P[P_KR] / r
            xy[b, m, 0] = r + r * math.cos(th)
            xy[b, m, 1] = r + r * math.sin(th)
    return rear, in_maj and in_min


@njit(cache=True, inline="always")
def _commands(b, x, v, cmd, P, lead, rl_cols, acc, lim):
    """The RL commands, clipped, replace the RL vehicles' accelerations; with
    rl_speed_cap="idm" SUMO's safe speed (speed mode bit 0) caps each at the vType's own IDM
    speed behind the leader (braking at most at b_e)."""
    M = x.shape[1]
    dt, L = P[P_DT], P[P_L]
    for n in range(rl_cols.shape[0]):
        m = rl_cols[n]
        acc[b, m] = min(max(cmd[b, n], P[P_CMD_MIN]), P[P_CMD_MAX])
        if P[P_RLCAP] != 0.0:
            w = v[b, m]
            r_j = 0.0
            if M > 1:
                gap = x[b, lead[m]] - x[b, m]
                if gap < 0.0:
                    gap += L
                r_j = idm_inter(w, v[b, lead[m]], gap - P[P_LEN], P[P_JS0], P[P_JT],
                                P[P_JSQ])
            a_j = P[P_JA] * (idm_free(w, P[P_V0], P[P_DELTA]) - r_j)
            lim[b, m] = min(lim[b, m], max(w + a_j * dt, max(w - P[P_BE_DT], 0.0)))


@njit(cache=True, inline="always")
def _failsafe_and_move(b, x, v, P, lead, acc, lim, lim_unbounded):
    """The failsafe behind the leader and lim (the junction's safe speed), at most the
    emergency deceleration; lim_unbounded: lim applies after that limit (fcfs, link_leader:
    SUMO brakes for a junction foe without one before the junction). Then the positions
    (leaders' old state: acc holds accelerations in, and the new speeds until every vehicle
    has its own)."""
    M = x.shape[1]
    dt, L, be = P[P_DT], P[P_L], P[P_BE]
    for m in range(M):
        w = v[b, m]
        u_new = min(w + acc[b, m] * dt, P[P_VMAX])
        if M > 1:
            lm = lead[m]
            gap = x[b, lm] - x[b, m]
            if gap < 0.0:
                gap += L
            gap -= P[P_LEN]
            u_new = min(u_new, safe_speed(gap, v[b, lm], be, dt))
        if lim_unbounded:
            acc[b, m] = min(max(u_new, max(w - P[P_BE_DT], 0.0)), lim[b, m])
        else:
            acc[b, m] = max(min(u_new, lim[b, m]), max(w - P[P_BE_DT], 0.0))
    for m in range(M):
        w = acc[b, m]
        s = x[b, m] + w * dt
        if s >= L:
            s -= L
        x[b, m] = s
        v[b, m] = w


@njit(cache=True)
def _env_substep(b, x, v, com, cmd, use_cmd, z, use_noise, P, lead, rl_cols, amax, yields,
                 d_maj, d_min, acc, lim):
    """One simulation step of env b (the rules of tests/reference_sim.py, in its order).
    d_maj, d_min, acc, lim: (B, M) scratch rows."""
    M = x.shape[1]
    dt, L, s0 = P[P_DT], P[P_L], P[P_S0]
    zone, be = P[P_ZONE], P[P_BE]
    # crossing geometry, per approach: distance to the entry (0 inside), clearing times of
    # each zone's occupants, earliest arrival of a major-approach vehicle
    occ_maj = False
    occ_min = False
    tc_maj = 0.0
    tc_min = 0.0
    foe_t = math.inf
    for m in range(M):
        w = v[b, m]
        dj = _to_zone(x[b, m], P[P_MAJ], P)
        dn = _to_zone(x[b, m], P[P_MIN], P)
        d_maj[b, m] = dj
        d_min[b, m] = dn
        if dj == 0.0:
            occ_maj = True
            tc_maj = max(tc_maj, _clearing_time(x[b, m], w, P[P_MAJ], P))
            foe_t = min(foe_t, 0.0)
        else:
            foe_t = min(foe_t, time_to_cover(dj, w, amax[m], P[P_VMAX]))
        if dn == 0.0:
            occ_min = True
            tc_min = max(tc_min, _clearing_time(x[b, m], w, P[P_MIN], P))

    for m in range(M):
        w = v[b, m]
        am = amax[m]
        dj, dn = d_maj[b, m], d_min[b, m]
        look = w * w / P[P_TWO_B] + w * dt + s0 + 5.0  # junction.brake_lookahead
        # brake for a foe inside the crossing that would still be there on arrival; only the
        # zone reached next counts (at speed the look-ahead spans both)
        stop_maj = occ_min and dj != 0.0 and dj < look and dj <= dn and \
            dj < w * tc_min + 0.5 * am * (tc_min * tc_min) + s0
        stop_min = occ_maj and dn != 0.0 and dn < look and dn <= dj and \
            dn < w * tc_maj + 0.5 * am * (tc_maj * tc_maj) + s0
        # gap acceptance on the minor approach; commitment lasts until the crossing is left
        near = dn < look and dn <= dj
        c = com[b, m]
        if near and not c:
            t_own = time_to_cover(dn + zone, w, am, P[P_VMAX])
            c = foe_t > t_own + P[P_GAP_ACC] or safe_speed(dn, 0.0, be, dt) < w - P[P_BE_DT]
            if not c and dn != 0.0 and (yields[m] or not use_cmd):
                stop_min = True
        com[b, m] = c and (dn == 0.0 or near)

        # human driver: IDM against the nearer constraint (leader or stop line), plus noise
        if M > 1:
            lm = lead[m]
            gap = x[b, lm] - x[b, m]
            if gap < 0.0:
                gap += L
            ratio = idm_inter(w, v[b, lm], gap - P[P_LEN], s0, P[P_T], P[P_SQRT_AB2])
        else:
            ratio = 0.0
        lim[b, m] = math.inf
        if stop_maj or stop_min:
            d_obs = dj if stop_maj else dn
            ratio = max(ratio, idm_inter(w, 0.0, d_obs, s0, P[P_T], P[P_SQRT_AB2]))
            lim[b, m] = safe_speed(d_obs, 0.0, be, dt)
        a = P[P_A] * (idm_free(w, P[P_V0], P[P_DELTA]) - ratio)
        if use_noise:
            a += P[P_NOISE] * z[b, m]
        acc[b, m] = a
    if use_cmd:
        _commands(b, x, v, cmd, P, lead, rl_cols, acc, lim)
    # failsafe: never faster than what allows stopping behind the leader / the stop line,
    # never braking harder than the emergency deceleration
    _failsafe_and_move(b, x, v, P, lead, acc, lim, False)


@njit(cache=True, inline="always")
def _region(x, start, P):
    """Progress of a front bumper into a junction region that starts P_PRE before the
    conflict zone and ends when the rear has left the zone; -1 outside."""
    rel = x - (start - P[P_PRE])
    if rel < 0.0:
        rel += P[P_L]
    return rel if rel < P[P_PRE] + P[P_ZONE] else -1.0


@njit(cache=True, inline="always")
def _on_internal_lane(x, start, P):
    """The front is on the crossing's internal lane (P_ILEN long, centred on the conflict
    point; its start is P_ILO after the conflict zone's start)."""
    rel = x - (start + P[P_ILO])
    if rel < 0.0:
        rel += P[P_L]
    return rel < P[P_ILEN]


@njit(cache=True)
def _env_substep_fcfs(b, x, v, tin, cmd, use_cmd, z, use_noise, P, lead, rl_cols, amax,
                      protect, d_maj, d_min, acc, lim):
    """One simulation step of env b under first come, first served (Flow's speed mode 1; the
    rules of tests/reference_sim.py's substep_fcfs, in its order). tin (B, M): time since the
    vehicle entered the junction region it is in (0 outside; the same value for vehicles that
    entered in the same step, which therefore ignore each other, with P_OCC until one of
    them is in the conflict zone). d_maj, d_min, acc, lim:
    (B, M) scratch rows."""
    M = x.shape[1]
    dt, L, s0 = P[P_DT], P[P_L], P[P_S0]
    be = P[P_BE]
    # the latest entry time of each junction region's occupants (a foe that entered earlier
    # than a vehicle exists iff that region's latest is later than the vehicle's: no scan
    # over foes), and who is on an internal lane (kept in lim until lim is written below)
    t_maj = -1.0
    t_min = -1.0
    occ_maj = False
    occ_min = False
    for m in range(M):
        s = x[b, m]
        d_maj[b, m] = _to_zone(s, P[P_MAJ], P)
        d_min[b, m] = _to_zone(s, P[P_MIN], P)
        occ_maj |= d_maj[b, m] == 0.0
        occ_min |= d_min[b, m] == 0.0
        if _region(s, P[P_MAJ], P) >= 0.0:
            t_maj = max(t_maj, tin[b, m])
        elif _region(s, P[P_MIN], P) >= 0.0:
            t_min = max(t_min, tin[b, m])
        # on an internal lane SUMO's own IDM drives (Flow's controller gives no action there)
        on_lane = _on_internal_lane(s, P[P_MAJ], P) or _on_internal_lane(s, P[P_MIN], P)
        lim[b, m] = 1.0 if on_lane else 0.0

    for m in range(M):
        w = v[b, m]
        dj, dn = d_maj[b, m], d_min[b, m]
        # the conflict zone reached next, and the latest entry into the foes' region
        d = dj if dj <= dn else dn
        t_foe = t_min if dj <= dn else t_maj
        # with P_OCC a foe inside the conflict zone blocks whenever it entered its region:
        # a same-step tie lasts only until one of the pair reaches the zone (SUMO's link
        # leader is whoever is on the crossing, not whoever came first)
        occ_foe = P[P_OCC] != 0.0 and (occ_min if dj <= dn else occ_maj)
        look = w * w / P[P_TWO_B] + w * dt + s0 + 5.0  # junction.brake_lookahead
        # brake to wait before the zone while a foe that entered its region earlier has
        # not left the conflict zone (SUMO's link leader: no guess of when it will have)
        stop = d != 0.0 and (d < look or d <= P[P_PRE]) and (t_foe > tin[b, m] or occ_foe)
        tie_yield = False
        if P[P_TIE] != 0.0 and not stop and d != 0.0 and tin[b, m] > 0.0 and \
                t_foe == tin[b, m]:
            # a same-step tie (the scan runs only while one lasts). nearer_first: the one
            # nearer its zone goes first, the major approach on equal distances. sumo: as
            # SUMO's MSVehicle::isLeader orders two vehicles that entered the junction in
            # the same step, the slower yields, the lower index on equal speeds
            to_major = dj <= dn
            for f in range(M):
                if tin[b, f] != tin[b, m]:
                    continue
                if to_major:
                    if _region(x[b, f], P[P_MIN], P) < 0.0:
                        continue
                    df = d_min[b, f]
                else:
                    if _region(x[b, f], P[P_MAJ], P) < 0.0:
                        continue
                    df = d_maj[b, f]
                if P[P_TIE] == 1.0:
                    tie_yield |= df < d if to_major else df <= d
                else:
                    tie_yield |= v[b, f] > w or (v[b, f] == w and f > m)
            stop = tie_yield
        internal = lim[b, m] != 0.0
        if internal:
            ia, is0, ith, isq = P[P_JA], P[P_JS0], P[P_JT], P[P_JSQ]
        else:
            ia, is0, ith, isq = P[P_A], s0, P[P_T], P[P_SQRT_AB2]
        if M > 1:
            lm = lead[m]
            gap = x[b, lm] - x[b, m]
            if gap < 0.0:
                gap += L
            ratio = idm_inter(w, v[b, lm], gap - P[P_LEN], is0, ith, isq)
        else:
            ratio = 0.0
        lim[b, m] = math.inf
        if stop:
            ratio = max(ratio, idm_inter(w, 0.0, d, is0, ith, isq))
            if protect[m] or not use_cmd:
                lim[b, m] = safe_speed(d, 0.0, be, dt)
                if internal and P[P_TIE] == 2.0:
                    # SUMO brakes for a junction foe without a limit only before the
                    # junction; on its internal lane at most at the emergency deceleration,
                    # so a fast yielder may not stop in time
                    lim[b, m] = max(lim[b, m], max(w - P[P_BE_DT], 0.0))
        a = ia * (idm_free(w, P[P_V0], P[P_DELTA]) - ratio)
        if use_noise and not internal:
            a += P[P_NOISE] * z[b, m]
        acc[b, m] = a
    if use_cmd:
        _commands(b, x, v, cmd, P, lead, rl_cols, acc, lim)
    _failsafe_and_move(b, x, v, P, lead, acc, lim, True)
    for m in range(M):
        s = x[b, m]
        inside = _region(s, P[P_MAJ], P) >= 0.0 or _region(s, P[P_MIN], P) >= 0.0
        tin[b, m] = tin[b, m] + dt if inside else 0.0


@njit(cache=True, inline="always")
def _ahead(a, b, L):
    """How far a lies ahead of b on the loop of length L, in [0, L)."""
    d = a - b
    return d + L if d < 0.0 else d


@njit(cache=True)
def _env_substep_link(b, x, v, tin, cmd, use_cmd, z, use_noise, P, lead, rl_cols, protect,
                      lane_j, lane_n, acc, lim):
    """One simulation step of env b under crossing="link_leader": SUMO's junction model under
    Flow's speed mode 1 (MSLink::getLeaderInfo, MSVehicle::isLeader / adaptToJunctionLeader;
    the rules of tests/reference_sim.py's substep_link, in its order). A foe that has a part
    on the foe internal lane and is not past the crossing point is a leader placed on ego's
    path at its rear's distance to the crossing point; crossing points are where the lanes'
    edges first meet (half a lane before the centre). Ego may still drive up to its minimum
    gap before the crossing point, timed to arrive when the foe has cleared it. Before its
    internal lane every such foe counts and ego may stop at the stop line without a
    deceleration limit; on its internal lane only a foe that entered earlier (the same step:
    the faster, the higher index on equal speeds) or whose front is past the crossing point
    counts, and ego brakes at most at the emergency deceleration. tin (B, M): time since the
    front entered an internal lane (0 off it). lane_j, lane_n, acc, lim: (B, M) scratch."""
    M = x.shape[1]
    dt, L, s0 = P[P_DT], P[P_L], P[P_S0]
    be = P[P_BE]
    ln = P[P_LEN]
    hw = 0.5 * (P[P_ZONE] - ln)
    half = 0.5 * P[P_ILEN]
    gmin = P[P_JS0]  # SUMO's minGap
    width = 2.0 * hw  # the conflict's size along a lane
    c_maj = P[P_MAJ] + hw
    c_min = P[P_MIN] + hw
    for m in range(M):  # front progress along each internal lane (from its start)
        lane_j[b, m] = _ahead(x[b, m], c_maj - half, L)
        lane_n[b, m] = _ahead(x[b, m], c_min - half, L)
    for m in range(M):
        w = v[b, m]
        s = x[b, m]
        dj = _ahead(c_maj, s, L)
        dn = _ahead(c_min, s, L)
        to_major = dj <= dn
        dc = dj if to_major else dn  # front to the next centre
        internal = lane_j[b, m] < P[P_ILEN] or lane_n[b, m] < P[P_ILEN]
        on_junction = dc <= half  # on the internal lane, before the centre
        if internal:
            ia, is0, ith, isq = P[P_JA], P[P_JS0], P[P_JT], P[P_JSQ]
        else:
            ia, is0, ith, isq = P[P_A], s0, P[P_T], P[P_SQRT_AB2]
        if M > 1:
            gap = x[b, lead[m]] - s
            if gap < 0.0:
                gap += L
            ratio = idm_inter(w, v[b, lead[m]], gap - ln, is0, ith, isq)
        else:
            ratio = 0.0
        cap = math.inf
        look = w * dt + (w + P[P_CMD_MAX] * dt) ** 2 / P[P_TWO_B] + half + 5.0
        d_edge = dc - hw  # to ego's crossing point
        if dc < look and d_edge > -width:
            for f in range(M):
                if f == m:
                    continue
                pf = lane_n[b, f] if to_major else lane_j[b, f]
                if pf >= P[P_ILEN] + ln:
                    continue  # no part on the foe internal lane
                back = half - hw + ln - pf  # the foe's rear to its crossing point
                if back + width < 0.0:
                    continue  # past the crossing point
                in_way = back < ln  # its front has reached the crossing point
                if on_junction and not in_way and not (
                        tin[b, f] > tin[b, m] or (tin[b, f] == tin[b, m] and (
                            v[b, f] > w or (v[b, f] == w and f > m)))):
                    continue  # ego came first: the foe waits for ego
                g = d_edge - gmin - back - width
                if g >= 0.0:
                    r = safe_speed(g, v[b, f], be, dt)  # follow it through the crossing
                elif not on_junction:
                    r = safe_speed(dc - half, 0.0, be, dt)  # wait at the stop line
                else:
                    r = max(w - P[P_BE_DT], 0.0)
                dd = d_edge - gmin
                if dd > 0.0:  # drive up, arriving when the foe has cleared the crossing
                    s_stop = max(0.0, w * P[P_JT] + w * w / P[P_JSQ])
                    v_stop = max(0.0, w + dt * P[P_JA] * (
                        idm_free(w, P[P_V0], P[P_DELTA]) - (s_stop / dd) ** 2))
                    t_clear = (d_edge - g) / max(v[b, f], 0.1)
                    v_final = max(w, 2.0 * dd / t_clear - w)
                    r = max(r, min(w + (v_final - w) / t_clear * dt, v_stop))
                cap = min(cap, r)
        lim[b, m] = math.inf
        if cap < math.inf and (protect[m] or not use_cmd):
            lim[b, m] = max(cap, max(w - P[P_BE_DT], 0.0)) if on_junction else cap
        a = ia * (idm_free(w, P[P_V0], P[P_DELTA]) - ratio)
        if use_noise and not internal:
            a += P[P_NOISE] * z[b, m]
        acc[b, m] = a
    if use_cmd:
        _commands(b, x, v, cmd, P, lead, rl_cols, acc, lim)
    _failsafe_and_move(b, x, v, P, lead, acc, lim, True)
    for m in range(M):
        inside = _ahead(x[b, m], c_maj - half, L) < P[P_ILEN] or \
            _ahead(x[b, m], c_min - half, L) < P[P_ILEN]
        tin[b, m] = tin[b, m] + dt if inside else 0.0


@njit(cache=True)
def _env_step(b, x, v, com, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols, amax,
              yields, d_maj, d_min, acc, lim, gap, xy, rear, conflict):
    """One MDP step (nsub simulation steps) of env b; collisions of any substep count."""
    rr = False
    cc = False
    for s in range(nsub):
        if P[P_FCFS] == 2.0:
            _env_substep_link(b, x, v, tin, cmd, use_cmd, noise[s if use_noise else 0],
                              use_noise, P, lead, rl_cols, yields, d_maj, d_min, acc, lim)
        elif P[P_FCFS] != 0.0:
            _env_substep_fcfs(b, x, v, tin, cmd, use_cmd, noise[s if use_noise else 0],
                              use_noise, P, lead, rl_cols, amax, yields, d_maj, d_min, acc,
                              lim)
        else:
            _env_substep(b, x, v, com, cmd, use_cmd, noise[s if use_noise else 0], use_noise,
                         P, lead, rl_cols, amax, yields, d_maj, d_min, acc, lim)
        r, c = _env_geometry(b, x, lead, gap, xy, P)
        rr |= r
        cc |= c
    rear[b] = rr
    conflict[b] = cc


@njit(cache=True, nogil=True)
def step_envs(lo, hi, x, v, com, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols,
              amax, yields, d_maj, d_min, acc, lim, gap, xy, rear, conflict):
    """Step envs lo..hi-1. Arrays (B, M) unless noted: x, v, com (bool), tin are updated in
    place; cmd (B, N); noise (nsub, B, M) standard normals; gap and xy (B, M, 2) and rear,
    conflict (B,) are outputs; the rest are scratch. Without the GIL: see threads.py."""
    for b in range(lo, hi):
        _env_step(b, x, v, com, tin, cmd, use_cmd, noise, use_noise, nsub, P, lead, rl_cols,
                  amax, yields, d_maj, d_min, acc, lim, gap, xy, rear, conflict)


@njit(cache=True)
def geometry(x, lead, gap, xy, rear, conflict, P):
    """Gaps, positions and collision flags of every env from x (after writing x outside)."""
    for b in range(x.shape[0]):
        rear[b], conflict[b] = _env_geometry(b, x, lead, gap, xy, P)
