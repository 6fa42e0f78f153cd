"""Scalar formulas of the compiled merge kernel (numba) and its vector of scenario constants.

Each formula is the one of svmix.sim.drivers / junction.py for one vehicle, written operation
for operation in the same order (no fastmath, no FMA contraction, no reciprocals), so that
the compiled kernel (merge_jit.py) gives the NumPy formulas' results bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# scenario constants, one float64 vector (the compiled code serves every merge scenario)
(DT, BE, LV, ZS, MX, END, RAMP0, VMAX, AMIN, AMAX, NOISE, PATIENCE,
 IA, IB, IV0, IT, IS0, IDELTA, ISQ, COS, SIN, SUBSTEPS, LBFAC) = range(23)
NPARAM = 23
# inflow streams, (S, 4) float64: period, on ramp, is RL, depart speed
S_PERIOD, S_RAMP, S_RL, S_DEP = 0, 1, 2, 3
# error_model='numpy': a division by zero gives inf / nan as in NumPy (the kernel this
# replaces) instead of raising, and costs no test per division; IEEE arithmetic otherwise.
jit = njit(cache=True, error_model="numpy")


def params(sc, road, zone_start: float) -> np.ndarray:
    p = sc.human
    out = np.zeros(NPARAM)
    out[[DT, BE, LV, ZS, MX, END, RAMP0, VMAX, AMIN, AMAX, PATIENCE]] = (
        sc.sim_dt_s, sc.emergency_decel_mps2, sc.vehicle_length_m, zone_start, road.merge_x,
        road.length, road.ramp_start, sc.speed_limit_mps, sc.rl_accel_min_mps2,
        sc.rl_accel_max_mps2, sc.merge_patience_s)
    out[NOISE] = np.sqrt(sc.sim_dt_s) * sc.human_noise_std  # as the NumPy kernel groups it
    out[[IA, IB, IV0, IT, IS0, IDELTA]] = (p.accel_mps2, p.decel_mps2, p.v0_mps,
                                           p.time_headway_s, p.min_gap_m, p.delta)
    out[ISQ] = 2.0 * np.sqrt(p.accel_mps2 * p.decel_mps2)
    out[[COS, SIN, SUBSTEPS]] = road.cos, road.sin, sc.sim_substeps
    # 1 / (2 b_e), rounded down a little: only used in a conservative bound (failsafe_slack)
    out[LBFAC] = (1.0 - 1e-12) / (2.0 * sc.emergency_decel_mps2)
    return out


# -- scalar formulas (drivers.py / junction.py, same operation order) ------------------------
@jit
def _max(a, b):  # np.maximum without NaNs (none arise here)
    return a if a >= b else b


@jit
def _min(a, b):
    return a if a <= b else b


@jit
def idm_inter(v, v_lead, gap, s0, th, sq):
    dv = v - v_lead
    s_star = s0 + _max(0.0, v * th + v * dv / sq)
    ratio = s_star / _max(gap, 1e-3)
    return ratio * ratio


@jit
def idm_free(v, v0, delta):
    q = v / v0
    if delta == 4.0:
        q = q * q
        return 1.0 - q * q
    return 1.0 - np.abs(q) ** delta


@jit
def stopping_distance(v, decel, dt):
    u = decel * dt
    n = np.floor(v / u)
    return dt * (n * v - u * n * (n + 1.0) * 0.5)


@jit
def safe_speed(gap, v_lead, decel, dt):
    u = decel * dt
    budget = _min(_max(gap, 0.0) + stopping_distance(v_lead, decel, dt), 1e7)
    n = np.floor((math.sqrt(1.0 + 8.0 * budget / (dt * u)) - 1.0) * 0.5)
    v = (budget / dt + u * n * (n + 1.0) * 0.5) / (n + 1.0)
    return _max(v - 1e-9, 0.0)


@jit
def failsafe_slack(vn, gap, v_lead, dt, u, lb_fac):
    """True if safe_speed(gap, v_lead, b_e, dt) >= vn for sure, so that min(vn, safe_speed)
    is vn and the (division-heavy) failsafe need not be computed — an exact shortcut.

    With F(v) = v dt + D(v) and D the stopping distance of drivers.py, safe_speed solves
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
    v = _min(v, v_max)
    t_acc = (v_max - v) / accel
    d_acc = v * t_acc + 0.5 * accel * t_acc * t_acc
    if dist <= d_acc:
        return (math.sqrt(v * v + 2.0 * accel * _max(dist, 0.0)) - v) / accel
    return t_acc + (dist - d_acc) / v_max


@jit
def brake_lookahead(v, prm):
    return v * v / (2.0 * prm[IB]) + v * prm[DT] + prm[IS0] + 5.0
