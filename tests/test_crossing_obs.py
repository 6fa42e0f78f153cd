"""The figure eight's `crossing` observation: the paper's, plus the agent's foe at its next
crossing (svmix.envs.mdp.crossing_foe)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import svmix
from svmix.cli import main
from svmix.envs import mdp
from svmix.registry import get_scenario


def test_it_is_the_papers_observation_with_three_more_columns():
    paper = svmix.make_vec_env("figureeight1", num_envs=2, seed=3)
    crossing = svmix.make_vec_env("figureeight1", num_envs=2, seed=3, obs_mode="crossing")
    assert (paper.obs_dim, crossing.obs_dim) == (9, 12)
    a, sa, _ = paper.reset(seed=3)
    b, sb, _ = crossing.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):  # the observation does not change the dynamics
        np.testing.assert_array_equal(b[..., :9], a)
        np.testing.assert_array_equal(sb, sa)
        act = rng.uniform(-3, 3, (2, 7))
        a, sa, *_ = paper.step(act)
        b, sb, *_ = crossing.step(act)
    # the last three columns are (v, x, y) of the foe the kernel names
    k = crossing.kernel
    feats = mdp.vehicle_features(k)
    foe = mdp.crossing_foe(k)
    for e in range(2):
        for i in range(7):
            np.testing.assert_allclose(b[e, i, 9:], np.clip(feats[e, foe[e, i]], -1, 1),
                                       rtol=0, atol=1e-6)


def test_the_foe_is_the_vehicle_that_reaches_the_crossing_with_the_agent():
    env = svmix.make_vec_env("figureeight1", num_envs=1, seed=0)
    env.reset(seed=0)
    k = env.kernel
    _, major, minor = k.road.crossing_zone(k.scenario)
    L = k.road.length
    me = int(k.agent_vehicle[0, 0])  # the first RL car
    human = 4
    assert k.is_rl[0, me] and not k.is_rl[0, human]
    # everyone parked on the upper ring, 7 m apart, far from both approaches; then the agent
    # 4 m before the westbound approach and the human 4.5 m before the northbound one
    x = major + 60.0 + 7.0 * np.arange(k.num_slots)
    x[me], x[human] = minor - 4.0, major - 4.5
    k.x[0] = x % L
    k._refresh()
    foe = mdp.crossing_foe(k)
    assert foe[0, 0] == human
    assert (foe[0] != k.agent_vehicle[0]).all() and (foe[0] >= 0).all()
    # the human moved 100 m past the crossing: another vehicle is the foe
    k.x[0, human] = (major + 100.0) % L
    k._refresh()
    assert mdp.crossing_foe(k)[0, 0] != human


def test_the_merge_refuses_it_by_name():
    with pytest.raises(ValueError, match="obs_mode.*no crossing"):
        get_scenario("merge1", obs_mode="crossing")


def test_a_population_trains_on_it_from_the_cli(tmp_path, capsys):
    rc = main(["train", "--algo", "qmix", "--seeds", "0,1", "--episodes", "1", "--horizon", "30",
               "--set", "obs_mode=crossing", "--runs-dir", str(tmp_path), "--no-progress",
               "--json"])
    assert rc == 0, capsys.readouterr().err
    json.loads(capsys.readouterr().out)
    cfg = (tmp_path / "figureeight1-v2" / "qmix" / "seed0" / "config.yaml").read_text()
    assert "obs_mode: crossing" in cfg and "obs_dim: 12" in cfg


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "separate-calls"])
def test_the_compiled_path_returns_what_the_generic_functions_return(fused):
    """Random, partly clipped commands through an unprotected crossing (so that episodes end
    by collisions, and by a short horizon, and auto-reset): the fast path, fused or not, and
    the generic MDP functions of svmix.envs.mdp give the same outputs: bit for bit, but for
    the reward's sum of squares, summed in another order (as for the paper's observation)."""
    num_envs = 3
    kw = dict(num_envs=num_envs, seed=5, obs_mode="crossing", rl_protected=False,
              horizon_steps=120, auto_reset=True)
    fast = svmix.make_vec_env("figureeight1", **kw)
    assert fast._fast is not None and fast._fused is not None
    if not fused:
        fast._fused = None  # VecEnv.step's separate calls (large B, split over threads)
    generic = svmix.make_vec_env("figureeight1", **kw)
    generic._fast = generic._fused = None
    got = [e.reset(seed=5) for e in (fast, generic)]
    np.testing.assert_array_equal(got[0][0], got[1][0])
    rng = np.random.default_rng(1)
    ended = collided = 0
    for _ in range(400):
        act = rng.normal(0.0, 4.0, (num_envs, 7))
        a, b = fast.step(act), generic.step(act)
        for x, y in zip(a[:2] + a[3:5], b[:2] + b[3:5]):  # obs, state, term., trunc.
            np.testing.assert_array_equal(x, y)
        np.testing.assert_allclose(a[2], b[2], rtol=1e-12, atol=0)
        assert a[0].dtype == np.float32 and a[0].shape == (num_envs, 7, 12)
        if "final_obs" in a[5]:
            np.testing.assert_array_equal(a[5]["final_obs"], b[5]["final_obs"])
        ended += int((a[3] | a[4]).sum())
        collided += int(a[3].sum())
    assert ended > collided > 0  # both kinds of episode end were exercised
