"""Per-agent actor/critic MLPs: separate weights, sharing, batching, std, parameter count."""

import pytest
import torch

from svmix.nn.agents import AgentCritic, BatchedLinear, GaussianActor, parameter_count_per_agent

N, D = 4, 9


def _obs(*lead):
    torch.manual_seed(1)
    return torch.randn(*lead, N, D)


@pytest.mark.parametrize("make", [lambda: GaussianActor(N, D), lambda: AgentCritic(N, D)])
def test_changing_agent0_weights_changes_only_agent0(make):
    torch.manual_seed(0)
    net = make()
    obs = _obs(6)
    before = net(obs)
    before = before[0] if isinstance(before, tuple) else before
    with torch.no_grad():
        first = next(m for m in net.modules() if isinstance(m, BatchedLinear))
        first.weight[0] += 0.5
    after = net(obs)
    after = after[0] if isinstance(after, tuple) else after
    assert not torch.allclose(before[:, 0], after[:, 0])
    assert torch.equal(before[:, 1:], after[:, 1:])


def test_agents_start_with_different_weights():
    actor = GaussianActor(N, D, state_dependent_std=False)
    w = actor.body.net[0].weight
    assert not torch.allclose(w[0], w[1])
    # Orthogonal init per agent: each (9, 64) slice has orthogonal rows of squared norm 2
    # (gain sqrt 2), which a single init over the flattened 3-D tensor would not give.
    for i in range(N):
        assert torch.allclose(w[i] @ w[i].T, 2.0 * torch.eye(D), atol=1e-5)


def test_share_parameters_gives_identical_outputs_for_identical_obs():
    torch.manual_seed(0)
    actor = GaussianActor(N, D, share_parameters=True)
    critic = AgentCritic(N, D, share_parameters=True)
    one = torch.randn(5, 1, D)
    obs = one.expand(5, N, D)
    mean, std = actor(obs)
    values = critic(obs)
    for t in (mean, std, values):
        assert torch.allclose(t, t[:, :1].expand_as(t))
    assert all(p.shape[0] == 1 for p in actor.parameters())


def test_batched_call_equals_per_agent_loop():
    torch.manual_seed(0)
    actor = GaussianActor(N, D, hidden=(16, 8))
    critic = AgentCritic(N, D, hidden=(16, 8))
    obs = _obs(3, 5)
    mean, std = actor(obs)
    values = critic(obs)

    def loop(layers, x, i):
        for layer in layers:
            if isinstance(layer, BatchedLinear):
                x = x @ layer.weight[i] + layer.bias[i]
            else:
                x = layer(x)
        return x

    for i in range(N):
        out = loop(actor.body.net, obs[..., i, :], i)
        assert torch.allclose(mean[..., i], out[..., 0], atol=1e-6)
        expected_std = actor.min_std + torch.nn.functional.softplus(out[..., 1] + actor._std_offset)
        assert torch.allclose(std[..., i], expected_std, atol=1e-6)
        assert torch.allclose(values[..., i], loop(critic.body.net, obs[..., i, :], i)[..., 0], atol=1e-6)


@pytest.mark.parametrize("state_dependent_std", [True, False])
def test_std_positive_initial_value_and_log_prob(state_dependent_std):
    actor = GaussianActor(N, D, log_std_init=-0.5, state_dependent_std=state_dependent_std)
    obs = _obs(7)
    mean, std = actor(obs)
    assert mean.shape == std.shape == (7, N)
    assert torch.all(std > 0)
    # The last layer starts small, so sigma starts near exp(log_std_init).
    assert torch.allclose(std, torch.full_like(std, torch.tensor(-0.5).exp().item()), atol=0.05)
    actions = torch.randn(7, N)
    lp = actor.log_prob(obs, actions)
    assert lp.shape == (7, N)
    assert torch.allclose(lp, torch.distributions.Normal(mean, std).log_prob(actions))
    # Even a huge negative pre-activation keeps sigma >= min_std.
    with torch.no_grad():
        if state_dependent_std:
            actor.body.net[-1].bias[:, 1] = -1e4
        else:
            actor.std_param.fill_(-1e4)
    assert torch.all(actor(obs)[1] >= actor.min_std)


def test_actor_gradients_reach_every_agent():
    actor = GaussianActor(N, D)
    actor.log_prob(_obs(3), torch.zeros(3, N)).sum().backward()
    g = actor.body.net[0].weight.grad
    assert torch.all(g.flatten(1).abs().sum(1) > 0)


def test_parameter_count_per_agent():
    # Hand count for obs 9, hidden (64, 64):
    # actor 9*64+64 + 64*64+64 + 64*2+2 = 640 + 4160 + 130 = 4930 (mean and std heads)
    # critic 640 + 4160 + 64*1+1 = 4865; total 9795.
    actor, critic = GaussianActor(7, 9), AgentCritic(7, 9)
    assert parameter_count_per_agent(actor) == 4930
    assert parameter_count_per_agent(critic) == 4865
    assert parameter_count_per_agent(actor, critic) == 9795
    # Sharing does not change one agent's count; a free std is 1 parameter instead of a head.
    assert parameter_count_per_agent(GaussianActor(7, 9, share_parameters=True), critic) == 9795
    assert parameter_count_per_agent(GaussianActor(7, 9, state_dependent_std=False)) == 4865 + 1
    # Total stored parameters are N times one agent's when not shared.
    assert sum(p.numel() for p in critic.parameters()) == 7 * 4865


def test_wrong_agent_axis_raises():
    with pytest.raises(ValueError, match="agent axis"):
        AgentCritic(N, D)(torch.randn(2, N + 1, D))
