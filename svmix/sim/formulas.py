"""The driver models as scalar compiled functions (numba), shared by both native kernels.

IDM (free-road and interaction terms), the exact discrete failsafe speed and the stopping
distance it rests on, travel times and the junction look-ahead. Plain IEEE arithmetic in a
fixed operation order (no fastmath, no FMA contraction, no reciprocals), so that results do
not depend on the kernel, the batch size or the number of threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# error_model='numpy': a division by zero gives inf / nan as in NumPy (the kernel this
# replaces) instead of raising, and costs no test per division; IEEE arithmetic otherwise.
jit = njit(cache=True, error_model="numpy")



@jit
def _max(a, b):  # np.maximum without NaNs (none arise here)
    return a if a >= b else b


@jit
def _min(a, b):
    return a if a <= b else b


@jit
def idm_inter(v, v_lead, gap, s0, th, sq):
    """(s*/s)^2, the IDM braking term for a leader (or an obstacle, v_lead = 0) at bumper gap
    `gap`; s0 jam gap, th time headway, sq = 2 sqrt(a b). The gap is floored at 1 mm so the
    term stays finite at contact."""
    dv = v - v_lead
    s_star = s0 + _max(0.0, v * th + v * dv / sq)
    ratio = s_star / _max(gap, 1e-3)
    return ratio * ratio


@jit
def idm_free(v, v0, delta):
    """1 - (v/v0)^delta, the IDM free-road term (delta = 4 without a slow pow)."""
    q = v / v0
    if delta == 4.0:
        q = q * q
        return 1.0 - q * q
    return 1.0 - np.abs(q) ** delta


@jit
def stopping_distance(v, decel, dt):
    """Distance covered braking at `decel` from speed v in the simulator's update (speed
    first, then position, one step of dt at a time): D(v) = dt sum_{k>=1} max(v - k u, 0),
    u = decel dt."""
    u = decel * dt
    n = np.floor(v / u)
    return dt * (n * v - u * n * (n + 1.0) * 0.5)


@jit
def safe_speed(gap, v_lead, decel, dt):
    """The failsafe (SUMO's safe speed with its emergency deceleration): the largest speed for the next step from which the vehicle
    can still stop behind its leader if both brake at `decel`, i.e. the largest v with
    v dt + D(v) <= gap + D(v_lead), less 1e-9. It is an exact bound of the discrete update, so
    a follower keeping to it never touches a leader that brakes at most that hard. F(v) =
    v dt + D(v) is piecewise linear with kinks at v = n u, F(n u) = dt u n (n + 1) / 2, which
    gives the segment n in closed form. Far leaders (gap = inf) count as 1e7 m of road."""
    u = decel * dt
    budget = _min(_max(gap, 0.0) + stopping_distance(v_lead, decel, dt), 1e7)
    n = np.floor((math.sqrt(1.0 + 8.0 * budget / (dt * u)) - 1.0) * 0.5)
    v = (budget / dt + u * n * (n + 1.0) * 0.5) / (n + 1.0)
    return _max(v - 1e-9, 0.0)


@jit
def failsafe_slack(vn, gap, v_lead, dt, u, lb_fac):
    """True if safe_speed(gap, v_lead, b_e, dt) >= vn for sure, so that min(vn, safe_speed)
    is vn and the (division-heavy) failsafe need not be computed — an exact shortcut.

    With F(v) = v dt + D(v) and D the stopping distance above, safe_speed solves
    F(v) = budget = min(max(gap, 0) + D(v_lead), 1e7) (then subtracts 1e-9). Bounds, for
    u = b_e dt: D(v) <= v^2 / (2 b_e), and D(v) >= (v - u)^2 / (2 b_e) for v >= u (the sum
    of D against its integral). So if vn dt + vn^2 / (2 b_e) (here at vn + 1e-6) stays 1e-6
    below the lower bound of the budget, the solution is above vn + 1e-6, far more than the
    1e-9 and the rounding errors (~1e-12) of the computed failsafe speed."""
    w = vn + 1e-6
    if w <= 0.0:
        return True  # the failsafe speed is >= 0
    r = v_lead - u
    lb = _max(gap, 0.0) + (r * r * lb_fac if r > 0.0 else 0.0)
    lb = _min(lb, 1e7) * (1.0 - 1e-9) - 1e-6
    return w * dt + w * w * lb_fac * (1.0 + 1e-9) <= lb


@jit
def time_to_cover(dist, v, accel, v_max):
    """Time to cover `dist` from speed v accelerating at `accel` up to v_max, then cruising
    (the earliest arrival a yielding driver assumes of a foe)."""
    v = _min(v, v_max)
    t_acc = (v_max - v) / accel
    d_acc = v * t_acc + 0.5 * accel * t_acc * t_acc
    if dist <= d_acc:
        return (math.sqrt(v * v + 2.0 * accel * _max(dist, 0.0)) - v) / accel
    return t_acc + (dist - d_acc) / v_max


@jit
def brake_lookahead(v, decel, dt, s0):
    """How far ahead a driver looks for a junction it may have to stop at: its comfortable
    braking distance plus one step and the jam gap, plus 5 m (SUMO's 'brake gap' idea)."""
    return v * v / (2.0 * decel) + v * dt + s0 + 5.0
