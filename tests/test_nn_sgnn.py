"""SGNN: Random Edge Sampling, the expected-filter theorem, masking, normalisation, shapes."""

import math

import pytest
import torch

from svmix.nn.sgnn import SGNN, complete_adjacency, expected_shift, sample_res_adjacency

DRAWS = 20_000
N, K, F = 5, 3, 2
P = 0.7


def _expected_filter(taps, shift_bar, v):
    """sum_k h_fk S_bar^k V for every filter: taps (F, K+1), shift_bar (N, N), v (N,) -> (F, N)."""
    powers = [v]
    for _ in range(taps.shape[1] - 1):
        powers.append(shift_bar @ powers[-1])
    stack = torch.stack(powers)  # (K+1, N)
    return taps @ stack


def _sgnn(shift, normalise=False, **kw):
    torch.manual_seed(0)
    net = SGNN(N, num_filters=F, order=K, keep_prob=P, shift=shift, normalise=normalise, **kw).double()
    with torch.no_grad():
        net.taps.copy_(torch.tensor([[0.5, -1.0, 0.3, 0.2], [1.0, 0.4, -0.2, 0.1]], dtype=torch.float64))
    return net


@pytest.mark.parametrize("shift", ["adjacency", "laplacian"])
@pytest.mark.parametrize("masked", [False, True])
def test_monte_carlo_mean_matches_expected_filter(shift, masked):
    net = _sgnn(shift)
    v = torch.tensor([1.0, -2.0, 0.5, 3.0, -1.0], dtype=torch.float64)
    mask = torch.ones(N, dtype=torch.bool)
    if masked:
        mask[3] = False
    g = torch.Generator().manual_seed(1)
    u = net.filter(v.expand(DRAWS, N), mask.expand(DRAWS, N), generator=g)  # (DRAWS, F, N)
    mc_mean = u.mean(0)
    # The standard error of a mean of DRAWS i.i.d. samples is std / sqrt(DRAWS); 5 standard
    # errors per entry leaves a ~1e-5 chance of a false failure over the 10 entries.
    tol = 5.0 * u.std(0) / math.sqrt(DRAWS) + 1e-9

    a = complete_adjacency(mask, torch.float64)
    shift_bar = expected_shift(a, P, shift)
    if shift == "laplacian":
        assert torch.allclose(shift_bar, P * (torch.diag(a.sum(1)) - a))
    else:
        assert torch.allclose(shift_bar, P * a + torch.eye(N, dtype=torch.float64))
    expected = _expected_filter(net.taps.detach(), shift_bar, v * mask)
    assert torch.all((mc_mean - expected).abs() <= tol), (mc_mean, expected, tol)

    # The test has power: the same tolerance rejects the expectation for a wrong p.
    wrong = _expected_filter(net.taps.detach(), expected_shift(a, P - 0.1, shift), v * mask)
    assert torch.any((mc_mean - wrong).abs() > tol)


def test_monte_carlo_mean_with_normalised_shift():
    net = _sgnn("adjacency", normalise=True)
    v = torch.tensor([1.0, -2.0, 0.5, 3.0, -1.0], dtype=torch.float64)
    mask = torch.tensor([True, True, False, True, True])
    g = torch.Generator().manual_seed(2)
    u = net.filter(v.expand(DRAWS, N), mask.expand(DRAWS, N), generator=g)
    tol = 5.0 * u.std(0) / math.sqrt(DRAWS) + 1e-9
    n_present = int(mask.sum())
    shift_bar = expected_shift(complete_adjacency(mask, torch.float64), P, "adjacency") / n_present
    expected = _expected_filter(net.taps.detach(), shift_bar, v * mask)
    assert torch.all((u.mean(0) - expected).abs() <= tol)


def test_sampled_adjacency_is_symmetric_masked_and_bernoulli():
    mask = torch.tensor([[True, True, False, True, True, True], [True] * 6])
    g = torch.Generator().manual_seed(3)
    a = sample_res_adjacency(mask, P, (32, 3), generator=g)  # (2, 32, 3, 6, 6)
    assert a.shape == (2, 32, 3, 6, 6)
    assert torch.equal(a, a.transpose(-1, -2))
    assert torch.all(torch.diagonal(a, dim1=-2, dim2=-1) == 0)
    assert set(a.unique().tolist()) <= {0.0, 1.0}
    assert torch.all(a[0, :, :, 2, :] == 0) and torch.all(a[0, :, :, :, 2] == 0)
    # Edge frequency among present pairs is p within 5 binomial standard errors.
    upper = torch.triu(complete_adjacency(mask), diagonal=1)[:, None, None].expand_as(a).bool()
    kept = a[upper]
    se = math.sqrt(P * (1 - P) / kept.numel())
    assert abs(kept.mean().item() - P) < 5 * se
    # Draws for different (f, k) are not copies of each other.
    assert not torch.equal(a[1, 0, 0], a[1, 0, 1]) or not torch.equal(a[1, 0, 0], a[1, 1, 0])


def test_expected_shift_rejects_unknown_kind():
    with pytest.raises(ValueError, match="adjacency"):
        expected_shift(torch.zeros(3, 3), 0.5, "rewire")


@pytest.mark.parametrize("shift", ["adjacency", "laplacian"])
def test_absent_agents_output_zero_and_do_not_influence_present(shift):
    torch.manual_seed(0)
    net = SGNN(6, num_filters=8, order=3, keep_prob=P, shift=shift)
    v = torch.randn(4, 6)
    mask = torch.ones(4, 6, dtype=torch.bool)
    mask[:, 1] = False
    mask[2, 4] = False
    out = net(v, mask, generator=torch.Generator().manual_seed(5))
    assert torch.all(out[~mask] == 0)
    v2 = v.clone()
    v2[~mask] = torch.randn(int((~mask).sum())) * 100.0
    out2 = net(v2, mask, generator=torch.Generator().manual_seed(5))
    assert torch.equal(out, out2)
    v2[~mask] = float("nan")
    assert torch.equal(out, net(v2, mask, generator=torch.Generator().manual_seed(5)))
    # Gradient into an absent slot is exactly zero.
    v3 = v.clone().requires_grad_(True)
    net(v3, mask, generator=torch.Generator().manual_seed(5)).sum().backward()
    assert torch.all(v3.grad[~mask] == 0)
    assert torch.any(v3.grad[mask] != 0)


@pytest.mark.parametrize("lead", [(), (3,), (2, 4)])
def test_output_shapes(lead):
    net = SGNN(7, num_filters=4, order=2)
    v = torch.randn(*lead, 7)
    assert net(v).shape == (*lead, 7)
    assert net.filter(v).shape == (*lead, 4, 7)
    mask = torch.rand(*lead, 7) > 0.3
    assert net(v, mask).shape == (*lead, 7)


def test_eval_mode_sampling_switch():
    net = _sgnn("laplacian", sample_in_eval=False).eval()
    v = torch.randn(3, N, dtype=torch.float64)
    u1, u2 = net.filter(v), net.filter(v)
    assert torch.equal(u1, u2)
    shift_bar = expected_shift(complete_adjacency(torch.ones(N, dtype=torch.bool), torch.float64), P, "laplacian")
    assert torch.allclose(u1[0], _expected_filter(net.taps.detach(), shift_bar, v[0]))
    # Default: eval keeps drawing subgraphs, as in training.
    stochastic = _sgnn("laplacian").eval()
    assert not torch.equal(stochastic.filter(v), stochastic.filter(v))
    # Training mode always samples.
    net.train()
    assert not torch.equal(net.filter(v), net.filter(v))


@pytest.mark.parametrize("shift", ["adjacency", "laplacian"])
def test_normalise_keeps_high_order_signals_bounded(shift):
    n, order = 13, 6
    net = SGNN(n, num_filters=16, order=order, keep_prob=0.9, shift=shift, normalise=True)
    with torch.no_grad():
        net.taps.zero_()
        net.taps[:, order] = 1.0  # u = V_K only
    v = torch.randn(256, n)
    u = net.filter(v)  # (256, F, N)
    # Each normalised shift has spectral norm <= 1, so ||V_K|| <= ||V||.
    assert torch.all(u.norm(dim=-1) <= v.norm(dim=-1, keepdim=True) * (1 + 1e-5))
    raw = SGNN(n, num_filters=16, order=order, keep_prob=0.9, shift=shift, normalise=False)
    raw.load_state_dict(net.state_dict())
    assert raw.filter(v).norm(dim=-1).mean() > 100 * v.norm(dim=-1).mean()


def test_monotone_option_requires_adjacency_and_gives_nonnegative_gradient():
    with pytest.raises(ValueError, match="adjacency"):
        SGNN(4, shift="laplacian", monotone=True)
    torch.manual_seed(0)
    net = SGNN(6, num_filters=8, order=3, monotone=True)
    v = torch.randn(64, 6, requires_grad=True)
    out = net(v)
    for i in range(6):
        (g,) = torch.autograd.grad(out[:, i].sum(), v, retain_graph=True)
        assert torch.all(g >= 0)


def test_parameters_receive_gradient():
    net = SGNN(5, num_filters=4, order=3)
    net(torch.randn(8, 5)).pow(2).sum().backward()
    assert net.taps.grad is not None and net.taps.grad.abs().sum() > 0
    assert net.readout_in.weight.grad.abs().sum() > 0


def _dense_reference_forward(net, values, mask, generator):
    """The dense formula the pair formula replaced: the same draws, (K, pairs, B, F), written to
    (i, j) and (j, i) of a dense (K, N, N, B, F) adjacency, then per order sum_j A_ij v_j."""
    n, f, order = net.num_agents, net.num_filters, net.order
    b = values.shape[0]
    pairs = torch.triu_indices(n, n, offset=1)
    kept = torch.empty(order, pairs.shape[1], b, f, dtype=values.dtype).uniform_(generator=generator)
    kept = (kept < net.keep_prob).to(values.dtype)
    kept = kept * (mask[:, pairs[0]] & mask[:, pairs[1]]).to(values.dtype).t()[None, :, :, None]
    adj = torch.zeros(order, n, n, b, f, dtype=values.dtype)
    adj[:, pairs[0], pairs[1]] = kept
    adj[:, pairs[1], pairs[0]] = kept
    h = net.filter_taps()
    vk = torch.where(mask, values, 0.0).t()[:, :, None].expand(n, b, f)
    u = vk * h[:, 0]
    for k in range(order):
        av = (adj[k] * vk.unsqueeze(0)).sum(1)
        vk = av + vk if net.shift == "adjacency" else adj[k].sum(1) * vk - av
        if net.normalise:
            vk = vk / mask.sum(-1).clamp(min=1).to(values.dtype)[:, None]
        u = u + vk * h[:, k + 1]
    features = torch.relu(u.permute(1, 0, 2)) * mask[..., None]  # (B, N, F)
    w_in, w_out = net.readout_in.weight, net.readout_out.weight
    if net.monotone:
        w_in, w_out = w_in.abs(), w_out.abs()
    hidden = torch.relu(torch.nn.functional.linear(features.reshape(b, -1), w_in, net.readout_in.bias))
    return torch.nn.functional.linear(hidden, w_out, net.readout_out.bias) * mask


@pytest.mark.parametrize("shift,monotone", [("adjacency", False), ("adjacency", True), ("laplacian", False)])
@pytest.mark.parametrize("normalise", [False, True])
@pytest.mark.parametrize("absent", [False, True])
def test_pair_formula_equals_dense_formula(shift, monotone, normalise, absent):
    """Same generator, same draws: outputs and gradients (values, taps, readout) of the SGNN
    equal the dense-adjacency formula's to float32 rounding."""
    torch.manual_seed(1)
    n, rows = 7, 33
    net = SGNN(n, num_filters=8, order=3, keep_prob=0.6, shift=shift, normalise=normalise,
               monotone=monotone, readout_hidden=16)
    values = torch.randn(rows, n)
    mask = torch.rand(rows, n) > 0.3 if absent else torch.ones(rows, n, dtype=torch.bool)
    if absent:
        mask[0] = False  # a row with no agent at all
        mask[1, 1:] = False  # a lone agent
    results = []
    for forward in (lambda v, g: net(v, mask, generator=g),
                    lambda v, g: _dense_reference_forward(net, v, mask, g)):
        net.zero_grad()
        v = values.clone().requires_grad_(True)
        out = forward(v, torch.Generator().manual_seed(5))
        (out * torch.linspace(-1, 1, n)).square().sum().backward()
        grads = [v.grad, net.taps.grad, net.readout_in.weight.grad, net.readout_out.weight.grad]
        results.append([out.detach()] + [g.clone() for g in grads])
    assert results[0][0].abs().max() > 0  # not a vacuous comparison
    for new, ref in zip(*results):
        scale = ref.abs().max().clamp(min=1e-12)
        assert float((new - ref).abs().max() / scale) < 1e-5


@pytest.mark.parametrize("shift", ["adjacency", "laplacian"])
def test_a_lone_agent_has_no_edges_and_still_trains(shift):
    """figureeight0 has one RL car: no pair to draw, so every shift is the identity (A + I)
    or zero (L); the sampled filter is then sum_k h_k v (or h_0 v), with gradients."""
    torch.manual_seed(0)
    net = SGNN(1, num_filters=4, order=3, keep_prob=0.7, shift=shift).double()
    v = torch.randn(5, 1, dtype=torch.float64, requires_grad=True)
    u = net.filter(v, torch.ones(5, 1, dtype=torch.bool))  # (5, F, 1)
    h = net.filter_taps()
    want = (h.sum(1) if shift == "adjacency" else h[:, 0])[None, :, None] * v[:, None, :]
    torch.testing.assert_close(u, want)
    net(v).sum().backward()
    assert v.grad is not None and torch.isfinite(v.grad).all()
    assert net.taps.grad is not None and torch.isfinite(net.taps.grad).all()
