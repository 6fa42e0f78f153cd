"""Flow's merge junction natively: the main road runs 24.53 m of junction lane past its
yield line before the ramp joins, and the ramp ends in 22.95 m of curve limited to
15.67 m/s, which ramp drivers slow down for as SUMO's IDM does; and SUMO's insertion rule
at the entries."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.backends import make_kernel
from svmix.scenarios import MERGE_JUNCTION

from test_merge_flow import _place

QUIET = dict(main_inflow_vph=0.0, ramp_inflow_vph=0.0, speed_dev=0.0, initial_humans=0)


def test_the_road_has_flows_junction_lanes():
    sc = svmix.get_scenario("merge1")
    k = make_kernel(sc, 1, seed=0)
    assert k.road.merge_x == pytest.approx(sc.merge_x_m + MERGE_JUNCTION["main_m"])
    assert k.road.ramp_length == pytest.approx(sc.ramp_length_m + MERGE_JUNCTION["ramp_m"])
    assert k.road.length - k.road.merge_x == pytest.approx(sc.post_merge_m)


def _lone_ramp_driver() -> tuple[list[float], list[float], float]:
    """A lone ramp driver 150 m before the merge point at 22 m/s: its (distance to the merge
    point, speed) every step until it joins, and the merge point."""
    sc = svmix.get_scenario("merge1", **QUIET)
    k = make_kernel(sc, 1, seed=0)
    mx = k.road.merge_x
    _place(k, 0, [(mx - 150.0, 22.0, True)])
    d, v = [], []
    while k.alive[0, 0] and k.on_ramp[0, 0]:
        d.append(mx - float(k.x[0, 0]))
        v.append(float(k.v[0, 0]))
        k.step(None)
    return d, v, mx


def test_ramp_drivers_slow_down_for_the_junction_curve():
    """SUMO's ramp cars reach the curve at its limit and keep to it (15.67 m/s times the
    speed factor; seed 0 of the SUMO replica: 21.3 -> 14.0 m/s over 3 s, 14.0 on the curve),
    braking gently before it, never at more than IDM's comfortable 4.5 m/s^2."""
    d, v, _ = _lone_ramp_driver()
    lim = MERGE_JUNCTION["ramp_speed_mps"]
    on_curve = [s for dist, s in zip(d, v) if dist <= MERGE_JUNCTION["ramp_m"]]
    assert on_curve and max(on_curve) <= lim + 1e-9
    assert min(v) > lim - 1.0  # it slows for the curve, it does not stop
    assert max(a - b for a, b in zip(v, v[1:])) <= 4.5 * 1.0 + 1e-9  # per 1 s step


def test_main_road_drivers_yield_at_the_junctions_start():
    """A main-road car that yields to a ramp vehicle waits with its front behind the
    pre-merge edge's end, 24.53 m before the merge point (on SUMO: the stop line of the
    minor link), not a vehicle length before it."""
    back = MERGE_JUNCTION["main_m"]
    sc = svmix.get_scenario("merge1", **QUIET)
    k = make_kernel(sc, 1, seed=0)
    mx = k.road.merge_x
    _place(k, 0, [(mx - 100.0, 8.0, True), (mx - 45.0, 8.0, False)])
    xs, vs = [], []
    for _ in range(30):
        ev = k.step(None)
        assert not ev.collided[0]
        if k.alive[0, 1] and k.x[0, 1] < mx:  # before the merge point
            xs.append(float(k.x[0, 1]))
            vs.append(float(k.v[0, 1]))
    slowest = int(np.argmin(vs))
    assert vs[slowest] < 1.0  # it waited
    assert xs[slowest] <= mx - back + 1e-6
    assert xs[slowest] > mx - back - 8.0  # at its line, not far behind it


def _insertion_gaps() -> list[tuple[float, float]]:
    """(bumper gap less the jam gap, IDM's desired gap s* from the depart speed) of every
    main-road vehicle found where it was inserted (front at the vehicle length) at the end of
    a step of a human-only merge1 episode: the state the entry was judged on."""
    sc = svmix.get_scenario("merge1")
    p = sc.human
    k = make_kernel(sc, 1, seed=3)
    L, v_dep = sc.vehicle_length_m, sc.main_depart_speed_mps
    out = []
    for _ in range(300):
        k.step(None)
        for m in np.flatnonzero(k.alive[0] & ~k.on_ramp[0] & (k.x[0] == L)):
            lead = k.leader[0, m]
            if lead < 0:
                continue
            s_star = max(0.0, v_dep * p.time_headway_s + v_dep * (v_dep - k.v[0, lead])
                         / (2 * np.sqrt(p.accel_mps2 * p.decel_mps2)))
            out.append((float(k.gap[0, m]) - p.min_gap_m, s_star))
    return out


def test_a_vehicle_is_inserted_only_where_idm_would_not_brake_from_its_depart_speed():
    """SUMO's insertionFollowSpeed: every newcomer has at least IDM's desired gap behind
    the entry's last vehicle (and the entry is used: some newcomers are near that bound)."""
    gaps = _insertion_gaps()
    assert len(gaps) > 20 and all(g >= s - 1e-9 for g, s in gaps)
    assert min(g - s for g, s in gaps) < 1.0
