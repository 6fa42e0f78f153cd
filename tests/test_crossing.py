"""The figure-eight crossing as Flow ran it on SUMO (speed mode 1): first come, first served,
humans and RL alike; and the earlier models kept as named scenario options (issue 10)."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.scenarios import FigureEight
from svmix.backends import make_kernel

#: the project's model before issue 10, in full
OLD = dict(crossing="priority", rl_protected=False, junction_length_m=0.0, joint_length_m=0.0)


def _duel(sc, lead_s: float, v0: float = 5.0, steps: int = 200, rl_accel=None):
    """Two vehicles (slot 0 heading for the major conflict zone, slot 1 for the minor one),
    both at v0; slot 1 arrives `lead_s` seconds after slot 0 at constant speed. Returns
    (kernel, per-step events, per-step speeds (steps, 2), per-step positions)."""
    k = make_kernel(sc, 1, seed=0)
    hw = 0.5 * sc.lane_width_m
    d0 = sc.junction_entry_m - hw + 2.0  # 2 m before the junction entry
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
    assert sc.crossing == "link_leader" and sc.rl_protected is True
    assert sc.loop_length_m == pytest.approx(421.9, abs=0.05)  # SPEC 1.1, Flow's SUMO net
    old = svmix.get_scenario("figureeight1", **OLD)
    assert old.loop_length_m == pytest.approx(402.74, abs=0.01)
    assert "crossing" in sc.to_dict() and "rl_protected" in sc.to_dict()  # in run configs


def test_bad_crossing_option_is_a_clear_error():
    with pytest.raises(ValueError, match="crossing='yield' is invalid"):
        FigureEight(crossing="yield")
    with pytest.raises(ValueError, match="junction_entry_m"):
        FigureEight(junction_entry_m=0.5)


@pytest.mark.parametrize("crossing", ["fcfs", "link_leader"])
def test_first_come_first_served_second_car_waits_without_collision(crossing):
    """Two human cars arriving a second apart at 5 m/s (without braking the second would
    enter the conflict zone 0.6 s before the first has left it): the second brakes and waits
    until the first has left, and neither collides."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, crossing=crossing)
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


@pytest.mark.parametrize("crossing,v0", [("fcfs", 5.0), ("link_leader", 10.0)])
def test_simultaneous_entry_is_a_collision(crossing, v0):
    """fcfs: a same-step pair collides. link_leader (SUMO's model): the pair is ordered, but
    at 10 m/s the one that must wait cannot stop on its internal lane at 9 m/s^2 (at 5 m/s
    it can: test_link_leader_resolves_a_simultaneous_entry_as_sumo_does)."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, crossing=crossing)
    _, evs, _, _ = _duel(sc, lead_s=0.0, v0=v0)
    assert any(e.conflict[0] for e in evs)
    assert all(bool(e.collided[0]) == bool(e.conflict[0] or e.rear_end[0]) for e in evs)


@pytest.mark.parametrize("crossing", ["fcfs", "link_leader"])
@pytest.mark.parametrize("protected", [True, False])
def test_rl_full_throttle_into_an_occupied_junction(protected, crossing):
    """An RL car commanding +3 m/s^2 towards a junction a human is crossing: with
    rl_protected (the default, Flow's speed mode 1) the command is capped by the junction's
    safe speed and nothing collides; without it (the harder task) the RL car drives in."""
    sc = FigureEight(num_vehicles=2, num_rl=1, human_noise_std=0.0, rl_protected=protected,
                     crossing=crossing)
    assert sc.rl_indices() == [1]
    k, evs, vs, _ = _duel(sc, lead_s=1.0, rl_accel=np.full((1, 1), 3.0), steps=60)
    crashed = any(e.conflict[0] for e in evs)
    if protected:
        assert not crashed
        assert vs[:, 1].min() < 1.0  # it was held back ...
        assert vs[-1, 1] > vs[:, 1].min() + 2.0  # ... and went on accelerating afterwards
    else:
        assert crashed


@pytest.mark.parametrize("crossing", ["fcfs", "link_leader"])
def test_human_only_alternates_at_flows_crossing_speed(crossing):
    """figureeight1 human-only: both approaches queue and cross one car at a time in strict
    alternation, at about 5 m/s (SPEC 1.1); the priority option gives the earlier model (the
    major road crosses at ~16 m/s, alternation ~0.15)."""
    from svmix.commands.parity import figure_eight_episode

    new = figure_eight_episode(svmix.get_scenario("figureeight1", crossing=crossing), seed=0,
                               policy="idm")
    assert new["collided"] is False
    assert new["alternation"] > 0.95
    assert 3.5 < new["crossing_speed_major"] < 7.0 and 3.5 < new["crossing_speed_minor"] < 7.0
    old = figure_eight_episode(svmix.get_scenario("figureeight1", **OLD), seed=0, policy="idm")
    assert old["alternation"] < 0.3
    assert old["crossing_speed_major"] > 12.0 > old["crossing_speed_minor"]


def test_old_options_reproduce_the_earlier_kernel_exactly():
    """With crossing="priority", rl_protected=False and no internal lanes the kernel gives
    the trajectories of the kernel before issue 10 (sums computed with main at 6502e58 by the
    same script: 400 steps, seed 7, random commands, every 4th step human-driven)."""
    golden = {"figureeight1": (4462.776928015863, 62.22011859365581),
              "figureeight2": (4476.829971979148, 59.26924543694968)}
    for name, (xs, vs) in golden.items():
        assert _scripted_sums(svmix.get_scenario(name, **OLD)) == pytest.approx((xs, vs),
                                                                                rel=1e-12)


def _scripted_sums(sc) -> tuple[float, float]:
    """Position and speed sums after 400 steps (2 envs, seed 7, random commands, every 4th
    step human-driven): they pin a kernel's trajectories."""
    k = make_kernel(sc, 2, seed=7)
    rng = np.random.default_rng(1)
    for t in range(400):
        a = rng.uniform(-3, 3.5, (2, sc.num_agents))
        k.step(None if t % 4 == 0 else a)
    return float(k.x.sum()), float(k.v.sum())


def test_junction_speeds_failsafe_reproduces_the_kernel_before_it_exactly():
    """junction_speeds="failsafe" gives the trajectories of the default kernel before SUMO's
    junction speeds (sums computed with main at 316a834 by _scripted_sums), and the default
    ("idm") differs from it."""
    golden = {"figureeight1": (4980.1537684816685, 138.32886627524786),
              "figureeight2": (5278.69279732137, 104.86978579550603)}
    for name, (xs, vs) in golden.items():
        old = _scripted_sums(svmix.get_scenario(name, junction_speeds="failsafe"))
        assert old == pytest.approx((xs, vs), rel=1e-12)
        assert _scripted_sums(svmix.get_scenario(name)) != pytest.approx((xs, vs), rel=1e-6)


def _stop_and_go_before_an_occupied_junction(junction_speeds: str) -> float:
    """An RL car 1 m before its stop line, commanded +3 and -3 m/s^2 in turn (so that it
    starts from rest every other step), while an RL foe stands 1 m into the other approach's
    internal lane, in the way. Returns the car's distance to its stop line after 200 steps."""
    sc = FigureEight(num_vehicles=2, num_rl=2, human_noise_std=0.0,
                     junction_speeds=junction_speeds)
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
    """SUMO's stop for a foe in the way (junction_speeds="idm"): the IDM stop speed to
    POSITION_EPS = 0.1 m before the stop line, so a car that keeps starting from rest stays
    off its internal lane; "failsafe" (before) let it reach the line itself."""
    assert _stop_and_go_before_an_occupied_junction("idm") == pytest.approx(0.1, abs=1e-3)
    assert _stop_and_go_before_an_occupied_junction("failsafe") == pytest.approx(0.0, abs=1e-3)


def test_junction_speeds_is_checked():
    with pytest.raises(ValueError, match="junction_speeds='krauss' is invalid"):
        svmix.get_scenario("figureeight1", junction_speeds="krauss")


def test_vehicles_that_start_inside_the_junction_are_first_come_first_served():
    """Flow's start (start="flow") puts an RL car just past the major conflict point, its rear
    still in the conflict zone, and a human at the minor approach's door: both start inside a
    junction region. The one further in counts as having entered first, so with the RL cars
    standing still the human waits at the door instead of driving into the RL car's rear."""
    sc = svmix.get_scenario("figureeight1", start="flow", crossing="fcfs")
    k = make_kernel(sc, 1, seed=0)
    inside = np.flatnonzero(k.in_junction()[0])
    assert len(inside) == 2 and k.is_rl[0, inside].tolist() == [True, False]
    rl_car, human = inside
    assert k.time_in_junction[0, rl_car] > k.time_in_junction[0, human] > 0
    stand = np.zeros((1, sc.num_agents))
    for _ in range(300):
        ev = k.step(stand)
        assert not ev.collided.any()
    _, _, minor_start = k.road.crossing_zone(sc)
    wait = np.mod(minor_start - k.x[0, human], k.road.length)  # front to the conflict zone
    assert 0.0 < wait < 4.0 and k.v[0, human] < 0.1  # stopped at the zone, not in it


def _tie_through_a_waiting_car(blocks: bool, steps: int = 300):
    """Three humans: C crawls (1 m/s) through the major zone; A (4 m/s) follows it into the
    major region in the same step as B (4 m/s) enters the minor one, so A and B tie. B waits
    for C; A follows C into the zone. Returns (kernel, tin after one step, collision step or
    None, per-step positions)."""
    sc = svmix.get_scenario("figureeight1", human_noise_std=0.0, num_vehicles=3, num_rl=0,
                            occupied_zone_blocks=blocks, crossing="fcfs")
    k = make_kernel(sc, 1, seed=0)
    hw = 0.5 * sc.lane_width_m
    pre = sc.junction_entry_m - hw
    step_m = 4.0 * sc.sim_dt_s  # both cross their region's start during the first step
    k.x[0, 0] = k.road.major_conflict - hw - pre - 0.5 * step_m      # A
    k.x[0, 1] = k.x[0, 0] + 8.0                                      # C
    k.x[0, 2] = k.road.minor_conflict - hw - pre - 0.5 * step_m      # B
    k.v[0] = [4.0, 1.0, 4.0]
    k._refresh()
    k.step(None)
    tin = k.time_in_junction[0].copy()
    xs, hit = [], None
    for t in range(steps):
        ev = k.step(None)
        xs.append(k.x[0].copy())
        if ev.collided[0]:
            hit = (t, bool(ev.conflict[0]))
            break
    return k, tin, hit, np.array(xs)


def test_a_same_step_tie_ends_when_one_of_the_pair_is_on_the_crossing():
    """occupied_zone_blocks=True: the waiting car of a tie does not drive into its partner,
    which has reached the conflict zone meanwhile; False (every committed result) keeps the
    tie until both have left, and the two collide on the crossing."""
    k, tin, hit, _ = _tie_through_a_waiting_car(False)
    assert tin[0] == tin[2] > 0 and tin[1] > tin[0]  # A and B tie; C came first
    assert hit is not None and hit[1], hit  # a crossing collision
    k, tin, hit, xs = _tie_through_a_waiting_car(True)
    assert tin[0] == tin[2] > 0 and tin[1] > tin[0]
    assert hit is None
    assert _passed(k, xs, 0, k.road.major_conflict) and _passed(k, xs, 2, k.road.minor_conflict)


def test_occupied_zone_blocks_is_validated_and_in_the_run_config():
    assert svmix.get_scenario("figureeight1").to_dict()["occupied_zone_blocks"] is True
    with pytest.raises(ValueError, match="occupied_zone_blocks"):
        FigureEight(occupied_zone_blocks="yes")


def test_nearer_first_resolves_a_same_step_pair_without_a_collision():
    """tie_break="nearer_first": of two cars entering in the same step, the one farther from
    its zone (on equal distances the minor approach) waits and the other crosses; with the
    default "none" both go and collide."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, crossing="fcfs")
    _, evs, _, _ = _duel(sc, lead_s=0.0)
    assert any(e.conflict[0] for e in evs)
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, tie_break="nearer_first",
                     crossing="fcfs")
    k, evs, vs, xs = _duel(sc, lead_s=0.0)
    assert not any(e.collided[0] for e in evs)
    assert _passed(k, xs, 0, k.road.major_conflict) and _passed(k, xs, 1, k.road.minor_conflict)
    assert vs[:, 1].min() < 0.5 and vs[:, 0].min() > 1.0  # slot 1 (minor, farther) waited


def test_tie_break_is_validated():
    with pytest.raises(ValueError, match="tie_break='first'"):
        FigureEight(tie_break="first")


def _same_step_pair(sc, v_major: float, v_minor: float, steps: int = 200):
    """Slot 0 (major approach, v_major) and slot 1 (minor, v_minor) both cross their region's
    start during the first step, slot 1 the farther from its zone afterwards. Returns (kernel,
    time in junction after one step, per-step events, speeds, positions)."""
    k = make_kernel(sc, 1, seed=0)
    hw = 0.5 * sc.lane_width_m
    pre = sc.junction_entry_m - hw
    dt = sc.sim_dt_s
    k.x[0, 0] = k.road.major_conflict - hw - pre - 0.5 * v_major * dt
    k.x[0, 1] = k.road.minor_conflict - hw - pre - 0.9 * v_minor * dt
    k.v[0] = [v_major, v_minor]
    k._refresh()
    evs, vs, xs = [k.step(None)], [], []
    tin = k.time_in_junction[0].copy()
    for _ in range(steps):
        evs.append(k.step(None))
        vs.append(k.v[0].copy())
        xs.append(k.x[0].copy())
    return k, tin, evs, np.array(vs), np.array(xs)


def test_sumo_tie_break_makes_the_slower_of_a_same_step_pair_wait():
    """tie_break="sumo" orders a same-step pair as SUMO's MSVehicle::isLeader does: the slower
    waits, here the nearer one, and the pair crosses without a collision."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, tie_break="sumo",
                     crossing="fcfs")
    k, tin, evs, vs, xs = _same_step_pair(sc, 4.0, 6.0)
    assert tin[0] == tin[1] > 0, tin  # a tie
    assert not any(e.collided[0] for e in evs)
    assert vs[:, 0].min() < 1.0 and vs[:, 1].min() > 5.0, vs.min(0)
    assert _passed(k, xs, 0, k.road.major_conflict)
    assert _passed(k, xs, 1, k.road.minor_conflict)


def test_sumo_tie_break_on_equal_speeds_makes_the_lower_index_wait():
    """Equal speeds at equal distances: SUMO's tie goes to the higher vehicle id, so slot 0
    (the major approach) waits; nearer_first makes the minor approach (slot 1) wait."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, tie_break="sumo",
                     crossing="fcfs")
    k, evs, vs, xs = _duel(sc, lead_s=0.0)
    assert not any(e.collided[0] for e in evs)
    assert vs[:, 0].min() < 0.5 and vs[:, 1].min() > 1.0


def test_sumo_tie_break_brakes_at_most_at_the_emergency_deceleration():
    """A fast same-step pair under "sumo": the yielder brakes hard, but from the internal
    lane on at most at the emergency deceleration (SUMO's limit on the junction)."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, tie_break="sumo",
                     crossing="fcfs")
    k, tin, evs, vs, xs = _same_step_pair(sc, 12.0, 12.5, steps=40)
    assert tin[0] == tin[1] > 0
    drops = (vs[:-1, 0] - vs[1:, 0]) / sc.sim_dt_s  # slot 0, the slower, yields
    rel = np.mod(xs[:-1, 0] - (k.road.major_conflict - 0.5 * sc.junction_length_m),
                 k.road.length)
    on_lane = rel < sc.junction_length_m  # the step starts on the internal lane
    assert on_lane.any() and 5.0 < drops[on_lane].max() <= sc.emergency_decel_mps2 + 1e-6
    assert not any(e.collided[0] for e in evs)  # the faster one is out before it comes


def test_rl_speed_cap_idm_caps_a_command_at_the_vtypes_idm():
    """SUMO's safe speed under speed mode 1: an RL car commanded +3 m/s^2 from rest on an
    open road gains only the IDM's 2.6 m/s^2; behind a close standing car it is held back
    although the failsafe would let it go on."""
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
    # 6 m behind a standing car at 5 m/s: the failsafe would allow +3 m/s^2, the IDM brakes
    assert one_step(6.0) < 5.0


def test_link_leader_resolves_a_simultaneous_entry_as_sumo_does():
    """crossing="link_leader": two cars entering their internal lanes in the same step at
    equal speeds are ordered as SUMO orders them (the lower index waits), without a
    collision; the earlier one never brakes for the other."""
    sc = FigureEight(num_vehicles=2, num_rl=0, human_noise_std=0.0, crossing="link_leader")
    k, evs, vs, xs = _duel(sc, lead_s=0.0)
    assert not any(e.collided[0] for e in evs)
    assert vs[:, 0].min() < 1.0 and vs[:, 1].min() > 4.0, vs.min(0)
    assert _passed(k, xs, 0, k.road.major_conflict)
    assert _passed(k, xs, 1, k.road.minor_conflict)


def test_link_leader_is_validated():
    with pytest.raises(ValueError, match="junction_length_m"):
        FigureEight(crossing="link_leader", junction_length_m=0.0, joint_length_m=0.0)
