"""Value-decomposition mixers behind one interface, with a name registry.

Every mixer maps per-agent values to one total value:

    mixer(values (..., N), state (..., S), mask (..., N) bool, obs=None (..., N, d)) -> v_tot (...)

Absent agents (mask False) contribute nothing and get no gradient. Adding a mixer is one class
and one decorator line, e.g. the whole of VDN::

    @register_mixer("vdn")
    class VDNMixer(Mixer):
        def forward(self, values, state, mask=None, obs=None):
            return torch.where(self._mask(values, mask), values, 0.0).sum(-1)

    mixer = make_mixer("vdn", num_agents=7, state_dim=42, obs_dim=9)
    v_tot = mixer(values, state, mask)          # (...,)

Registered: vmix (alias qmix), svmix (SGNN in front of VMIX), vdn, mgan, and central
(MAPPO's centralised critic V(s_t), which ignores the V_i).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import nn
from torch.nn import functional as F

from .. import paper
from .sgnn import SGNN

__all__ = [
    "Mixer",
    "MIXERS",
    "register_mixer",
    "make_mixer",
    "VMIXMixer",
    "SVMIXMixer",
    "VDNMixer",
    "MGANMixer",
    "CentralCritic",
]

MIXERS: dict[str, type["Mixer"]] = {}


def register_mixer(*names: str) -> Callable[[type["Mixer"]], type["Mixer"]]:
    """Class decorator adding a Mixer subclass to MIXERS under one or more names."""
    if not names:
        raise ValueError("register_mixer needs at least one name")

    def decorate(cls: type["Mixer"]) -> type["Mixer"]:
        for name in names:
            if name in MIXERS and MIXERS[name] is not cls:
                raise ValueError(f"mixer name {name!r} already registered to {MIXERS[name].__name__}")
            MIXERS[name] = cls
        return cls

    return decorate


def make_mixer(name: str, num_agents: int, state_dim: int, obs_dim: int | None = None, **kwargs) -> "Mixer":
    """Build the mixer registered as ``name``; extra kwargs go to its constructor."""
    try:
        cls = MIXERS[name]
    except KeyError:
        raise ValueError(f"unknown mixer {name!r}; known mixers: {', '.join(sorted(MIXERS))}") from None
    return cls(num_agents, state_dim, obs_dim, **kwargs)


class Mixer(nn.Module):
    """Base class: stores sizes and resolves the mask; subclasses implement ``forward``.

    forward(values (..., N), state (..., S), mask (..., N) bool or None = all present,
    obs (..., N, d) or None) -> v_tot (...).
    """

    def __init__(self, num_agents: int, state_dim: int, obs_dim: int | None = None) -> None:
        super().__init__()
        self.num_agents = num_agents
        self.state_dim = state_dim
        self.obs_dim = obs_dim

    def _mask(self, values: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        if values.shape[-1] != self.num_agents:
            raise ValueError(f"expected {self.num_agents} agents at dim -1, got {tuple(values.shape)}")
        if mask is None:
            return torch.ones(values.shape, dtype=torch.bool, device=values.device)
        return mask.to(torch.bool).expand(values.shape)

    def forward(self, values, state, mask=None, obs=None):  # pragma: no cover - interface
        raise NotImplementedError


def _two_layer(inp: int, hidden: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, out))


@register_mixer("vmix", "qmix")
class VMIXMixer(Mixer):
    """QMIX-style monotone mixing of state values (paper eq. (eq9)).

    Hypernetworks on s give W1 = |hyper_w1(s)| (C, N), b1 = hyper_b1(s) (C),
    w2 = |hyper_w2(s)| (C), b2 = Linear-ReLU-Linear(s); V_tot = w2^T ELU(W1 V + b1) + b2.
    hyper_w1 and hyper_w2 are two-layer (width ``hypernet_hidden``), hyper_b1 is one layer,
    as in QMIX. Non-negative W1, w2 and the monotone ELU make V_tot non-decreasing in each V_i.

    Shapes: values (..., N), state (..., S), mask (..., N) -> (...).
    """

    def __init__(
        self,
        num_agents: int,
        state_dim: int,
        obs_dim: int | None = None,
        embed_dim: int = paper.EMBED_DIM,
        hypernet_hidden: int = 64,
    ) -> None:
        super().__init__(num_agents, state_dim, obs_dim)
        self.embed_dim = embed_dim
        self.hyper_w1 = _two_layer(state_dim, hypernet_hidden, embed_dim * num_agents)
        self.hyper_b1 = nn.Linear(state_dim, embed_dim)
        self.hyper_w2 = _two_layer(state_dim, hypernet_hidden, embed_dim)
        self.hyper_b2 = _two_layer(state_dim, hypernet_hidden, 1)

    def forward(self, values, state, mask=None, obs=None):
        mask = self._mask(values, mask)
        m = mask.to(values.dtype)
        lead = values.shape[:-1]
        w1 = self.hyper_w1(state).abs().reshape(*lead, self.embed_dim, self.num_agents)
        # Selecting V (torch.where) stops gradient into absent slots and ignores whatever
        # padding they hold; zeroing W1's columns too keeps the effective mixing weights of
        # empty slots at exactly 0.
        w1 = w1 * m.unsqueeze(-2)
        v = torch.where(mask, values, 0.0)
        hidden = F.elu((w1 @ v.unsqueeze(-1)).squeeze(-1) + self.hyper_b1(state))
        w2 = self.hyper_w2(state).abs()
        return (w2 * hidden).sum(-1) + self.hyper_b2(state).squeeze(-1)


@register_mixer("svmix")
class SVMIXMixer(Mixer):
    """SVMIX: V_agg = SGNN(V, mask), then V_tot = VMIX(V_agg, s, mask).

    SGNN kwargs: num_filters, order, keep_prob, shift, normalise, readout_hidden,
    sample_in_eval, monotone (see :class:`svmix.nn.sgnn.SGNN`). VMIX kwargs: embed_dim,
    hypernet_hidden. V_tot is monotone in V only with ``monotone=True`` (not the paper's
    SGNN, whose taps and READOUT are unconstrained). ``generator`` fixes the RES draw.

    Shapes: values (..., N), state (..., S), mask (..., N) -> (...).
    """

    def __init__(
        self,
        num_agents: int,
        state_dim: int,
        obs_dim: int | None = None,
        num_filters: int = paper.NUM_FILTERS,
        order: int = paper.ORDER,
        keep_prob: float = paper.KEEP_PROB,
        shift: str = "adjacency",
        normalise: bool = False,
        readout_hidden: int = 64,
        sample_in_eval: bool = True,
        monotone: bool = False,
        embed_dim: int = paper.EMBED_DIM,
        hypernet_hidden: int = 64,
    ) -> None:
        super().__init__(num_agents, state_dim, obs_dim)
        self.sgnn = SGNN(
            num_agents,
            num_filters=num_filters,
            order=order,
            keep_prob=keep_prob,
            shift=shift,
            normalise=normalise,
            readout_hidden=readout_hidden,
            sample_in_eval=sample_in_eval,
            monotone=monotone,
        )
        self.vmix = VMIXMixer(num_agents, state_dim, obs_dim, embed_dim, hypernet_hidden)

    def forward(self, values, state, mask=None, obs=None, generator: torch.Generator | None = None):
        mask = self._mask(values, mask)
        v_agg = self.sgnn(values, mask, generator=generator)
        return self.vmix(v_agg, state, mask)


@register_mixer("vdn")
class VDNMixer(Mixer):
    """VDN: V_tot = sum_i mask_i V_i (no parameters). Shapes: (..., N) -> (...)."""

    def forward(self, values, state, mask=None, obs=None):
        return torch.where(self._mask(values, mask), values, 0.0).sum(-1)


@register_mixer("mgan")
class MGANMixer(Mixer):
    """Multi-graph attention value decomposition (MGAN baseline).

    Each of H heads embeds the observations, e_i = W_e o_i (width ``width``), and runs
    scaled dot-product attention on the complete graph of present agents:
    a_{j->i} = softmax_i(q_j . k_i / sqrt(width)) over present i, with q = W_q e, k = W_k e.
    Agent i's head weight is the attention it receives, averaged over present senders:
    alpha_{i,h} = mean_j a_{j->i}, so alpha >= 0, sums to 1 over present agents and is 0 for
    absent ones (their keys get -inf). Then

        V_tot = sum_h |w_h(s)| sum_i alpha_{i,h} V_i + b(s),

    with w (H outputs) and b (1 output) from Linear-ReLU-Linear hypernets on s. Non-negative
    weights make V_tot non-decreasing in each V_i. Observations are required.

    Shapes: values (..., N), state (..., S), mask (..., N), obs (..., N, d) -> (...).
    """

    def __init__(
        self,
        num_agents: int,
        state_dim: int,
        obs_dim: int | None = None,
        num_heads: int = 4,
        width: int = 32,
        hypernet_hidden: int = 64,
    ) -> None:
        if obs_dim is None:
            raise ValueError("mgan needs obs_dim (it attends over the agents' observations)")
        super().__init__(num_agents, state_dim, obs_dim)
        self.num_heads = num_heads
        self.width = width
        self.embed = nn.Linear(obs_dim, num_heads * width)
        self.query = nn.Linear(num_heads * width, num_heads * width, bias=False)
        self.key = nn.Linear(num_heads * width, num_heads * width, bias=False)
        self.hyper_w = _two_layer(state_dim, hypernet_hidden, num_heads)
        self.hyper_b = _two_layer(state_dim, hypernet_hidden, 1)

    def agent_weights(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """obs (..., N, d), mask (..., N) bool -> alpha (..., H, N), each head summing to 1
        over present agents (all zero when no agent is present)."""
        lead, n = obs.shape[:-2], self.num_agents

        def heads(x: torch.Tensor) -> torch.Tensor:  # (..., N, H*W) -> (..., H, N, W)
            return x.reshape(*lead, n, self.num_heads, self.width).transpose(-2, -3)

        # Padding rows may hold anything (even nan); absent senders must not reach the sums.
        obs = torch.where(mask.unsqueeze(-1), obs, 0.0)
        e = torch.tanh(self.embed(obs))
        q, k = heads(self.query(e)), heads(self.key(e))
        scores = q @ k.transpose(-1, -2) / math.sqrt(self.width)  # (..., H, N_from, N_to)
        present = mask.unsqueeze(-2).unsqueeze(-2)  # (..., 1, 1, N_to)
        scores = scores.masked_fill(~present, float("-inf"))
        # A row with no present target would be all -inf (NaN softmax); give it zeros instead.
        any_present = mask.any(-1)[..., None, None, None]
        attn = torch.softmax(scores.masked_fill(~any_present, 0.0), dim=-1) * present
        senders = mask.to(attn.dtype).unsqueeze(-2).unsqueeze(-1)  # (..., 1, N_from, 1)
        n_present = mask.sum(-1).clamp(min=1).to(attn.dtype)[..., None, None]
        return (attn * senders).sum(-2) / n_present

    def forward(self, values, state, mask=None, obs=None):
        if obs is None:
            raise ValueError("mgan mixer needs obs of shape (..., N, obs_dim); got obs=None")
        mask = self._mask(values, mask)
        alpha = self.agent_weights(obs, mask)  # (..., H, N)
        per_head = (alpha * torch.where(mask, values, 0.0).unsqueeze(-2)).sum(-1)  # (..., H)
        w = self.hyper_w(state).abs()
        return (w * per_head).sum(-1) + self.hyper_b(state).squeeze(-1)


@register_mixer("central")
class CentralCritic(Mixer):
    """MAPPO's centralised critic written as a mixer: V(s_t) from the global state (and mask).

    The per-agent values are ignored on purpose (MAPPO has no decomposition); being a mixer
    lets the value-decomposition learner train it unchanged: its "V_tot" is V(s_t). The
    agent mask is appended to the state so the critic knows which slots are filled (merge's
    state zero-pads empty slots, which alone cannot tell an empty slot from a stopped car
    at the origin). ``hidden``: widths of the tanh MLP (the learner passes its actor/critic
    widths). Absent agents therefore change nothing: neither their values nor their
    observations are read.

    Shapes: values (..., N) (shape only), state (..., S), mask (..., N) -> (...).
    """

    def __init__(
        self,
        num_agents: int,
        state_dim: int,
        obs_dim: int | None = None,
        hidden: tuple[int, ...] = (64, 64),
    ) -> None:
        super().__init__(num_agents, state_dim, obs_dim)
        widths = [state_dim + num_agents, *hidden]
        layers: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            layers += [nn.Linear(a, b), nn.Tanh()]
        layers.append(nn.Linear(widths[-1], 1))
        self.net = nn.Sequential(*layers)

    def forward(self, values, state, mask=None, obs=None):
        mask = self._mask(values, mask)
        x = torch.cat([state, mask.to(state.dtype)], dim=-1)
        return self.net(x).squeeze(-1)
