"""Per-agent actor and critic MLPs, batched over the agent axis.

Every agent owns its own weights (the paper: "each agent has its own parameters"), but the N
networks are evaluated together: weights are stacked into tensors of shape (N, in, out) and
applied with a single einsum, so a forward pass costs one kernel per layer whatever N is.
``share_parameters=True`` stores a single set (1, in, out) used by every agent.

Every parameter tensor keeps the agent axis first (size N, or 1 when shared); the per-agent
parameter count relies on that.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn
from torch.nn import functional as F

__all__ = [
    "BatchedLinear",
    "AgentMLP",
    "GaussianActor",
    "gaussian_log_prob",
    "gaussian_entropy",
    "AgentCritic",
    "parameter_count_per_agent",
    "with_agent_id",
    "tanh_log_det_jacobian",
]


class BatchedLinear(nn.Module):
    """N independent affine maps applied in one call.

    Args:
        num_agents: N.
        in_features, out_features: layer widths.
        share_parameters: store one (1, in, out) set broadcast to every agent.
        gain: orthogonal-init gain, applied to each agent's matrix separately.

    Shapes: input (..., N, in) -> output (..., N, out).
    """

    def __init__(
        self,
        num_agents: int,
        in_features: int,
        out_features: int,
        share_parameters: bool = False,
        gain: float = math.sqrt(2.0),
    ) -> None:
        super().__init__()
        if num_agents < 1:
            raise ValueError(f"num_agents must be >= 1, got {num_agents}")
        self.num_agents = num_agents
        self.in_features = in_features
        self.out_features = out_features
        self.share_parameters = share_parameters
        sets = 1 if share_parameters else num_agents
        self.weight = nn.Parameter(torch.empty(sets, in_features, out_features))
        self.bias = nn.Parameter(torch.zeros(sets, out_features))
        self.reset_parameters(gain)

    @torch.no_grad()
    def reset_parameters(self, gain: float = math.sqrt(2.0)) -> None:
        """Orthogonal weights per agent (so agents start different but equally scaled), zero bias."""
        # A single orthogonal_ call on the 3-D tensor would flatten the agent axis into the
        # matrix and couple the agents; each agent gets its own orthogonal matrix instead.
        for w in self.weight:
            nn.init.orthogonal_(w, gain=gain)
        self.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-2] != self.num_agents:
            raise ValueError(
                f"expected agent axis of size {self.num_agents} at dim -2, got shape {tuple(x.shape)}"
            )
        if self.share_parameters:
            return torch.addmm(self.bias[0], x.reshape(-1, self.in_features), self.weight[0]).reshape(
                *x.shape[:-1], self.out_features)
        # One batched GEMM with the agent axis as the batch: (N, rows, in) @ (N, in, out) + b.
        # baddbmm is ~2x cheaper than the equivalent einsum for the small per-step batches.
        if x.dim() == 3:
            return torch.baddbmm(self.bias.unsqueeze(1), x.transpose(0, 1), self.weight).transpose(0, 1)
        lead = x.shape[:-2]
        xn = x.reshape(-1, self.num_agents, self.in_features).transpose(0, 1)
        y = torch.baddbmm(self.bias.unsqueeze(1), xn, self.weight)  # (N, rows, out)
        return y.transpose(0, 1).reshape(*lead, self.num_agents, self.out_features)

    def extra_repr(self) -> str:
        return (
            f"num_agents={self.num_agents}, in_features={self.in_features}, "
            f"out_features={self.out_features}, share_parameters={self.share_parameters}"
        )


class AgentMLP(nn.Module):
    """Stack of :class:`BatchedLinear` layers with an activation between them.

    Args:
        num_agents: N.
        in_dim: per-agent input width d.
        hidden: hidden widths, e.g. (64, 64).
        out_dim: per-agent output width.
        share_parameters: one set of weights for all agents.
        activation: module class used between layers (Tanh, the usual PPO choice).
        output_gain: orthogonal gain of the last layer (small for policy means, 1 for values).

    Shapes: (..., N, in_dim) -> (..., N, out_dim).
    """

    def __init__(
        self,
        num_agents: int,
        in_dim: int,
        hidden: Sequence[int],
        out_dim: int,
        share_parameters: bool = False,
        activation: type[nn.Module] = nn.Tanh,
        output_gain: float = 1.0,
    ) -> None:
        super().__init__()
        widths = [in_dim, *hidden]
        layers: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            layers.append(BatchedLinear(num_agents, a, b, share_parameters, gain=math.sqrt(2.0)))
            layers.append(activation())
        layers.append(BatchedLinear(num_agents, widths[-1], out_dim, share_parameters, gain=output_gain))
        self.net = nn.Sequential(*layers)
        self._layers = tuple(layers)  # plain tuple (not registered): the forward loop

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Same as self.net(x), but the activations stay agent-major (N, rows, width) from the
        # first layer to the last: one transpose in, one out, one baddbmm per layer, and no
        # nn.Module call overhead per layer (acting runs this once per env step).
        layers = self._layers
        first = layers[0]
        if x.shape[-2] != first.num_agents:
            raise ValueError(
                f"expected agent axis of size {first.num_agents} at dim -2, got shape {tuple(x.shape)}"
            )
        if first.share_parameters:
            for layer in layers:
                x = layer.forward(x)
            return x
        lead, n = x.shape[:-2], first.num_agents
        h = x.reshape(-1, n, x.shape[-1]).transpose(0, 1)  # (N, rows, in)
        for layer in layers:
            if isinstance(layer, BatchedLinear):
                h = torch.baddbmm(layer.bias.unsqueeze(1), h, layer.weight)
            else:
                h = layer.forward(h)
        return h.transpose(0, 1).reshape(*lead, n, h.shape[-1])


_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_LOG_2 = math.log(2.0)


def with_agent_id(obs: torch.Tensor) -> torch.Tensor:
    """obs (..., N, d) -> (..., N, d + N): each agent's observation with its slot one-hot, so
    that one shared network can still act differently per slot."""
    n = obs.shape[-2]
    eye = torch.eye(n, dtype=obs.dtype, device=obs.device).expand(*obs.shape[:-1], n)
    return torch.cat([obs, eye], -1)


def tanh_log_det_jacobian(u: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh(u)^2), computed as 2 (log 2 - u - softplus(-2u)): finite for any u
    (the direct form is log(0) = -inf once tanh rounds to 1)."""
    return 2.0 * (_LOG_2 - u - F.softplus(-2.0 * u))


def gaussian_log_prob(mean: torch.Tensor, std: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """log N(x; mean, std^2), elementwise; what torch.distributions.Normal.log_prob gives, without
    building a distribution object (and its argument validation) per call."""
    z = (x - mean) / std
    return -0.5 * z * z - std.log() - _HALF_LOG_2PI


def gaussian_entropy(std: torch.Tensor) -> torch.Tensor:
    """Entropy of N(., std^2), elementwise: 1/2 + 1/2 log(2 pi) + log std."""
    return 0.5 + _HALF_LOG_2PI + std.log()


def _inverse_softplus(y: float) -> float:
    return y + math.log(-math.expm1(-y))


class GaussianActor(nn.Module):
    """Per-agent Gaussian policy over a scalar action: o_i -> (mu_i, sigma_i).

    Args:
        num_agents: N.
        obs_dim: d.
        hidden: hidden widths of each agent's MLP.
        share_parameters: one policy for all agents.
        log_std_init: log of the initial standard deviation.
        state_dependent_std: the MLP outputs sigma as a second head (the paper's actor outputs
            mu_i and sigma_i); otherwise sigma is a free per-agent parameter.
        min_std: floor added to sigma so log-probabilities stay finite.
        agent_id: append each agent's slot one-hot to its observation (useful with
            ``share_parameters``: one network, slot-specific behaviour).
        squash: None (the paper: a plain Gaussian; the environment clips the acceleration to
            its bounds, so the executed action is not the sample and the mean mu is not the
            mean executed action) or (low, high): the executed action is
            a = c + h tanh(u), c = (high + low)/2, h = (high - low)/2, u ~ N(mu, sigma^2), always
            inside the bounds; its log-density is log N(u; mu, sigma) - log(h (1 - tanh(u)^2)).
            The deterministic action is c + h tanh(mu), the median of a.

    Samples are always returned as u (the Gaussian variable, stored for the PPO ratio:
    inverting tanh near the bounds is ill-conditioned); :meth:`to_env` maps u to the action the
    environment executes. Without squashing ``to_env`` is the identity.

    sigma = min_std + softplus(raw + c), with c chosen so that sigma = exp(log_std_init) when
    raw = 0. Softplus instead of exp keeps sigma from exploding for large raw outputs while
    keeping a gradient everywhere (a hard clamp would not). The action bounds of the
    environment are not applied here; the environment clips.

    Shapes: obs (..., N, d) -> mean (..., N), std (..., N).
    """

    def __init__(
        self,
        num_agents: int,
        obs_dim: int,
        hidden: Sequence[int] = (64, 64),
        share_parameters: bool = False,
        log_std_init: float = 0.0,
        state_dependent_std: bool = True,
        min_std: float = 1e-3,
        agent_id: bool = False,
        squash: tuple[float, float] | None = None,
    ) -> None:
        super().__init__()
        if squash is not None and not squash[0] < squash[1]:
            raise ValueError(f"squash bounds {squash!r} are invalid: need low < high")
        self.agent_id = agent_id
        self.squash = None if squash is None else (float(squash[0]), float(squash[1]))
        init_std = math.exp(log_std_init)
        if not init_std > min_std:
            raise ValueError(f"exp(log_std_init)={init_std} must exceed min_std={min_std}")
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.state_dependent_std = state_dependent_std
        self.min_std = min_std
        self._std_offset = _inverse_softplus(init_std - min_std)
        out_dim = 2 if state_dependent_std else 1
        # gain 0.01 on the output: near-zero means and near-initial std at the start, so early
        # exploration is set by log_std_init rather than by random weights.
        in_dim = obs_dim + (num_agents if agent_id else 0)
        self.body = AgentMLP(num_agents, in_dim, hidden, out_dim, share_parameters, output_gain=0.01)
        if not state_dependent_std:
            sets = 1 if share_parameters else num_agents
            self.std_param = nn.Parameter(torch.zeros(sets, 1))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (..., N, d) -> (mean (..., N), std (..., N)) of the Gaussian u, std >= min_std > 0."""
        out = self.body(with_agent_id(obs) if self.agent_id else obs)
        mean = out[..., 0]
        if self.state_dependent_std:
            raw = out[..., 1]
        else:
            raw = self.std_param[:, 0].expand(mean.shape)
        std = self.min_std + F.softplus(raw + self._std_offset)
        return mean, std

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        """Independent Normal per agent, batch shape (..., N)."""
        mean, std = self(obs)
        return torch.distributions.Normal(mean, std)

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """obs (..., N, d), samples u (..., N) -> log pi_i(a_i | o_i) (..., N) of the executed
        action a = to_env(u) (the squashed density when squashing)."""
        mean, std = self(obs)
        return self.log_prob_from(mean, std, actions)

    def log_prob_from(self, mean: torch.Tensor, std: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """log-density of a = to_env(u) given the Gaussian's (mean, std)."""
        logp = gaussian_log_prob(mean, std, u)
        if self.squash is None:
            return logp
        half = 0.5 * (self.squash[1] - self.squash[0])
        return logp - math.log(half) - tanh_log_det_jacobian(u)

    def to_env(self, u: torch.Tensor) -> torch.Tensor:
        """Samples (or means) u -> the action the environment executes."""
        if self.squash is None:
            return u
        low, high = self.squash
        return 0.5 * (high + low) + 0.5 * (high - low) * torch.tanh(u)

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (..., N, d) -> (a = mu + sigma * eps, log pi(a)) with eps ~ N(0, 1), both (..., N).

        The log-prob of a reparameterised sample is -eps^2/2 - log sigma - log(2 pi)/2 exactly,
        so no subtraction or division is needed."""
        mean, std = self(obs)
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        return self.sample_with(mean, std, eps)

    def sample_with(self, mean: torch.Tensor, std: torch.Tensor, eps: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`sample` with the Gaussian's (mean, std) and the standard normal draws
        ``eps`` given (population training draws each member's eps from its own stream)."""
        a = torch.addcmul(mean, std, eps)
        logp = torch.addcmul(std.log().neg_().sub_(_HALF_LOG_2PI), eps, eps, value=-0.5)
        if self.squash is not None:
            half = 0.5 * (self.squash[1] - self.squash[0])
            logp = logp - math.log(half) - tanh_log_det_jacobian(a)
        return a, logp


class AgentCritic(nn.Module):
    """Per-agent state-value MLP: o_i -> V_i(o_i).

    Shapes: obs (..., N, d) -> values (..., N).
    """

    def __init__(
        self,
        num_agents: int,
        obs_dim: int,
        hidden: Sequence[int] = (64, 64),
        share_parameters: bool = False,
        agent_id: bool = False,
    ) -> None:
        super().__init__()
        self.num_agents = num_agents
        self.obs_dim = obs_dim
        self.agent_id = agent_id
        in_dim = obs_dim + (num_agents if agent_id else 0)
        self.body = AgentMLP(num_agents, in_dim, hidden, 1, share_parameters, output_gain=1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(with_agent_id(obs) if self.agent_id else obs)[..., 0]


def parameter_count_per_agent(*modules: nn.Module) -> int:
    """Number of scalars in one agent's networks (e.g. ``parameter_count_per_agent(actor, critic)``).

    Counts one agent's slice of every parameter (the agent axis is always first), so the answer
    is the same with or without ``share_parameters``. With obs_dim 9 and the default (64, 64)
    widths: actor 4,930 + critic 4,865 = 9,795 (the paper's 11,653 matches no natural choice).
    """
    total = 0
    for module in modules:
        for p in module.parameters():
            total += p[0].numel()
    return total
