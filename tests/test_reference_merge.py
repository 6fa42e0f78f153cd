"""The vectorised merge kernel against the per-vehicle reference (tests/reference_merge.py),
side by side from the same state, slot by slot: which slots hold a vehicle, positions, speeds,
ramp / commitment flags, waiting times, entry order, agent slots, leaders and gaps, the
inflow counters, and the step events (collisions, insertions, exits, waiting vehicles)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import svmix
from svmix.backends import make_kernel

from reference_merge import ReferenceMerge

TOL = 1e-9
#: identical drivers on an empty road at reset
PLAIN = dict(speed_dev=0.0, initial_humans=0)


def _check(k, refs, ev, outs, t):
    for b, (ref, out) in enumerate(zip(refs, outs)):
        where = f"env {b}, step {t}"
        s = ref.slot_arrays()
        assert k.alive[b].tolist() == s["alive"], f"alive slots, {where}"
        m = np.flatnonzero(k.alive[b])
        for key in ("x", "v", "wait_s"):
            np.testing.assert_allclose(getattr(k, key)[b, m], [s[key][i] for i in m],
                                       rtol=0, atol=TOL, err_msg=f"{key}, {where}")
        for key in ("on_ramp", "is_rl", "committed", "entry", "agent_of", "leader"):
            assert getattr(k, key)[b, m].tolist() == [s[key][i] for i in m], f"{key}, {where}"
        np.testing.assert_allclose(k.gap[b, m], [s["gap"][i] for i in m], rtol=0, atol=1e-8,
                                   err_msg=f"gap, {where}")
        assert k.agent_vehicle[b].tolist() == ref.agents, f"agent slots, {where}"
        assert k.inflow.inserted[b].tolist() == ref.inserted, f"inflow counters, {where}"
        assert k.entered[b] == ref.entered, where
        assert abs(k.time_s[b] - ref.time) < 1e-9, where
        assert bool(ev.rear_end[b]) == out["rear_end"], f"rear-end flag, {where}"
        assert bool(ev.conflict[b]) == out["conflict"], f"conflict flag, {where}"
        assert bool(ev.collided[b]) == (out["rear_end"] or out["conflict"]), where
        assert int(ev.inserted[b]) == out["inserted"], f"inserted, {where}"
        assert int(ev.exited[b]) == out["exited"], f"exited, {where}"
        assert int(ev.waiting[b]) == out["waiting"], f"waiting, {where}"


def _run(sc, k, steps, rng, human_every=0, all_human=False, noise_rng=None, lo=-1.5, hi=1.5):
    """Step the kernel and one reference per env side by side, checking after every step.
    Returns totals of what happened."""
    B = k.num_envs
    refs = [ReferenceMerge.from_kernel(k, b) for b in range(B)]
    tot = dict(inserted=0, exited=0, rear_end=0, conflict=0, agents=0, waiting=0)
    for t in range(steps):
        a = rng.uniform(lo, hi, (B, sc.num_agents))
        human = all_human or (human_every and t % human_every == 0)
        z = None
        if noise_rng is not None:  # the kernel's draws: one (B, M) per simulation step
            z = [noise_rng.standard_normal((B, sc.vehicle_slots)) for _ in range(sc.sim_substeps)]
        ev = k.step(None if human else a)
        outs = [ref.step(None if human else a[b].tolist(),
                         None if z is None else [zk[b].tolist() for zk in z])
                for b, ref in enumerate(refs)]
        _check(k, refs, ev, outs, t)
        for key in ("inserted", "exited", "rear_end", "conflict", "waiting"):
            tot[key] += sum(int(o[key]) for o in outs)
        tot["agents"] += int((k.agent_vehicle >= 0).sum())
    for key in ("n_commit", "n_cannot_stop", "n_joined", "n_ramp_stop",
                "n_lead_refused", "n_main_yield"):
        tot[key] = sum(getattr(r, key) for r in refs)
    return tot


@pytest.mark.parametrize("human_every", [0, 3])
def test_merge_matches_reference_flow_right_of_way(human_every):
    """merge1 (Flow's network): the ramp's right of way, main-road drivers yielding at the
    junction, ramp drivers slowing for its lane, each vehicle its own desired speed."""
    sc = svmix.get_scenario("merge1")
    assert sc.speed_dev == 0.1
    k = make_kernel(sc, 3, seed=0)
    assert len(set(np.round(k._SF[0, :20], 6))) == 20  # factors differ by vehicle
    tot = _run(sc, k, 400, np.random.default_rng(11), human_every=human_every)
    refs_yield = tot["n_main_yield"]
    assert tot["n_joined"] > 0 and refs_yield > 0 and tot["exited"] > 50


def test_merge_matches_reference_rl_speed_cap():
    """Commands above the IDM (here up to +3 m/s^2) are cut back to the RL vType's IDM
    speed, the yield stop included; the kernel follows the reference through it."""
    sc = svmix.get_scenario("merge1")
    k = make_kernel(sc, 2, seed=0)
    tot = _run(sc, k, 300, np.random.default_rng(5), lo=0.0, hi=3.0)
    assert tot["agents"] > 0 and tot["exited"] > 50


def test_merge_matches_reference_random_rl():
    sc = svmix.get_scenario("merge1", **PLAIN)
    assert sc.human_noise_std == 0.0
    k = make_kernel(sc, 3, seed=0)
    tot = _run(sc, k, 300, np.random.default_rng(1))
    assert tot["inserted"] > 100 and tot["exited"] > 50 and tot["agents"] > 0
    assert tot["n_joined"] > 0 and tot["n_commit"] > 0  # ramp vehicles did merge


def test_merge_matches_reference_all_human():
    sc = svmix.get_scenario("merge1", **PLAIN)
    k = make_kernel(sc, 3, seed=0)
    tot = _run(sc, k, 300, np.random.default_rng(2), all_human=True)
    assert tot["exited"] > 50 and tot["n_joined"] > 0


def test_merge_matches_reference_under_pressure():
    """A busy ramp: queues on the ramp and at the main road's yield line, blocked entries."""
    sc = svmix.get_scenario("merge1", ramp_inflow_vph=600.0, **PLAIN)
    k = make_kernel(sc, 3, seed=0)
    # commands beyond the bounds: clipped alike
    tot = _run(sc, k, 300, np.random.default_rng(3), human_every=4, lo=-2.5, hi=2.5)
    assert tot["n_joined"] > 20 and tot["n_main_yield"] > 0
    assert tot["waiting"] > 0  # entries were blocked at times


def test_merge_matches_reference_dense_main_road():
    """A dense main road (close to the entry's capacity) with slow agents: queues, blocked
    main entry, ramp drivers that wait; a mid-episode snapshot (committed vehicles, agents
    assigned) taken as the reference's start."""
    sc = svmix.get_scenario("merge1", main_inflow_vph=3000.0, ramp_inflow_vph=400.0)
    k = make_kernel(sc, 3, seed=0)
    rng = np.random.default_rng(4)
    for _ in range(60):
        k.step(rng.uniform(-1.5, 0.5, (3, sc.num_agents)))
    tot = _run(sc, k, 200, rng, human_every=5, lo=-1.5, hi=0.5)
    assert tot["waiting"] > 0 and tot["n_joined"] > 0 and tot["n_main_yield"] > 0


def test_merge_matches_reference_with_noise():
    """Human noise on: the reference gets the same standard normals as the kernel (one (B, M)
    draw per simulation step from a generator seeded alike; no speed factors, which the
    kernel would draw from that generator first)."""
    sc = svmix.get_scenario("merge1", human_noise_std=0.2, ramp_inflow_vph=300.0, **PLAIN)
    k = make_kernel(sc, 2, seed=7)
    twin = np.random.default_rng(7)
    tot = _run(sc, k, 150, np.random.default_rng(5), human_every=2, noise_rng=twin)
    assert tot["n_joined"] > 0


def _place(k, b, cars):
    """Replace env b's vehicles by `cars` [(x, v, on_ramp)] in slots 0.. (humans, entry order
    = slot order); the kernel's views are rebuilt from the positions."""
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


def test_merge_matches_reference_collisions():
    """Written-in states with collisions: env 0 has a main-road vehicle driving into a
    stopped one (rear-end) and a ramp vehicle beside a main-road one just before the zone
    that can no longer stop (it commits and overlaps: a merge conflict); env 1 a ramp vehicle
    slightly ahead of a main-road one, both too fast to stop. Flags must agree every step."""
    sc = svmix.get_scenario("merge1", **PLAIN)
    k = make_kernel(sc, 2, seed=0)
    zs = k.road.merge_x - sc.lane_width_m / math.sin(math.radians(sc.merge_angle_deg))
    _place(k, 0, [(300, 10, False), (zs - 0.5, 14, False), (660, 14, False), (zs - 0.5, 14, True),
                  (200, 20, False), (203, 0, False), (zs - 30, 12, True)])
    _place(k, 1, [(zs - 2, 12, True), (zs - 3, 12, False), (100, 10, False)])
    k._refresh()
    tot = _run(sc, k, 60, np.random.default_rng(6), all_human=True)
    assert tot["rear_end"] > 0 and tot["conflict"] >= 2 and tot["n_cannot_stop"] >= 2


def test_merge_decision_matches_reference_on_random_states():
    """The gap-acceptance decision alone, on many written-in states around the merge (a ramp
    driver near the zone, main-road vehicles behind and ahead at random): the kernel's `_decide_merge` against the reference's `decide`, then the views
    (leaders) after linking the committed driver in."""
    sc = svmix.get_scenario("merge1", **PLAIN)
    B = 400
    k = make_kernel(sc, B, seed=0)
    zs = k.road.merge_x - sc.lane_width_m / math.sin(math.radians(sc.merge_angle_deg))
    rng = np.random.default_rng(8)
    for b in range(B):
        if b % 4:
            x_c = zs - rng.uniform(0.0, 40.0)
            cars = [(x_c, rng.uniform(0.0, 20.0), True)]
            if rng.random() < 0.8:  # follower at (a tie) or behind
                cars.append((x_c - rng.choice([0.0, rng.uniform(0.0, 40.0)]),
                             rng.uniform(0, 20), False))
            if rng.random() < 0.8:  # leader ahead
                cars.append((x_c + rng.uniform(0.5, 40.0), rng.uniform(0, 20), False))
        else:  # a slow leader close ahead, room to stop: where only the leader check refuses
            x_c = zs - rng.uniform(20.0, 25.0)
            cars = [(x_c, rng.uniform(12.0, 15.0), True),
                    (x_c + rng.uniform(5.5, 7.0), rng.uniform(0.0, 2.0), False)]
        cars.append((100.0, 10.0, False))
        _place(k, b, cars)
    k._refresh()
    refs = [ReferenceMerge.from_kernel(k, b) for b in range(B)]
    k._decide_merge()
    k._update(decide=False)
    k._publish()
    for b, ref in enumerate(refs):
        ref.decide()
        s = ref.slot_arrays()
        m = np.flatnonzero(k.alive[b])
        assert k.committed[b, m].tolist() == [s["committed"][i] for i in m], b
        assert k.leader[b, m].tolist() == [s["leader"][i] for i in m], b
    n = [sum(getattr(r, key) for r in refs) for key in ("n_commit", "n_lead_refused")]
    assert n[0] > 20 and n[1] > 5, n
    assert n[0] < B - 20  # and many refused
