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

import numpy as np
import torch
from torch import nn

from ..nn.agents import (AgentCritic, GaussianActor, gaussian_entropy,
                         parameter_count_per_agent)
from ..nn.mixers import make_mixer
from ..nn.value_norm import ValueNorm
from .diagnostics import action_spread, explained_variance
from .losses import gae_advantages, ppo_clip_loss, value_loss
# The config and the segment live in their own modules; they are re-exported here because
# `from svmix.algos.vd_ppo import VDPPOConfig, Segment` is how users and scripts import them.
from .segment import Segment, bootstrap_rows, episode_flags, segment_returns
from .vd_config import VD_ALGOS, VDPPOConfig, uses_paper_update

__all__ = ["VD_ALGOS", "VDPPOConfig", "Segment", "bootstrap_rows", "segment_returns",
           "uses_paper_update", "VDPPO"]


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
            if c.normalise_advantages:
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
        stop, cut = episode_flags(seg, c.bootstrap_truncation)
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
                if c.normalise_advantages:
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
