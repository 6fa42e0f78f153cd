"""Scenario presets against the SPEC tables (SPEC 1.1, 1.2) and parameter validation."""

from __future__ import annotations

import dataclasses
import math

import pytest

import svmix
from svmix import FigureEight, IDMParams, Merge, get_scenario


def test_preset_names():
    assert set(svmix.PRESETS) == {"figureeight0", "figureeight1", "figureeight2",
                                  "merge0", "merge1", "merge2",
                                  "merge0-queue", "merge1-queue", "merge2-queue", "ring0"}
    for name, sc in svmix.PRESETS.items():
        assert sc.name == name
        assert get_scenario(name) is sc


# -- figure eight ---------------------------------------------------------------------------
def test_figure_eight_geometry():
    sc = get_scenario("figureeight1")
    assert sc.radius_m == 30.0
    assert sc.ring_length_m == pytest.approx(1.5 * math.pi * 30.0)
    assert round(sc.ring_length_m, 2) == 141.37
    # Flow's SUMO network: two 9.4 m internal lanes at the crossing, four 0.1 m joints
    assert round(sc.loop_length_m, 1) == 421.9
    assert sc.loop_length_m == pytest.approx(2 * (60.0 + 9.4) + 2 * sc.ring_length_m
                                             + 4 * 0.1)
    assert sc.vehicle_length_m == 5.0


@pytest.mark.parametrize("name,num_rl", [("figureeight0", 1), ("figureeight1", 7),
                                          ("figureeight2", 14)])
def test_figure_eight_presets(name, num_rl):
    sc = get_scenario(name)
    assert isinstance(sc, FigureEight)
    assert sc.num_vehicles == 14 and sc.max_vehicles == 14
    assert sc.num_rl == num_rl and sc.num_agents == num_rl
    assert len(sc.rl_indices()) == num_rl
    assert len(set(sc.rl_indices())) == num_rl
    assert all(0 <= i < 14 for i in sc.rl_indices())
    assert sc.dt_s == 0.1 and sc.sim_substeps == 1 and sc.sim_dt_s == pytest.approx(0.1)
    assert sc.horizon_steps == 1500
    assert sc.rl_accel_min_mps2 == -3.0 and sc.rl_accel_max_mps2 == 3.0
    assert sc.speed_limit_mps == 30.0
    assert sc.human_noise_std == 0.2
    assert sc.emergency_decel_mps2 == 9.0
    assert sc.desired_speed_mps == 20.0
    assert sc.penalty_coef == 0.0  # alpha = 0 on the figure eight
    assert sc.rl_protected is True  # Flow's speed mode 1 holds RL commands at the junction
    h = sc.human  # Flow's IDMController
    assert (h.v0_mps, h.time_headway_s, h.accel_mps2, h.decel_mps2, h.delta, h.min_gap_m) == \
        (30.0, 1.0, 1.0, 1.5, 4.0, 2.0)


def test_figureeight1_alternates_human_rl():
    sc = get_scenario("figureeight1")
    kinds = [i in set(sc.rl_indices()) for i in range(14)]
    assert kinds == [False, True] * 7  # human, RL, human, RL, ...


def test_figureeight2_all_rl():
    assert sorted(get_scenario("figureeight2").rl_indices()) == list(range(14))


# -- merge ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name,frac,n", [("merge0", 0.1, 5), ("merge1", 0.25, 13),
                                         ("merge2", 1.0 / 3.0, 17)])
def test_merge_presets(name, frac, n):
    sc = get_scenario(name)
    assert isinstance(sc, Merge)
    assert sc.rl_fraction == pytest.approx(frac, abs=1e-3)
    assert sc.agents == n and sc.num_agents == n
    assert sc.main_inflow_vph == 2000.0 and sc.ramp_inflow_vph == 100.0
    assert sc.main_depart_speed_mps == 10.0 and sc.ramp_depart_speed_mps == 7.5
    assert (sc.main_inflow_edge_m, sc.pre_merge_m, sc.post_merge_m) == (100.0, 500.0, 100.0)
    assert (sc.ramp_inflow_edge_m, sc.ramp_m) == (100.0, 100.0)
    assert sc.merge_angle_deg == 45.0
    assert sc.merge_x_m == 600.0 and sc.main_length_m == 700.0 and sc.ramp_length_m == 200.0
    assert sc.dt_s == 1.0 and sc.sim_substeps == 2 and sc.sim_dt_s == pytest.approx(0.5)
    assert sc.horizon_steps == 750
    assert sc.rl_accel_min_mps2 == -1.5 and sc.rl_accel_max_mps2 == 1.5
    assert sc.human_noise_std == 0.0
    assert sc.penalty_coef == pytest.approx(0.1)
    assert sc.desired_gap_m == 10.0
    assert sc.vehicle_length_m == 5.0
    h = sc.human  # SUMO's IDM defaults
    assert (h.accel_mps2, h.decel_mps2, h.time_headway_s, h.min_gap_m, h.delta, h.v0_mps) == \
        (2.6, 4.5, 1.0, 2.5, 4.0, 30.0)


def test_merge1_inflow_streams():
    streams = get_scenario("merge1").inflow_streams()
    by = {(road, rl): (vph, speed) for road, vph, rl, speed in streams}
    assert by[("main", False)] == (pytest.approx(1500.0), 10.0)
    assert by[("main", True)] == (pytest.approx(500.0), 10.0)
    assert by[("ramp", False)] == (pytest.approx(100.0), 7.5)
    assert sum(s[1] for s in streams) == pytest.approx(2100.0)
    assert len(streams) == 3


# -- overrides ------------------------------------------------------------------------------
def test_override_replaces_field_and_keeps_preset():
    sc = get_scenario("figureeight1", horizon_steps=10, human={"accel_mps2": 2.0})
    assert sc.horizon_steps == 10 and sc.human.accel_mps2 == 2.0
    assert sc.human.decel_mps2 == 1.5
    assert get_scenario("figureeight1").horizon_steps == 1500
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.horizon_steps = 5  # type: ignore[misc]


def test_scenario_object_accepted():
    sc = FigureEight(num_rl=3)
    assert get_scenario(sc) is sc
    assert get_scenario(sc, radius_m=40.0).radius_m == 40.0


# -- validation -----------------------------------------------------------------------------
def _raises(fn, *words):
    with pytest.raises(ValueError) as err:
        fn()
    msg = str(err.value)
    for w in words:
        assert w in msg, f"{w!r} not in error message {msg!r}"
    return msg


@pytest.mark.parametrize("field", ["vehicle_length_m", "radius_m", "lane_width_m"])
def test_negative_length_fig8(field):
    _raises(lambda: get_scenario("figureeight1", **{field: -1.0}), field, "> 0")


@pytest.mark.parametrize("field", ["pre_merge_m", "post_merge_m", "ramp_m",
                                   "main_inflow_edge_m", "ramp_inflow_edge_m"])
def test_negative_length_merge(field):
    _raises(lambda: get_scenario("merge1", **{field: -5.0}), field, "> 0")


def test_more_rl_than_vehicles():
    msg = _raises(lambda: FigureEight(num_vehicles=14, num_rl=15), "num_rl")
    assert "[0, num_vehicles=14]" in msg
    _raises(lambda: get_scenario("figureeight0", num_rl=-1), "num_rl", "[0, num_vehicles=14]")


@pytest.mark.parametrize("name", ["figureeight1", "merge1"])
@pytest.mark.parametrize("dt", [0.0, -0.1])
def test_dt_not_positive(name, dt):
    _raises(lambda: get_scenario(name, dt_s=dt), "dt_s", "> 0")


def test_inflow_that_cannot_fit():
    # at 10 m/s a 5 m car plus 2.5 m jam gap leaves room for at most 4800 veh/h
    msg = _raises(lambda: get_scenario("merge1", main_inflow_vph=6000.0), "main_inflow_vph",
                  "<= 4800")
    assert "6000" in msg
    _raises(lambda: get_scenario("merge1", ramp_inflow_vph=4000.0), "ramp_inflow_vph", "<= 3600")
    # the boundary itself is allowed
    get_scenario("merge1", main_inflow_vph=4800.0)


def test_too_many_vehicles_for_loop():
    _raises(lambda: get_scenario("figureeight0", num_vehicles=100, num_rl=1), "num_vehicles")


def test_other_ranges():
    _raises(lambda: get_scenario("merge1", rl_fraction=1.5), "rl_fraction", "[0, 1]")
    _raises(lambda: get_scenario("merge1", merge_angle_deg=90.0), "merge_angle_deg", "(0, 90)")
    _raises(lambda: get_scenario("merge1", agents=0), "agents", ">= 1")
    _raises(lambda: get_scenario("figureeight1", horizon_steps=0), "horizon_steps", ">= 1")
    _raises(lambda: get_scenario("figureeight1", sim_substeps=0), "sim_substeps", ">= 1")
    _raises(lambda: get_scenario("figureeight1", obs_mode="bogus"), "obs_mode", "relative")
    _raises(lambda: get_scenario("figureeight1", rl_accel_min_mps2=1.0), "rl_accel_min_mps2")
    _raises(lambda: get_scenario("figureeight1", human_noise_std=-0.1), "human_noise_std", ">= 0")
    _raises(lambda: IDMParams(v0_mps=0.0), "v0_mps", "> 0")
    _raises(lambda: IDMParams(min_gap_m=-1.0), "min_gap_m", ">= 0")


def test_unknown_preset_name():
    msg = _raises(lambda: get_scenario("figureeight9"), "figureeight9")
    for name in svmix.PRESETS:
        assert name in msg


def test_unknown_override_field():
    msg = _raises(lambda: get_scenario("merge1", no_such_field=1), "no_such_field")
    assert "horizon_steps" in msg  # lists the valid fields
    # a figure-eight field is not a merge field
    _raises(lambda: get_scenario("merge1", radius_m=30.0), "radius_m")


def test_bad_scenario_type():
    _raises(lambda: get_scenario(42), "scenario")
