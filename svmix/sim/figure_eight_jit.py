"""The compiled figure-eight step: one loop over the environments, one over the vehicles.

NumPy spends 2–3 µs per array call however small the array, and a figure-eight step is a
few hundred such calls: at B = 1 that, not the arithmetic, was the whole cost. Compiled with
numba, the rules (formulas.py: IDM, the exact discrete failsafe; here: conflict zones and
one of three crossings: SUMO's own link-leader model (crossing="link_leader", the default;
figure_eight_link_jit.py), first come, first served, or the priority model with gap
acceptance and commitment) run as scalar code. The rules the three share, and the layout of
the parameter array P, are in figure_eight_rules.py.
No fastmath: every operation is the IEEE operation the per-vehicle reference
(tests/reference_sim.py) performs, so trajectories agree with it to rounding.

Environments are independent: `step_envs` steps a range of them, so that large batches can
be split over threads (threads.py) with the results of one serial call.

numba caches a compiled function by its own file only; the end of this module adds the
files compiled into it (module_cache_depends_on), so that editing them recompiles the step.
"""

from __future__ import annotations

import math

from numba import njit

from . import figure_eight_link_jit, figure_eight_rules, formulas
from .figure_eight_link_jit import _env_substep_link
from .figure_eight_rules import (P_DT, P_L, P_LEN, P_VMAX, P_S0, P_T, P_A, P_TWO_B,
    P_SQRT_AB2, P_V0, P_DELTA, P_NOISE, P_BE, P_BE_DT, P_ZONE, P_MAJ, P_MIN, P_GAP_ACC,
    P_FCFS, P_PRE, P_JA, P_JS0, P_JT, P_JSQ, P_OCC, P_TIE, _to_zone, _clearing_time,
    _env_geometry, _commands, _failsafe_and_move, _region, _on_internal_lane)
from .formulas import idm_free, idm_inter, safe_speed, time_to_cover
from .jit_cache import module_cache_depends_on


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


module_cache_depends_on(globals(), formulas, figure_eight_rules, figure_eight_link_jit)
