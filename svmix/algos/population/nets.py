"""The solo learners' networks as functions of a population's (P, *shape) parameter views.

Each function computes, for every member at once, what the module of the same name in
:mod:`svmix.nn` computes for one learner, with the same operations in the same order
(batched matrix products with the member as the batch axis), so that a member's outputs
equal its solo learner's to float rounding. Tensors carry the member axis first:
obs (P, R, N, d), values (P, R, N), state (P, R, S), mask (P, R, N) bool.

Randomness is never drawn here: the RES edge draws come in as ``res_noise`` (see
:func:`draw_res_noise`), drawn member by member from each member's own generator, so that
every member sees the stream its solo run would see.
"""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F

from ...nn.agents import GaussianActor, with_agent_id
from ...nn.sgnn import _pair_tables, res_filter

__all__ = ["linear", "agent_mlp", "actor_forward", "critic_forward", "draw_res_noise",
           "mixer_forward"]

def _one(t: torch.Tensor) -> torch.Tensor:
    """A population of one's row: squeeze, not t[0], since select's backward allocates a
    zero tensor of the whole input and copies into it, squeeze's is a view."""
    return t.squeeze(0)


def linear(p: dict, name: str, x: torch.Tensor) -> torch.Tensor:
    """nn.Linear ``name`` of every member: x (P, ..., in) -> (P, ..., out)."""
    w = p[f"{name}.weight"]  # (P, out, in)
    b = p.get(f"{name}.bias")
    if w.shape[0] == 1:  # a population of one (a solo run): the plain product is cheaper
        return F.linear(_one(x), _one(w), None if b is None else _one(b)).unsqueeze(0)
    lead = x.shape[1:-1]
    x2 = x.reshape(x.shape[0], -1, x.shape[-1])
    y = torch.bmm(x2, w.transpose(1, 2)) if b is None else \
        torch.baddbmm(b.unsqueeze(1), x2, w.transpose(1, 2))
    return y.reshape(x.shape[0], *lead, w.shape[1])


def _two_layer(p: dict, name: str, x: torch.Tensor) -> torch.Tensor:
    return linear(p, f"{name}.2", torch.relu(linear(p, f"{name}.0", x)))


def agent_mlp(p: dict, prefix: str, x: torch.Tensor, n_layers: int) -> torch.Tensor:
    """:class:`svmix.nn.agents.AgentMLP` (tanh between layers): x (P, R, N, in) -> (P, R, N, out).

    Per-agent weights (P, N, in, out) run as one baddbmm over P*N matrices, shared ones
    (P, 1, in, out) as one over P."""
    P, R, N, _ = x.shape
    w0 = p[f"{prefix}.net.0.weight"]
    shared = w0.shape[1] == 1
    if P == 1 and not shared:  # a population of one: the solo module's ops, no fold copy
        h = _one(x).transpose(0, 1)  # (N, R, in)
        for i in range(n_layers):
            w, b = _one(p[f"{prefix}.net.{2 * i}.weight"]), _one(p[f"{prefix}.net.{2 * i}.bias"])
            h = torch.baddbmm(b.unsqueeze(1), h, w)
            if i < n_layers - 1:
                h = torch.tanh(h)
        return h.transpose(0, 1).unsqueeze(0)
    if shared:
        h = x.reshape(P, R * N, x.shape[-1])
    else:
        h = x.transpose(1, 2).reshape(P * N, R, x.shape[-1])
    for i in range(n_layers):
        w, b = p[f"{prefix}.net.{2 * i}.weight"], p[f"{prefix}.net.{2 * i}.bias"]
        if shared and P == 1:  # a population of one: one plain product
            h = torch.addmm(_one(_one(b)), _one(h), _one(_one(w))).unsqueeze(0)
        elif shared:
            h = torch.baddbmm(b[:, 0].unsqueeze(1), h, w[:, 0])
        else:
            h = torch.baddbmm(b.reshape(P * N, 1, -1), h, w.reshape(P * N, *w.shape[2:]))
        if i < n_layers - 1:
            h = torch.tanh(h)
    out = h.shape[-1]
    if shared:
        return h.reshape(P, R, N, out)
    return h.reshape(P, N, R, out).transpose(1, 2)


def _n_layers(body) -> int:
    """The linear layers of a solo AgentMLP (read off the module: acting asks every step)."""
    return (len(body._layers) + 1) // 2


def actor_forward(p: dict, actor: GaussianActor, obs: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """GaussianActor.forward of every member: obs (P, R, N, d) -> mean, std (P, R, N);
    ``actor`` is any member's solo module (its flags and constants, not its weights)."""
    x = with_agent_id(obs) if actor.agent_id else obs
    out = agent_mlp(p, "body", x, _n_layers(actor.body))
    mean = out[..., 0]
    if actor.state_dependent_std:
        raw = out[..., 1]
    else:
        raw = p["std_param"][:, None, :, 0].expand(mean.shape)
    std = actor.min_std + F.softplus(raw + actor._std_offset)
    return mean, std


def critic_forward(p: dict, critic, obs: torch.Tensor) -> torch.Tensor:
    """AgentCritic.forward of every member: (P, R, N, d) -> (P, R, N)."""
    x = with_agent_id(obs) if critic.agent_id else obs
    return agent_mlp(p, "body", x, _n_layers(critic.body))[..., 0]


# -- mixers -----------------------------------------------------------------------------
def draw_res_noise(generators: list[torch.Generator], rows: list[int], order: int,
                   num_agents: int, num_filters: int) -> torch.Tensor:
    """The uniforms of SGNN's RES draws for each member, laid out (K, pairs, P, R_max, F).

    Member k draws (K, pairs, rows[k], F) from its own generator, the draw the solo SGNN
    makes for a forward pass over rows[k] rows; rows past rows[k] are 1.0, which no keep
    probability p <= 1 keeps. The member axis sits inside the pair axis so that the filter
    runs over one long (P*R*F) column axis, as the solo one does over (R*F)."""
    n_pairs = num_agents * (num_agents - 1) // 2
    # Filled in place: on the merge this tensor is ~100 MB per update, and a torch.ones
    # followed by a torch.rand and a copy per member touched it three times. uniform_ on
    # the strided member view draws the same numbers, in the same order, as torch.rand of
    # that shape (tests/test_population_sgnn.py checks it).
    out = torch.empty(order, n_pairs, len(generators), max(rows), num_filters)
    if order > 0:
        for k, (g, r) in enumerate(zip(generators, rows)):
            out[:, :, k, :r].uniform_(generator=g)
            out[:, :, k, r:] = 1.0
    return out


def _sgnn(p: dict, sgnn, values: torch.Tensor, mask: torch.Tensor, noise: torch.Tensor,
          keep_prob: torch.Tensor) -> torch.Tensor:
    """SGNN.forward (sampled) of every member: values, mask (P, R, N) -> V_agg (P, R, N).
    ``keep_prob`` (P,) may differ between members (the SGNN study's p). ``noise`` (from
    :func:`draw_res_noise`) is used up: it is thresholded in place into the 0/1 edges."""
    P, R, n = values.shape
    order, f = sgnn.order, sgnn.num_filters
    v0 = torch.where(mask, values, 0.0)
    h = p["sgnn.taps"].abs() if sgnn.monotone else p["sgnn.taps"]  # (P, F, K+1)
    kept = noise if noise.shape[3] == R else noise[:, :, :, :R]
    kept = kept.lt_(keep_prob.view(1, 1, P, 1, 1).to(kept.dtype))  # (K, pairs, P, R, F) 0/1
    if order > 0 and not bool(mask.all()):
        pairs, _ = _pair_tables(n, v0.dtype, v0.device)
        both = (mask[..., pairs[0]] & mask[..., pairs[1]]).to(v0.dtype)  # (P, R, pairs)
        kept.mul_(both.permute(2, 0, 1)[None, :, :, :, None])
    scale = mask.sum(-1).clamp(min=1).to(v0.dtype)[:, :, None] if sgnn.normalise else None
    vk = v0.permute(2, 0, 1)[..., None].expand(n, P, R, f)  # (N, P, R, F)
    u = res_filter(vk, kept, [h[:, None, :, k] for k in range(order + 1)], sgnn.shift, scale)
    features = torch.relu(u.permute(1, 2, 0, 3)) * mask[..., None]  # (P, R, N, F)
    flat = features.reshape(P, R, n * f)
    w_in, w_out = p["sgnn.readout_in.weight"], p["sgnn.readout_out.weight"]
    if sgnn.monotone:
        p = {**p, "sgnn.readout_in.weight": w_in.abs(), "sgnn.readout_out.weight": w_out.abs()}
    hidden = torch.relu(linear(p, "sgnn.readout_in", flat))
    return linear(p, "sgnn.readout_out", hidden) * mask


def _vmix(p: dict, prefix: str, embed_dim: int, values, state, mask) -> torch.Tensor:
    P, R, n = values.shape
    m = mask.to(values.dtype)
    w1 = _two_layer(p, f"{prefix}hyper_w1", state).abs().reshape(P, R, embed_dim, n)
    w1 = w1 * m.unsqueeze(-2)
    v = torch.where(mask, values, 0.0)
    hidden = F.elu((w1 @ v.unsqueeze(-1)).squeeze(-1) + linear(p, f"{prefix}hyper_b1", state))
    w2 = _two_layer(p, f"{prefix}hyper_w2", state).abs()
    return (w2 * hidden).sum(-1) + _two_layer(p, f"{prefix}hyper_b2", state).squeeze(-1)


def _mgan(p: dict, mixer, values, state, mask, obs) -> torch.Tensor:
    P, R, n = values.shape
    H, W = mixer.num_heads, mixer.width

    def heads(x):  # (P, R, N, H*W) -> (P, R, H, N, W)
        return x.reshape(P, R, n, H, W).transpose(-2, -3)

    o = torch.where(mask.unsqueeze(-1), obs, 0.0)
    e = torch.tanh(linear(p, "embed", o))
    q, k = heads(linear(p, "query", e)), heads(linear(p, "key", e))
    scores = q @ k.transpose(-1, -2) / math.sqrt(W)
    present = mask.unsqueeze(-2).unsqueeze(-2)
    scores = scores.masked_fill(~present, float("-inf"))
    any_present = mask.any(-1)[..., None, None, None]
    attn = torch.softmax(scores.masked_fill(~any_present, 0.0), dim=-1) * present
    senders = mask.to(attn.dtype).unsqueeze(-2).unsqueeze(-1)
    n_present = mask.sum(-1).clamp(min=1).to(attn.dtype)[..., None, None]
    alpha = (attn * senders).sum(-2) / n_present  # (P, R, H, N)
    per_head = (alpha * torch.where(mask, values, 0.0).unsqueeze(-2)).sum(-1)
    w = _two_layer(p, "hyper_w", state).abs()
    return (w * per_head).sum(-1) + _two_layer(p, "hyper_b", state).squeeze(-1)


def _central(p: dict, mixer, state, mask) -> torch.Tensor:
    x = torch.cat([state, mask.to(state.dtype)], dim=-1)
    n_lin = sum(1 for k in p if k.startswith("net.") and k.endswith(".weight"))
    for i in range(n_lin):
        x = linear(p, f"net.{2 * i}", x)
        if i < n_lin - 1:
            x = torch.tanh(x)
    return x.squeeze(-1)


def mixer_forward(p: dict, mixer, values, state, mask, obs, noise=None, keep_prob=None):
    """mixer(values, state, mask, obs) of every member (P, R); ``p`` holds the mixer's own
    parameter names. The built-in mixers (svmix, vmix/qmix, vdn, mgan, central) run as
    batched products; any other through :func:`vmapped_mixer`."""
    from ...nn.mixers import CentralCritic, MGANMixer, SVMIXMixer, VDNMixer, VMIXMixer

    if isinstance(mixer, SVMIXMixer):
        v_agg = _sgnn(p, mixer.sgnn, values, mask, noise, keep_prob)
        return _vmix(p, "vmix.", mixer.vmix.embed_dim, v_agg, state, mask)
    if isinstance(mixer, VMIXMixer):
        return _vmix(p, "", mixer.embed_dim, values, state, mask)
    if isinstance(mixer, VDNMixer):
        return torch.where(mask, values, 0.0).sum(-1)
    if isinstance(mixer, MGANMixer):
        return _mgan(p, mixer, values, state, mask, obs)
    if isinstance(mixer, CentralCritic):
        return _central(p, mixer, state, mask)
    return vmapped_mixer(p, mixer, values, state, mask, obs)


def vmapped_mixer(p: dict, mixer, values, state, mask, obs) -> torch.Tensor:
    """Any other registered mixer (one defined outside svmix, say): its own forward over the
    member axis, torch.func.vmap of functional_call with each member's parameters. A mixer
    that draws random numbers inside its forward cannot be batched this way (its members
    would not see their solo streams); the built-in SVMIX takes its draws as inputs."""
    from torch.func import functional_call, vmap

    def one(params, v, st, m, o):
        return functional_call(mixer, params, (v, st, m, o))

    return vmap(one, in_dims=(0, 0, 0, 0, None if obs is None else 0))(
        p, values, state, mask, obs)
