"""The MDP layer (SPEC 2) through the public APIs: VecEnv and the PettingZoo adapter."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import svmix
from svmix.envs import mdp

from conftest import crossing_actions, place_crossing_pair

PRESETS = sorted(svmix.PRESETS)
EPS32 = float(np.finfo(np.float32).eps)


# -- PettingZoo ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_parallel_api(name):
    env = svmix.parallel_env(name, horizon_steps=60)
    parallel_api_test(env, num_cycles=150)  # runs past the horizon: episode ends, resets


@pytest.mark.parametrize("name", PRESETS)
def test_parallel_seed(name):
    parallel_seed_test(lambda: svmix.parallel_env(name, horizon_steps=40), num_cycles=50)


def test_parallel_env_state_and_infos():
    # 10 steps: Flow's initial human at the entry holds the first inflow back, and SUMO's
    # insertion rule lets the first RL car in only at ~6 s
    env = svmix.parallel_env("merge1", horizon_steps=10)
    obs, infos = env.reset(seed=0)
    assert env.state().shape == (117,) and env.state_space.shape == (117,)
    assert set(obs) == set(env.possible_agents) and len(env.possible_agents) == 13
    for _ in range(10):
        acts = {a: env.action_space(a).sample() for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
    assert all(trunc.values()) and env.agents == []
    assert any(i["active"] for i in infos.values())
    with pytest.raises(RuntimeError):
        env.step({})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agents"):
        env.step({"agent_99": np.zeros(1)})
    with pytest.raises(ValueError, match="one"):
        env.step({"agent_0": np.zeros(2)})


# -- VecEnv shapes -------------------------------------------------------------------------
@pytest.mark.parametrize("name,n,s", [("figureeight0", 1, 42), ("figureeight1", 7, 42),
                                      ("figureeight2", 14, 42), ("merge0", 5, 45),
                                      ("merge1", 13, 117), ("merge2", 17, 153)])
def test_vec_shapes(name, n, s):
    B = 3
    env = svmix.make_vec_env(name, num_envs=B, seed=0)
    obs, state, mask = env.reset(seed=0)
    assert obs.shape == (B, n, 9) and obs.dtype == np.float32
    assert state.shape == (B, s) and state.dtype == np.float32
    assert mask.shape == (B, n) and mask.dtype == bool
    for _ in range(10):  # Flow's initial human at the entry holds the first inflow back
        out = env.step(np.zeros((B, n)))
    obs, state, reward, term, trunc, info = out
    assert obs.shape == (B, n, 9) and state.shape == (B, s)
    for arr in (reward, term, trunc):
        assert arr.shape == (B,)
    assert term.dtype == bool and trunc.dtype == bool
    assert info["agent_graph"].shape == (B, n, n) and info["v2v_graph"].shape == (B, n, n)
    assert np.all(np.abs(obs) <= 1.0) and np.all(np.abs(state) <= 1.0)
    if name.startswith("figureeight"):
        assert mask.all()  # every RL vehicle is present
    else:
        # zero padding of empty agent slots, and the state is the concatenated observations
        mask = env.kernel.agent_vehicle >= 0
        assert mask.any() and not mask.all()
        assert np.all(obs[~mask] == 0.0)
        assert np.all(np.any(obs[mask] != 0.0, axis=-1))
        np.testing.assert_array_equal(state, obs.reshape(B, -1))
    # (B, N, 1) actions are accepted too
    env.step(np.zeros((B, n, 1)))


def test_figure_eight_obs_and_state_values():
    env = svmix.make_vec_env("figureeight1", num_envs=2, seed=0)
    env.reset(seed=0)
    for _ in range(50):
        obs, state, *_ = env.step(np.full((2, 7), 1.0))
    k = env.kernel
    feats = np.concatenate([k.v[..., None] / 30.0, k.xy / 60.0], axis=-1)  # half extent 2r
    np.testing.assert_allclose(state, feats.reshape(2, -1), atol=1e-6)
    for b in range(2):
        for j, m in enumerate(k.agent_vehicle[b]):
            lead, fol = k.leader[b, m], k.follower[b, m]
            want = np.concatenate([feats[b, lead], feats[b, m], feats[b, fol]])
            np.testing.assert_allclose(obs[b, j], want, atol=1e-6)
            assert lead == (m + 1) % 14 and fol == (m - 1) % 14
    np.testing.assert_array_equal(k.agent_vehicle[0], [1, 3, 5, 7, 9, 11, 13])


# -- action validation ---------------------------------------------------------------------
@pytest.mark.parametrize("name,n", [("figureeight1", 7), ("merge1", 13)])
def test_bad_actions_raise(name, n):
    env = svmix.make_vec_env(name, num_envs=2, seed=0)
    env.reset(seed=0)
    for bad in (np.zeros((2, n + 1)), np.zeros((3, n)), np.zeros(n), np.zeros((2, n, 2))):
        with pytest.raises(ValueError, match="shape"):
            env.step(bad)
    for val in (np.nan, np.inf, -np.inf):
        a = np.zeros((2, n))
        a[1, 2] = val
        with pytest.raises(ValueError, match="NaN or infinite") as err:
            env.step(a)
        assert "env 1" in str(err.value) and "agent 2" in str(err.value)
    env.step(np.zeros((2, n)))  # still usable


def test_step_before_reset_raises():
    env = svmix.make_vec_env("figureeight1", num_envs=1)
    with pytest.raises(RuntimeError):
        env.step(np.zeros((1, 7)))


def test_bad_num_envs():
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="num_envs"):
            svmix.make_vec_env("figureeight1", num_envs=bad)


# -- termination, truncation, auto-reset ----------------------------------------------------
def test_collision_terminates_with_zero_reward():
    env = svmix.make_vec_env("figureeight2-v1", num_envs=2, seed=0, auto_reset=False,
                             human_noise_std=0.0)
    env.reset(seed=0)
    place_crossing_pair(env.kernel)
    env.kernel.v[1, [0, 7]] = 0.0  # env 1: nobody moves towards the crossing
    a = crossing_actions(2, 14)
    a[1] = -3.0
    for t in range(40):
        obs, state, reward, term, trunc, info = env.step(a)
        assert not term[1] and reward[1] >= 0
        if term[0]:
            break
    else:
        pytest.fail("no collision")
    assert info["collided"][0] and info["conflict"][0] and not trunc[0]
    assert reward[0] == 0.0
    assert info["reward_terms"]["speed"][0] > 0.0  # the term is there, the reward is cut
    assert info["episode_length"][0] == t + 1
    assert np.isnan(info["episode_utility"][1])
    assert np.isfinite(info["episode_utility"][0])


def test_truncated_at_horizon_and_auto_reset():
    H = 25
    env = svmix.make_vec_env("figureeight1", num_envs=2, seed=0, horizon_steps=H)
    obs0, state0, _ = env.reset(seed=0)
    rewards = []
    for t in range(1, H + 1):
        obs, state, reward, term, trunc, info = env.step(np.full((2, 7), 2.0))
        rewards.append(reward)
        assert not term.any()
        if t < H:
            assert not trunc.any() and np.all(np.isnan(info["episode_utility"]))
            assert np.all(info["t"] == t)
    assert trunc.all()
    # U = (1/L) sum_t r_t
    np.testing.assert_allclose(info["episode_utility"], np.sum(rewards, axis=0) / H, rtol=1e-12)
    assert np.all(info["episode_length"] == H)
    # the final observation of the finished episode vs the first of the new one
    assert "final_obs" in info and info["final_obs"].shape == obs.shape
    assert not np.allclose(info["final_obs"], obs)
    np.testing.assert_array_equal(obs, obs0)  # back at the start (positions, speed 0)
    np.testing.assert_array_equal(state, state0)
    assert np.all(env.kernel.v == 0.0) and np.all(env.kernel.time_s == 0.0)
    obs, state, reward, term, trunc, info = env.step(np.zeros((2, 7)))
    assert np.all(info["t"] == 1) and not trunc.any()


def test_auto_reset_only_finished_envs():
    env = svmix.make_vec_env("figureeight2-v1", num_envs=2, seed=0, human_noise_std=0.0)
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.full((2, 14), 1.0))
    place_crossing_pair(env.kernel)
    env.kernel.v[1] = 5.0
    env.kernel.x[1] = env.kernel._start  # env 1: driving along, clear of the crossing
    env.kernel._refresh()
    a = crossing_actions(2, 14)
    a[1] = 0.0
    for _ in range(40):
        obs, state, reward, term, trunc, info = env.step(a)
        if term[0]:
            break
    assert term[0] and not term[1]
    t1 = info["t"][1]
    assert info["episode_length"][0] == info["t"][0] > 30 and info["episode_length"][1] == 0
    assert np.all(env.kernel.v[0] == 0.0) and np.all(env.kernel.v[1] > 0.0)
    np.testing.assert_array_equal(env.kernel.x[0], env.kernel._start)
    np.testing.assert_array_equal(info["final_mask"], np.ones((2, 14), bool))
    assert info["final_obs"].shape == (2, 14, 9)
    *_, info = env.step(np.zeros((2, 14)))
    assert info["t"][0] == 1 and info["t"][1] == t1 + 1


def test_no_auto_reset_needs_reset():
    env = svmix.make_vec_env("figureeight1", num_envs=1, seed=0, horizon_steps=3,
                             auto_reset=False)
    env.reset()
    for _ in range(3):
        *_, trunc, info = env.step(None)
    assert trunc[0] and "final_obs" not in info
    with pytest.raises(RuntimeError):
        env.step(None)


# -- reward terms ---------------------------------------------------------------------------
def _speed_term(v, alive, vd=20.0):
    n = alive.sum(axis=1)
    cost = np.sqrt(np.sum(np.where(alive, (vd - v) ** 2, 0.0), axis=1))
    return np.maximum(vd * np.sqrt(n) - cost, 0.0) / (vd * np.sqrt(n) + EPS32)


def test_reward_terms_figure_eight():
    env = svmix.make_vec_env("figureeight1", num_envs=2, seed=0)
    env.reset(seed=0)
    for _ in range(80):
        obs, state, reward, term, trunc, info = env.step(np.full((2, 7), 1.0))
    k = env.kernel
    terms = info["reward_terms"]
    assert set(terms) == {"speed", "headway_penalty"}
    np.testing.assert_allclose(terms["speed"], _speed_term(k.v, k.alive), rtol=1e-12)
    np.testing.assert_array_equal(terms["headway_penalty"], 0.0)  # alpha = 0
    np.testing.assert_allclose(reward, terms["speed"] - terms["headway_penalty"])
    assert np.all(reward > 0)
    np.testing.assert_allclose(info["mean_speed"], k.v.mean(axis=1))


def test_speed_term_clipped_at_zero():
    env = svmix.make_vec_env("figureeight1", num_envs=1, seed=0)
    env.reset(seed=0)
    terms = mdp.reward_terms(env.kernel, np.zeros(1, bool))  # everybody at rest: cost = V_d
    assert terms["speed"][0] == pytest.approx(0.0, abs=1e-6)
    env.kernel.v[:] = 30.0  # |v - v_d| = 10 for all: (V_d - 10 sqrt(M)) / V_d = 0.5
    terms = mdp.reward_terms(env.kernel, np.zeros(1, bool))
    assert terms["speed"][0] == pytest.approx(0.5, rel=1e-6)
    env.kernel.v[:] = 45.0  # cost > V_d: clipped at 0
    terms = mdp.reward_terms(env.kernel, np.zeros(1, bool))
    assert terms["speed"][0] == 0.0
    assert mdp.reward_terms(env.kernel, np.ones(1, bool))["reward"][0] == 0.0


def test_reward_terms_merge_headway_penalty():
    env = svmix.make_vec_env("merge1-v1", num_envs=2, seed=0)
    env.reset(seed=0)
    for t in range(120):  # RL vehicles spread along the road, then all brake
        obs, state, reward, term, trunc, info = env.step(np.full((2, 13), 0.0 if t < 60 else -1.5))
    k = env.kernel
    terms = info["reward_terms"]
    np.testing.assert_allclose(terms["speed"], _speed_term(k.v, k.alive), rtol=1e-12)
    D = np.zeros(2)
    for b in range(2):
        for m in np.flatnonzero(k.alive[b]):
            ld = k.leader[b, m]
            if ld >= 0:
                D[b] += max(10.0 - np.linalg.norm(k.xy[b, ld] - k.xy[b, m]), 0.0)
    np.testing.assert_allclose(terms["headway_penalty"], 0.1 * D, rtol=1e-9, atol=1e-12)
    assert np.all(D > 0)  # braking RL vehicles bunch the traffic up
    np.testing.assert_allclose(reward, np.where(term, 0.0,
                                                terms["speed"] - terms["headway_penalty"]))


# -- graphs ---------------------------------------------------------------------------------
def test_agent_graph_mask_aware():
    mask = np.array([[True, False, True, True], [False, False, False, True]])
    g = mdp.agent_graph(mask)
    for b in range(2):
        for i in range(4):
            for j in range(4):
                assert g[b, i, j] == (mask[b, i] and mask[b, j] and i != j)
    assert not g[1].any()  # a lone agent has no edges


def test_agent_graph_in_merge_env():
    env = svmix.make_vec_env("merge1", num_envs=2, seed=0)
    env.reset(seed=0)
    seen_partial = False
    for _ in range(40):
        obs, state, reward, term, trunc, info = env.step(np.zeros((2, 13)))
        mask = env.kernel.agent_vehicle >= 0
        g = info["agent_graph"]
        assert not np.any(np.diagonal(g, axis1=1, axis2=2))
        np.testing.assert_array_equal(g, g.transpose(0, 2, 1))
        assert not g[~mask].any() and not g.transpose(0, 2, 1)[~mask].any()
        np.testing.assert_array_equal(g, mask[:, :, None] & mask[:, None, :] & ~np.eye(13, dtype=bool))
        seen_partial |= bool((mask.any(axis=1) & ~mask.all(axis=1)).any())
    assert seen_partial


@pytest.mark.parametrize("name,rng_m", [("figureeight1", 40.0), ("figureeight1", 100.0),
                                        ("merge1", 100.0)])
def test_v2v_graph_respects_comm_range(name, rng_m):
    env = svmix.make_vec_env(name, num_envs=2, seed=0, comm_range_m=rng_m)
    env.reset(seed=0)
    n = env.num_agents
    some_in = some_out = False
    for _ in range(60):
        *_, info = env.step(np.full((2, n), 0.5))
        k = env.kernel
        g = info["v2v_graph"]
        for b in range(2):
            for i in range(n):
                for j in range(n):
                    mi, mj = k.agent_vehicle[b, i], k.agent_vehicle[b, j]
                    if i == j or mi < 0 or mj < 0:
                        assert not g[b, i, j]
                        continue
                    d = np.hypot(*(k.xy[b, mi] - k.xy[b, mj]))
                    assert g[b, i, j] == (d <= rng_m), (b, i, j, d)
                    some_in |= d <= rng_m
                    some_out |= d > rng_m
    assert some_in and some_out


# -- relative observations ------------------------------------------------------------------
@pytest.mark.parametrize("name,s", [("figureeight1", 42), ("merge1", 65)])
def test_relative_obs_mode(name, s):
    env = svmix.make_vec_env(name, num_envs=2, seed=0, obs_mode="relative")
    obs, state, mask = env.reset(seed=0)
    n = env.num_agents
    assert obs.shape == (2, n, 5) and state.shape == (2, s)
    for _ in range(30):
        obs, state, *_ = env.step(np.full((2, n), 0.5))
    k = env.kernel
    mask = k.agent_vehicle >= 0
    assert mask.any()
    length = k.road.length
    for b in range(2):
        for j in np.flatnonzero(mask[b]):
            m = k.agent_vehicle[b, j]
            ld, fo = k.leader[b, m], k.follower[b, m]
            want = [k.v[b, m] / 30.0,
                    (k.v[b, ld] - k.v[b, m]) / 30.0 if ld >= 0 else 0.0,
                    k.gap[b, m] / length if ld >= 0 else 0.0,
                    (k.v[b, m] - k.v[b, fo]) / 30.0 if fo >= 0 else 0.0,
                    k.gap[b, fo] / length if fo >= 0 else 0.0]
            np.testing.assert_allclose(obs[b, j], np.clip(want, -1, 1), atol=1e-6)
    assert np.all(obs[~mask] == 0.0)


# -- import hygiene ---------------------------------------------------------------------------
def test_import_svmix_does_no_heavy_work():
    code = ("import sys, svmix; heavy = [m for m in ('torch', 'matplotlib', 'pettingzoo', "
            "'gymnasium', 'libsumo', 'traci', 'svmix.scenarios.figure_eight.kernel', 'svmix.scenarios.merge.kernel', "
            "'svmix.envs.vec') if m in sys.modules]; assert not heavy, heavy; "
            "svmix.get_scenario('merge1'); assert 'torch' not in sys.modules")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


# -- Gymnasium spaces, partial reset, action semantics -----------------------------------------
@pytest.mark.parametrize("name,n,s,lo", [("figureeight1", 7, 42, -3.0), ("merge1", 13, 117, -1.5)])
def test_vec_spaces(name, n, s, lo):
    B = 2
    env = svmix.make_vec_env(name, num_envs=B, seed=0)
    assert env.observation_space.shape == (B, n, 9) and env.state_space.shape == (B, s)
    assert env.action_space.shape == (B, n) and env.action_space.low.min() == lo
    assert env.single_observation_space.shape == (n, 9)
    assert env.single_state_space.shape == (s,) and env.single_action_space.shape == (n,)
    obs, state, mask = env.reset(seed=0)
    assert env.observation_space.contains(obs) and env.state_space.contains(state)
    for _ in range(5):
        obs, state, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and env.state_space.contains(state)


def test_out_of_range_actions_are_clipped():
    envs = [svmix.make_vec_env("figureeight1", num_envs=1, seed=0) for _ in range(2)]
    for e in envs:
        e.reset(seed=0)
    for _ in range(20):
        a, _, r_a, *_ = envs[0].step(np.full((1, 7), 3.0))
        b, _, r_b, *_ = envs[1].step(np.full((1, 7), 50.0))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(r_a, r_b)


def test_non_numeric_actions_raise():
    env = svmix.make_vec_env("figureeight1", num_envs=1, seed=0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not a numeric array"):
        env.step({"agent_0": 1.0})


def test_partial_reset():
    env = svmix.make_vec_env("figureeight1", num_envs=3, seed=0, auto_reset=False)
    obs0, *_ = env.reset(seed=0)
    for _ in range(10):
        obs, *_, info = env.step(np.full((3, 7), 1.0))
    obs, state, mask = env.reset(envs=np.array([False, True, False]))
    np.testing.assert_array_equal(obs[1], obs0[1])
    assert not np.allclose(obs[0], obs0[0]) and not np.allclose(obs[2], obs0[2])
    *_, info = env.step(np.zeros((3, 7)))
    np.testing.assert_array_equal(info["t"], [11, 1, 11])
    with pytest.raises(ValueError, match="mask"):
        env.reset(envs=np.array([True, False]))
