"""Flow's merge reward (WaveAttenuationMergePOEnv): a case worked out by hand, its floor at 0,
the queue versions' speed term over the waiting vehicles too, and the same value from the
native fast path and from the generic terms the SUMO backend uses, for the same state."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import svmix
from svmix.envs import mdp
from svmix.scenarios.merge import mdp_jit as merge_mdp
from svmix.scenarios.merge.kernel_jit import ALIVE, GAP, LEAD, V

EPS32 = float(np.finfo(np.float32).eps)


def _state(sc, v, leader, gap, agents):
    """A kernel-like state of one env: M vehicles, the controlled agents' slots."""
    M = len(v)
    alive = np.ones((1, M), bool)
    xy = np.stack([np.arange(M) * 30.0, np.zeros(M)], -1)[None]
    return SimpleNamespace(scenario=sc, v=np.array([v], float), alive=alive,
                           leader=np.array([leader]), gap=np.array([gap], float), xy=xy,
                           agent_vehicle=np.array([agents + [-1] * (sc.num_agents - len(agents))]),
                           num_envs=1)


def _speed_term(v, vd=20.0):
    v = np.asarray(v, float)
    max_cost = vd * math.sqrt(len(v))
    return max(max_cost - math.sqrt(((vd - v) ** 2).sum()), 0.0) / (max_cost + EPS32)


def test_hand_computed_case():
    """Two RL cars: slot 1 at 10 m/s, 5 m behind its leader (0.5 s: (0.5 - 1) / 1 = -0.5);
    slot 2 leads the road (no leader: no term). A human (slot 0) counts only in the speed term."""
    sc = svmix.get_scenario("merge1-v2")
    st = _state(sc, v=[12.0, 10.0, 15.0], leader=[1, 2, -1], gap=[20.0, 5.0, np.inf],
                agents=[1, 2])
    terms = mdp.reward_terms(st, np.array([False]))
    speed = _speed_term([12.0, 10.0, 15.0])
    assert terms["speed"][0] == pytest.approx(speed)
    assert terms["headway_penalty"][0] == pytest.approx(0.1 * 0.5)
    assert terms["reward"][0] == pytest.approx(speed - 0.05)
    # a stopped RL car behind a leader has no term (v > 0 is required, as Flow's)
    st = _state(sc, v=[12.0, 0.0, 15.0], leader=[1, 2, -1], gap=[20.0, 1.0, np.inf],
                agents=[1, 2])
    assert mdp.reward_terms(st, np.array([False]))["headway_penalty"][0] == 0.0
    # a collision zeroes the reward, not its terms
    assert mdp.reward_terms(st, np.array([True]))["reward"][0] == 0.0


def test_floor_at_zero_and_each_term_bounded():
    """Slow traffic (a small speed term) and 13 RL cars at a zero headway: the penalty is
    0.1 per car (its term bounded by -1), the reward floored at 0."""
    sc = svmix.get_scenario("merge1-v2")
    M = 14
    v = [1.0] * M
    st = _state(sc, v=v, leader=list(range(1, M)) + [-1], gap=[0.0] * (M - 1) + [np.inf],
                agents=list(range(13)))
    terms = mdp.reward_terms(st, np.array([False]))
    assert terms["speed"][0] == pytest.approx(_speed_term(v))
    assert terms["headway_penalty"][0] == pytest.approx(1.3)
    assert terms["reward"][0] == 0.0
    # the distance form goes below 0 on the same traffic (cars 6 m apart, C2 = 10 m)
    st.scenario = svmix.get_scenario("merge1-v1")
    st.xy = np.stack([np.arange(M) * 6.0, np.zeros(M)], -1)[None]
    assert mdp.reward_terms(st, np.array([False]))["reward"][0] < 0


def test_queue_versions_count_the_waiting_vehicles_at_speed_0():
    """merge1-queue-v1: 3 vehicles in the network (12, 10, 15 m/s) and 4 waiting to enter.
    V_d = 20 sqrt(3 + 4) = 52.915; cost = sqrt(8^2 + 10^2 + 5^2 + 4 * 20^2) = sqrt(1789) =
    42.297; speed term 10.618 / 52.915 = 0.20066 (Flow's term over the 3: 0.3729)."""
    sc = svmix.get_scenario("merge1-queue-v1")
    assert sc.reward_counts_waiting and not svmix.get_scenario("merge1").reward_counts_waiting
    st = _state(sc, v=[12.0, 10.0, 15.0], leader=[1, 2, -1], gap=[20.0, 5.0, np.inf],
                agents=[1, 2])
    terms = mdp.reward_terms(st, np.array([False]), np.array([4]))
    max_cost = 20.0 * math.sqrt(7)
    assert terms["speed"][0] == pytest.approx((max_cost - math.sqrt(1789.0))
                                              / (max_cost + EPS32), rel=1e-12)
    assert terms["speed"][0] == pytest.approx(0.20066, abs=1e-5)
    assert terms["headway_penalty"][0] == pytest.approx(0.05)  # unchanged: the RL headways
    assert terms["reward"][0] == pytest.approx(terms["speed"][0] - 0.05)
    # nobody waiting: Flow's term; merge1-v2 ignores the waiting vehicles
    flow_term = _speed_term([12.0, 10.0, 15.0])
    assert mdp.reward_terms(st, np.array([False]), np.array([0]))["speed"][0] ==         pytest.approx(flow_term)
    st.scenario = svmix.get_scenario("merge1-v2")
    assert mdp.reward_terms(st, np.array([False]), np.array([4]))["speed"][0] ==         pytest.approx(flow_term)
    # everyone waiting, nobody in: a zero term, not a division by zero
    st = _state(svmix.get_scenario("merge1-queue-v1"), v=[0.0], leader=[-1], gap=[np.inf],
                agents=[])
    st.alive[:] = False
    assert mdp.reward_terms(st, np.array([False]), np.array([5]))["speed"][0] == 0.0
    with pytest.raises(ValueError, match="waiting"):
        mdp.reward_terms(_state(sc, v=[1.0], leader=[-1], gap=[np.inf], agents=[0]),
                         np.array([False]))


@pytest.mark.parametrize("version", ["merge1-v2", "merge1-v1", "merge2-v2", "merge1-queue-v1",
                                     "merge0-queue-v1"])
def test_fast_path_equals_the_generic_terms_on_the_same_state(version):
    """The native step's compiled reward against svmix.envs.mdp.reward_terms (which the SUMO
    backend computes its reward with) on the kernel's own state, over a driven episode."""
    env = svmix.make_vec_env(version, num_envs=2, seed=3)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    seen_waiting = False
    for t in range(300):
        _, _, reward, term, _, info = env.step(rng.uniform(-1.5, 1.5, (2, env.num_agents)))
        if term.any():
            continue
        ref = mdp.reward_terms(env.kernel, np.zeros(2, bool), info["waiting"])
        assert np.allclose(ref["reward"], reward, rtol=1e-12, atol=1e-12), t
        assert np.allclose(ref["speed"], info["reward_terms"]["speed"], rtol=1e-12, atol=1e-12)
        assert np.allclose(ref["headway_penalty"], info["reward_terms"]["headway_penalty"],
                           rtol=1e-12, atol=1e-12)
        seen_waiting |= bool((info["waiting"] > 0).any())
    if env.scenario.reward_counts_waiting:
        assert seen_waiting  # the term was exercised with vehicles waiting
    # the compiled function on a state with short headways, too
    k = env.kernel
    F, I, Z = k._F.copy(), k._I.copy(), k._Z.copy()
    av = k.agent_vehicle
    for j in range(av.shape[1]):
        m = av[0, j]
        if m >= 0 and I[0, LEAD, m] < F.shape[2] - 1 and F[0, V, m] > 0:
            F[0, GAP, m] = 0.3 * F[0, V, m]  # a 0.3 s headway
    out = np.empty((2, 4))
    sc = k.scenario
    waiting = np.array([7, 0], np.int64)
    merge_mdp.rewards(F, I, Z, k._xy, k._P, av, sc.desired_speed_mps, sc.penalty_coef,
                      sc.desired_gap_m, sc.headway_time_s, sc.reward == "flow", EPS32,
                      sc.reward_counts_waiting, waiting, np.zeros(2, bool), out)
    fake = SimpleNamespace(scenario=sc, v=F[:, V, :-1], alive=Z[:, ALIVE, :-1],
                           leader=np.where(I[:, LEAD, :-1] < F.shape[2] - 1, I[:, LEAD, :-1], -1),
                           gap=F[:, GAP, :-1], xy=k._xy[:, :-1], agent_vehicle=av, num_envs=2)
    ref = mdp.reward_terms(fake, np.zeros(2, bool), waiting)
    assert np.allclose(out[:, 2], ref["headway_penalty"]) and np.allclose(out[:, 0], ref["reward"])
    assert np.allclose(out[:, 1], ref["speed"], rtol=1e-12, atol=1e-12)
    if sc.reward == "flow":
        assert (out[:, 2] > 0).any()
