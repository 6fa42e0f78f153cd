"""The training-only collision penalty: the learner's segments hold Flow's reward less C at a
collision's step, in a solo round and in a population round alike; what a run records (the
episode return, tests, U) stays Flow's reward."""

from __future__ import annotations

import numpy as np
import pytest

from svmix.algos import rollout
from svmix.algos.population import PopulationLearner, population_round
from svmix.algos.presets import resolve
from svmix.algos.registry import LearnerConfig
from svmix.experiments import population as pop
from svmix.experiments.protocol import ProtocolConfig

C = 7.5
SEEDS = (0, 1)


def test_learner_rewards_subtract_the_penalty_at_collisions_only():
    reward = np.array([0.4, 0.0, 0.3])
    term = np.array([False, True, False])
    got = rollout.learner_rewards(reward, term, LearnerConfig(collision_penalty=C))
    np.testing.assert_array_equal(got, [0.4, -C, 0.3])
    same = rollout.learner_rewards(reward, term, LearnerConfig())
    np.testing.assert_array_equal(same, reward)


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_a_bad_penalty_is_refused_by_name(value):
    with pytest.raises(ValueError, match="collision_penalty"):
        LearnerConfig(collision_penalty=value)


def _build(seed):
    """A run that collides within a short round: the figure eight's RL car unprotected at the
    junction, driven by a wide Gaussian policy (sigma = e^1.5 m/s^2)."""
    pc = ProtocolConfig(scenario="figureeight1", algo="qmix", seed=seed, horizon=400,
                        num_envs=3, scenario_overrides={"rl_protected": False})
    lc = resolve("paper", "qmix", {"batch_size": 64, "log_std_init": 1.5,
                                   "collision_penalty": C})
    env, _, policy, gen = pop.build_member(pc, lc)
    return env, policy, gen


def _spy(monkeypatch, envs):
    """Record, per env, what it returned (reward, terminated, valid) and what the learner's
    buffer stored, in step order."""
    seen = {id(e): [] for e in envs}
    stored = []
    for env in envs:
        step = env.step

        def spy_step(a, _step=step, _env=env):
            out = _step(a)
            seen[id(_env)].append((out[2].copy(), out[3].copy()))
            return out

        monkeypatch.setattr(env, "step", spy_step)
    add = rollout._Buffer.add

    def spy_add(self, **arrays):
        stored.append((arrays["rewards"].copy(), arrays["terminated"].copy(),
                       arrays["valid"].copy()))
        return add(self, **arrays)

    monkeypatch.setattr(rollout._Buffer, "add", spy_add)
    return seen, stored


def _check(returned, stored):
    assert len(returned) == len(stored)
    collisions = 0
    for (r_env, t_env), (r_seg, t_seg, valid) in zip(returned, stored):
        np.testing.assert_array_equal(t_env, t_seg)
        np.testing.assert_allclose(r_seg, r_env - C * t_env, rtol=0, atol=0)
        collisions += int((t_env & valid).sum())
    return collisions


def test_a_solo_round_trains_on_the_penalised_reward_and_reports_flows(monkeypatch):
    env, policy, _ = _build(0)
    seen, stored = _spy(monkeypatch, [env])
    episodes, _, _ = rollout.train_round(policy, env)
    returned = seen[id(env)]
    assert _check(returned, stored) > 0, "no collision in the round: the test saw nothing"
    # The episode returns are Flow's: the env's rewards summed while each episode ran.
    active = np.ones(env.num_envs, bool)
    ret = np.zeros(env.num_envs)
    for r, t in returned:
        ret += np.where(active, r, 0.0)
        active &= ~t
        if not active.any():
            break
    ended = [e for e in episodes if e["collided"]]
    assert ended
    for b, e in enumerate(episodes):
        if e["collided"]:
            assert e["return"] == pytest.approx(ret[b], abs=1e-9)
            assert e["return"] >= 0.0  # no -C in it


def test_a_population_round_stores_what_its_solo_runs_store(monkeypatch):
    built = [_build(s) for s in SEEDS]
    L = PopulationLearner([b[1] for b in built], [b[2] for b in built])
    envs = {k: b[0] for k, b in enumerate(built)}
    seen, stored = _spy(monkeypatch, list(envs.values()))
    population_round(L, envs, list(range(len(SEEDS))))
    # The members step in turn: split the buffer rows back by member.
    per_member = [seen[id(envs[k])] for k in range(len(SEEDS))]
    order = []
    counts = [len(p) for p in per_member]
    i = [0] * len(SEEDS)
    while any(i[k] < counts[k] for k in range(len(SEEDS))):
        for k in range(len(SEEDS)):
            if i[k] < counts[k]:
                order.append((k, i[k]))
                i[k] += 1
    assert len(order) == len(stored)
    collisions = 0
    for k in range(len(SEEDS)):
        rows = [stored[n] for n, (m, _) in enumerate(order) if m == k]
        collisions += _check(per_member[k], rows)
    assert collisions > 0, "no collision in the round: the test saw nothing"
