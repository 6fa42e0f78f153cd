"""Value-decomposition PPO (paper Algorithm 1): one learner, a mixer each.

PPO actors pi_i(a_i | o_i) and critics V_i(o_i) per agent; a mixer from
:mod:`svmix.nn.mixers` turns the V_i into V_tot(o_t). ``algo`` names the mixer:

    svmix -> SGNN + VMIX,  qmix -> VMIX on the raw V_i,  vdn -> sum,  mgan -> attention.

One update (:meth:`VDPPO.update`) takes a :class:`Segment` (up to N_batch time steps of B
envs) and runs N_epoch full-batch epochs. Each epoch recomputes V_tot(o_j), the detached
bootstrap V_tot(o_{|B|+1}), the returns G and A = G - V_tot(o_j); the value path (critics +
mixer) minimises 1/2 A^2, the actors the PPO clip loss with A detached, each with its own
optimiser and gradient clipping.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from ..nn.agents import (AgentCritic, GaussianActor, gaussian_entropy,
                         parameter_count_per_agent)
from ..nn.mixers import make_mixer
from ..nn.value_norm import ValueNorm
from .diagnostics import action_spread, explained_variance
from .losses import discounted_returns, gae_advantages, ppo_clip_loss, value_loss

__all__ = ["VD_ALGOS", "VDPPOConfig", "Segment", "bootstrap_rows", "segment_returns", "VDPPO"]

#: --algo choices served by this learner (all are mixer registry names).
VD_ALGOS = ("svmix", "qmix", "vdn", "mgan")
ADVANTAGES = ("nstep", "gae")
ACTION_DISTS = ("gaussian", "tanh")


@dataclass(frozen=True)
class VDPPOConfig:
    """Hyperparameters of the value-decomposition PPO learner.

    Paper values (SPEC 3): gamma, clip_eps, num_filters F, order K, keep_prob p. SPEC's
    suggestions: batch_size N_batch = 256, epochs N_epoch = 4 (N_epoch * N_batch = 1024),
    embed_dim C = 32. Everything else is our choice (the paper is silent), picked as common
    PPO defaults: (64, 64) tanh MLPs, Adam with lr 3e-4 (actor) / 1e-3 (value path), global
    gradient-norm clip 0.5, initial sigma = exp(log_std_init) = 1 m/s^2, no entropy bonus and
    no advantage normalisation (the paper's loss, eq. (10), has neither).

    These defaults were kept after a short sweep on figureeight1 (40 training episodes, seeds
    0 and 1, seed 2 too for the two front runners; test U = mean of the 5 test episodes, "c" =
    collided test episodes of 5; one thread each, two runs at a time):

    ============================  ===================  ===================  ==============
    change from the defaults      U@30 (s0 / s1 / s2)  U@40 (s0 / s1 / s2)  c@30+40 (/10)
    ============================  ===================  ===================  ==============
    none (defaults)               .066 / .045 / .094   .081 / .093 / .096   0 / 0 / 0
    lr_actor 1e-3                 .062 / .039          .070 / .086          0 / 0
    lr_actor 3e-3                 .054 / .055          .092 / .020          0 / 0
    max_grad_norm 5               .053 / .045          .059 / .062          0 / 0
    normalize_advantages          .077 / .084 / .107   .130 / .093 / .048   1 / 3 / 0
    norm_adv + lr_actor 1e-3      .044 / .033          .038 / .096          0 / 0
    norm_adv + log_std_init -.69  .019 / .048          .102 / .048          5 / 0
    log_std_init -0.69 (sigma .5) .073 / .071          .066 / .044          0 / 0
    ============================  ===================  ===================  ==============

    A larger actor lr does move the policy (approx-KL 2e-4 -> 7e-3, clip fraction 0 -> 0.08
    at 1e-3; 0.12-0.25 and unstable at 3e-3) but does not raise U by episode 40; a looser
    gradient clip is worse (Adam is insensitive to the gradient's scale, the clip mostly caps
    outliers). Advantage normalisation is the only change with a higher mean U at 30-40, but
    with more collisions (4 of 30 test episodes at 30/40, 5 of 5 at episode 50 for seed 2,
    19 vs 5 training-episode collisions in 3 x 40) and no clear margin at 2-3 seeds; extended
    to 60 episodes it falls behind (U@60 .056 / .009 / .139 with 5 collisions, defaults .081 /
    .125 / .087 with none), so it stays an option, not the default.

    At the full 300 episodes (2026-12-13, seeds 0-3, mean test U over the evaluations at
    210-300 episodes / share of collided test episodes there): defaults .071 / .315 / .121 /
    .092 (mean .150, collided 24 %); normalize_advantages .270 / .206 / .069 / .126 (mean .168,
    collided 36 %); per_agent_ratio on seeds 0 and 1 ended at .226 and .004 (defaults .042 and
    .362). No setting beats the seed-to-seed spread, so the defaults stay the paper's.
    """

    algo: str = "svmix"  #: mixer name: svmix | qmix | vdn | mgan
    gamma: float = 0.99
    clip_eps: float = 0.2
    batch_size: int = 256  #: N_batch, time steps per segment (of all B envs)
    epochs: int = 4  #: N_epoch, full-batch epochs per segment
    lr_actor: float = 3e-4
    lr_value: float = 1e-3  #: critics + SGNN + VMIX (one optimiser)
    max_grad_norm: float = 0.5  #: per optimiser, global L2 norm
    hidden: tuple[int, ...] = (64, 64)  #: actor and critic hidden widths
    share_parameters: bool = False  #: one actor/critic for all agents (paper: separate)
    log_std_init: float = 0.0
    state_dependent_std: bool = True  #: sigma_i(o_i) from the actor MLP, as in the paper
    entropy_coef: float = 0.0
    normalize_advantages: bool = False  #: actor sees (A - mean) / std; not the paper's
    per_agent_ratio: bool = False  #: one ratio per agent instead of the joint ratio
    bootstrap_truncation: bool = False  #: horizon is not terminal: bootstrap V_tot(final obs)
    # SGNN (svmix only)
    num_filters: int = 32  #: F
    order: int = 3  #: K
    keep_prob: float = 0.7  #: p, RES edge keep probability
    shift: str = "adjacency"  #: S_k = A_k + I ("adjacency") or L_k ("laplacian")
    normalise_shift: bool = False
    readout_hidden: int = 64
    # VMIX (svmix, qmix)
    embed_dim: int = 32  #: C
    hypernet_hidden: int = 64
    # MGAN
    mgan_heads: int = 4
    mgan_width: int = 32
    # Ingredients of the `tuned` preset (svmix/algos/presets.py), each switchable on its own;
    # every default is the paper's learner (SPEC 3). share_parameters, normalize_advantages,
    # per_agent_ratio and normalise_shift above are ingredients too.
    agent_id_input: bool = False  #: append the slot one-hot to actor and critic inputs
    minibatches: int = 1  #: minibatches per epoch over the segment (1: full-batch steps)
    advantage: str = "nstep"  #: "nstep" (SPEC 3's segment return minus V) or "gae"
    gae_lambda: float = 0.95  #: GAE lambda (advantage="gae" only)
    value_norm: bool = False  #: the value path predicts ValueNorm-normalised targets
    action_dist: str = "gaussian"  #: "gaussian" (the env clips) or "tanh" (squashed, in bounds)
    action_low: float = -3.0  #: executed-action bounds for action_dist="tanh" (the scenarios'
    action_high: float = 3.0  #: rl_accel_min/max_mps2; protocol.train takes them from the env)

    def __post_init__(self) -> None:
        if self.algo not in VD_ALGOS:
            raise ValueError(f"algo={self.algo!r} is invalid: must be one of {VD_ALGOS}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma={self.gamma!r} is invalid: must be in [0, 1]")
        if not self.clip_eps > 0:
            raise ValueError(f"clip_eps={self.clip_eps!r} is invalid: must be > 0")
        for name in ("batch_size", "epochs", "num_filters", "embed_dim", "mgan_heads", "mgan_width"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be >= 1")
        if self.order < 0:
            raise ValueError(f"order={self.order!r} is invalid: must be >= 0")
        if not 0.0 <= self.keep_prob <= 1.0:
            raise ValueError(f"keep_prob={self.keep_prob!r} is invalid: must be in [0, 1]")
        for name in ("lr_actor", "lr_value", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be > 0")
        if not isinstance(self.minibatches, int) or self.minibatches < 1:
            raise ValueError(f"minibatches={self.minibatches!r} is invalid: must be an integer >= 1")
        if self.advantage not in ADVANTAGES:
            raise ValueError(f"advantage={self.advantage!r} is invalid: must be one of {ADVANTAGES}")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda={self.gae_lambda!r} is invalid: must be in [0, 1]")
        if self.action_dist not in ACTION_DISTS:
            raise ValueError(f"action_dist={self.action_dist!r} is invalid: must be one of "
                             f"{ACTION_DISTS}")
        if not self.action_low < self.action_high:
            raise ValueError(f"action_low={self.action_low!r} must be below action_high="
                             f"{self.action_high!r}")
        # YAML round trips give lists; keep the dataclass hashable and comparable.
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))

    @classmethod
    def from_dict(cls, d: dict) -> "VDPPOConfig":
        """Build from a dict, ignoring unknown keys (so a run's config.yaml can be fed back)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})

    def mixer_kwargs(self) -> dict:
        if self.algo == "svmix":
            return dict(num_filters=self.num_filters, order=self.order, keep_prob=self.keep_prob,
                        shift=self.shift, normalise=self.normalise_shift,
                        readout_hidden=self.readout_hidden, embed_dim=self.embed_dim,
                        hypernet_hidden=self.hypernet_hidden)
        if self.algo == "qmix":
            return dict(embed_dim=self.embed_dim, hypernet_hidden=self.hypernet_hidden)
        if self.algo == "mgan":
            return dict(num_heads=self.mgan_heads, width=self.mgan_width,
                        hypernet_hidden=self.hypernet_hidden)
        return {}


@dataclass
class Segment:
    """One batch B of Algorithm 1, time-major: T <= N_batch steps of B envs.

    obs (T,B,N,d), state (T,B,S), mask (T,B,N) bool: o_t; actions (T,B,N) raw Gaussian
    samples (before the env's clipping) and logp (T,B,N) their log-probs at collection;
    rewards (T,B); terminated/truncated (T,B) bool, kept apart; next_obs/next_state/next_mask:
    o_{t+1} of the same episode (the final observation where the episode ended, not the
    auto-reset one); valid (T,B) bool, False for steps of an env whose episode of this round
    had already ended (those rows are padding and weigh nothing); graph (B,N,N) bool or None,
    the V2V communication graph after the segment's last step (FIRL's consensus graph).
    """

    obs: torch.Tensor
    state: torch.Tensor
    mask: torch.Tensor
    actions: torch.Tensor
    logp: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    next_obs: torch.Tensor
    next_state: torch.Tensor
    next_mask: torch.Tensor
    valid: torch.Tensor = field(default=None)  # type: ignore[assignment]
    graph: torch.Tensor | None = None  #: (B,N,N) bool V2V graph G_t after the last step

    def __post_init__(self) -> None:
        if self.valid is None:
            self.valid = torch.ones(self.rewards.shape, dtype=torch.bool)


def _episode_flags(seg: Segment, bootstrap_truncation: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """(stop, cut) (T,B) bool: rows whose return has no successor term / bootstraps instead."""
    term = seg.terminated.bool()
    trunc = seg.truncated.bool() & ~term
    if not bootstrap_truncation:
        # The paper's done: the horizon counts as terminal.
        return term | trunc, torch.zeros_like(trunc)
    return term, trunc


def bootstrap_rows(seg: Segment, bootstrap_truncation: bool) -> torch.Tensor:
    """(T,B) bool, rows whose return reads V_tot(o_{t+1}): the last row unless its episode
    ended there, and (with ``bootstrap_truncation``) rows that hit the horizon."""
    stop, cut = _episode_flags(seg, bootstrap_truncation)
    need = cut.clone()
    need[-1] |= ~stop[-1]
    return need & seg.valid


def segment_returns(
    seg: Segment,
    next_values: torch.Tensor,
    gamma: float,
    bootstrap_truncation: bool,
) -> torch.Tensor:
    """Returns G_j (T,B) of a segment (paper eq. (advantage_in_batch) with done).

    Args:
        seg: the segment.
        next_values: (T,B) detached V_tot(o_{t+1}); read only at :func:`bootstrap_rows`.
        gamma: discount.
        bootstrap_truncation: False = the paper's ``done = 1 at t = T`` (no bootstrap at the
            horizon); True = a time limit is not terminal, bootstrap V_tot(final obs).

    A collision (terminated) never bootstraps. Every episode end also stops the sum from
    running into the rows that follow it (the next episode, or padding).
    """
    stop, cut = _episode_flags(seg, bootstrap_truncation)
    return discounted_returns(seg.rewards, stop, next_values, gamma, truncated=cut)


def _adam(params, lr: float):
    """Adam, computed by torch's fused kernel (one kernel for all parameters: ~3x cheaper per
    step on CPU than the per-tensor loop) but without torch.optim, whose every optimiser
    imports torch._dynamo (~1 s of start-up) on first use (svmix.algos.adam); the plain
    torch Adam where this torch lacks the fused kernel (the same update rule)."""
    from .adam import FusedAdam, fused_kernel_available
    params = list(params)
    if fused_kernel_available():
        return FusedAdam(params, lr=lr)
    return torch.optim.Adam(params, lr=lr)


def build_agents(c: VDPPOConfig, num_agents: int, obs_dim: int
                 ) -> tuple[GaussianActor, AgentCritic]:
    """The per-agent actors and critics every PPO learner here starts from."""
    squash = (c.action_low, c.action_high) if c.action_dist == "tanh" else None
    actor = GaussianActor(num_agents, obs_dim, c.hidden, c.share_parameters,
                          log_std_init=c.log_std_init, state_dependent_std=c.state_dependent_std,
                          agent_id=c.agent_id_input, squash=squash)
    return actor, AgentCritic(num_agents, obs_dim, c.hidden, c.share_parameters,
                              agent_id=c.agent_id_input)


def uses_paper_update(c: VDPPOConfig) -> bool:
    """The paper's update (N_epoch full-batch epochs, the value loss on the same forward pass
    as the targets) serves every config without minibatches, GAE or value normalisation;
    the others take the minibatch update."""
    return c.minibatches == 1 and c.advantage == "nstep" and not c.value_norm


def sample_actions(actor: GaussianActor, obs: np.ndarray, deterministic: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """obs (B,N,d) -> (actions (B,N), logp (B,N)). Samples u of the actor's Gaussian (the
    segment stores them; :meth:`PPOLearnerBase.env_actions` turns them into what the env
    executes: the same numbers for the paper's Gaussian, which the env clips to its bounds,
    the squashed ones for action_dist="tanh"). ``deterministic`` gives the executed mean
    action (mu_i, or the squashed mu_i) for evaluation."""
    with torch.inference_mode():
        o = torch.as_tensor(obs, dtype=torch.float32)
        if deterministic:
            mean, _ = actor(o)
            mean = actor.to_env(mean)
            return mean.numpy().astype(np.float64), np.zeros(mean.shape, np.float32)
        a, logp = actor.sample(o)
        return a.numpy().astype(np.float64), logp.numpy()


class PPOLearnerBase(nn.Module):
    """What every PPO learner here shares: per-agent actors and critics, two optimisers
    (actor / value path), acting, parameter counts and checkpoints."""

    actor_opt: torch.optim.Optimizer
    value_opt: torch.optim.Optimizer

    def act(self, obs: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """obs (B,N,d) -> (actions (B,N), logp (B,N)); see :func:`sample_actions`."""
        return sample_actions(self.actor, obs, deterministic)

    def env_actions(self, samples: np.ndarray) -> np.ndarray:
        """Samples from :meth:`act` -> the accelerations to step the env with."""
        if self.actor.squash is None:
            return samples
        with torch.inference_mode():
            return self.actor.to_env(torch.as_tensor(samples)).numpy()

    def _setup_value_norm(self, shape: tuple[int, ...]) -> None:
        self.value_normalizer = ValueNorm(shape) if self.config.value_norm else None

    def _denorm(self, v: torch.Tensor) -> torch.Tensor:
        return v if self.value_normalizer is None else self.value_normalizer.denormalize(v)

    def _mixer_parameter_count(self) -> int:
        return 0

    def parameter_counts(self) -> dict[str, int]:
        """Per-agent actor / critic / total and the mixer's total parameter count."""
        actor = parameter_count_per_agent(self.actor)
        critic = parameter_count_per_agent(self.critic)
        return {"actor_per_agent": actor, "critic_per_agent": critic,
                "agent_total": actor + critic, "mixer": self._mixer_parameter_count()}

    def checkpoint_state(self) -> dict:
        return {"model": self.state_dict(), "actor_opt": self.actor_opt.state_dict(),
                "value_opt": self.value_opt.state_dict()}

    def load_checkpoint_state(self, d: dict) -> None:
        self.load_state_dict(d["model"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.value_opt.load_state_dict(d["value_opt"])


class VDPPO(PPOLearnerBase):
    """The learner: actors, critics, a mixer, two optimisers.

    Args:
        config: :class:`VDPPOConfig`.
        num_agents, obs_dim, state_dim: from the env.
    """

    def __init__(self, config: VDPPOConfig, num_agents: int, obs_dim: int, state_dim: int) -> None:
        super().__init__()
        self.config = config
        self.num_agents, self.obs_dim, self.state_dim = num_agents, obs_dim, state_dim
        c = config
        self.actor, self.critic = build_agents(c, num_agents, obs_dim)
        self.mixer = make_mixer(c.algo, num_agents, state_dim, obs_dim, **c.mixer_kwargs())
        value_params = list(self.critic.parameters()) + list(self.mixer.parameters())
        self.value_params = value_params
        self.actor_opt = _adam(self.actor.parameters(), c.lr_actor)
        self.value_opt = _adam(value_params, c.lr_value)
        self._setup_value_norm(())

    # -- acting -------------------------------------------------------------------------
    def v_tot(self, obs: torch.Tensor, state: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(...,N,d), (...,S), (...,N) -> V_tot (...)."""
        return self.mixer(self.critic(obs), state, mask, obs=obs)

    # -- learning -----------------------------------------------------------------------
    def bootstrap_values(self, seg: Segment, need: torch.Tensor) -> torch.Tensor:
        """(T,B) detached V_tot(o_{t+1}), evaluated only where ``need`` (zeros elsewhere)."""
        out = torch.zeros(seg.rewards.shape)
        if bool(need.any()):
            with torch.no_grad():
                out[need] = self.v_tot(seg.next_obs[need], seg.next_state[need], seg.next_mask[need])
        return out

    def returns(self, seg: Segment) -> torch.Tensor:
        """G (T,B) with the current value path for the bootstrap (detached)."""
        c = self.config
        need = bootstrap_rows(seg, c.bootstrap_truncation)
        return segment_returns(seg, self.bootstrap_values(seg, need), c.gamma, c.bootstrap_truncation)

    def update(self, seg: Segment) -> dict[str, float]:
        """One update on a segment (the paper's or the minibatch one, see
        :func:`uses_paper_update`); returns means of the logged quantities plus the
        diagnostics explained_variance (value path, first epoch) and action_spread."""
        present = seg.mask & seg.valid.unsqueeze(-1)
        spread = action_spread(self.actor, seg.obs, present)
        logs = (self._paper_update(seg) if uses_paper_update(self.config)
                else self._minibatch_update(seg))
        logs["action_spread"] = spread
        return logs

    def _paper_update(self, seg: Segment) -> dict[str, float]:
        """N_epoch full-batch epochs on one segment; returns means of the logged quantities."""
        c = self.config
        valid = seg.valid
        present = seg.mask & valid.unsqueeze(-1)
        logs: dict[str, list[float]] = {k: [] for k in (
            "actor_loss", "value_loss", "clip_fraction", "approx_kl", "entropy", "mean_std",
            "actor_grad_norm", "value_grad_norm")}
        # The bootstrap rows V_tot(o_{t+1}) ride along in the segment's forward pass (one call
        # instead of two per epoch) and are detached: the same values as bootstrap_values
        # (every sample draws its own RES graphs either way), no gradient through them.
        need = bootstrap_rows(seg, c.bootstrap_truncation)
        n_rows = seg.rewards.numel()
        n_boot = int(need.sum())
        obs_all = torch.cat([seg.obs.reshape(n_rows, *seg.obs.shape[2:]), seg.next_obs[need]])
        state_all = torch.cat([seg.state.reshape(n_rows, -1), seg.next_state[need]])
        mask_all = torch.cat([seg.mask.reshape(n_rows, -1), seg.next_mask[need]])
        own_returns = type(self).returns is not VDPPO.returns  # a subclass's returns() wins
        ev = float("nan")
        for epoch in range(c.epochs):
            if own_returns:
                g = self.returns(seg)
                adv = g - self.v_tot(seg.obs, seg.state, seg.mask)
            else:
                v_all = self.v_tot(obs_all, state_all, mask_all)
                next_values = torch.zeros(seg.rewards.shape)
                if n_boot:
                    next_values[need] = v_all[n_rows:].detach()
                g = segment_returns(seg, next_values, c.gamma, c.bootstrap_truncation)
                adv = g - v_all[:n_rows].reshape(seg.rewards.shape)
            v_loss = value_loss(adv, valid)
            if epoch == 0:
                ev = explained_variance(g - adv.detach(), g, valid)
            actor_adv = adv.detach()
            if c.normalize_advantages:
                sel = actor_adv[valid]
                actor_adv = (actor_adv - sel.mean()) / (sel.std(unbiased=False) + 1e-8)
            mean, std = self.actor(seg.obs)
            logp = self.actor.log_prob_from(mean, std, seg.actions)
            pi_loss, info = ppo_clip_loss(logp, seg.logp, actor_adv, seg.mask, c.clip_eps,
                                          joint=not c.per_agent_ratio, sample_mask=valid)
            m = present.to(std.dtype)
            n_present = m.sum().clamp(min=1.0)
            entropy = (gaussian_entropy(std) * m).sum() / n_present
            a_loss = pi_loss - c.entropy_coef * entropy

            self._step_and_log(logs, a_loss, v_loss, pi_loss, info, entropy, std, m, n_present)
        out = {k: float(np.mean(v)) for k, v in logs.items()}
        out["explained_variance"] = ev
        return out

    def _minibatch_update(self, seg: Segment) -> dict[str, float]:
        """N_epoch epochs; each recomputes the targets with the current value path (no
        gradient; GAE or the segment return; ValueNorm statistics updated with the new
        returns), then takes ``minibatches`` gradient steps on disjoint random subsets of
        the valid rows. Same data budget as the paper's update (every valid sample N_epoch
        times), N_epoch x minibatches steps instead of N_epoch."""
        c = self.config
        t_len, n_env = seg.rewards.shape
        valid = seg.valid
        need = bootstrap_rows(seg, c.bootstrap_truncation)
        stop, cut = _episode_flags(seg, c.bootstrap_truncation)
        n_rows = t_len * n_env
        obs_r = seg.obs.reshape(n_rows, *seg.obs.shape[2:])
        state_r = seg.state.reshape(n_rows, -1)
        mask_r = seg.mask.reshape(n_rows, -1)
        act_r = seg.actions.reshape(n_rows, -1)
        logp_old_r = seg.logp.reshape(n_rows, -1)
        obs_all = torch.cat([obs_r, seg.next_obs[need]])
        state_all = torch.cat([state_r, seg.next_state[need]])
        mask_all = torch.cat([mask_r, seg.next_mask[need]])
        rows = valid.reshape(-1).nonzero().squeeze(1)
        logs: dict[str, list[float]] = {k: [] for k in (
            "actor_loss", "value_loss", "clip_fraction", "approx_kl", "entropy", "mean_std",
            "actor_grad_norm", "value_grad_norm")}
        ev = float("nan")
        for epoch in range(c.epochs):
            with torch.no_grad():
                v_all = self._denorm(self.v_tot(obs_all, state_all, mask_all))
                values = v_all[:n_rows].reshape(t_len, n_env)
                next_values = torch.zeros(seg.rewards.shape)
                next_values[need] = v_all[n_rows:]
                if c.advantage == "gae":
                    adv = gae_advantages(seg.rewards, values, next_values, stop, c.gamma,
                                         c.gae_lambda, truncated=cut)
                else:
                    adv = segment_returns(seg, next_values, c.gamma, c.bootstrap_truncation) - values
                ret = adv + values
                if epoch == 0:
                    ev = explained_variance(values, ret, valid)
                if self.value_normalizer is not None:
                    self.value_normalizer.update(ret[valid])
                    target = self.value_normalizer.normalize(ret)
                else:
                    target = ret
                actor_adv = adv
                if c.normalize_advantages:
                    sel = adv[valid]
                    actor_adv = (adv - sel.mean()) / (sel.std(unbiased=False) + 1e-8)
                target_r, adv_r = target.reshape(-1), actor_adv.reshape(-1)
            for mb in rows[torch.randperm(rows.numel())].chunk(c.minibatches):
                v_mb = self.v_tot(obs_r[mb], state_r[mb], mask_r[mb])
                v_loss = (0.5 * (target_r[mb] - v_mb).pow(2)).mean()
                mean, std = self.actor(obs_r[mb])
                logp = self.actor.log_prob_from(mean, std, act_r[mb])
                pi_loss, info = ppo_clip_loss(logp[None], logp_old_r[mb][None], adv_r[mb][None],
                                              mask_r[mb][None], c.clip_eps,
                                              joint=not c.per_agent_ratio)
                m = mask_r[mb].to(std.dtype)
                n_present = m.sum().clamp(min=1.0)
                entropy = (gaussian_entropy(std) * m).sum() / n_present
                a_loss = pi_loss - c.entropy_coef * entropy
                self._step_and_log(logs, a_loss, v_loss, pi_loss, info, entropy, std, m,
                                   n_present)
        out = {k: float(np.mean(v)) for k, v in logs.items()}
        out["explained_variance"] = ev
        return out

    def _step_and_log(self, logs, a_loss, v_loss, pi_loss, info, entropy, std, m,
                      n_present) -> None:
        """One actor step and one value-path step, each gradient clipped to max_grad_norm
        (the norms logged are those before clipping), shared by both update paths."""
        c = self.config
        self.actor_opt.zero_grad(set_to_none=True)
        a_loss.backward()
        a_norm = nn.utils.clip_grad_norm_(self.actor.parameters(), c.max_grad_norm)
        self.actor_opt.step()
        self.value_opt.zero_grad(set_to_none=True)
        v_loss.backward()
        v_norm = nn.utils.clip_grad_norm_(self.value_params, c.max_grad_norm)
        self.value_opt.step()
        logs["actor_loss"].append(float(pi_loss.detach()))
        logs["value_loss"].append(float(v_loss.detach()))
        logs["clip_fraction"].append(float(info["clip_fraction"]))
        logs["approx_kl"].append(float(info["approx_kl"]))
        logs["entropy"].append(float(entropy.detach()))
        logs["mean_std"].append(float((std.detach() * m).sum() / n_present))
        logs["actor_grad_norm"].append(float(a_norm))
        logs["value_grad_norm"].append(float(v_norm))

    # -- bookkeeping --------------------------------------------------------------------
    def _mixer_parameter_count(self) -> int:
        return sum(p.numel() for p in self.mixer.parameters())
