"""The TorchRL adapter (svmix[torchrl]): batched specs, check_env_specs, rollouts, resets."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl",
                    reason="TorchRL is not installed: pip install 'svmix[torchrl]'")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import svmix  # noqa: E402
from svmix.adapters.torchrl import SvmixTorchRLEnv  # noqa: E402


@pytest.mark.parametrize("name,n,s", [("figureeight1", 7, 42), ("merge1", 13, 117)])
def test_check_env_specs_and_rollout(name, n, s):
    B, H = 3, 20
    env = SvmixTorchRLEnv(name, num_envs=B, seed=0, horizon_steps=H)
    assert env.batch_size == torch.Size([B])
    assert env.full_action_spec["agents", "action"].shape == (B, n, 1)
    assert env.full_observation_spec["agents", "observation"].shape == (B, n, 9)
    assert env.full_observation_spec["state"].shape == (B, s)
    check_env_specs(env)
    td = env.rollout(2 * H + 5, break_when_any_done=False)
    assert td.batch_size == torch.Size([B, 2 * H + 5])
    done = td["next", "done"][..., 0]
    assert done[:, H - 1].all() and done[:, 2 * H - 1].all() and done.sum() == 2 * B
    assert td["next", "truncated"][..., 0].equal(done) and not td["next", "terminated"].any()
    # U of each episode = (1/L) sum of its rewards; the same reward for every agent
    r = td["next", "agents", "reward"]
    assert (r == r[:, :, :1]).all()
    want = r[:, :H, 0, 0].sum(1) / H
    torch.testing.assert_close(td["next", "episode_utility"][:, H - 1, 0], want)
    assert (td["next", "episode_length"][:, H - 1] == H).all()
    assert (td["next", "episode_utility"][~done] == 0).all()
    # after the end, the rollout goes on from a reset, not from the final observation
    o = td["agents", "observation"]
    assert not torch.equal(o[:, H], td["next", "agents", "observation"][:, H - 1])
    if name == "figureeight1":  # fixed start: the new episode starts where the first did
        torch.testing.assert_close(o[:, H], o[:, 0])
    mask = td["next", "agents", "mask"]
    obs = td["next", "agents", "observation"]
    assert (obs[~mask] == 0).all()
    if name == "merge1":
        assert mask.any() and not mask.all()
    env.close()


def test_matches_the_vec_env():
    env = SvmixTorchRLEnv("merge1", num_envs=2, seed=5)
    ref = svmix.make_vec_env("merge1", num_envs=2, seed=5)
    td = env.reset()
    obs, state, mask = ref.reset()
    np.testing.assert_array_equal(td["agents", "observation"].numpy(), obs)
    for _ in range(30):
        a = torch.full((2, 13, 1), 0.7)
        td["agents", "action"] = a
        out = env.step(td)["next"]
        obs, state, reward, *_ = ref.step(a.numpy())
        np.testing.assert_array_equal(out["agents", "observation"].numpy(), obs)
        np.testing.assert_array_equal(out["state"].numpy(), state)
        np.testing.assert_allclose(out["agents", "reward"][:, 0, 0].numpy(),
                                   reward.astype(np.float32))
        td = out


def test_partial_reset_restarts_only_flagged_envs():
    env = SvmixTorchRLEnv("figureeight1", num_envs=3, seed=0)
    first = env.reset()
    td = first.clone()
    for _ in range(10):
        td["agents", "action"] = torch.ones(3, 7, 1)
        td = env.step(td)["next"]
    td["_reset"] = torch.tensor([[False], [True], [False]])
    out = env.reset(td)
    obs = out["agents", "observation"]
    torch.testing.assert_close(obs[1], first["agents", "observation"][1])
    torch.testing.assert_close(obs[0], td["agents", "observation"][0])
    assert list(env.env.kernel.time_s) == pytest.approx([1.0, 0.0, 1.0])


def test_set_seed_reproducible():
    def run(seed):
        env = SvmixTorchRLEnv("figureeight1", num_envs=1)
        env.set_seed(seed)
        def still(td):
            return td.set(("agents", "action"), torch.zeros(1, 7, 1))
        return env.rollout(50, policy=still)["next", "agents", "observation"]
    torch.testing.assert_close(run(1), run(1))
    assert not torch.equal(run(1), run(2))


def test_random_policy_actions_are_in_spec():
    env = SvmixTorchRLEnv("merge1", num_envs=2, seed=0)
    td = env.rand_step(env.reset())
    a = td["agents", "action"]
    assert a.shape == (2, 13, 1) and (a.abs() <= 1.5).all()
    assert isinstance(td["next"], TensorDict) and td["next", "agents", "reward"].shape == (2, 13, 1)
