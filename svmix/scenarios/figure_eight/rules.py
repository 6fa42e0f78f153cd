"""The figure eight's compiled rules besides the junction model: the parameter layout `P`
(one float64 array, one argument to unbox instead of thirty, which matters at B = 1; the
`P_*` indices name its entries), the geometry and collision check, the commands and their
cap, the failsafe and the move. figure_eight_jit.py steps the environments with them;
figure_eight_link_jit.py holds SUMO's junction model.
No fastmath: every operation is the IEEE operation the per-vehicle reference
(tests/reference_sim.py) performs, so trajectories agree with it to rounding.
"""

from __future__ import annotations

import math

from numba import njit

from ...sim import formulas
from ...sim.jit_cache import module_cache_depends_on
from ...sim.formulas import idm_free, idm_inter, safe_speed

(P_DT, P_L, P_LEN, P_VMAX, P_S0, P_T, P_A, P_TWO_B, P_SQRT_AB2, P_V0, P_DELTA, P_NOISE,
 P_BE, P_BE_DT, P_ZONE, P_MAJ, P_MIN, P_CMD_MIN, P_CMD_MAX, P_R, P_E1, P_E2, P_E3, P_KS,
 P_KR, P_ILEN, P_JA, P_JS0, P_JT, P_JSQ, P_RL_STOP) = range(31)
NUM_PARAMS = 31


@njit(cache=True, inline="always")
def _to_zone(x, start, P):
    """Distance from the front bumper to a zone's entry; 0 inside (front in, rear not out)."""
    rel = x - start
    if rel < 0.0:
        rel += P[P_L]
    return 0.0 if rel < P[P_ZONE] else P[P_L] - rel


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
    """The RL commands, clipped, replace the RL vehicles' accelerations; SUMO's safe speed
    (speed mode bit 0) caps each at the vType's own IDM speed behind the leader (braking at
    most at b_e)."""
    M = x.shape[1]
    dt, L = P[P_DT], P[P_L]
    for n in range(rl_cols.shape[0]):
        m = rl_cols[n]
        acc[b, m] = min(max(cmd[b, n], P[P_CMD_MIN]), P[P_CMD_MAX])
        w = v[b, m]
        r_j = 0.0
        if M > 1:
            gap = x[b, lead[m]] - x[b, m]
            if gap < 0.0:
                gap += L
            r_j = idm_inter(w, v[b, lead[m]], gap - P[P_LEN], P[P_JS0], P[P_JT], P[P_JSQ])
        a_j = P[P_JA] * (idm_free(w, P[P_V0], P[P_DELTA]) - r_j)
        lim[b, m] = min(lim[b, m], max(w + a_j * dt, max(w - P[P_BE_DT], 0.0)))


@njit(cache=True, inline="always")
def _failsafe_and_move(b, x, v, P, lead, acc, lim):
    """The failsafe behind the leader, at most the emergency deceleration, then lim (the
    junction's safe speed) after that limit: SUMO brakes for a junction foe without one
    before the junction. Then the positions (leaders' old state: acc holds accelerations in,
    and the new speeds until every vehicle has its own)."""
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
        acc[b, m] = min(max(u_new, max(w - P[P_BE_DT], 0.0)), lim[b, m])
    for m in range(M):
        w = acc[b, m]
        s = x[b, m] + w * dt
        if s >= L:
            s -= L
        x[b, m] = s
        v[b, m] = w


@njit(cache=True, inline="always")
def _ahead(a, b, L):
    """How far a lies ahead of b on the loop of length L, in [0, L)."""
    d = a - b
    return d + L if d < 0.0 else d


module_cache_depends_on(globals(), formulas)
