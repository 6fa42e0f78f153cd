"""The merge as Flow's network makes it: the ramp has the right of way, main-road drivers
yield at the merge, every vehicle its own desired speed, the blocked entry counted, RL
commands capped at the IDM speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

import svmix
from svmix.scenarios import Merge
from svmix.backends import make_kernel

#: the Flow-faithful SUMO 1.28 replica's point speed std 100 m before the merge (human-only
#: merge1, seeds 0-9) is 3.3 m/s. Waves are there when it exceeds 60 % of the replica's.
WAVE_STD_MPS = 0.6 * 3.3


def _place(k, b, cars):
    """Env b holds exactly `cars` [(x, v, on_ramp)] in slots 0.. (humans), views rebuilt."""
    k.alive[b] = False
    k.x[b] = 1e6
    k.v[b] = 0.0
    for arr in (k.on_ramp, k.committed, k.is_rl):
        arr[b] = False
    k.wait_s[b] = 0.0
    k.agent_of[b] = -1
    k.agent_vehicle[b] = -1
    for m, (x, v, ramp) in enumerate(cars):
        k.alive[b, m] = True
        k.x[b, m], k.v[b, m], k.on_ramp[b, m], k.entry[b, m] = x, v, ramp, m
    k.entered[b] = len(cars)
    k._refresh()


def test_a_ramp_vehicle_makes_the_main_road_car_at_the_merge_yield():
    """A ramp vehicle 60 m before the merge point at 15 m/s and a main-road car 60 m before
    it at 15 m/s, nothing else (no inflows): the ramp has the right of way, so the main-road
    car brakes hard before the merge and the ramp vehicle goes through first, without
    slowing down."""
    sc = svmix.get_scenario("merge1", main_inflow_vph=0.0, ramp_inflow_vph=0.0,
                            speed_dev=0.0)
    k = make_kernel(sc, 1, seed=0)
    mx = k.road.merge_x  # past Flow's junction lane
    _place(k, 0, [(mx - 60.0, 15.0, True), (mx - 60.0, 15.0, False)])
    v_ramp, v_main, order = [], [], []
    for _ in range(30):
        ev = k.step(None)
        assert not ev.collided[0]
        if k.alive[0, 0]:
            v_ramp.append(k.v[0, 0])
        if k.alive[0, 1]:
            v_main.append(k.v[0, 1])
        for m in (0, 1):
            if k.x[0, m] >= mx and m not in order:
                order.append(m)
    assert order == [0, 1]  # the ramp vehicle first
    assert min(v_main) < 10.0  # the main-road car braked hard for it
    assert min(v_ramp) >= 15.0 - 1e-9  # the ramp vehicle never braked


def test_speed_factors_differ_by_vehicle_and_seed():
    sc = svmix.get_scenario("merge1")
    k0 = make_kernel(sc, 2, seed=0)
    k1 = make_kernel(sc, 1, seed=1)
    for _ in range(60):
        k0.step(None)
        k1.step(None)
    d0 = k0.desired_speed[0][k0.alive[0]]
    assert len(np.unique(np.round(d0, 9))) > 5 and np.all(d0 <= sc.speed_limit_mps)
    assert np.all(d0 >= 0.2 * sc.speed_limit_mps)
    assert not np.allclose(k0.x[0], k1.x[0])  # the seed matters ...
    assert not np.allclose(k0.x[0], k0.x[1])  # ... and so does the env's own stream
    same = make_kernel(svmix.get_scenario("merge1", speed_dev=0.0), 1, seed=0)
    same.step(None)
    assert np.all(same.desired_speed[0][same.alive[0]] == sc.speed_limit_mps)


def test_human_only_merge_makes_waves_and_a_queue():
    """Human-only merge1: each ramp vehicle stops the main road and sends a stop-and-go
    band upstream; the queue reaches the entry, which then blocks insertions (counted as
    waiting)."""
    from svmix.commands.parity import episode

    new = episode(svmix.get_scenario("merge1"), 0, "idm", "native")
    assert new["point_speed_std_100m"] > WAVE_STD_MPS
    assert new["pre_merge_speed"] < 12.0  # a 5-8 m/s queue from ~200 s
    assert new["waiting"] > 20 and new["inserted_main"] < 400
    assert not new["collided"]


def test_bad_merge_options_are_clear_errors():
    with pytest.raises(ValueError, match="speed_dev"):
        Merge(speed_dev=-0.1)
    with pytest.raises(ValueError, match="main_yield_gap_s"):
        Merge(main_yield_gap_s=-1.0)
    assert math.isfinite(Merge().main_yield_gap_s)


def _yielding_speeds(sc, commanded: bool) -> list[float]:
    """Speeds of a main-road car that yields to a ramp vehicle (both 60 m before the merge
    at 15 m/s, nothing else), driven by IDM or commanded to +1.5 m/s^2 throughout."""
    k = make_kernel(sc, 1, seed=0)
    mx = k.road.merge_x
    _place(k, 0, [(mx - 60.0, 15.0, True), (mx - 60.0, 15.0, False)])
    if commanded:
        k.is_rl[0, 1] = True
        k.agent_of[0, 1], k.agent_vehicle[0, 0] = 0, 1
        k._refresh()
    speeds = []
    for _ in range(10):
        k.step(np.full((1, sc.num_agents), sc.rl_accel_max_mps2) if commanded else None)
        speeds.append(float(k.v[0, 1]))
    return speeds


def test_the_rl_cap_holds_a_yielding_car_to_idms_approach():
    """SUMO's safe speed caps a command at the vType's own IDM speed, the stop for a junction
    foe included (its vSafe): a commanded car that yields to a ramp vehicle is never faster
    than an IDM driver in its place."""
    base = dict(main_inflow_vph=0.0, ramp_inflow_vph=0.0)
    idm = _yielding_speeds(svmix.get_scenario("merge1", **base), commanded=False)
    capped = _yielding_speeds(svmix.get_scenario("merge1", **base), commanded=True)
    assert min(idm[:4]) < 10.0  # it did yield (the test of the ramp's right of way above)
    assert all(c <= h + 1e-9 for c, h in zip(capped, idm))


def test_constant_commands_congest_the_merge_as_on_sumo():
    """merge1 under constant +1 m/s^2 commands: the Flow-faithful SUMO 1.28 replica gives
    U = -0.013 +- 0.037 (docs/parity/merge1.json, seeds 0-9): the commanded cars queue at the
    merge like the humans (seed 0: U -0.06)."""
    from svmix.commands.parity import episode

    u = episode(svmix.get_scenario("merge1-v1"), 0, "const", "native")["utility"]
    assert u < 0.05


def _agent_gaps(sc, steps: int = 300, seed: int = 0) -> np.ndarray:
    """Gaps (m) of the commanded RL cars to their leaders, every step of a merge1 episode in
    which every agent commands the largest acceleration."""
    env = svmix.make_vec_env(sc, seed=seed, auto_reset=False)
    env.reset(seed)
    k, gaps = env.kernel, []
    try:
        for _ in range(steps):
            env.step(np.full((1, env.num_agents), sc.rl_accel_max_mps2))
            for m in k.agent_vehicle[0]:
                if m >= 0 and k.leader[0, m] >= 0:
                    gaps.append(float(k.gap[0, m]))
    finally:
        env.close()
    return np.array(gaps)


def test_merge_caps_rl_commands_at_sumos_idm_speed():
    """RL cars run speed mode 9, so SUMO's safe speed, the IDM speed behind the leader (and
    towards a yield stop), caps every command. Commanded to accelerate all the time, they
    keep IDM's gaps: on SUMO 1.28 (seeds 0-4, +1 m/s^2) 0.2 % of the agents' gaps are under
    3 m, natively 0.7 %."""
    capped = _agent_gaps(svmix.get_scenario("merge1"))
    assert len(capped) > 1000
    assert (capped < 3.0).mean() < 0.02
