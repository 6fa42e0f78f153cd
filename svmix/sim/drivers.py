"""Driver models as pure functions on arrays: IDM, the failsafe speed, and travel times.

All functions broadcast over any array shape; none holds state.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import IDMParams

_MIN_GAP = 1e-3  # keeps the IDM interaction term finite at contact


def idm_interaction(v: np.ndarray, v_lead: np.ndarray, gap: np.ndarray,
                    p: IDMParams) -> np.ndarray:
    """(s*/s)^2, the IDM braking term for one leader (or obstacle) at bumper gap `gap`."""
    dv = v - v_lead
    s_star = p.min_gap_m + np.maximum(
        0.0, v * p.time_headway_s + v * dv / (2.0 * np.sqrt(p.accel_mps2 * p.decel_mps2)))
    ratio = s_star / np.maximum(gap, _MIN_GAP)
    return ratio * ratio


def idm_free(v: np.ndarray, p: IDMParams) -> np.ndarray:
    """1 - (v/v0)^delta, the IDM free-road term."""
    q = v / p.v0_mps
    if p.delta == 4.0:  # the common case, without a slow pow
        q = q * q
        return 1.0 - q * q
    return 1.0 - np.power(np.abs(q), p.delta)


def idm_accel(v: np.ndarray, v_lead: np.ndarray, gap: np.ndarray, p: IDMParams,
              has_leader: np.ndarray | bool = True) -> np.ndarray:
    """IDM acceleration (m/s^2). Where `has_leader` is False the road ahead is free."""
    inter = idm_interaction(v, v_lead, gap, p)
    return p.accel_mps2 * (idm_free(v, p) - np.where(has_leader, inter, 0.0))


def stopping_distance(v: np.ndarray, decel: float, dt: float) -> np.ndarray:
    """Distance covered while braking at `decel` from speed v, in the simulator's update
    (speed first, then position, one step of dt at a time): D(v) = dt * sum_k max(v - k u, 0)
    for k >= 1 with u = decel*dt."""
    u = decel * dt
    n = np.floor(v / u)
    return dt * (n * v - u * n * (n + 1.0) * 0.5)


def safe_speed(gap: np.ndarray, v_lead: np.ndarray, decel: float, dt: float) -> np.ndarray:
    """Largest speed for the next step from which the vehicle can still stop behind its leader
    without contact, if the leader brakes at `decel` from now and so does the follower after
    this step: the largest v with v*dt + D(v) <= gap + D(v_lead).

    Because this is an exact bound of the discrete update, a follower that keeps to it never
    touches a leader that decelerates by at most `decel` per unit time (SPEC 1.3)."""
    u = decel * dt
    # Clamp far-away leaders (gap = inf for 'none') to a finite budget: 1e7 m is free road.
    budget = np.minimum(np.maximum(gap, 0.0) + stopping_distance(v_lead, decel, dt), 1e7)
    # F(v) = v dt + D(v) is piecewise linear with kinks at v = n u, F(n u) = dt u n(n+1)/2.
    n = np.floor((np.sqrt(1.0 + 8.0 * budget / (dt * u)) - 1.0) * 0.5)
    v = (budget / dt + u * n * (n + 1.0) * 0.5) / (n + 1.0)
    return np.maximum(v - 1e-9, 0.0)


def time_to_cover(dist: np.ndarray, v: np.ndarray, accel: float | np.ndarray,
                  v_max: float) -> np.ndarray:
    """Time to cover `dist` from speed v accelerating at `accel` up to v_max (then cruising)."""
    v = np.minimum(v, v_max)
    t_acc = (v_max - v) / accel
    d_acc = v * t_acc + 0.5 * accel * t_acc * t_acc
    t_in_acc = (np.sqrt(v * v + 2.0 * accel * np.maximum(dist, 0.0)) - v) / accel
    return np.where(dist <= d_acc, t_in_acc, t_acc + (dist - d_acc) / v_max)
