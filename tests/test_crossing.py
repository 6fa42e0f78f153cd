"""The figure-eight crossing as Flow ran it on SUMO (speed mode 1): SUMO's junction model,
humans and RL alike."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.scenarios import FigureEight
from svmix.backends import make_kernel

def _duel(sc, lead_s: float, v0: float = 5.0, steps: int = 200, rl_accel=None):
    """Two vehicles (slot 0 heading for the major conflict zone, slot 1 for the minor one),
    both at v0; slot 1 arrives `lead_s` seconds after slot 0 at constant speed. Returns
    (kernel, per-step events, per-step speeds (steps, 2), per-step positions)."""
    k = make_kernel(sc, 1, seed=0)
    hw = 0.5 * sc.lane_width_m
    d0 = 9.4 - hw + 2.0  # the front 11.4 m before the conflict point
    k.x[0, 0] = k.road.major_conflict - hw - d0
    k.x[0, 1] = k.road.minor_conflict - hw - d0 - v0 * lead_s
    k.v[0] = v0
    k._refresh()
    evs, vs, xs = [], [], []
    for _ in range(steps):
        evs.append(k.step(rl_accel))
        vs.append(k.v[0].copy())
        xs.append(k.x[0].copy())
    return k, evs, np.array(vs), np.array(xs)


def _passed(k, xs, slot, conflict):
    """The slot's front went past the conflict point during the run."""
    d = np.mod(conflict - xs[:, slot], k.road.length)
    return bool(np.any(np.diff(d) > 1.0))  # the distance wrapped: it passed


def test_defaults_are_flows_crossing_and_loop():
    sc = svmix.get_scenario("figureeight1")
    assert sc.rl_protected is True
    assert sc.loop_length_m == pytest.approx(421.9, abs=0.05)  # Flow's SUMO network
    assert "rl_protected" in sc.to_dict()  # in run configs


@pytest.mark.parametrize("field,value", [("crossing", "fcfs"), ("tie_break", "sumo"),
                                         ("occupied_zone_blocks", False),
                                         ("junction_speeds", "failsafe"),
                                         ("junction_entry_m", 9.4)])
def test_the_crossing_has_one_model(field, value):
    """SUMO's junction model is the only one: the options of other models are not fields."""
    with pytest.raises(ValueError, match=f"unknown FigureEight field.*{field}"):
        svmix.get_scenario("figureeight1", **{field: value})


def test_first_come_first_served_second_car_waits_without_collision():
    """Two human cars arriving a second apart at 5 m/s (without braking the second would
    enter the conflict zone 0.6 s before the first has left it): the second brakes and waits
    until the first has left, and neither collides."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0)
    k, evs, vs, xs = _duel(sc, lead_s=1.0)
    assert not any(e.collided[0] for e in evs)
    assert vs[:, 1].min() < 4.0  # the second one braked
    assert np.all(np.diff(vs[:40, 0]) > 0)  # the first one never did
    assert _passed(k, xs, 0, k.road.major_conflict)
    assert _passed(k, xs, 1, k.road.minor_conflict)  # and the second went through later
    # the order of the crossings is the order of arrival
    t0 = np.argmax(np.diff(np.mod(k.road.major_conflict - xs[:, 0], k.road.length)) > 1)
    t1 = np.argmax(np.diff(np.mod(k.road.minor_conflict - xs[:, 1], k.road.length)) > 1)
    assert t0 < t1


def test_simultaneous_entry_is_a_collision():
    """A same-step pair is ordered, but at 10 m/s the one that must wait cannot stop on its
    internal lane, where it brakes at most at the emergency deceleration, 9 m/s^2 (at 5 m/s
    it can: test_simultaneous_entry_is_resolved_as_sumo_does)."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0)
    k, evs, vs, xs = _duel(sc, lead_s=0.0, v0=10.0, steps=40)
    assert any(e.conflict[0] for e in evs)
    drops = (vs[:-1, 0] - vs[1:, 0]) / sc.sim_dt_s  # slot 0, the lower index, yields
    rel = np.mod(xs[:-1, 0] - (k.road.major_conflict - 0.5 * sc.junction_length_m),
                 k.road.length)
    on_lane = rel < sc.junction_length_m  # the step starts on the internal lane
    assert on_lane.any() and 5.0 < drops[on_lane].max() <= sc.emergency_decel_mps2 + 1e-6
    assert all(bool(e.collided[0]) == bool(e.conflict[0] or e.rear_end[0]) for e in evs)


@pytest.mark.parametrize("protected", [True, False])
def test_rl_full_throttle_into_an_occupied_junction(protected):
    """An RL car commanding +3 m/s^2 towards a junction a human is crossing: with
    rl_protected (the default, Flow's speed mode 1) the command is capped by the junction's
    safe speed and nothing collides; without it (the harder task) the RL car drives in."""
    sc = FigureEight(num_vehicles=2, num_rl=1, human_noise_std=0.0, rl_protected=protected)
    assert sc.rl_indices() == [1]
    k, evs, vs, _ = _duel(sc, lead_s=1.0, rl_accel=np.full((1, 1), 3.0), steps=60)
    crashed = any(e.conflict[0] for e in evs)
    if protected:
        assert not crashed
        assert vs[:, 1].min() < 1.0  # it was held back ...
        assert vs[-1, 1] > vs[:, 1].min() + 2.0  # ... and went on accelerating afterwards
    else:
        assert crashed


def test_human_only_alternates_at_flows_crossing_speed():
    """figureeight1 human-only: both approaches queue and cross one car at a time in strict
    alternation, at about 5 m/s, as on Flow's SUMO network."""
    from svmix.commands.parity import episode

    new = episode(svmix.get_scenario("figureeight1"), 0, "idm", "native")
    assert new["collided"] is False
    assert new["alternation"] > 0.95
    assert 3.5 < new["crossing_speed_major"] < 7.0 and 3.5 < new["crossing_speed_minor"] < 7.0


def _stop_and_go_before_an_occupied_junction() -> float:
    """An RL car 1 m before its stop line, commanded +3 and -3 m/s^2 in turn (so that it
    starts from rest every other step), while an RL foe stands 1 m into the other approach's
    internal lane, in the way. Returns the car's distance to its stop line after 200 steps."""
    sc = FigureEight(num_vehicles=2, num_rl=2, human_noise_std=0.0)
    k = make_kernel(sc, 1, seed=0)
    half = 0.5 * sc.junction_length_m
    k.x[0, 0] = k.road.major_conflict - half - 1.0
    k.x[0, 1] = k.road.minor_conflict - half + 1.0
    k.v[0] = 0.0
    k._refresh()
    for t in range(200):
        ev = k.step(np.array([[3.0 if t % 2 == 0 else -3.0, -3.0]]))
        assert not ev.collided[0]
    assert k.x[0, 1] == pytest.approx(k.road.minor_conflict - half + 1.0)  # the foe stood
    return float(k.road.major_conflict - half - k.x[0, 0])


def test_a_car_held_by_a_junction_foe_stops_just_before_its_stop_line():
    """SUMO's stop for a foe in the way: the IDM stop speed to POSITION_EPS = 0.1 m before
    the stop line, so a car that keeps starting from rest stays off its internal lane."""
    assert _stop_and_go_before_an_occupied_junction() == pytest.approx(0.1, abs=1e-3)


def test_a_car_that_starts_on_the_junction_holds_the_foe_approach():
    """Flow's start (start="flow") puts an RL car at the end of the major internal lane, its
    rear still over the crossing point, and a human at the minor approach's door. The RL car
    counts as having entered its internal lane, so with the RL cars standing still the human
    waits before the conflict zone instead of driving into the RL car's rear."""
    sc = svmix.get_scenario("figureeight1", start="flow")
    k = make_kernel(sc, 1, seed=0)
    inside = np.flatnonzero(k.in_junction()[0])
    assert len(inside) == 1 and k.is_rl[0, inside].all()
    assert k.time_in_junction[0, inside[0]] > 0
    human = int(np.argmin(np.mod(k.road.minor_conflict - k.x[0], k.road.length)))
    assert not k.is_rl[0, human]
    stand = np.zeros((1, sc.num_agents))
    for _ in range(300):
        ev = k.step(stand)
        assert not ev.collided.any()
    _, _, minor_start = k.road.crossing_zone(sc)
    wait = np.mod(minor_start - k.x[0, human], k.road.length)  # front to the conflict zone
    assert 0.0 < wait < 4.0 and k.v[0, human] < 0.1  # stopped at the zone, not in it


def test_rl_commands_are_capped_at_the_vtypes_idm():
    """SUMO's safe speed under speed mode 1: an RL car commanded +3 m/s^2 from rest on an
    open road gains only the IDM's 2.6 m/s^2; 6 m behind a standing car at 5 m/s it is held
    back although the failsafe would allow +3 m/s^2 (a stop within 5 m at 9 m/s^2)."""
    def one_step(gap_m):
        sc = FigureEight(num_vehicles=2, num_rl=1, human_noise_std=0.0)
        k = make_kernel(sc, 1, seed=0)
        rl = int(sc.rl_indices()[0])
        other = 1 - rl
        k.x[0, rl] = 20.0  # on the straight, far from the crossing
        k.x[0, other] = 20.0 + sc.vehicle_length_m + gap_m
        k.v[0] = 0.0  # the other car stands
        k.v[0, rl] = 0.0 if gap_m > 50 else 5.0
        k._refresh()
        k.step(np.full((1, sc.num_agents), 3.0))
        return float(k.v[0, rl])
    dt = FigureEight().sim_dt_s
    q = FigureEight().junction_human
    assert one_step(100.0) == pytest.approx(q.accel_mps2 * dt, rel=1e-3)
    assert one_step(6.0) < 5.0


def test_simultaneous_entry_is_resolved_as_sumo_does():
    """Two cars entering their internal lanes in the same step at equal speeds are ordered as
    SUMO orders them (the lower index waits), without a collision; the other never brakes
    for it."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0)
    k, evs, vs, xs = _duel(sc, lead_s=0.0)
    assert not any(e.collided[0] for e in evs)
    assert vs[:, 0].min() < 1.0 and vs[:, 1].min() > 4.0, vs.min(0)
    assert _passed(k, xs, 0, k.road.major_conflict)
    assert _passed(k, xs, 1, k.road.minor_conflict)


def test_the_junction_needs_its_internal_lanes():
    with pytest.raises(ValueError, match="junction_length_m"):
        FigureEight(junction_length_m=0.0, joint_length_m=0.0)
