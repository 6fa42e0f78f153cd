"""The PettingZoo adapter as the ecosystem uses it: render, close, infos, warnings, SuperSuit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import svmix
from svmix.envs.pettingzoo import INFO_KEYS

SCENARIOS = [("figureeight1", 7), ("merge1", 13)]


@pytest.mark.parametrize("name,n", SCENARIOS)
def test_render_rgb_array(name, n):
    env = svmix.parallel_env(name, render_mode="rgb_array", horizon_steps=10)
    assert env.render_mode == "rgb_array" and env.metadata["render_modes"] == ["rgb_array"]
    env.reset(seed=0)
    f0 = env.render()
    assert f0.ndim == 3 and f0.shape[2] == 3 and f0.dtype == np.uint8
    for _ in range(5):
        env.step({a: np.array([1.0]) for a in env.agents})
    f1 = env.render()
    assert f1.shape == f0.shape and np.any(f1 != f0)  # the vehicles moved
    env.close()


def test_render_without_mode_warns_and_bad_mode_raises():
    env = svmix.parallel_env("figureeight1")
    assert env.render_mode is None
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    with pytest.raises(ValueError, match="render_mode='human'"):
        svmix.parallel_env("figureeight1", render_mode="human")


def test_closed_state():
    env = svmix.parallel_env("figureeight1")
    env.reset(seed=0)
    assert not env.closed
    env.close()
    env.close()  # twice is fine
    assert env.closed and env.agents == []
    for call in (lambda: env.reset(seed=0), lambda: env.step({}), env.render):
        with pytest.raises(RuntimeError, match="closed"):
            call()


@pytest.mark.parametrize("name,n", SCENARIOS)
def test_flat_infos_same_keys_and_episode_figures(name, n):
    H = 12
    env = svmix.parallel_env(name, horizon_steps=H)
    _, infos = env.reset(seed=0)
    assert set(infos) == set(env.possible_agents)
    rewards = []
    seen = [infos]
    while env.agents:
        acts = {a: np.array([0.5], np.float32) for a in env.agents}
        _, rew, term, trunc, infos = env.step(acts)
        rewards.append(rew["agent_0"])
        seen.append(infos)
    for step_infos in seen:
        for info in step_infos.values():
            assert tuple(info) == INFO_KEYS
            assert all(np.isscalar(v) for v in info.values()), info
    for step_infos in seen[:-1]:
        assert step_infos["agent_0"]["episode_length"] == 0
    last = seen[-1]["agent_0"]
    assert last["episode_length"] == H == last["t"]
    assert last["episode_utility"] == pytest.approx(sum(rewards) / H, rel=1e-12)
    assert last["episode_mean_speed"] > 0
    assert len({r for r in rewards}) > 1
    # the latest episode's figures survive the next reset
    _, infos = env.reset(seed=1)
    assert infos["agent_0"]["episode_length"] == 0
    assert infos["agent_0"]["last_episode_utility"] == last["episode_utility"]
    assert infos["agent_0"]["last_episode_length"] == H


def test_every_agent_gets_the_team_reward_and_empty_slots_are_inactive():
    env = svmix.parallel_env("merge1", horizon_steps=40)
    env.reset(seed=0)
    seen_inactive = False
    for _ in range(40):
        obs, rew, _, _, infos = env.step({a: np.zeros(1) for a in env.agents})
        assert len(set(rew.values())) == 1
        for a in env.possible_agents:
            if not infos[a]["active"]:
                seen_inactive = True
                assert np.all(obs[a] == 0.0)
    assert seen_inactive


@pytest.mark.parametrize("name,n", SCENARIOS)
def test_warns_once_for_clipped_and_missing_actions(name, n):
    env = svmix.parallel_env(name, horizon_steps=30)
    env.reset(seed=0)
    for _ in range(10):  # merge: let a few RL vehicles in
        env.step({a: np.zeros(1) for a in env.agents})
    hi = env.action_space("agent_0").high[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            env.step({a: np.array([hi + 1.0]) for a in env.agents})
        for _ in range(3):
            env.step({})
    msgs = [str(w.message) for w in caught]
    assert sum("clipped" in m for m in msgs) == 1, msgs
    assert sum("no action for active agents" in m for m in msgs) == 1, msgs
    # no warning for in-range actions of every agent
    env2 = svmix.parallel_env(name, horizon_steps=30)
    env2.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(5):
            env2.step({a: np.array([hi]) for a in env2.agents})


def test_bad_action_value_is_one_line_error():
    env = svmix.parallel_env("figureeight1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="agent_0 is not a number"):
        env.step({"agent_0": "fast"})


@pytest.mark.parametrize("name,n", SCENARIOS)
def test_supersuit_vec_env_recipe(name, n):
    """The standard recipe, no workaround: PettingZoo -> SuperSuit -> SB3 vector env, past
    several episode ends (no black_death needed: the agents never change)."""
    ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed: pip install "
                             "'svmix[sb3]'")
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is not installed: "
                        "pip install 'svmix[sb3]'")
    H = 20
    env = svmix.parallel_env(name, horizon_steps=H)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=0, base_class="stable_baselines3")
    assert venv.num_envs == 2 * n
    obs = venv.reset()
    assert obs.shape == (2 * n, 9)
    ends = 0
    for t in range(1, 3 * H + 1):
        obs, rew, done, infos = venv.step(np.zeros((venv.num_envs, 1), np.float32))
        assert obs.shape == (2 * n, 9) and rew.shape == (2 * n,)
        assert done.all() == (t % H == 0) and (done.any() == done.all())
        if done.all():
            ends += 1
            assert all("terminal_observation" in i for i in infos)
            assert all(i["last_episode_length"] == H for i in infos)
            assert all(np.isfinite(i["last_episode_utility"]) for i in infos)
    assert ends == 3
    venv.close()


def test_black_death_unnecessary_agents_never_change():
    env = svmix.parallel_env("merge1", horizon_steps=15)
    env.reset(seed=0)
    while env.agents:
        assert env.agents == env.possible_agents
        env.step({a: np.zeros(1) for a in env.agents})
