"""The merge as Flow's network makes it (issue 10, SPEC 1.2): the ramp has the right of way,
main-road drivers yield at the merge, every vehicle its own desired speed, the blocked
entry counted; and the earlier model kept as named options."""

from __future__ import annotations

import math

import numpy as np
import pytest

import svmix
from svmix.scenarios import Merge
from svmix.backends import make_kernel

#: the project's merge before issue 10
OLD = dict(right_of_way="main", speed_dev=0.0, initial_humans=0, junction="none",
           insertion="failsafe")
#: SPEC 1.2: the Flow-faithful SUMO 1.28 replica's point speed std 100 m before the merge
#: (human-only merge1, seeds 0-9) is 3.3 m/s; the earlier native model gave 1.1. Waves are
#: there when it exceeds 60 % of the replica's.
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


@pytest.mark.parametrize("right_of_way", ["ramp", "main"])
def test_a_ramp_vehicle_makes_the_main_road_car_at_the_merge_yield(right_of_way):
    """A ramp vehicle 60 m before the merge point at 15 m/s and a main-road car 60 m before
    it at 15 m/s, nothing else (no inflows): with the ramp's right of way (the default) the
    main-road car brakes hard before the merge and the ramp vehicle goes through first,
    without slowing down; with the main road's (the earlier model) it is the other way
    round."""
    sc = svmix.get_scenario("merge1", main_inflow_vph=0.0, ramp_inflow_vph=0.0,
                            right_of_way=right_of_way, speed_dev=0.0)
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
    if right_of_way == "ramp":
        assert order == [0, 1]  # the ramp vehicle first
        assert min(v_main) < 10.0  # the main-road car braked hard for it
        assert min(v_ramp) >= 15.0 - 1e-9  # the ramp vehicle never braked
    else:
        assert order == [1, 0]
        assert min(v_main) >= 15.0 - 1e-9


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
    old = make_kernel(svmix.get_scenario("merge1", **OLD), 1, seed=0)
    old.step(None)
    assert np.all(old.desired_speed[0][old.alive[0]] == sc.speed_limit_mps)


def test_human_only_merge_makes_waves_and_a_queue():
    """Human-only merge1: each ramp vehicle stops the main road and sends a stop-and-go
    band upstream; the queue reaches the entry, which then blocks insertions (counted as
    waiting); the earlier main-road priority has no waves."""
    from svmix.commands.parity import merge_episode

    new = merge_episode(svmix.get_scenario("merge1"), seed=0)
    assert new["point_speed_std_100m"] > WAVE_STD_MPS
    assert new["pre_merge_speed"] < 12.0  # SPEC: a 5-8 m/s queue from ~200 s
    assert new["waiting"] > 20 and new["inserted_main"] < 400
    assert not new["collided"]
    old = merge_episode(svmix.get_scenario("merge1", **OLD), seed=0)
    assert old["point_speed_std_100m"] < WAVE_STD_MPS
    assert old["waiting"] == 0 and old["pre_merge_speed"] > 20.0


def test_old_options_reproduce_the_earlier_kernel_exactly():
    """right_of_way="main", speed_dev=0: the trajectories of the kernel before issue 10
    (sums computed with main at 6502e58 by the same loop: seed 7, 300 steps, random
    commands, every 4th step human-driven)."""
    x, v, alive, entered = golden_sums(svmix.get_scenario("merge1", **OLD))
    assert x == pytest.approx(15786.424250037999, rel=1e-12)
    assert v == pytest.approx(755.0883525294712, rel=1e-12)
    assert alive == 49 and entered == [166, 159]


def golden_sums(sc) -> tuple[float, float, int, list[int]]:
    """Sums of a scripted run (2 envs, seed 7, 300 steps, random commands, every 4th step
    human-driven) that pin a kernel's trajectories: positions, speeds, vehicles present and
    vehicles entered."""
    k = make_kernel(sc, 2, seed=7)
    rng = np.random.default_rng(1)
    for t in range(300):
        a = rng.uniform(-1.5, 1.5, (2, sc.num_agents))
        k.step(None if t % 4 == 0 else a)
    return (float(np.where(k.alive, k.x, 0).sum()), float(k.v.sum()), int(k.alive.sum()),
            k.entered.tolist())


def test_bad_merge_options_are_clear_errors():
    with pytest.raises(ValueError, match="right_of_way='both' is invalid"):
        Merge(right_of_way="both")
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
    than an IDM driver in its place. rl_cap_includes_yield=False (the cap behind the leader
    alone, as on the morning of 2026-12-18) lets it run ahead of IDM as it leaves the line."""
    base = dict(main_inflow_vph=0.0, ramp_inflow_vph=0.0)
    idm = _yielding_speeds(svmix.get_scenario("merge1", **base), commanded=False)
    capped = _yielding_speeds(svmix.get_scenario("merge1", **base), commanded=True)
    leader_only = _yielding_speeds(
        svmix.get_scenario("merge1", rl_cap_includes_yield=False, **base), commanded=True)
    assert min(idm[:4]) < 10.0  # it did yield (the test of the ramp's right of way above)
    assert all(c <= h + 1e-9 for c, h in zip(capped, idm))
    assert max(c - h for c, h in zip(leader_only, idm)) > 0.5


def test_constant_commands_congest_the_merge_as_on_sumo():
    """merge1 under constant +1 m/s^2 commands: the Flow-faithful SUMO 1.28 replica gives
    U = -0.013 +- 0.037 (docs/parity/merge1.json, seeds 0-9): the commanded cars queue at the
    merge like the humans. The cap behind the leader alone lets them run ahead of IDM as
    they leave the yield line, and the queue stays short (seed 0: U 0.13 against -0.06)."""
    from svmix.commands.parity import merge_episode

    new = merge_episode(svmix.get_scenario("merge1-v1"), seed=0, policy="const")["utility"]
    old = merge_episode(svmix.get_scenario("merge1-v1", rl_cap_includes_yield=False), seed=0,
                        policy="const")["utility"]
    assert new < 0.05 and old > new + 0.1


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
    """SPEC 1.2: RL cars run speed mode 9, so SUMO's safe speed, the IDM speed behind the
    leader (and towards a yield stop), caps every command (the default since 2026-12-18).
    Commanded to accelerate all the time, they keep IDM's gaps: on SUMO 1.28
    (seeds 0-4, +1 m/s^2) 0.2 % of the agents' gaps are
    under 3 m, natively 0.7 %. With the failsafe alone (the
    earlier default, kept as rl_speed_cap="failsafe" and with right_of_way="main") half are."""
    capped = _agent_gaps(svmix.get_scenario("merge1"))
    assert len(capped) > 1000
    assert (capped < 3.0).mean() < 0.02
    free = _agent_gaps(svmix.get_scenario("merge1", rl_speed_cap="failsafe"))
    assert (free < 3.0).mean() > 0.2
    assert not svmix.get_scenario("merge1", **OLD).rl_cap_is_idm
