"""Returns, advantages and PPO losses against numbers worked out by hand."""

import math

import pytest
import torch

from svmix.algos.losses import advantages, discounted_returns, ppo_clip_loss, value_loss


def col(*xs):
    """A (T, 1) column: one environment."""
    return torch.tensor(xs, dtype=torch.float64)[:, None]


def flags(*xs):
    return torch.tensor(xs, dtype=torch.bool)[:, None]


def test_returns_no_done_bootstrap_from_last_value():
    # gamma 0.5, r = [1, 2, 3], V(o_3) = 4:
    # G2 = 3 + 0.5*4 = 5;  G1 = 2 + 0.5*5 = 4.5;  G0 = 1 + 0.5*4.5 = 3.25
    # (= 1 + 0.5*2 + 0.25*3 + 0.125*4 = 3.25)
    g = discounted_returns(col(1, 2, 3), flags(0, 0, 0), torch.tensor([4.0], dtype=torch.float64), 0.5)
    assert torch.allclose(g, col(3.25, 4.5, 5.0))
    # next_values given as (T, B): only the last entry is read.
    g2 = discounted_returns(col(1, 2, 3), flags(0, 0, 0), col(99, -99, 4), 0.5)
    assert torch.allclose(g2, g)


def test_returns_terminal_in_the_middle():
    # terminated[1]: o_2 is terminal, so G1 = r1 = 2 and nothing flows back past it from step 2.
    # G2 = 3 + 0.5*4 = 5 (a new episode);  G1 = 2;  G0 = 1 + 0.5*2 = 2
    g = discounted_returns(col(1, 2, 3), flags(0, 1, 0), col(0, 123, 4), 0.5)
    assert torch.allclose(g, col(2.0, 2.0, 5.0))


def test_returns_terminal_at_last_step_ignores_bootstrap():
    # G2 = 3;  G1 = 2 + 0.5*3 = 3.5;  G0 = 1 + 0.5*3.5 = 2.75
    g = discounted_returns(col(1, 2, 3), flags(0, 0, 1), col(0, 0, 4), 0.5)
    assert torch.allclose(g, col(2.75, 3.5, 3.0))


def test_returns_truncation_bootstraps_from_real_next_observation():
    # truncated[1]: the episode is cut after step 1 and V(o_2 of the old episode) = 10.
    # G2 = 3 + 0.5*4 = 5;  G1 = 2 + 0.5*10 = 7 (not G2);  G0 = 1 + 0.5*7 = 4.5
    g = discounted_returns(col(1, 2, 3), flags(0, 0, 0), col(9, 10, 4), 0.5, truncated=flags(0, 1, 0))
    assert torch.allclose(g, col(4.5, 7.0, 5.0))
    # terminated wins over truncated at the same step: G1 = 2, G0 = 1 + 0.5*2 = 2
    g = discounted_returns(col(1, 2, 3), flags(0, 1, 0), col(9, 10, 4), 0.5, truncated=flags(0, 1, 0))
    assert torch.allclose(g, col(2.0, 2.0, 5.0))
    with pytest.raises(ValueError, match="truncation"):
        discounted_returns(col(1, 2, 3), flags(0, 0, 0), torch.tensor([4.0]), 0.5, truncated=flags(0, 1, 0))


def test_returns_environments_are_independent():
    rewards = torch.tensor([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    terminated = torch.tensor([[False, False], [False, True], [False, False]])
    g = discounted_returns(rewards, terminated, torch.tensor([4.0, 4.0]), 0.5)
    assert torch.allclose(g[:, 0], torch.tensor([3.25, 4.5, 5.0]))
    assert torch.allclose(g[:, 1], torch.tensor([2.0, 2.0, 5.0]))


@pytest.mark.parametrize("done", [False, True])
def test_returns_match_spec_segment_formula(done):
    # SPEC: A_j = sum_{k=j}^{|B|} g^{k-j} r_k + (1-done) g^{|B|-j+1} V(o_{|B|+1}) - V(o_j).
    torch.manual_seed(0)
    size, gamma = 12, 0.99
    r = torch.randn(size, dtype=torch.float64)
    v = torch.randn(size, dtype=torch.float64)
    v_next = 1.7
    term = torch.zeros(size, 1, dtype=torch.bool)
    term[-1] = done
    g = discounted_returns(r[:, None], term, torch.tensor([v_next], dtype=torch.float64), gamma)
    adv = advantages(g[:, 0], v)
    for j in range(size):  # 0-based j here is the SPEC's j+1
        tail = sum(gamma ** (k - j) * r[k].item() for k in range(j, size))
        boot = (1 - int(done)) * gamma ** (size - j) * v_next
        assert adv[j].item() == pytest.approx(tail + boot - v[j].item(), abs=1e-10)


def test_advantages_are_returns_minus_values():
    # G = [3.25, 4.5, 5], V = [3, 4, 5] -> A = [0.25, 0.5, 0]
    assert torch.allclose(advantages(col(3.25, 4.5, 5.0), col(3, 4, 5)), col(0.25, 0.5, 0.0))


def _lp(ratios):
    """log-prob pair with the given ratios: logp_old = 0, logp_new = log(ratio)."""
    new = torch.log(torch.tensor(ratios, dtype=torch.float64))
    return new, torch.zeros_like(new)


def test_clip_loss_single_agent_hand_values():
    # eps 0.2, one agent, T = 5 samples, B = 1:
    #   ratio 1.5, A =  2: min(3.0, 1.2*2 =  2.4) =  2.4
    #   ratio 1.5, A = -2: min(-3.0, 1.2*-2 = -2.4) = -3.0
    #   ratio 0.5, A =  1: min(0.5, 0.8) = 0.5
    #   ratio 0.5, A = -1: min(-0.5, -0.8) = -0.8
    #   ratio 1.0, A =  1: 1.0
    # loss = -(2.4 - 3.0 + 0.5 - 0.8 + 1.0)/5 = -0.1/5 = -0.02; 4 of 5 ratios outside [0.8, 1.2]
    new, old = _lp([1.5, 1.5, 0.5, 0.5, 1.0])
    shape = (5, 1, 1)
    adv = torch.tensor([2.0, -2.0, 1.0, -1.0, 1.0], dtype=torch.float64)[:, None]
    mask = torch.ones(shape, dtype=torch.bool)
    loss, info = ppo_clip_loss(new.reshape(shape), old.reshape(shape), adv, mask)
    assert loss.item() == pytest.approx(-0.02)
    assert info["clip_fraction"].item() == pytest.approx(0.8)
    # approx_kl = mean((r - 1) - log r): 2*(0.5 - ln 1.5) + 2*(-0.5 - ln 0.5) + 0, over 5
    kl = (2 * (0.5 - math.log(1.5)) + 2 * (-0.5 - math.log(0.5))) / 5
    assert info["approx_kl"].item() == pytest.approx(kl)


def test_joint_ratio_is_product_over_present_agents():
    # Agents' ratios 1.2 and 1.25 give the joint ratio 1.5; A = 2 -> clipped to 1.2*2 = 2.4.
    # A third, absent agent with ratio 3 must not change it.
    new = torch.log(torch.tensor([[[1.2, 1.25, 3.0]]]))
    old = torch.zeros_like(new)
    adv = torch.tensor([[2.0]])
    present = torch.tensor([[[True, True, False]]])
    loss, info = ppo_clip_loss(new, old, adv, present)
    assert loss.item() == pytest.approx(-2.4)
    assert info["clip_fraction"].item() == 1.0
    loss_two, _ = ppo_clip_loss(new[..., :2], old[..., :2], adv, present[..., :2])
    assert loss.item() == pytest.approx(loss_two.item())
    # Within the clip range: ratios 1.05 * 1.1 = 1.155, A = 2 -> loss -2.31, unclipped.
    new = torch.log(torch.tensor([[[1.05, 1.1, 0.1]]]))
    loss, info = ppo_clip_loss(new, old, adv, present)
    assert loss.item() == pytest.approx(-2.31)
    assert info["clip_fraction"].item() == 0.0


def test_per_agent_ratios_averaged_over_present_agents():
    # joint=False, A = 2: agent ratios 1.5 -> 2.4, 1.0 -> 2.0, absent ratio 3 ignored.
    # loss = -(2.4 + 2.0)/2 = -2.2; one of two present ratios clipped.
    new = torch.log(torch.tensor([[[1.5, 1.0, 3.0]]]))
    loss, info = ppo_clip_loss(new, torch.zeros_like(new), torch.tensor([[2.0]]),
                               torch.tensor([[[True, True, False]]]), joint=False)
    assert loss.item() == pytest.approx(-2.2)
    assert info["clip_fraction"].item() == pytest.approx(0.5)


def test_sample_mask_excludes_padding_steps():
    # Sample 0: ratio 1.5, A = 2 -> 2.4. Sample 1 (padding): ratio 1, A = 100 -> ignored.
    new = torch.log(torch.tensor([[[1.5]], [[1.0]]]))
    adv = torch.tensor([[2.0], [100.0]])
    loss, _ = ppo_clip_loss(new, torch.zeros_like(new), adv, torch.ones(2, 1, 1, dtype=torch.bool),
                            sample_mask=torch.tensor([[True], [False]]))
    assert loss.item() == pytest.approx(-2.4)


def test_clip_loss_gradients_reach_policy_only():
    new = torch.log(torch.tensor([[[1.1, 0.9]]])).requires_grad_(True)
    adv = torch.tensor([[1.0]], requires_grad=True)
    loss, _ = ppo_clip_loss(new, torch.zeros(1, 1, 2), adv, torch.ones(1, 1, 2, dtype=torch.bool))
    loss.backward()
    # Joint ratio 0.99 is inside the clip range: d(-rho A)/d logp_i = -rho A = -0.99.
    assert torch.allclose(new.grad, torch.full((1, 1, 2), -0.99))
    assert adv.grad is None


def test_value_loss_hand_values_and_gradient():
    # A = [1, -2, 3]: mean(0.5 A^2) = 0.5*(1 + 4 + 9)/3 = 7/3; masking out the third: 0.5*5/2 = 1.25
    a = torch.tensor([[1.0], [-2.0], [3.0]], requires_grad=True)
    assert value_loss(a).item() == pytest.approx(7 / 3)
    loss = value_loss(a, torch.tensor([[True], [True], [False]]))
    assert loss.item() == pytest.approx(1.25)
    loss.backward()
    # d/dA of 0.5 A^2 / 2 = A / 2 on valid samples, 0 on the masked one.
    assert torch.allclose(a.grad, torch.tensor([[0.5], [-1.0], [0.0]]))
