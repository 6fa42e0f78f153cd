"""Compiled MDP terms of the merge kernel (numba): observations, reward terms, graphs, read
straight from the kernel's env-major arrays (merge_jit.py) — the fast path behind
svmix.scenarios.merge.fast.MergeFast.

Why compiled: these are per-agent gathers and per-env sums over a few dozen vehicles; as
NumPy calls they cost more in dispatch than in work at small B. Each function computes what
the generic functions of svmix.envs.mdp compute, in the same operation order (so the
observations and graphs are the same bit for bit, the reward's sums too: they run over the
slots in order, as NumPy's bincount over the vehicles present did).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernel_jit import ALIVE, FOL, GAP, LEAD, V

# error_model='numpy': a division by zero gives inf / nan as in NumPy (the kernel this
# replaces) instead of raising, and costs no test per division; IEEE arithmetic otherwise.
jit = njit(cache=True, error_model="numpy")


@jit
def _feat(val, scale):
    """np.clip(float32(val / scale), -1, 1): clipping before or after the (monotone)
    rounding to float32 gives the same value, as -1 and 1 are exact."""
    q = val / scale
    if q > 1.0:
        q = 1.0
    elif q < -1.0:
        q = -1.0
    return np.float32(q)


@jit
def _observe_env(b, F, I, XY, AV, vmax, half, r2, obs, mask, g, close):
    """Paper observations (v, x, y of the leader, the agent's vehicle, the follower;
    normalised; zeros for a missing neighbour or an empty agent slot), the agent mask and
    both graphs (G+ and the communication graph) of env b."""
    M = F.shape[2] - 1
    N = AV.shape[1]
    v = F[b, V]
    for j in range(N):
        m = AV[b, j]
        mask[b, j] = m >= 0
        if m < 0:
            obs[b, j, :] = 0.0
            continue
        for k in range(3):
            s = I[b, LEAD, m] if k == 0 else (m if k == 1 else I[b, FOL, m])
            if s >= M:  # the sentinel: v = 0, xy = 0
                obs[b, j, 3 * k] = obs[b, j, 3 * k + 1] = obs[b, j, 3 * k + 2] = 0.0
            else:
                obs[b, j, 3 * k] = _feat(v[s], vmax)
                obs[b, j, 3 * k + 1] = _feat(XY[b, s, 0], half)
                obs[b, j, 3 * k + 2] = _feat(XY[b, s, 1], half)
    for i in range(N):
        mi = AV[b, i]
        for j in range(N):
            mj = AV[b, j]
            gij = mi >= 0 and mj >= 0 and i != j
            g[b, i, j] = gij
            if gij:
                dx = XY[b, mi, 0] - XY[b, mj, 0]
                dy = XY[b, mi, 1] - XY[b, mj, 1]
                dx *= dx
                dy *= dy
                # squared distance against the squared range: the test ||d|| <= range
                # except within an ulp of the boundary
                close[b, i, j] = dx + dy <= r2
            else:
                close[b, i, j] = False


@jit
def observe(F, I, XY, AV, vmax, half, r2, obs, mask, g, close):
    for b in range(F.shape[0]):
        _observe_env(b, F, I, XY, AV, vmax, half, r2, obs, mask, g, close)


@jit
def _rewards_env(b, F, I, Z, XY, P, AV, vd, coef, desired_gap, t_min, flow, eps, cw,
                 waiting, collided, out):
    """The reward of env b: out[b] = (reward, speed term, headway penalty, mean speed). The
    speed term's sums run over the slots in order (as NumPy's bincount over the vehicles
    present did). flow: Flow's merge reward (the controlled RL vehicles' time-headway
    penalty, the reward floored at 0); else the paper's distance penalty (svmix.envs.mdp).
    cw (reward_counts_waiting): the speed term also counts the waiting[b] vehicles due to
    enter as vehicles at speed 0 (the mean speed, Flow's metric, does not)."""
    M = F.shape[2] - 1
    v = F[b, V]
    alive = Z[b, ALIVE]
    lead = I[b, LEAD]
    n = 0
    sq = 0.0
    vs = 0.0
    close = 0.0
    for m in range(P[b, 3]):  # KB: the slots that may hold a vehicle
        if not alive[m]:
            continue
        n += 1
        dv = vd - v[m]
        sq += dv * dv
        vs += v[m]
        if coef > 0 and not flow:
            ld = lead[m]
            d = 0.0
            if ld < M:
                dx = XY[b, ld, 0] - XY[b, m, 0]
                dy = XY[b, ld, 1] - XY[b, m, 1]
                d = desired_gap - math.sqrt(dx * dx + dy * dy)
                d = d if d > 0.0 else 0.0
            close += d
    speed = 0.0
    nw = n
    if cw:
        nw += waiting[b]
        sq += waiting[b] * vd * vd
    if nw > 0:
        max_cost = vd * math.sqrt(nw)
        s = max_cost - math.sqrt(sq)
        speed = (s if s > 0.0 else 0.0) / (max_cost + eps)
    if coef > 0 and flow:
        for j in range(AV.shape[1]):  # the controlled RL vehicles, in slot order
            m = AV[b, j]
            if m < 0 or lead[m] >= M or v[m] <= 0.0:
                continue
            t = F[b, GAP, m] / v[m]
            t = t if t > 0.0 else 0.0
            short = (t - t_min) / t_min
            close -= short if short < 0.0 else 0.0
    pen = coef * close if coef > 0 else 0.0
    r = speed - pen
    if flow and r < 0.0:
        r = 0.0
    out[b, 0] = 0.0 if collided[b] else r
    out[b, 1] = speed
    out[b, 2] = pen
    out[b, 3] = vs / n if n > 0 else 0.0


@jit
def rewards(F, I, Z, XY, P, AV, vd, coef, desired_gap, t_min, flow, eps, cw, waiting,
            collided, out):
    for b in range(F.shape[0]):
        _rewards_env(b, F, I, Z, XY, P, AV, vd, coef, desired_gap, t_min, flow, eps, cw,
                     waiting, collided, out)


@jit
def outputs(F, I, Z, XY, P, AV, vmax, half, r2, vd, coef, desired_gap, t_min, flow, eps,
            cw, waiting, collided, obs, mask, g, close, out):
    """Everything VecEnv.step needs after the kernel step, in one call."""
    for b in range(F.shape[0]):
        _observe_env(b, F, I, XY, AV, vmax, half, r2, obs, mask, g, close)
        _rewards_env(b, F, I, Z, XY, P, AV, vd, coef, desired_gap, t_min, flow, eps, cw,
                     waiting, collided, out)
