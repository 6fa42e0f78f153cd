"""svmix.algos.adam.FusedAdam is torch's Adam(fused=True): the same updates, the same
state_dict layout (checkpoints load either way)."""

import pytest
import torch

from svmix.algos.adam import FusedAdam

SHAPES = [(7, 16, 64), (7, 64), (7, 64, 1), (32, 32), (1,)]


def _params(seed=0):
    g = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.randn(s, generator=g)) for s in SHAPES]


def _grads(steps, seed=1):
    g = torch.Generator().manual_seed(seed)
    return [[torch.randn(s, generator=g) for s in SHAPES] for _ in range(steps)]


def _run(opt, params, grads, skip=None):
    for i, gs in enumerate(grads):
        opt.zero_grad(set_to_none=True)
        for k, (p, g) in enumerate(zip(params, gs)):
            if (i, k) != skip:  # a parameter without a gradient this step is left alone
                p.grad = g.clone()
        opt.step()


def test_updates_equal_torch_fused_adam():
    grads = _grads(25)
    a, b = _params(), _params()
    _run(FusedAdam(a, lr=3e-4), a, grads, skip=(3, 2))
    _run(torch.optim.Adam(b, lr=3e-4, fused=True), b, grads, skip=(3, 2))
    assert all(torch.equal(x, y) for x, y in zip(a, b))  # the same kernel: to the bit
    c = _params()  # and Adam is Adam: torch's per-tensor loop agrees to rounding
    _run(torch.optim.Adam(c, lr=3e-4, foreach=False), c, grads, skip=(3, 2))
    assert max((x - y).abs().max().item() for x, y in zip(a, c)) < 1e-6
    assert not all(torch.equal(x, y) for x, y in zip(a, _params()))  # it did move


@pytest.mark.parametrize("into_torch", [True, False])
def test_state_dict_round_trips_with_torch(into_torch):
    grads = _grads(12)
    ref = _params()
    ref_opt = torch.optim.Adam(ref, lr=1e-3, fused=True)
    _run(ref_opt, ref, grads)
    a = _params()
    first = FusedAdam(a, lr=1e-3) if into_torch else torch.optim.Adam(a, lr=1e-3, fused=True)
    _run(first, a, grads[:5])
    second = torch.optim.Adam(a, lr=1e-3, fused=True) if into_torch else FusedAdam(a, lr=1e-3)
    second.load_state_dict(first.state_dict())
    _run(second, a, grads[5:])
    assert all(torch.equal(x, y) for x, y in zip(a, ref))
    assert second.state_dict()["param_groups"][0]["params"] == list(range(len(SHAPES)))


def test_bad_state_and_params_are_named():
    with pytest.raises(ValueError, match="empty"):
        FusedAdam([], lr=1e-3)
    p = _params()
    with pytest.raises(ValueError, match="twice"):
        FusedAdam([p[0], p[0]], lr=1e-3)
    with pytest.raises(ValueError, match="does not match"):
        FusedAdam(p[:2], lr=1e-3).load_state_dict(FusedAdam(p, lr=1e-3).state_dict())


@pytest.mark.parametrize("size,fused", [(1, True), (1, False), (3, True)])
def test_stacked_adam_steps_each_member_as_torch_adam_does(size, fused, monkeypatch):
    # A population's Adam (its own learning rate per member; a population of one takes
    # torch's fused kernel, or foreach calls where that kernel is missing) against torch's
    # Adam run member by member on the same gradients.
    from svmix.algos.population import flat
    from svmix.algos.population.flat import Stacked, StackedAdam

    monkeypatch.setattr(flat, "fused_kernel_available", lambda: fused)

    members = [_params(seed=s) for s in range(size)]
    lrs = [1e-3 * (k + 1) for k in range(size)]
    stacked = Stacked([str(i) for i in range(len(SHAPES))], members)
    opt = StackedAdam(stacked, torch.tensor(lrs))
    grads = _grads(5)
    for gs in grads:
        opt.step([torch.stack([g * (k + 1) for k in range(size)]) for g in gs],
                 torch.arange(size))
    for k, params in enumerate(members):
        ref = torch.optim.Adam(params, lr=lrs[k])
        _run(ref, params, [[g * (k + 1) for g in gs] for gs in grads])
        for p, t in zip(params, stacked.tensors):
            torch.testing.assert_close(t[k], p.detach(), rtol=1e-5, atol=1e-7)
