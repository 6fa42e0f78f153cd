"""Mixers: registry, shapes, masking, monotonicity, absent-agent gradients."""

import pytest
import torch

from svmix.nn.mixers import MIXERS, Mixer, SVMIXMixer, VMIXMixer, make_mixer, register_mixer

N, S, D = 6, 10, 9
ALL = sorted(MIXERS)


def _inputs(*lead, seed=0):
    g = torch.Generator().manual_seed(seed)
    values = torch.randn(*lead, N, generator=g)
    state = torch.randn(*lead, S, generator=g)
    mask = torch.rand(*lead, N, generator=g) > 0.3
    mask[..., 0] = True
    obs = torch.randn(*lead, N, D, generator=g)
    return values, state, mask, obs


def _build(name, **kw):
    torch.manual_seed(0)
    return make_mixer(name, N, S, D, **kw)


def _call(mixer, values, state, mask, obs, seed=7):
    if isinstance(mixer, SVMIXMixer):
        return mixer(values, state, mask, obs, generator=torch.Generator().manual_seed(seed))
    return mixer(values, state, mask, obs)


def test_registry_contents_and_aliases():
    assert {"vmix", "qmix", "svmix", "vdn", "mgan"} <= set(MIXERS)
    assert MIXERS["qmix"] is MIXERS["vmix"] is VMIXMixer
    assert all(issubclass(cls, Mixer) for cls in MIXERS.values())


def test_unknown_name_lists_known_ones():
    with pytest.raises(ValueError) as err:
        make_mixer("coma", N, S, D)
    for name in ("vmix", "qmix", "svmix", "vdn", "mgan"):
        assert name in str(err.value)


def test_registering_a_new_mixer_is_one_class_and_one_line():
    @register_mixer("_test_max")
    class MaxMixer(Mixer):
        def forward(self, values, state, mask=None, obs=None):
            return values.masked_fill(~self._mask(values, mask), -1e9).max(-1).values

    try:
        v, s, m, _ = _inputs(3)
        out = make_mixer("_test_max", N, S)(v, s, m)
        assert torch.equal(out, v.masked_fill(~m, -1e9).max(-1).values)
        with pytest.raises(ValueError, match="already registered"):
            register_mixer("_test_max")(VMIXMixer)
    finally:
        del MIXERS["_test_max"]


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("lead", [(), (5,), (4, 3)])
def test_output_shape(name, lead):
    mixer = _build(name)
    v, s, m, o = _inputs(*lead)
    assert _call(mixer, v, s, m, o).shape == lead
    # mask=None means every slot is present.
    assert _call(mixer, v, s, None, o).shape == lead


@pytest.mark.parametrize("name", ALL)
def test_absent_agents_do_not_matter_and_get_zero_gradient(name):
    mixer = _build(name)
    v, s, m, o = _inputs(32)
    v = v.requires_grad_(True)
    out = _call(mixer, v, s, m, o)
    # central (MAPPO's V(s_t)) reads no V_i at all: its gradient is "unused", i.e. zero.
    (grad,) = torch.autograd.grad(out.sum(), v, allow_unused=name == "central")
    grad = torch.zeros_like(v) if grad is None else grad
    assert torch.all(grad[~m] == 0)
    if name not in ("vdn", "central"):
        assert torch.any(grad[m] != 0)
    # Changing absent agents' values and observations changes nothing, even to nan padding.
    for pad in (50.0, float("nan")):
        v2, o2 = v.detach().clone(), o.clone()
        v2[~m] = pad
        o2[~m] = -pad
        assert torch.allclose(_call(mixer, v2, s, m, o2), out.detach())


@pytest.mark.parametrize("name", ["vmix", "qmix", "mgan", "svmix"])
def test_monotone_in_each_agent_value(name):
    # svmix is monotone only with the (non-paper) monotone SGNN; each forward pass is one
    # fixed RES draw, so the gradient is that of one fixed stochastic network.
    mixer = _build(name, monotone=True) if name == "svmix" else _build(name)
    for seed in range(5):
        v, s, m, o = _inputs(256, seed=seed)
        v = (3.0 * v).requires_grad_(True)
        (grad,) = torch.autograd.grad(_call(mixer, v, s, m, o, seed=seed).sum(), v)
        assert torch.all(grad >= 0), grad.min()
        assert torch.any(grad > 0)


def test_paper_svmix_is_not_constrained_monotone():
    # With the paper's SGNN (free taps and READOUT) some gradients are negative: this is a
    # property of the architecture, documented rather than hidden.
    mixer = _build("svmix")
    v, s, m, o = _inputs(256)
    v = (3.0 * v).requires_grad_(True)
    (grad,) = torch.autograd.grad(_call(mixer, v, s, m, o).sum(), v)
    assert torch.any(grad < 0)


def test_vdn_equals_masked_sum():
    v, s, m, o = _inputs(8, 3)
    assert torch.allclose(make_mixer("vdn", N, S)(v, s, m), (v * m).sum(-1))
    assert torch.allclose(make_mixer("vdn", N, S)(v, s), v.sum(-1))


def test_vmix_matches_formula():
    mixer = _build("vmix", embed_dim=8)
    v, s, m, _ = _inputs(4)
    w1 = mixer.hyper_w1(s).abs().reshape(4, 8, N)
    b1 = mixer.hyper_b1(s)
    w2 = mixer.hyper_w2(s).abs()
    b2 = mixer.hyper_b2(s)[:, 0]
    vm = v * m
    expected = (w2 * torch.nn.functional.elu(torch.einsum("bcn,bn->bc", w1, vm) + b1)).sum(-1) + b2
    assert torch.allclose(mixer(v, s, m), expected, atol=1e-6)


def test_svmix_is_sgnn_then_vmix():
    mixer = _build("svmix", num_filters=8, order=2, keep_prob=0.5, shift="laplacian", embed_dim=16)
    assert (mixer.sgnn.num_filters, mixer.sgnn.order, mixer.sgnn.shift) == (8, 2, "laplacian")
    assert mixer.vmix.embed_dim == 16
    v, s, m, o = _inputs(5)
    out = mixer(v, s, m, generator=torch.Generator().manual_seed(3))
    v_agg = mixer.sgnn(v, m, generator=torch.Generator().manual_seed(3))
    assert torch.allclose(out, mixer.vmix(v_agg, s, m))


def test_mgan_weights_are_a_distribution_over_present_agents():
    mixer = _build("mgan")
    v, s, m, o = _inputs(16)
    alpha = mixer.agent_weights(o, m)  # (16, H, N)
    assert alpha.shape == (16, 4, N)
    assert torch.all(alpha >= 0)
    assert torch.all(alpha.masked_select(~m[:, None, :].expand_as(alpha)) == 0)
    assert torch.allclose(alpha.sum(-1), torch.ones(16, 4))


def test_mgan_needs_obs():
    mixer = _build("mgan")
    v, s, m, _ = _inputs(2)
    with pytest.raises(ValueError, match="obs"):
        mixer(v, s, m)
    with pytest.raises(ValueError, match="obs_dim"):
        make_mixer("mgan", N, S)


@pytest.mark.parametrize("name", ALL)
def test_no_agent_present_is_finite(name):
    mixer = _build(name)
    v, s, _, o = _inputs(3)
    out = _call(mixer, v, s, torch.zeros(3, N, dtype=torch.bool), o)
    assert torch.all(torch.isfinite(out))
