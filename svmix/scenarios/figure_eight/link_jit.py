"""The figure eight's junction model: SUMO's under Flow's speed mode 1, as SUMO's source has
it (MSLink::getLeaderInfo, MSVehicle::isLeader, adaptToJunctionLeader), one simulation step
of one environment. Compiled into figure_eight_jit.step_envs; the rules it shares with the
rest of the step are in figure_eight_rules.py."""

from __future__ import annotations

import math

from numba import njit

from . import rules as figure_eight_rules
from ...sim import formulas
from ...sim.jit_cache import module_cache_depends_on
from ...sim.formulas import idm_free, idm_inter
from .rules import (P_DT, P_L, P_LEN, P_S0, P_T, P_A, P_TWO_B, P_SQRT_AB2, P_V0, P_DELTA, P_NOISE,
                    P_BE_DT, P_ZONE, P_MAJ, P_MIN, P_CMD_MAX, P_ILEN, P_JA, P_JS0, P_JT, P_JSQ,
                    P_RL_STOP, _commands, _failsafe_and_move, _ahead)


#: SUMO's POSITION_EPS: a driver held before its junction stops this far before the stop line
POSITION_EPS = 0.1
#: SUMO's NUMERICAL_EPS
NUMERICAL_EPS = 0.001


@njit(cache=True)
def _idm_stop_speed(w, gap, P):
    """SUMO's MSCFModel_IDM::stopSpeed for the vType (junction_human): one IDM step against a
    standing obstacle `gap` ahead, without the jam gap; from rest, where IDM gives nothing,
    the Euler maximumSafeStopSpeed (headway one step); never more than covers the gap."""
    dt = P[P_DT]
    if gap < 0.01:
        return 0.0
    s = max(0.0, w * P[P_JT] + w * w / P[P_JSQ])
    r = max(0.0, w + dt * P[P_JA] * (idm_free(w, P[P_V0], P[P_DELTA]) - (s / gap) ** 2))
    if w < NUMERICAL_EPS and r < NUMERICAL_EPS:
        g = gap - NUMERICAL_EPS
        if g < 0.0:
            return 0.0
        b = 0.25 * P[P_JSQ] * P[P_JSQ] / P[P_JA] * dt  # the vType's decel, per step
        t = dt  # the action step as headway
        n = math.floor(0.5 - (t - 0.5 * math.sqrt(dt * dt + 4.0 * (dt * (2.0 * g / b - t)
                                                                   + t * t))) / dt)
        h = 0.5 * n * (n - 1.0) * b * dt + n * b * t
        r = n * b + (g - h) / (n * dt + t)
    return min(r, gap / dt)


# inlined into figure_eight_jit._env_step: as a call, its sixteen arguments (arrays passed as
# their fields, ~140 words) were copied onto the stack once per env and substep, and that copy
# took up to a quarter of the step depending on the caller's frame layout (0e5f19a: +25 %)
@njit(cache=True, inline="always")
def _is_column(m, cols):
    """Whether column m is one of cols (the RL vehicles: a handful)."""
    for c in cols:
        if c == m:
            return True
    return False


@njit(cache=True, inline="always")
def _env_substep_link(b, x, v, tin, cmd, use_cmd, z, use_noise, P, lead, rl_cols, protect,
                      lane_j, lane_n, acc, lim):
    """One simulation step of env b: SUMO's junction model under Flow's speed mode 1
    (MSLink::getLeaderInfo, MSVehicle::isLeader / adaptToJunctionLeader; the rules of
    tests/reference_sim.py's substep, in its order). A foe that has a part
    on the foe internal lane and is not past the crossing point is a leader placed on ego's
    path at its rear's distance to the crossing point; crossing points are where the lanes'
    edges first meet (half a lane before the centre). Ego may still drive up to its minimum
    gap before the crossing point, timed to arrive when the foe has cleared it. Before its
    internal lane every such foe counts and ego may stop at the stop line without a
    deceleration limit; on its internal lane only a foe that entered earlier (the same step:
    the faster, the higher index on equal speeds) or whose front is past the crossing point
    counts, and ego brakes at most at the emergency deceleration, unless ego is an RL car
    under commands and P_RL_STOP is set: SUMO stops such a car (slowDown, speed mode 1)
    within one step there too (figureeight*-v2). Its speeds are its vType's
    IDM ones, as SUMO's car-following model gives them: ego follows a foe at the IDM speed
    behind it (followSpeed), stops POSITION_EPS before its stop line and drives up at the IDM
    stop speed (stopSpeed). tin (B, M): time since the front entered an internal lane (0 off
    it). protect (M,): whose commands the junction holds. lane_j, lane_n, acc, lim: (B, M)
    scratch."""
    M = x.shape[1]
    dt, L, s0 = P[P_DT], P[P_L], P[P_S0]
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
        # an RL car under commands may stop dead on its internal lane (v2); SUMO drives the
        # others there itself, within its emergency deceleration
        stop_dead = use_cmd and P[P_RL_STOP] > 0.0 and _is_column(m, rl_cols)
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
                if g >= 0.0:  # follow it through the crossing, at the IDM speed
                    r = max(0.0, w + dt * P[P_JA] * (idm_free(w, P[P_V0], P[P_DELTA]) - idm_inter(
                        w, v[b, f], g + gmin, gmin, P[P_JT], P[P_JSQ])))
                elif not on_junction:  # wait just before the stop line
                    r = _idm_stop_speed(w, dc - half - POSITION_EPS, P)
                elif stop_dead:
                    r = 0.0
                else:
                    r = max(w - P[P_BE_DT], 0.0)
                dd = d_edge - gmin
                if dd > 0.0:  # drive up, arriving when the foe has cleared the crossing
                    v_stop = _idm_stop_speed(w, dd, P)
                    t_clear = (d_edge - g) / max(v[b, f], 0.1)
                    v_final = max(w, 2.0 * dd / t_clear - w)
                    r = max(r, min(w + (v_final - w) / t_clear * dt, v_stop))
                cap = min(cap, r)
        lim[b, m] = math.inf
        if cap < math.inf and (protect[m] or not use_cmd):
            lim[b, m] = max(cap, max(w - P[P_BE_DT], 0.0)) if on_junction and not stop_dead \
                else cap
        a = ia * (idm_free(w, P[P_V0], P[P_DELTA]) - ratio)
        if use_noise and not internal:
            a += P[P_NOISE] * z[b, m]
        acc[b, m] = a
    if use_cmd:
        _commands(b, x, v, cmd, P, lead, rl_cols, acc, lim)
    _failsafe_and_move(b, x, v, P, lead, acc, lim)
    for m in range(M):
        inside = _ahead(x[b, m], c_maj - half, L) < P[P_ILEN] or \
            _ahead(x[b, m], c_min - half, L) < P[P_ILEN]
        tin[b, m] = tin[b, m] + dt if inside else 0.0


module_cache_depends_on(globals(), formulas, figure_eight_rules)
