"""Physics with analytic answers (SPEC 1.1-1.3): IDM equilibrium and free-road approach,
stopping behind obstacles, the exactness of the failsafe bound, collision detection at the
crossing, inflow counts, and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

import svmix
from svmix.sim import formulas
from svmix.backends import make_kernel

from conftest import crossing_actions, place_crossing_pair

FLOW = svmix.IDMParams()
DT = 0.1
BE = 9.0


# The kernels' compiled scalar formulas, over arrays (what the tests below feed them).
def idm_accel(v, v_lead, gap, p, has_leader=True):
    sq = 2.0 * math.sqrt(p.accel_mps2 * p.decel_mps2)
    one = np.vectorize(lambda a, b, g: p.accel_mps2 * (
        formulas.idm_free(a, p.v0_mps, p.delta)
        - (formulas.idm_inter(a, b, g, p.min_gap_m, p.time_headway_s, sq) if has_leader
           else 0.0)))
    return one(v, v_lead, gap)


safe_speed = np.vectorize(formulas.safe_speed)
stopping_distance = np.vectorize(formulas.stopping_distance)


def s_e(v, p=FLOW):
    """IDM equilibrium gap for speed v: (s0 + vT) / sqrt(1 - (v/v0)^delta)."""
    return (p.min_gap_m + v * p.time_headway_s) / math.sqrt(1.0 - (v / p.v0_mps) ** p.delta)


def v_e(gap, p=FLOW):
    """Inverse of s_e by bisection (s_e is increasing on [0, v0))."""
    lo, hi = 0.0, p.v0_mps * (1 - 1e-15)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if s_e(mid, p) < gap else (lo, mid)
    return 0.5 * (lo + hi)


# -- IDM ------------------------------------------------------------------------------------
@pytest.mark.parametrize("p", [FLOW, svmix.scenarios.SUMO_IDM])
def test_idm_zero_accel_at_equilibrium_gap(p):
    v = np.linspace(0.5, 28.0, 30)
    gap = np.array([s_e(x, p) for x in v])
    np.testing.assert_allclose(idm_accel(v, v, gap, p), 0.0, atol=1e-9)
    # closer than equilibrium brakes, farther accelerates
    assert np.all(idm_accel(v, v, 0.9 * gap, p) < 0)
    assert np.all(idm_accel(v, v, 1.1 * gap, p) > 0)
    # free road: a (1 - (v/v0)^delta)
    np.testing.assert_allclose(idm_accel(v, v, gap, p, has_leader=False),
                               p.accel_mps2 * (1 - (v / p.v0_mps) ** p.delta), rtol=1e-12)


def test_idm_ring_settles_at_equilibrium_gap():
    """n IDM vehicles on a plain ring (the crossing of the figure eight would platoon them,
    so this ring is integrated here with the simulator's pure functions and update rule:
    speed first, failsafe, then position)."""
    n, C = 10, 400.0
    rng = np.random.default_rng(1)
    x = np.arange(n) * C / n + rng.uniform(-3, 3, n)
    v = rng.uniform(0, 10, n)
    lead = np.roll(np.arange(n), -1)
    for _ in range(6000):
        gap = np.mod(x[lead] - x, C) - 5.0
        acc = idm_accel(v, v[lead], gap, FLOW)
        vn = np.minimum(np.maximum(v + acc * DT, 0.0), safe_speed(gap, v[lead], BE, DT))
        x, v = np.mod(x + vn * DT, C), vn
    gap = np.mod(x[lead] - x, C) - 5.0
    np.testing.assert_allclose(gap, C / n - 5.0, atol=1e-6)
    np.testing.assert_allclose(v, v_e(C / n - 5.0), atol=1e-6)
    np.testing.assert_allclose(gap, [s_e(s) for s in v], atol=1e-5)


def _ode_speed(t_end, v0=0.0, p=FLOW, h=1e-2):
    """dv/dt = a (1 - (v/v0)^delta), RK4."""
    f = lambda v: p.accel_mps2 * (1 - (v / p.v0_mps) ** p.delta)  # noqa: E731
    v, out = v0, {}
    steps = int(round(t_end / h))
    for i in range(1, steps + 1):
        k1 = f(v); k2 = f(v + 0.5 * h * k1); k3 = f(v + 0.5 * h * k2); k4 = f(v + h * k3)
        v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i] = v
    return out


def _lone_vehicle(v0):
    human = svmix.IDMParams(v0_mps=v0)
    sc = svmix.FigureEight(num_vehicles=1, num_rl=0, human_noise_std=0.0, human=human,
                           junction_human=human)  # the same driver on internal lanes
    k = make_kernel(sc, 2, seed=0)
    ode = _ode_speed(200.0, p=human)
    v_euler, x_euler = 0.0, k.x[0, 0]
    for step in range(1, 2001):
        ev = k.step(None)
        assert not ev.collided.any()
        # the simulator's own discretisation (explicit Euler, speed then position)
        v_euler = v_euler + DT * human.accel_mps2 * (1 - (v_euler / v0) ** 4)
        x_euler = (x_euler + v_euler * DT) % sc.loop_length_m
        assert k.v[0, 0] == pytest.approx(v_euler, abs=1e-9), (step, k.x[0, 0])
        if step % 100 == 0:
            # the continuous ODE, within the Euler error
            assert abs(k.v[0, 0] - ode[step * 10]) < 0.05, step
    assert k.x[0, 0] == pytest.approx(x_euler, abs=1e-6)
    np.testing.assert_array_equal(k.v[0], k.v[1])
    assert v0 - 1.0 < k.v[0, 0] < v0  # close to v0 after 200 s, never above it
    assert k.gap[0, 0] == np.inf and k.leader[0, 0] == -1


def test_lone_vehicle_approaches_v0_slow_driver():
    """v0 = 20 m/s: the braking look-ahead never reaches past the crossing."""
    _lone_vehicle(20.0)


def test_lone_vehicle_approaches_v0():
    """Flow's v0 = 30 m/s: at that speed the junction look-ahead spans both crossings, and a
    driver must heed only the one it reaches next (it once braked for its own crossing)."""
    _lone_vehicle(30.0)


# -- stopping ---------------------------------------------------------------------------------
@pytest.mark.parametrize("v_start,gap0", [(25.0, 60.0), (30.0, 200.0), (10.0, 8.0),
                                          (20.0, 25.0)])
def test_stop_behind_stopped_obstacle_pure(v_start, gap0):
    """IDM + failsafe (the simulator's update) stops behind a stopped obstacle without
    contact, even when the gap is far too short for comfortable braking."""
    v, gap, min_gap = v_start, gap0, gap0
    for _ in range(1000):
        a = float(idm_accel(np.array(v), 0.0, np.array(gap), FLOW))
        vn = min(v + a * DT, float(safe_speed(np.array(gap), 0.0, BE, DT)))
        vn = max(vn, v - BE * DT, 0.0)
        gap -= vn * DT
        v = vn
        min_gap = min(min_gap, gap)
    assert min_gap >= 0.0
    assert v < 0.05
    assert gap < FLOW.min_gap_m + 1.0  # IDM creeps up to about its jam gap


def test_stop_behind_stopped_vehicle_kernel():
    """Kernel: a human follows an RL vehicle that stands still (commanded full braking)."""
    sc = svmix.FigureEight(num_vehicles=2, num_rl=1, human_noise_std=0.0)
    k = make_kernel(sc, 3, seed=0)
    assert k.is_rl[0].tolist() == [False, True]
    k.x[:] = [[110.0, 190.0], [150.0, 190.0], [175.0, 190.0]]  # on the upper ring
    k.v[:] = [[20.0, 0.0], [25.0, 0.0], [12.0, 0.0]]
    k._refresh()
    min_gap = np.inf
    for _ in range(600):
        ev = k.step(np.full((3, 1), -3.0))
        assert not ev.collided.any()
        min_gap = min(min_gap, k.gap[:, 0].min())
    assert min_gap >= 0.0
    np.testing.assert_array_equal(k.v[:, 1], 0.0)
    assert np.all(k.v[:, 0] < 0.05)
    assert np.all(k.gap[:, 0] < 3.0)


def _brake_run(gap, v_f, v_l, dt=DT, decel=BE):
    """Follower drives one step at v_f, then both brake at `decel` (speed first, then
    position) until stopped. Returns the minimum gap over the run."""
    g, min_g = gap, gap
    vf, vl = v_f, v_l
    first = True
    for _ in range(10000):
        vl = max(vl - decel * dt, 0.0)
        vf = vf if first else max(vf - decel * dt, 0.0)
        first = False
        g += (vl - vf) * dt
        min_g = min(min_g, g)
        if vf == 0.0 and vl == 0.0:
            break
    return min_g, g


def test_failsafe_bound_is_exact():
    rng = np.random.default_rng(3)
    gaps = rng.uniform(0.0, 80.0, 300)
    v_lead = rng.uniform(0.0, 30.0, 300)
    vs = safe_speed(gaps, v_lead, BE, DT)
    assert np.all(vs >= 0)
    for g, vl, v in zip(gaps, v_lead, vs):
        min_g, _ = _brake_run(g, v, vl)
        assert min_g >= -1e-9, (g, vl, v)  # never touched at the bound
        _, final = _brake_run(g, v + 1e-6, vl)
        assert final < 0.0, (g, vl, v)  # and a hair faster does touch: the bound is tight
    # the closed form of the discrete stopping distance
    for v in rng.uniform(0, 30, 50):
        u, d, w = BE * DT, 0.0, v
        while w > 0:
            w = max(w - u, 0.0)
            d += w * DT
        assert float(stopping_distance(np.array(v), BE, DT)) == pytest.approx(d, abs=1e-9)


# -- random RL actions, crossing collisions ----------------------------------------------------
def test_random_rl_actions_never_rear_end():
    sc = svmix.get_scenario("figureeight1")
    B = 64
    k = make_kernel(sc, B, seed=0)
    rng = np.random.default_rng(0)
    conflicts = 0
    for _ in range(1000):
        ev = k.step(rng.uniform(-3.0, 3.0, (B, sc.num_agents)))
        assert not ev.rear_end.any()
        assert np.all(k.gap >= -1e-6)
        conflicts += int(ev.conflict.sum())
        if ev.collided.any():
            k.reset(ev.collided)
    assert np.all(np.isfinite(k.x)) and np.all(k.v >= 0) and np.all(k.v <= 30.0)


def test_two_vehicles_into_crossing_is_a_collision():
    # v1: the same-step pair collides (v2 stops the slower car dead: test_junction_tie.py)
    sc = svmix.get_scenario("figureeight2-v1", human_noise_std=0.0)
    k = make_kernel(sc, 2, seed=0)
    place_crossing_pair(k)
    collided = np.zeros(2, bool)
    for _ in range(40):
        ev = k.step(crossing_actions(2, 14))
        assert not ev.rear_end.any()
        collided |= ev.conflict
        assert np.array_equal(ev.collided, ev.rear_end | ev.conflict)
    assert collided.all()


@pytest.mark.parametrize("move", [(0,), (7,)])
def test_one_vehicle_through_crossing_is_not_a_collision(move):
    sc = svmix.get_scenario("figureeight2", human_noise_std=0.0)
    k = make_kernel(sc, 1, seed=0)
    place_crossing_pair(k, v_major=10.0 if 0 in move else 0.0,
                        v_minor=10.0 if 7 in move else 0.0)
    x0 = k.x[0, move[0]]
    for _ in range(40):
        ev = k.step(crossing_actions(1, 14, move))
        assert not ev.collided.any()
    assert (k.x[0, move[0]] - x0) % sc.loop_length_m > 30.0  # it did go through


def test_human_only_figure_eight_never_collides_on_sumos_junction_model():
    """10 episodes of 1500 steps from the clear start, batched as 10 envs (each with its own
    noise stream): on SUMO's junction model humans neither rear-end nor collide on the
    crossing, as on SUMO 1.28 (0 / 10, README parity)."""
    sc = svmix.get_scenario("figureeight1")
    assert sc.start == "clear" and sc.horizon_steps == 1500 and sc.human_noise_std == 0.2
    k = make_kernel(sc, 10, seed=0)
    for _ in range(1500):
        assert not k.step(None).collided.any()
    speeds = k.v.mean(axis=1)
    assert np.all(speeds > 2.0)  # and traffic flows
    assert len(set(speeds.tolist())) == 10  # the envs' noise differs


# -- merge inflow --------------------------------------------------------------------------------
def test_merge_insertions_match_inflow():
    """With a lighter main inflow (no queue reaches the entry) every scheduled vehicle
    enters on time; with merge1's the queue blocks the entry, and every scheduled vehicle is
    either inserted or counted as waiting."""
    sc = svmix.get_scenario("merge1", main_inflow_vph=1000.0, speed_dev=0.0, initial_humans=0)
    k = make_kernel(sc, 2, seed=0)
    inserted = np.zeros(2, np.int64)
    for _ in range(750):
        ev = k.step(None)
        inserted += ev.inserted
    assert k.time_s[0] == pytest.approx(750.0)
    expected = (1000.0 + 100.0) * 750.0 / 3600.0
    assert np.all(np.abs(inserted - expected) <= 0.05 * expected), inserted
    # per stream: 750 human + 250 RL veh/h main, 100 veh/h ramp
    for s, (_, vph, _, _) in enumerate(sc.inflow_streams()):
        want = vph * 750.0 / 3600.0
        assert np.all(np.abs(k.inflow.inserted[:, s] - want) <= max(0.05 * want, 1.0)), s
    assert np.all(ev.waiting <= 3)

    flow = make_kernel(svmix.get_scenario("merge1"), 2, seed=0)
    # those due at t = 0 (Flow's initial humans are on the road, not scheduled)
    inserted = np.zeros(2, np.int64) + flow.alive.sum(axis=1) - flow.scenario.initial_humans
    for _ in range(750):
        ev = flow.step(None)
        inserted += ev.inserted
    due = flow.inflow.due(flow.time_s).sum(axis=1)
    assert np.array_equal(inserted + ev.waiting, due)
    assert np.all(ev.waiting > 20)  # ~70 main-road vehicles never inserted


# -- determinism ---------------------------------------------------------------------------------
def _trajectory(name, seed, steps, B=2):
    sc = svmix.get_scenario(name)
    k = make_kernel(sc, B, seed=seed)
    rng = np.random.default_rng(123)
    xs = []
    for _ in range(steps):
        k.step(rng.uniform(sc.rl_accel_min_mps2, sc.rl_accel_max_mps2, (B, sc.num_agents)))
        xs.append(np.concatenate([k.x.copy(), k.v.copy()], axis=1))
    return np.array(xs)


def test_same_seed_same_trajectory_figure_eight():
    a = _trajectory("figureeight1", 7, 300)
    b = _trajectory("figureeight1", 7, 300)
    np.testing.assert_array_equal(a, b)
    c = _trajectory("figureeight1", 8, 300)
    assert not np.allclose(a, c)


def test_reseed_reproduces_figure_eight():
    env = svmix.make_vec_env("figureeight1", num_envs=2)
    runs = []
    for seed in (4, 4, 5):
        env.reset(seed=seed)
        for _ in range(100):
            env.step(None)
        runs.append(env.kernel.x.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def test_same_seed_same_trajectory_merge():
    a = _trajectory("merge1", 3, 150)
    b = _trajectory("merge1", 3, 150)
    np.testing.assert_array_equal(a, b)
