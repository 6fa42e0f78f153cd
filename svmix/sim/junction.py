"""Right of way at a conflict zone (the figure-eight crossing, the merge point).

A conflict zone is an interval of one approach's coordinate; a vehicle is inside it while any
part of its body overlaps the interval. Vehicles on the minor approach that must yield use gap
acceptance: they enter only if every major-approach vehicle would reach the zone later than
their own clearing time plus a margin; otherwise they stop at the zone entry. Once a yielding
vehicle has accepted a gap (or can no longer stop) it is committed until it has passed.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import IDMParams
from .drivers import safe_speed, time_to_cover


def zone_relation(x: np.ndarray, zone_start: float, zone_len: float,
                  loop_length: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For front positions x: (inside, distance from the front to the zone entry).

    `zone_len` is the length of the interval plus one vehicle length, so that `inside` holds
    from the moment the front enters until the rear leaves. On a loop, a vehicle that has
    left the zone is approaching it again from the far side."""
    rel = x - zone_start
    if loop_length is not None:
        rel = np.mod(rel, loop_length)
        dist = loop_length - rel
    else:
        dist = -rel
    inside = (rel >= 0.0) & (rel < zone_len)
    return inside, np.where(inside, 0.0, dist)


def brake_lookahead(v: np.ndarray, p: IDMParams, dt: float) -> np.ndarray:
    """How far ahead a driver looks for a junction it may have to stop at: its comfortable
    braking distance plus one step and the jam gap (SUMO's 'brake gap' idea)."""
    return v * v / (2.0 * p.decel_mps2) + v * dt + p.min_gap_m + 5.0


def arrival_time(dist: np.ndarray, v: np.ndarray, inside: np.ndarray, accel: np.ndarray,
                 v_max: float) -> np.ndarray:
    """Earliest time each vehicle could reach the zone (0 if inside), assuming it accelerates
    as hard as it can: the conservative view a yielding driver takes of a major vehicle."""
    return np.where(inside, 0.0, time_to_cover(dist, v, accel, v_max))


def yield_decision(dist: np.ndarray, v: np.ndarray, clear_len: float, own_accel: np.ndarray,
                   v_max: float, foe_arrival: np.ndarray, margin_s: float,
                   committed: np.ndarray, emergency_decel: float, dt: float,
                   lookahead: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gap acceptance for vehicles that must yield.

    dist (B,M) to the zone entry; foe_arrival (B,1) the earliest arrival of a major vehicle;
    committed (B,M) vehicles already going. Returns (must_stop, committed) — the vehicles that
    keep a stopped obstacle at the zone entry, and the updated commitment."""
    near = dist < lookahead
    t_clear = time_to_cover(dist + clear_len, v, own_accel, v_max)
    accept = foe_arrival > t_clear + margin_s
    # A driver too close to stop even with emergency braking goes through rather than stop
    # inside the junction.
    cannot_stop = safe_speed(dist, 0.0, emergency_decel, dt) < v - emergency_decel * dt
    committed = committed | (near & (accept | cannot_stop))
    return near & ~committed, committed
