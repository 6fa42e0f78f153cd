"""The vectorised figure-eight kernel against the per-vehicle reference (tests/reference_sim.py)
from the same state, under random RL actions, with the human drivers' noise off."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.backends import make_kernel

from conftest import place_crossing_pair
from reference_sim import ReferenceFigureEight

def _compare(sc, k, steps, rng, scale=1.2, all_human_every=0, bias=0.0, atol=1e-9,
             resync=False):
    """Step kernel and one reference per env side by side; assert the trajectories agree
    (resync: the reference restarts from the kernel's state after every step, so that only
    one-step differences count)."""
    B = k.num_envs
    refs = [ReferenceFigureEight(sc, k.x[b], k.v[b], k.time_in_junction[b]) for b in range(B)]
    lo, hi = sc.rl_accel_min_mps2 * scale + bias, sc.rl_accel_max_mps2 * scale + bias
    events = {"conflict": 0, "stopped": 0}
    for t in range(steps):
        a = rng.uniform(lo, hi, (B, sc.num_agents))
        human_step = all_human_every and t % all_human_every == 0
        ev = k.step(None if human_step else a)
        for b, ref in enumerate(refs):
            rear, conflict = ref.step(None if human_step else a[b].tolist())
            np.testing.assert_allclose(k.x[b], ref.x, rtol=0, atol=atol,
                                       err_msg=f"x, env {b}, step {t}")
            np.testing.assert_allclose(k.v[b], ref.v, rtol=0, atol=atol,
                                       err_msg=f"v, env {b}, step {t}")
            assert bool(ev.rear_end[b]) == rear, (b, t)
            assert bool(ev.conflict[b]) == conflict, (b, t)
            assert bool(ev.collided[b]) == (rear or conflict), (b, t)
            np.testing.assert_allclose(k.time_in_junction[b], ref.t_in, rtol=0, atol=1e-9)
            events["conflict"] += conflict
            if resync:
                ref.x, ref.v = k.x[b].tolist(), k.v[b].tolist()
                ref.t_in = k.time_in_junction[b].tolist()
        events["stopped"] += int((k.v < 0.1).sum())
    events["foe_brake"] = sum(r.n_foe_brake for r in refs)
    return events


@pytest.mark.parametrize("name", ["figureeight1-v1", "figureeight1", "figureeight2"])
def test_kernel_matches_reference_from_reset(name):
    """SUMO's link leaders: the same trajectories through commands, all-human steps and the
    clear start's first crossings, and foes were followed."""
    sc = svmix.get_scenario(name, human_noise_std=0.0)
    k = make_kernel(sc, 3, seed=0)
    # the drive-up speed divides by the squared distance left to the stop point, which
    # magnifies the last-bit differences of the two IDM implementations near a stop; SUMO's
    # speeds approach the stop line in explicit IDM steps, where a difference of 1e-13 grows
    # tenfold per step: only one-step differences count
    ev = _compare(sc, k, 300, np.random.default_rng(11), bias=1.0, all_human_every=4,
                  resync=True)
    assert ev["foe_brake"] > 0


def test_kernel_matches_reference_unprotected_noise_and_random_starts():
    """Unprotected RL, noise and random starts. The reference restarts from the kernel's
    state after every step: with the IDM cap, a crawling car's drive-up speed amplifies
    last-bit differences without bound, so only the one-step difference is compared."""
    sc = svmix.get_scenario("figureeight1", rl_protected=False)
    B, M = 2, sc.num_vehicles
    k = make_kernel(sc, B, seed=3)
    k.x[:] = np.sort(np.random.default_rng(8).uniform(0, k.road.length, (B, M)), axis=1)
    k.v[:] = 4.0
    k._refresh()
    twin = np.random.default_rng(3)
    refs = [ReferenceFigureEight(sc, k.x[b], k.v[b], t_in=k.time_in_junction[b])
            for b in range(B)]
    rng = np.random.default_rng(4)
    for t in range(300):
        human = t % 3 == 0
        a = rng.uniform(-2.0, 3.5, (B, sc.num_agents))
        z = twin.standard_normal((B, M))
        ev = k.step(None if human else a)
        for b, ref in enumerate(refs):
            rear, conflict = ref.step(None if human else a[b].tolist(), noise=[z[b].tolist()])
            np.testing.assert_allclose(k.x[b], ref.x, rtol=0, atol=1e-9, err_msg=f"{b} {t}")
            np.testing.assert_allclose(k.v[b], ref.v, rtol=0, atol=1e-9, err_msg=f"{b} {t}")
            assert bool(ev.conflict[b]) == conflict and bool(ev.rear_end[b]) == rear
            ref.x, ref.v = k.x[b].tolist(), k.v[b].tolist()
    assert sum(r.n_foe_brake for r in refs) > 0


def test_kernel_matches_reference_random_start():
    """Random (ordered) positions and speeds, some steps human-driven, some RL."""
    sc = svmix.get_scenario("figureeight1", human_noise_std=0.0)
    B = 3
    k = make_kernel(sc, B, seed=0)
    rng = np.random.default_rng(5)
    L, M = sc.loop_length_m, sc.num_vehicles
    for b in range(B):
        gaps = rng.uniform(0.0, 1.0, M) + 1e-3
        gaps = gaps / gaps.sum() * (L - M * (sc.vehicle_length_m + 1.0))
        x = np.cumsum(sc.vehicle_length_m + 1.0 + gaps) + rng.uniform(0, L)
        k.x[b] = np.mod(x, L)
        k.v[b] = rng.uniform(0, 15, M)
    k._refresh()
    ev = _compare(sc, k, 300, rng, all_human_every=3, resync=True)  # one-step differences
    assert ev["foe_brake"] > 0


def test_kernel_matches_reference_crossing_collision():
    """Unprotected RL cars driving into the crossing together collide there, on both."""
    sc = svmix.get_scenario("figureeight2", human_noise_std=0.0, rl_protected=False)
    k = make_kernel(sc, 2, seed=0)
    place_crossing_pair(k)
    # zero commands: the two coast into the crossing together; everyone else stays put
    ev = _compare(sc, k, 60, np.random.default_rng(2), scale=0.0)
    assert ev["conflict"] > 0
    k2 = make_kernel(sc, 2, seed=0)
    place_crossing_pair(k2)
    refs = [ReferenceFigureEight(sc, k2.x[b], k2.v[b], k2.time_in_junction[b])
            for b in range(2)]
    a = np.full((2, 14), -3.0)
    a[:, [0, 7]] = 3.0
    hit = [False, False]
    for _ in range(40):
        e = k2.step(a)
        for b in range(2):
            rear, conflict = refs[b].step(a[b].tolist())
            assert conflict == bool(e.conflict[b]) and rear == bool(e.rear_end[b])
            np.testing.assert_allclose(k2.x[b], refs[b].x, atol=1e-9)
            hit[b] |= conflict
    assert all(hit)


def test_kernel_matches_reference_with_same_noise():
    """Human noise on (figureeight1's 0.2): the reference is fed the same standard normals,
    drawn from a generator seeded like the kernel's, one (B, M) draw per simulation step (the
    kernel's draw order)."""
    sc = svmix.get_scenario("figureeight1")
    assert sc.human_noise_std == 0.2
    B, M = 2, sc.num_vehicles
    k = make_kernel(sc, B, seed=3)
    twin = np.random.default_rng(3)
    refs = [ReferenceFigureEight(sc, k.x[b], k.v[b]) for b in range(B)]
    rng = np.random.default_rng(4)
    for t in range(300):
        human = t % 2 == 0
        a = rng.uniform(-3.5, 3.5, (B, sc.num_agents))
        z = twin.standard_normal((B, M))
        k.step(None if human else a)
        for b, ref in enumerate(refs):
            ref.step(None if human else a[b].tolist(), noise=[z[b].tolist()])
            np.testing.assert_allclose(k.x[b], ref.x, rtol=0, atol=1e-9, err_msg=f"{b} {t}")
            np.testing.assert_allclose(k.v[b], ref.v, rtol=0, atol=1e-9, err_msg=f"{b} {t}")
    # and the noise mattered: without it the reference ends elsewhere
    quiet = ReferenceFigureEight(sc, k._start, np.zeros(M))
    rng = np.random.default_rng(4)
    for t in range(300):
        a = rng.uniform(-3.5, 3.5, (B, sc.num_agents))
        quiet.step(None if t % 2 == 0 else a[0].tolist())
    assert not np.allclose(quiet.v, refs[0].v, atol=1e-3)
