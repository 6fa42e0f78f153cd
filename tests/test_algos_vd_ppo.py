"""The value-decomposition PPO learner: segment returns/advantages by hand, mask invariance,
one update's plumbing."""

import numpy as np
import pytest
import torch

import svmix
from svmix.algos.rollout import train_round
from svmix.algos.vd_ppo import VDPPO, VDPPOConfig, Segment, bootstrap_rows, segment_returns


def _seg(rewards, terminated, truncated, valid=None, n=2, d=3, s=4):
    """A (T,1) segment with the given flags; observations random (values are supplied)."""
    r = torch.tensor(rewards, dtype=torch.float32)[:, None]
    t = r.shape[0]
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(t, 1, n, d, generator=g)
    st = torch.randn(t, 1, s, generator=g)
    m = torch.ones(t, 1, n, dtype=torch.bool)
    return Segment(obs=obs, state=st, mask=m, actions=torch.zeros(t, 1, n),
                   logp=torch.zeros(t, 1, n), rewards=r,
                   terminated=torch.tensor(terminated, dtype=torch.bool)[:, None],
                   truncated=torch.tensor(truncated, dtype=torch.bool)[:, None],
                   next_obs=obs.clone(), next_state=st.clone(), next_mask=m.clone(),
                   valid=None if valid is None else torch.tensor(valid)[:, None])


def test_segment_cut_by_batch_bootstraps_last_value():
    # gamma 0.5, r = [1, 2, 3], no episode end: G2 = 3 + 0.5*V(o_4) with V = 4 -> 5;
    # G1 = 2 + 0.5*5 = 4.5; G0 = 1 + 0.5*4.5 = 3.25. Only the last row is read.
    seg = _seg([1, 2, 3], [0, 0, 0], [0, 0, 0])
    assert bootstrap_rows(seg, False).squeeze(1).tolist() == [False, False, True]
    nv = torch.tensor([[99.0], [-99.0], [4.0]])
    g = segment_returns(seg, nv, 0.5, bootstrap_truncation=False)
    assert torch.allclose(g.squeeze(1), torch.tensor([3.25, 4.5, 5.0]))
    # A = G - V_tot(o_j), e.g. V_tot = [1, 1, 1] -> [2.25, 3.5, 4]
    assert torch.allclose((g - 1.0).squeeze(1), torch.tensor([2.25, 3.5, 4.0]))


def test_horizon_is_done_in_paper_mode_and_bootstraps_in_option():
    seg = _seg([1, 2, 3], [0, 0, 0], [0, 0, 1])
    nv = torch.tensor([[0.0], [0.0], [4.0]])
    # paper: done at t = T, no bootstrap: G = [1 + .5*2 + .25*3, 2 + .5*3, 3] = [2.75, 3.5, 3]
    g = segment_returns(seg, nv, 0.5, bootstrap_truncation=False)
    assert not bootstrap_rows(seg, False).any()
    assert torch.allclose(g.squeeze(1), torch.tensor([2.75, 3.5, 3.0]))
    # option: the time limit is not terminal, V(final obs) = 4 is bootstrapped -> [3.25, 4.5, 5]
    g = segment_returns(seg, nv, 0.5, bootstrap_truncation=True)
    assert bootstrap_rows(seg, True).squeeze(1).tolist() == [False, False, True]
    assert torch.allclose(g.squeeze(1), torch.tensor([3.25, 4.5, 5.0]))


def test_collision_never_bootstraps_and_padding_does_not_leak():
    # Collision after row 1; rows 2-3 are padding (another episode) with huge rewards.
    seg = _seg([1, 2, 1000, 1000], [0, 1, 0, 0], [0, 0, 0, 0], valid=[1, 1, 0, 0])
    nv = torch.full((4, 1), 77.0)
    for boot in (False, True):
        g = segment_returns(seg, nv, 0.5, bootstrap_truncation=boot)
        assert torch.allclose(g[:2].squeeze(1), torch.tensor([2.0, 2.0]))  # 1 + .5*2, 2
        # the last row is padding: nothing is read for it
        assert not bootstrap_rows(seg, boot).any()


def test_update_uses_detached_bootstrap_and_learner_returns():
    # The learner's own returns() on a batch-cut segment equals segment_returns with
    # V_tot(o_{|B|+1}) from its value path, and carries no gradient.
    torch.manual_seed(0)
    cfg = VDPPOConfig(algo="vdn", gamma=0.9)
    lrn = VDPPO(cfg, num_agents=2, obs_dim=3, state_dim=4)
    seg = _seg([1, 2, 3], [0, 0, 0], [0, 0, 0])
    g = lrn.returns(seg)
    assert not g.requires_grad
    with torch.no_grad():
        v_next = lrn.v_tot(seg.next_obs[-1], seg.next_state[-1], seg.next_mask[-1])
    expect = torch.tensor([1 + 0.9 * 2 + 0.81 * 3, 2 + 0.9 * 3, 3.0]) + \
        torch.tensor([0.9**3, 0.9**2, 0.9]) * v_next
    assert torch.allclose(g.squeeze(1), expect, atol=1e-5)


@pytest.mark.parametrize("algo", ["svmix", "qmix", "vdn", "mgan"])
def test_absent_agents_change_neither_joint_ratio_nor_vtot_gradient(algo):
    torch.manual_seed(1)
    n, d, s = 4, 5, 6
    lrn = VDPPO(VDPPOConfig(algo=algo), n, d, s)
    t, b = 3, 2
    obs = torch.randn(t, b, n, d)
    state = torch.randn(t, b, s)
    mask = torch.ones(t, b, n, dtype=torch.bool)
    mask[..., 3] = False  # slot 3 empty (as in merge)
    actions = torch.randn(t, b, n)
    junk_obs, junk_act = obs.clone(), actions.clone()
    junk_obs[..., 3, :] = 1e3 * torch.randn(t, b, d)
    junk_act[..., 3] = 50.0

    from svmix.algos.losses import ppo_clip_loss

    def losses(o, a):
        lrn.zero_grad()
        logp_old = lrn.actor.log_prob(o, a).detach() + 0.1  # ratio != 1 on present agents
        logp = lrn.actor.log_prob(o, a)
        adv = torch.randn(t, b, generator=torch.Generator().manual_seed(3))
        loss, info = ppo_clip_loss(logp, logp_old, adv, mask, 0.2, joint=True)
        gen = torch.Generator().manual_seed(5)
        if algo == "svmix":
            v = lrn.mixer(lrn.critic(o), state, mask, generator=gen)
        else:
            v = lrn.v_tot(o, state, mask)
        (loss + v.sum()).backward()
        grads = [p.grad.clone() if p.grad is not None else torch.zeros_like(p)
                 for p in lrn.parameters()]
        return loss.detach(), v.detach(), grads

    l1, v1, g1 = losses(obs, actions)
    l2, v2, g2 = losses(junk_obs, junk_act)
    assert torch.allclose(l1, l2) and torch.allclose(v1, v2, atol=1e-5)
    for a, c in zip(g1, g2):
        assert torch.allclose(a, c, atol=1e-5)
    # and the absent agent's own critic gets no gradient from V_tot
    lrn.zero_grad()
    lrn.v_tot(obs, state, mask).sum().backward() if algo != "svmix" else \
        lrn.mixer(lrn.critic(obs), state, mask).sum().backward()
    w = lrn.critic.body.net[0].weight.grad
    assert torch.count_nonzero(w[3]) == 0 and torch.count_nonzero(w[0]) > 0


def test_one_round_updates_both_paths_and_logs():
    torch.manual_seed(0)
    env = svmix.make_vec_env("figureeight1", num_envs=2, seed=0, horizon_steps=40)
    lrn = VDPPO(VDPPOConfig(algo="svmix", batch_size=16, epochs=2), env.num_agents,
                env.obs_dim, env.state_dim)
    before = {k: v.clone() for k, v in lrn.state_dict().items()}
    episodes, updates, steps = train_round(lrn, env)
    assert len(episodes) == 2 and steps == 80 and len(updates) == 3  # 16 + 16 + 8 rows
    for e in episodes:
        assert e["length"] == 40 and np.isfinite(e["utility"])
    changed = {k.split(".")[0] for k, v in lrn.state_dict().items() if not torch.equal(v, before[k])}
    assert {"actor", "critic", "mixer"} <= changed
    for k in ("actor_loss", "value_loss", "clip_fraction", "entropy", "mean_std"):
        assert np.isfinite(updates[-1][k])


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="keep_prob"):
        VDPPOConfig(keep_prob=1.5)
    with pytest.raises(ValueError, match="algo"):
        VDPPOConfig(algo="nope")
