"""The Stable-Baselines3 adapter (svmix[sb3]): SB3's VecEnv contract and a short PPO run."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3",
                    reason="Stable-Baselines3 is not installed: pip install 'svmix[sb3]'")

import svmix  # noqa: E402
from svmix.adapters.sb3 import SB3VecEnv, evaluate_utility  # noqa: E402


@pytest.mark.parametrize("name,n", [("figureeight1", 7), ("merge1", 13)])
def test_sub_env_per_agent_slot_and_truncation(name, n):
    H = 15
    env = SB3VecEnv(name, num_envs=2, seed=0, horizon_steps=H)
    assert env.num_envs == 2 * n and env.observation_space.shape == (9,)
    assert env.action_space.shape == (1,)
    ref = svmix.make_vec_env(name, num_envs=2, seed=0, horizon_steps=H)
    obs = env.reset()
    want, _, _ = ref.reset()
    np.testing.assert_array_equal(obs, want.reshape(2 * n, 9))
    ret = np.zeros(2)
    for t in range(1, H + 1):
        a = np.full((2 * n, 1), 0.5, np.float32)
        obs, rew, done, infos = env.step(a)
        w_obs, _, w_rew, _, _, w_info = ref.step(a.reshape(2, n))
        ret += w_rew
        np.testing.assert_array_equal(rew, np.repeat(w_rew, n).astype(np.float32))
        np.testing.assert_array_equal(obs, w_obs.reshape(2 * n, 9))
        if t < H:
            assert not done.any() and all(i == {} for i in infos)
    assert done.all()
    for j, info in enumerate(infos):
        b, i = divmod(j, n)
        assert info["TimeLimit.truncated"] is True and info["collided"] is False
        np.testing.assert_array_equal(info["terminal_observation"], w_info["final_obs"][b, i])
        assert info["episode"]["l"] == H and info["episode"]["r"] == pytest.approx(ret[b])
        assert info["episode_utility"] == pytest.approx(ret[b] / H)


def test_collision_is_not_truncation():
    from conftest import crossing_actions, place_crossing_pair
    env = SB3VecEnv("figureeight2-v1", num_envs=1, seed=0, human_noise_std=0.0)
    env.reset()
    place_crossing_pair(env.env.kernel)
    a = crossing_actions(1, 14).reshape(14, 1)
    for _ in range(40):
        _, rew, done, infos = env.step(a)
        if done.any():
            break
    assert done.all() and infos[0]["collided"] and infos[0]["TimeLimit.truncated"] is False
    assert rew[0] == 0.0


def test_seed_takes_effect_at_reset():
    def rollout(seed):
        env = SB3VecEnv("figureeight1", num_envs=1)
        assert env.seed(seed)[0] == seed
        env.reset()
        return np.stack([env.step(np.zeros((7, 1)))[0] for _ in range(60)])
    np.testing.assert_array_equal(rollout(3), rollout(3))
    assert not np.array_equal(rollout(3), rollout(4))  # human-driver noise differs


def test_bad_actions_and_attributes():
    env = SB3VecEnv("figureeight1", num_envs=1)
    env.reset()
    with pytest.raises(ValueError, match=r"\(7, 1\)"):
        env.step(np.zeros((6, 1)))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full((7, 1), np.nan))
    assert env.get_attr("render_mode") == [None] * 7
    assert env.get_attr("horizon", [0, 1]) == [1500, 1500]
    assert env.env_is_wrapped(object) == [False] * 7
    with pytest.raises(AttributeError, match="share one svmix VecEnv"):
        env.set_attr("horizon", 3)
    with pytest.raises(ValueError, match="auto_reset=True"):
        SB3VecEnv(svmix.make_vec_env("figureeight1", auto_reset=False))


def test_ppo_trains_and_its_test_utility_is_recorded(record_property):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    H = 200
    env = SB3VecEnv("figureeight1", num_envs=1, horizon_steps=H)
    model = PPO("MlpPolicy", env, seed=0, n_steps=128, batch_size=128, n_epochs=2,
                device="cpu")
    model.learn(total_timesteps=2000 * env.num_agents)
    assert model.num_timesteps >= 2000 * 7
    episodes = model.num_timesteps // 7 // H
    assert len(model.ep_info_buffer) == min(100, 7 * episodes)  # SB3's logger saw them all
    recs = evaluate_utility(model, "figureeight1", episodes=2, seed=123, horizon_steps=H)
    idm = evaluate_utility(None, "figureeight1", episodes=2, seed=123, horizon_steps=H)
    u = [r["utility"] for r in recs]
    record_property("sb3_ppo_test_utility", u)
    record_property("idm_test_utility", [r["utility"] for r in idm])
    print(f"SB3 PPO test U after 2000 env steps: {u} (IDM {[r['utility'] for r in idm]})")
    assert len(u) == 2 and all(np.isfinite(u)) and all(r["length"] > 0 for r in recs)
    # the same model on the same seeds gives the same U (deterministic test episodes)
    again = evaluate_utility(model, "figureeight1", episodes=2, seed=123, horizon_steps=H)
    assert [r["utility"] for r in again] == u


def test_the_documented_example_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parent.parent / "examples" / "sb3_ppo_figureeight.py"
    out = subprocess.run([sys.executable, str(script), "--env-steps", "64", "--horizon", "50",
                          "--n-steps", "64", "--save", str(tmp_path / "model.zip")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "IDM baseline U = " in out.stdout and "PPO after 64 env steps: U = " in out.stdout
    assert (tmp_path / "model.zip").exists()
