"""Compiled per-env step of the merge kernel (numba), on the state of svmix.scenarios.merge.kernel.

Why compiled: the NumPy kernel paid for dozens of array calls per simulation step whatever
the batch size (B = 1 ran at ~1k steps/s), and its gathers over (slot, env) flat indices
were memory bound at large B. Here one call runs a whole MDP step, env by env, vehicle by
vehicle, with the linked view lists of the NumPy kernel (see merge.py's docstring) updated
in place.

Exactness: the formulas (formulas.py) and the rules here were written operation for operation
as in the NumPy kernel this replaced (same operand order, no fastmath, no FMA contraction, no
reciprocals), so they give its results bit for bit, and the same on any number of threads (envs are independent; nothing is reduced across envs).
Random draws stay outside (NumPy's generator, passed in), so the random stream is unchanged.

State layout (env-major, so that one env's data is contiguous for its thread):
  F (B, 4, M + 1) float64: X, V, WAIT, GAP     I (B, 8, M + 1) int32: view links, ENTRY, AGENT
  Z (B, 4, M + 1) bool: ALIVE, RAMP, RL, COMM  XY (B, M + 1, 2) float64
  P (B, 4) int64: TAIL_M, TAIL_R, NEXT, KB (1 + highest slot that may hold a vehicle)
  V0 (B, M + 1) float64: each vehicle's desired speed (its speed factor times the limit, at
  most the IDM v0; SUMO's speedFactor), also its speed cap
  SF (B, K) float64: the speed factors of the episode's vehicles, in order of entry
Column M is the sentinel "no vehicle" (x = inf, v = 0, gap = inf, links M, xy = 0); it is
never written, so that gathers through a missing link read zeros / inf.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...sim import formulas
from . import kernel_params as merge_params
from ...sim.formulas import (_max, _min, brake_lookahead, failsafe_slack, idm_free, idm_inter, jit,
                             safe_speed, time_to_cover)
from ...sim.jit_cache import module_cache_depends_on
from .kernel_params import (AMAX, AMIN, BE, COS, DT, END, GAP_ACC, IA, IB, IDELTA, IS0, ISQ, IT,
                            IV0, LBFAC, LV, MJ, MX, NOISE, RAMP0, RJL, RJV, SIN, SUBSTEPS, VMAX,
                            ZS, S_DEP, S_PERIOD, S_RAMP, S_RL)

X, V, WAIT, GAP = 0, 1, 2, 3
MLEAD, MFOL, RLEAD, RFOL, LEAD, FOL, ENTRY, AGENT = 0, 1, 2, 3, 4, 5, 6, 7
ALIVE, RAMP, RL, COMM = 0, 1, 2, 3
TAIL_M, TAIL_R, NEXT, KB = 0, 1, 2, 3
FAR = 1e6  # x of empty slots (as the NumPy kernel)


# -- one env, one simulation step (the NumPy kernel's _move, _exit, _insert, _update) ---------
@jit
def move(b, F, I, Z, P, prm, V0, SF, cmd, has_cmd, noise, sub, has_noise):
    """IDM + failsafe against the leaders and gaps of the last `update` (all from the
    speeds before this step: new speeds go to a buffer first); ramp drivers that have not
    committed stop at the zone entry; then ramp vehicles whose front passed the merge point
    join the main road (committed, so in the main view already) and leave the ramp view.
    Returns (stale, leaving): the views must be rebuilt (a joined vehicle was not
    committed: cannot happen while committing is sticky); some vehicle passed the end."""
    M = F.shape[2] - 1
    K = P[b, KB]
    dt, be, zs, a = prm[DT], prm[BE], prm[ZS], prm[IA]
    s0, th, sq, delta = prm[IS0], prm[IT], prm[ISQ], prm[IDELTA]
    vdes = V0[b]
    u = be * dt
    x, v, wait, gap = F[b, X], F[b, V], F[b, WAIT], F[b, GAP]
    alive, ramp, com = Z[b, ALIVE], Z[b, RAMP], Z[b, COMM]
    lead, agent = I[b, LEAD], I[b, AGENT]
    lb_fac = prm[LBFAC]
    vl = np.empty(K)
    inter = np.empty(K)
    v_new = np.empty(K)
    for m in range(K):  # (empty slots: any link is a valid index; their results go unused)
        vl[m] = v[lead[m]]  # the sentinel's speed is 0
    # IDM against the leader and the speed limit, over every slot without branches: this
    # loop vectorises and overlaps its divisions; the per-vehicle cases come after.
    if delta == 4.0:
        for m in range(K):
            vm = v[m]
            it = idm_inter(vm, vl[m], gap[m], s0, th, sq)
            inter[m] = it
            q = vm / vdes[m]
            q = q * q
            v_new[m] = _min(vm + a * ((1.0 - q * q) - it) * dt, vdes[m])
    else:
        for m in range(K):
            vm = v[m]
            it = idm_inter(vm, vl[m], gap[m], s0, th, sq)
            inter[m] = it
            v_new[m] = _min(vm + a * (idm_free(vm, vdes[m], delta) - it) * dt, vdes[m])
    # the ramp's right of way: the ramp vehicle nearest the merge, and when it could arrive
    c = M
    x_c = -np.inf
    for m in range(K):
        if alive[m] and ramp[m] and x[m] > x_c:
            x_c, c = x[m], m
    t_c = np.inf
    lane0 = prm[MX] - prm[RJL]  # where the ramp's junction lane starts
    entry = I[b, ENTRY]
    if c < M:  # (it cannot pass its junction lane faster than that lane's limit)
        vc = _min(vdes[c], _ramp_lane_limit(prm, SF, b, entry[c]))
        t_c = time_to_cover(prm[MX] - x[c], v[c], a, vc)
    # a yielding main-road driver's front stays behind this: the start of the junction's
    # main-road lane (at least a vehicle length before the merge point)
    line = prm[MX] - _max(prm[LV], prm[MJ])
    for m in range(K):
        if not alive[m]:
            continue
        vm, g = v[m], gap[m]
        if ramp[m]:
            wait[m] = wait[m] + (dt if vm < 0.1 else 0.0)
        else:
            wait[m] = 0.0
        stop = False
        d_r = 0.0
        if ramp[m] and not com[m]:
            d_r = _max(zs - x[m], 0.0)
            stop = x[m] < zs and d_r < brake_lookahead(vm, prm[IB], prm[DT], prm[IS0])
        elif c < M and not ramp[m] and x[m] < line:
            # a main-road driver yields (stops at its line) to the ramp vehicle nearest the
            # merge when that one could reach the merge point before it has cleared it plus
            # the gap time (SUMO's minor link), unless it can no longer stop comfortably
            d_r = line - x[m]
            if d_r < brake_lookahead(vm, prm[IB], prm[DT], prm[IS0]):
                t_m = time_to_cover(prm[MX] - x[m] + prm[LV], vm, a, vdes[m])
                stop = t_c < t_m + prm[GAP_ACC] and \
                    safe_speed(d_r, 0.0, prm[IB], dt) >= vm - prm[IB] * dt
        is_agent = has_cmd and agent[m] >= 0
        vn = v_new[m]
        v_idm = vn  # the vType's own IDM speed behind the leader
        vd = vdes[m]  # the desired speed here (lower on the ramp's junction lane)
        v_lane = np.inf  # the speed that slows a ramp driver for that lane's limit
        jl = False
        if ramp[m]:
            vlim = _ramp_lane_limit(prm, SF, b, entry[m])
            if x[m] >= lane0:
                jl = vlim < vd
                vd = _min(vd, vlim)
            else:
                v_lane = _slow_for_limit(vm, vlim, lane0 - x[m], vdes[m], a, th, sq, delta, dt)
        if stop or has_noise or is_agent or jl:  # another acceleration than plain IDM
            acc = a * (idm_free(vm, vd, delta) - inter[m])
            if stop:  # IDM against a standing obstacle at the zone entry too
                acc = a * (idm_free(vm, vd, delta)
                           - _max(inter[m], idm_inter(vm, 0.0, d_r, s0, th, sq)))
            if stop or jl:  # SUMO's vSafe holds the junction's stop and lane limit too
                v_idm = _min(vm + acc * dt, vd)
            if has_noise:
                acc += prm[NOISE] * noise[sub, b, m]
            if is_agent:  # np.clip(command, lo, hi)
                acc = _min(_max(cmd[b, agent[m]], prm[AMIN]), prm[AMAX])
            # SUMO's safe speed caps a command at the RL vType's IDM speed
            vn = _min(vm + acc * dt, vd)
            if is_agent:
                vn = _min(vn, v_idm)
        vn = _min(vn, v_lane)
        if not failsafe_slack(vn, g, vl[m], dt, u, lb_fac):
            vn = _min(vn, safe_speed(g, vl[m], be, dt))
        if stop:
            vn = _min(vn, safe_speed(d_r, 0.0, be, dt))
        v_new[m] = _max(vn, _max(vm - be * dt, 0.0))
    rlead, rfol = I[b, RLEAD], I[b, RFOL]
    stale = False
    joined = False
    leaving = False
    for m in range(K):
        if not alive[m]:
            continue
        v[m] = v_new[m]
        x[m] = x[m] + v_new[m] * dt
        leaving |= x[m] >= prm[END]  # (a ramp vehicle is never beyond the merge point)
        if ramp[m] and x[m] >= prm[MX]:
            joined = True
            stale |= not com[m]
            ramp[m] = False
            com[m] = False
            if rfol[m] < M:
                rlead[rfol[m]] = M
            rfol[m] = M
            rlead[m] = M
    if joined and not ramp[P[b, TAIL_R]]:  # the back of the ramp left it (ramp[M] is False)
        P[b, TAIL_R] = M
    return stale, leaving


@jit
def exit_main(b, F, I, Z, XY, P, AV, prm):
    """Main-road vehicles whose front passed the end leave (the front of the main view)."""
    M = F.shape[2] - 1
    x = F[b, X]
    alive, ramp = Z[b, ALIVE], Z[b, RAMP]
    mlead, mfol, agent = I[b, MLEAD], I[b, MFOL], I[b, AGENT]
    n = 0
    for m in range(P[b, KB]):
        if not alive[m] or ramp[m] or x[m] < prm[END]:
            continue
        n += 1
        alive[m] = False
        x[m] = FAR
        F[b, V, m] = 0.0
        F[b, GAP, m] = np.inf
        if mfol[m] < M:
            mlead[mfol[m]] = M
        mlead[m] = mfol[m] = I[b, LEAD, m] = I[b, FOL, m] = M
        XY[b, m, 0] = XY[b, m, 1] = 0.0
        if agent[m] >= 0:
            AV[b, agent[m]] = -1
        agent[m] = -1
        Z[b, RL, m] = False
    if n:
        if not alive[P[b, TAIL_M]]:
            P[b, TAIL_M] = M
        K = P[b, KB]  # the slots in use may have shrunk
        while K > 0 and not alive[K - 1]:
            K -= 1
        P[b, KB] = K
    return n


@jit
def _due(t, period):  # InflowSchedule.due for one stream
    return np.int64(np.floor(t / period + 1e-9)) + 1


@jit
def _speed_factor(SF, b, e):
    """SUMO's speedFactor of env b's e-th vehicle to enter (drawn at reset; 1 past the draws)."""
    return SF[b, e] if e < SF.shape[1] else 1.0


@jit
def _desired_speed(prm, SF, b, e):
    """The desired speed of env b's e-th vehicle to enter: its speed factor times the limit,
    capped at the limit and at IDM's v0."""
    f = _speed_factor(SF, b, e)
    return _min(prm[IV0], prm[VMAX] * f) if f < 1.0 else _min(prm[IV0], prm[VMAX])


@jit
def _ramp_lane_limit(prm, SF, b, e):
    """A ramp driver's speed on the junction's ramp lane: SUMO's lane limit times the
    driver's speed factor (not capped at the road's limit), at most IDM's v0."""
    return _min(prm[IV0], prm[RJV] * _speed_factor(SF, b, e))


@jit
def _slow_for_limit(v, vlim, seen, vdes, a, th, sq, delta, dt):
    """The most a driver may take with a lower limit `seen` metres ahead, as SUMO's IDM has
    it (MSCFModel_IDM::freeSpeed): above the limit, IDM against a standing obstacle (no jam
    gap) at `seen`, or at the limit's secure gap if that is farther; at or below it, no
    bound (IDM's own free speed); and the limit itself once within the secure gap (no
    overshoot)."""
    secure = vlim * th + vlim * vlim / sq
    out = np.inf
    if v > vlim:
        r = (v * th + v * v / sq) / _max(seen, secure)
        out = v + a * (idm_free(v, vdes, delta) - r * r) * dt
    return _min(out, vlim) if seen < secure else out


@jit
def place_initial(b, F, I, Z, P, E, prm, V0, SF, INIT):
    """The humans on the road at reset (INIT: (n, 2) axis position and ramp flag), at rest,
    in the lowest slots, entering first; then the view lists from their positions."""
    x, v = F[b, X], F[b, V]
    for i in range(INIT.shape[0]):
        x[i] = INIT[i, 0]
        v[i] = 0.0
        Z[b, ALIVE, i] = True
        Z[b, RAMP, i] = INIT[i, 1] != 0.0
        Z[b, RL, i] = False
        Z[b, COMM, i] = False
        F[b, WAIT, i] = 0.0
        I[b, AGENT, i] = -1
        I[b, ENTRY, i] = E[b]
        V0[b, i] = _desired_speed(prm, SF, b, E[b])
        E[b] += 1
    rebuild(b, F, I, Z, P)


@jit
def insert(b, F, I, Z, P, T, E, INS, ST, prm, V0, SF):
    """InflowSchedule.next_on_road + the entry check + the lowest free slot, main entry
    then ramp entry: the newcomer is the back of its view. The entry is clear where the
    IDM would not brake from the depart speed behind the entry's last vehicle (SUMO's
    MSCFModel_IDM::insertionFollowSpeed)."""
    M = F.shape[2] - 1
    x, v = F[b, X], F[b, V]
    alive = Z[b, ALIVE]
    L, t = prm[LV], T[b]
    n = 0
    for on_ramp in (False, True):
        s = -1
        best = np.inf
        for k in range(ST.shape[0]):  # the waiting vehicle due longest ago, first stream on ties
            if (ST[k, S_RAMP] != 0.0) == on_ramp and _due(t, ST[k, S_PERIOD]) - INS[b, k] > 0:
                nd = INS[b, k] * ST[k, S_PERIOD]
                if nd < best:
                    best, s = nd, k
        if s < 0:
            continue
        entry_x = (prm[RAMP0] if on_ramp else 0.0) + L
        tp = TAIL_R if on_ramp else TAIL_M
        tail = P[b, tp]
        gap = x[tail] - L - entry_x  # inf: empty road
        v_dep = ST[s, S_DEP]
        # the depart speed only where IDM would not brake from it, i.e. at least its
        # desired gap s* behind the back of the entry
        if gap < np.inf and gap - prm[IS0] < max(
                0.0, v_dep * prm[IT] + v_dep * (v_dep - v[tail]) / prm[ISQ]):
            continue
        m = 0
        while m < M and alive[m]:
            m += 1
        if m == M:
            continue  # no free slot
        if on_ramp:
            I[b, RLEAD, m] = tail
            I[b, RFOL, m] = M
            if tail < M:
                I[b, RFOL, tail] = m
            if P[b, NEXT] == M:
                P[b, NEXT] = m
        else:
            I[b, MLEAD, m] = tail
            I[b, MFOL, m] = M
            if tail < M:
                I[b, MFOL, tail] = m
        P[b, tp] = m
        x[m] = entry_x
        v[m] = v_dep
        V0[b, m] = _desired_speed(prm, SF, b, E[b])
        alive[m] = True
        Z[b, RAMP, m] = on_ramp
        Z[b, RL, m] = ST[s, S_RL] != 0.0
        Z[b, COMM, m] = False
        F[b, WAIT, m] = 0.0
        I[b, AGENT, m] = -1
        I[b, ENTRY, m] = E[b]
        E[b] += 1
        INS[b, s] += 1
        n += 1
        P[b, KB] = max(P[b, KB], m + 1)
    return n


@jit
def decide(b, F, I, Z, P, prm):
    """MergeKernel._decide_merge for one env (see its docstring): the front-most
    uncommitted ramp driver, once within its brake lookahead of the zone, commits unless the
    main-road driver it would pass (the front-most one still behind its yield line) can no
    longer stop there even at the emergency deceleration, or unless it cannot keep the
    failsafe behind the main-view vehicle it would follow (and land behind it); one that can
    no longer stop goes anyway. It is linked into the main view ahead of that main-road
    driver, who waits behind its line until the ramp vehicle's rear has passed."""
    M = F.shape[2] - 1
    c = P[b, NEXT]
    if c == M:
        return
    x, v = F[b, X], F[b, V]
    alive, ramp = Z[b, ALIVE], Z[b, RAMP]
    dt, be, L, mx, s0 = prm[DT], prm[BE], prm[LV], prm[MX], prm[IS0]
    x_c, v_c = x[c], v[c]
    d_r = _max(prm[ZS] - x_c, 0.0)
    if not d_r < brake_lookahead(v_c, prm[IB], prm[DT], prm[IS0]):
        return
    line = mx - _max(L, prm[MJ])
    f = M
    x_f = -np.inf
    for m in range(P[b, KB]):  # argmax: the lowest slot on ties
        if alive[m] and not ramp[m] and x[m] < line and x[m] > x_f:
            x_f, f = x[m], m
    ld = I[b, MLEAD, f] if f < M else P[b, TAIL_M]
    ok = True
    if f < M:
        ok = safe_speed(line - x_f, 0.0, be, dt) >= v[f] - be * dt
    if ld < M:
        v_l = v[ld]
        t_reach = time_to_cover(mx - x_c, v_c, prm[IA], prm[VMAX])
        land = x[ld] + v_l * t_reach - L - mx
        lead_ok = safe_speed(x[ld] - L - x_c, v_l, be, dt) >= v_c - be * dt
        ok = ok and land >= s0 and lead_ok
    cannot_stop = safe_speed(d_r, 0.0, be, dt) < v_c - be * dt
    if not (ok or cannot_stop):
        return
    Z[b, COMM, c] = True
    I[b, MLEAD, c] = ld
    I[b, MFOL, c] = f
    if ld < M:
        I[b, MFOL, ld] = c
    if f < M:
        I[b, MLEAD, f] = c
    else:
        P[b, TAIL_M] = c
    P[b, NEXT] = I[b, RFOL, c]


@jit
def update(b, F, I, Z, P, prm, with_decide):
    """[decide, then] each vehicle's leader (main view for main-road and committed ramp
    vehicles, else the ramp view) and bumper gap; returns the (rear-end, merge-conflict)
    flags: an overlap on one lane, or between a ramp and a main-road vehicle once the
    follower's front is past the start of the zone where the lanes overlap."""
    if with_decide:
        decide(b, F, I, Z, P, prm)
    x = F[b, X]
    alive, ramp, com = Z[b, ALIVE], Z[b, RAMP], Z[b, COMM]
    mlead, rlead, lead = I[b, MLEAD], I[b, RLEAD], I[b, LEAD]
    L, zs = prm[LV], prm[ZS]
    rear = conflict = False
    for m in range(P[b, KB]):
        if not alive[m]:
            continue
        ld = mlead[m] if (not ramp[m] or com[m]) else rlead[m]
        g = x[ld] - L - x[m]  # the sentinel is at x = inf
        lead[m] = ld
        F[b, GAP, m] = g
        if g < -1e-6:
            if ramp[m] != ramp[ld]:
                if x[m] > zs:
                    conflict = True
            else:
                rear = True
    return rear, conflict


@jit
def publish(b, F, I, Z, XY, P, prm):
    """Followers (in the view the leader comes from, as the NumPy kernel) and xy (road.xy)."""
    x = F[b, X]
    alive, ramp = Z[b, ALIVE], Z[b, RAMP]
    mx = prm[MX]
    for m in range(P[b, KB]):
        if not alive[m]:
            continue
        if ramp[m]:
            I[b, FOL, m] = I[b, RFOL, m]
            to_merge = mx - x[m]
            XY[b, m, 0] = mx - to_merge * prm[COS]
            XY[b, m, 1] = -to_merge * prm[SIN]
        else:
            I[b, FOL, m] = I[b, MFOL, m]
            XY[b, m, 0] = x[m]
            XY[b, m, 1] = 0.0


@jit
def rebuild(b, F, I, Z, P):
    """The view lists, tails and next candidate from a stable sort of the positions (state
    written from outside); the same lists as the incremental updates give."""
    M = F.shape[2] - 1
    x = F[b, X]
    alive, ramp, com = Z[b, ALIVE], Z[b, RAMP], Z[b, COMM]
    key = np.empty(M)
    K = 0
    for m in range(M):
        key[m] = x[m] if alive[m] else FAR
        if alive[m]:
            K = m + 1
    P[b, KB] = K
    # stable insertion sort (what np.argsort(kind="stable") gives; M is ~100 and this runs
    # only on written-in states, and it compiles in a fraction of numba's argsort)
    order = np.empty(M, np.int64)
    for i in range(M):
        j = i
        while j > 0 and key[order[j - 1]] > key[i]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    for view in range(2):
        lo, fo = (MLEAD, MFOL) if view == 0 else (RLEAD, RFOL)
        I[b, lo, :M] = M
        I[b, fo, :M] = M
        prev = M
        for i in range(M):
            m = order[i]
            if alive[m] and ((not ramp[m] or com[m]) if view == 0 else ramp[m]):
                I[b, fo, m] = prev
                if prev < M:
                    I[b, lo, prev] = m
                prev = m
    tm, tr, nx = M, M, M
    btm, btr, bnx = np.inf, np.inf, np.inf
    for m in range(M):  # argmin: the lowest slot on ties
        if not alive[m]:
            continue
        if (not ramp[m] or com[m]) and x[m] < btm:
            btm, tm = x[m], m
        if ramp[m] and x[m] < btr:
            btr, tr = x[m], m
        if ramp[m] and not com[m] and -x[m] < bnx:
            bnx, nx = -x[m], m
    P[b, TAIL_M], P[b, TAIL_R], P[b, NEXT] = tm, tr, nx


@jit
def assign(b, Z, I, AV, P):
    """assign_agents_vm for one env: free agent slots, in order, take the RL vehicles
    present and not controlled, earliest entry first."""
    alive, rl, agent, entry = Z[b, ALIVE], Z[b, RL], I[b, AGENT], I[b, ENTRY]
    for j in range(AV.shape[1]):
        if AV[b, j] >= 0:
            continue
        best, bm = np.iinfo(np.int64).max, -1
        for m in range(P[b, KB]):
            if alive[m] and rl[m] and agent[m] < 0 and entry[m] < best:
                best, bm = entry[m], m
        if bm < 0:
            return
        AV[b, j] = bm
        agent[bm] = j


# -- whole envs ---------------------------------------------------------------------------------
@jit
def env_step(b, F, I, Z, XY, P, T, E, AV, INS, ST, prm, V0, SF, cmd, has_cmd, noise, has_noise,
             evb, evi):
    """One MDP step of env b; evb[:, b] = (rear-end, conflict, collided),
    evi[:, b] = (inserted, exited, waiting)."""
    rear = conflict = False
    n_in = n_out = 0
    for sub in range(int(prm[SUBSTEPS])):
        stale, leaving = move(b, F, I, Z, P, prm, V0, SF, cmd, has_cmd, noise, sub, has_noise)
        T[b] = T[b] + prm[DT]
        if leaving:
            n_out += exit_main(b, F, I, Z, XY, P, AV, prm)
        n_in += insert(b, F, I, Z, P, T, E, INS, ST, prm, V0, SF)
        if stale:
            rebuild(b, F, I, Z, P)
        r, c = update(b, F, I, Z, P, prm, True)
        rear |= r
        conflict |= c
    publish(b, F, I, Z, XY, P, prm)
    assign(b, Z, I, AV, P)
    waiting = 0
    for k in range(ST.shape[0]):
        waiting += _due(T[b], ST[k, S_PERIOD]) - INS[b, k]
    evb[0, b], evb[1, b], evb[2, b] = rear, conflict, rear or conflict
    evi[0, b], evi[1, b], evi[2, b] = n_in, n_out, waiting


@njit(cache=True, error_model="numpy", nogil=True)
def step_envs(lo, hi, F, I, Z, XY, P, T, E, AV, INS, ST, prm, V0, SF, cmd, has_cmd, noise,
              has_noise, evb, evi):
    """One MDP step of envs lo..hi-1. Without the GIL: merge.py runs disjoint ranges on
    Python threads for large batches (the envs share nothing, so any split gives the same
    results), which needs no second, parallel=True compilation (~10 s) of the step."""
    for b in range(lo, hi):
        env_step(b, F, I, Z, XY, P, T, E, AV, INS, ST, prm, V0, SF, cmd, has_cmd, noise,
                 has_noise, evb, evi)


@jit
def reset_envs(envs, F, I, Z, XY, P, T, E, AV, INS, ST, prm, V0, SF, INIT):
    """Empty the envs where `envs` is True, place the initial humans (INIT), then insert the
    vehicles due at t = 0."""
    M = F.shape[2] - 1
    for b in range(F.shape[0]):
        if not envs[b]:
            continue
        F[b, X, :M] = FAR
        F[b, V] = 0.0
        F[b, WAIT] = 0.0
        F[b, GAP] = np.inf
        I[b, :ENTRY] = M
        I[b, ENTRY] = 0
        I[b, AGENT] = -1
        Z[b] = False
        XY[b] = 0.0
        P[b, :KB] = M
        P[b, KB] = 0
        AV[b] = -1
        T[b] = 0.0
        E[b] = 0
        INS[b] = 0
        V0[b] = prm[VMAX]
        if INIT.shape[0]:
            place_initial(b, F, I, Z, P, E, prm, V0, SF, INIT)
        insert(b, F, I, Z, P, T, E, INS, ST, prm, V0, SF)
        update(b, F, I, Z, P, prm, True)
        publish(b, F, I, Z, XY, P, prm)


@jit
def rebuild_all(F, I, Z, P):
    for b in range(F.shape[0]):
        rebuild(b, F, I, Z, P)


@jit
def decide_all(F, I, Z, P, prm):
    for b in range(F.shape[0]):
        decide(b, F, I, Z, P, prm)


@jit
def update_all(F, I, Z, P, prm, with_decide, rear, conflict):
    for b in range(F.shape[0]):
        rear[b], conflict[b] = update(b, F, I, Z, P, prm, with_decide)


@jit
def publish_all(F, I, Z, XY, P, prm):
    for b in range(F.shape[0]):
        publish(b, F, I, Z, XY, P, prm)


# numba caches by this file only; formulas.py and merge_params.py are compiled into every step
module_cache_depends_on(globals(), formulas, merge_params)
