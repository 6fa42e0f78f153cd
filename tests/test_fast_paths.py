"""The compiled figure-eight paths against their definitions: VecEnv's observations, state,
reward terms and graphs against the generic functions of svmix.envs.mdp, and the threaded
kernel step against the serial one."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.envs import mdp
from svmix.sim import threads
from svmix.backends import make_kernel


def _assert_matches_generic(k, obs, state, reward, info):
    """A VecEnv step's outputs against the generic functions on the kernel's state; returns
    the generic reward terms and graphs."""
    feats = mdp.vehicle_features(k)
    g_obs = mdp.observations(k, feats)
    mask = k.agent_vehicle >= 0
    g_terms = mdp.reward_terms(k, info["collided"])
    g_agent, g_v2v = mdp.agent_graph(mask), mdp.v2v_graph(k, mask)
    np.testing.assert_array_equal(obs, g_obs)
    np.testing.assert_array_equal(state, mdp.global_state(k, g_obs, feats))
    np.testing.assert_allclose(reward, g_terms["reward"], rtol=0, atol=1e-12)
    for name in ("speed", "headway_penalty"):
        np.testing.assert_allclose(info["reward_terms"][name], g_terms[name], rtol=0,
                                   atol=1e-12)
    np.testing.assert_array_equal(info["agent_graph"], g_agent)
    np.testing.assert_array_equal(info["v2v_graph"], g_v2v)
    return g_terms, g_agent, g_v2v


@pytest.fixture
def split_small_batches(monkeypatch):
    """Split steps over 2 threads from 2 envs on (whatever the machine's cores)."""
    monkeypatch.setattr(threads, "MIN_SLOTS", 2)
    monkeypatch.setattr(threads, "num_threads", lambda: 2)


# Per scenario: overrides that make every term of the reward and both kinds of V2V entries
# appear (the penalty on, a short range), the action bound, the steps, and how many to skip
# first (the merge road starts empty).
_OUTPUT_CASES = {
    "figureeight1": (dict(reward="distance", desired_gap_m=30.0, comm_range_m=60.0), 3.0, 120,
                     0),
    "merge1": (dict(reward="distance", desired_gap_m=40.0, comm_range_m=80.0), 1.5, 300, 100),
    # Flow's reward: its time-headway penalty is rare under the IDM cap (a capped RL car
    # keeps about IDM's gap); a longer headway time makes it appear
    "merge1-flow": (dict(headway_time_s=3.0, comm_range_m=80.0), 1.5, 300, 100),
}


# "split" runs the step and the outputs over two threads
@pytest.mark.parametrize("name,num_envs,split", [
    ("figureeight1", 1, False), ("figureeight1", 5, False), ("figureeight1", 7, True),
    ("merge1", 1, False), ("merge1", 4, False), ("merge1", 5, True),
    ("merge1-flow", 1, False), ("merge1-flow", 4, False)])
def test_outputs_match_generic_functions(name, num_envs, split, request):
    if split:
        request.getfixturevalue("split_small_batches")
    overrides, bound, steps, skip = _OUTPUT_CASES[name]
    env = svmix.make_vec_env(name.removesuffix("-flow"), num_envs=num_envs, seed=1,
                             penalty_coef=0.1, **overrides)
    env.reset(seed=1)
    assert env.kernel._split == split
    rng = np.random.default_rng(0)
    seen_penalty = seen_edge = seen_no_edge = False
    for t in range(steps):
        a = rng.uniform(-bound, bound, (num_envs, env.num_agents))
        obs, state, reward, term, trunc, info = env.step(a)
        if t < skip or info.get("final_obs") is not None:
            continue  # an env restarted: the kernel holds the new episode
        k = env.kernel
        g_terms, g_agent, g_v2v = _assert_matches_generic(k, obs, state, reward, info)
        n = k.alive.sum(axis=1)
        np.testing.assert_array_equal(info["num_vehicles"], n)
        np.testing.assert_allclose(info["mean_speed"],
                                   np.where(k.alive, k.v, 0.0).sum(axis=1) / n, atol=1e-12)
        seen_penalty |= bool(np.any(g_terms["headway_penalty"] > 0))
        seen_edge |= bool(g_v2v.any())
        seen_no_edge |= bool((~g_v2v & g_agent).any())
    assert seen_penalty and seen_edge and seen_no_edge


@pytest.mark.parametrize("name", ["figureeight1", "merge1"])
def test_threaded_kernel_step_equals_serial(split_small_batches, name):
    """Same seed, same commands: the step split over threads equals the serial one, through
    human-driven steps and a partial reset too."""
    sc = svmix.get_scenario(name)
    B = 5
    a, b = make_kernel(sc, B, seed=4), make_kernel(sc, B, seed=4)
    assert a._split
    b._split = False
    rng = np.random.default_rng(3)
    for t in range(300):
        cmd = None if t % 7 == 0 else rng.uniform(-3.0, 3.0, (B, sc.num_agents))
        ea, eb = a.step(cmd), b.step(cmd)
        state = ("time_in_junction",) if name.startswith("figureeight") else ("committed",)
        for field in ("x", "v", "alive", "agent_vehicle") + state:
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        for field in ("collided", "inserted", "exited", "waiting"):
            np.testing.assert_array_equal(getattr(ea, field), getattr(eb, field),
                                          err_msg=field)
        if t == 200:
            mask = np.array([True, False, True, False, False])
            a.reset(mask)
            b.reset(mask)
    assert float(a.v.sum()) > 0


def test_actions_array_not_modified_and_outputs_fresh():
    """The step must neither write into the caller's actions nor hand out arrays that a later
    step overwrites (rollout buffers keep them)."""
    env = svmix.make_vec_env("figureeight1", num_envs=2, seed=0)
    env.reset(seed=0)
    a = np.full((2, 7), 5.0)  # beyond the bounds: clipped inside, not in place
    obs1, state1, r1, *_ = env.step(a)
    keep = obs1.copy(), state1.copy(), r1.copy()
    for _ in range(5):
        env.step(a)
    np.testing.assert_array_equal(a, 5.0)
    for before, now in zip(keep, (obs1, state1, r1)):
        np.testing.assert_array_equal(before, now)


def test_kernel_rejects_wrong_command_shape():
    from svmix.scenarios.figure_eight.kernel import FigureEightKernel
    k = FigureEightKernel(svmix.get_scenario("figureeight1"), 2, seed=0)
    with pytest.raises(ValueError, match=r"expected \(num_envs, num_agents\) = \(2, 7\)"):
        k.step(np.zeros((2, 6)))
