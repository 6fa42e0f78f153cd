"""Flow's merge junction natively (Merge.junction="flow", the default): the main road runs
24.53 m of junction lane past its yield line before the ramp joins, and the ramp ends in
22.95 m of curve limited to 15.67 m/s, which ramp drivers slow down for as SUMO's IDM does;
junction="none" keeps the merge as it was before."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.backends import make_kernel
from svmix.scenarios import MERGE_JUNCTION

from test_merge_flow import _place, golden_sums

QUIET = dict(main_inflow_vph=0.0, ramp_inflow_vph=0.0, speed_dev=0.0, initial_humans=0)


def test_the_road_has_flows_junction_lanes():
    sc = svmix.get_scenario("merge1")
    k = make_kernel(sc, 1, seed=0)
    assert k.road.merge_x == pytest.approx(sc.merge_x_m + MERGE_JUNCTION["main_m"])
    assert k.road.ramp_length == pytest.approx(sc.ramp_length_m + MERGE_JUNCTION["ramp_m"])
    assert k.road.length - k.road.merge_x == pytest.approx(sc.post_merge_m)
    none = make_kernel(svmix.get_scenario("merge1", junction="none"), 1, seed=0)
    assert none.road.merge_x == sc.merge_x_m and none.road.ramp_length == sc.ramp_length_m
    with pytest.raises(ValueError, match="junction='sumo' is invalid"):
        svmix.get_scenario("merge1", junction="sumo")


def _lone_ramp_driver(junction: str) -> tuple[list[float], list[float], float]:
    """A lone ramp driver 150 m before the merge point at 22 m/s: its (distance to the merge
    point, speed) every step until it joins, and the merge point."""
    sc = svmix.get_scenario("merge1", junction=junction, **QUIET)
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
    d, v, _ = _lone_ramp_driver("flow")
    lim = MERGE_JUNCTION["ramp_speed_mps"]
    on_curve = [s for dist, s in zip(d, v) if dist <= MERGE_JUNCTION["ramp_m"]]
    assert on_curve and max(on_curve) <= lim + 1e-9
    assert min(v) > lim - 1.0  # it slows for the curve, it does not stop
    assert max(a - b for a, b in zip(v, v[1:])) <= 4.5 * 1.0 + 1e-9  # per 1 s step
    d0, v0, _ = _lone_ramp_driver("none")
    assert min(v0) >= 22.0 - 1e-9  # without the junction it never slows


def test_main_road_drivers_yield_at_the_junctions_start():
    """A main-road car that yields to a ramp vehicle waits with its front behind the
    pre-merge edge's end, 24.53 m before the merge point (on SUMO: the stop line of the
    minor link), not a vehicle length before it as without the junction."""
    for junction, back in (("flow", MERGE_JUNCTION["main_m"]), ("none", 5.0)):
        sc = svmix.get_scenario("merge1", junction=junction, **QUIET)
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
        assert vs[slowest] < 1.0, junction  # it waited
        assert xs[slowest] <= mx - back + 1e-6, junction
        assert xs[slowest] > mx - back - 8.0, junction  # at its line, not far behind it


def test_junction_none_reproduces_the_merge_before_it_exactly():
    """junction="none" with the 6 s yield gap it had: the trajectories of the kernel before
    Flow's junction (sums computed at 5794130 by the same loop as
    test_old_options_reproduce_the_earlier_kernel_exactly)."""
    x, v, alive, entered = golden_sums(svmix.get_scenario("merge1", junction="none",
                                                         main_yield_gap_s=6.0,
                                                         insertion="failsafe"))
    assert x == pytest.approx(32443.473238688544, rel=1e-12)
    assert v == pytest.approx(394.617854854818, rel=1e-12)
    assert alive == 101 and entered == [144, 141]


def test_insertion_failsafe_reproduces_the_merge_before_it_exactly():
    """insertion="failsafe": the trajectories of the default merge before SUMO's insertion
    rule (sums computed at 15ad791 by golden_sums), for both presets."""
    golden = {"merge1": (35776.426709011444, 410.7683544242264, 108, [144, 136]),
              "merge2": (38033.774274091054, 362.1814660214918, 117, [136, 137])}
    for name, (xs, vs, n, entered) in golden.items():
        x, v, alive, ent = golden_sums(svmix.get_scenario(name, insertion="failsafe"))
        assert (x, v) == pytest.approx((xs, vs), rel=1e-12) and (alive, ent) == (n, entered)
        assert golden_sums(svmix.get_scenario(name))[:2] != pytest.approx((xs, vs), rel=1e-6)


def _insertion_gaps(insertion: str) -> list[tuple[float, float]]:
    """(bumper gap less the jam gap, IDM's desired gap s* from the depart speed) of every
    main-road vehicle found where it was inserted (front at the vehicle length) at the end of
    a step of a human-only merge1 episode: the state the entry was judged on."""
    sc = svmix.get_scenario("merge1", insertion=insertion)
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
    """insertion="idm" (SUMO's insertionFollowSpeed): every newcomer has at least IDM's
    desired gap behind the entry's last vehicle; "failsafe" (before) inserted closer."""
    idm = _insertion_gaps("idm")
    assert len(idm) > 20 and all(g >= s - 1e-9 for g, s in idm)
    old = _insertion_gaps("failsafe")
    assert any(g < s - 1.0 for g, s in old)


def test_insertion_is_checked():
    with pytest.raises(ValueError, match="insertion='sumo' is invalid"):
        svmix.get_scenario("merge1", insertion="sumo")
