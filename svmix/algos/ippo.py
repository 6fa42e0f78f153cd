"""Independent PPO (IPPO): every agent learns alone on the shared global reward.

Agent i has its own actor pi_i(a_i | o_i) and critic V_i(o_i); there is no mixer and nothing
is exchanged. Each critic regresses the same discounted global return, but bootstrapped from
its *own* value: G_i = sum_k gamma^k r + gamma^{|B|-j+1} V_i(o_{i,|B|+1}) (detached), with
exactly the segment rules of the value-decomposition learner (``segment_returns``: a
collision never bootstraps, the horizon is terminal unless ``bootstrap_truncation``, episode
ends stop the sum, padding weighs nothing). The advantage is A_i = G_i - V_i(o_i) and each
actor takes a PPO-clip step on its own ratio pi_i / pi_i,old with its own A_i.

With ``share_parameters`` (the ``tuned`` preset) the agents are one shared network trained on
every agent's own advantage and ratio (IPPO as usually benchmarked); without it, independence
is exact: every loss is a per-agent mean over that agent's present samples,
summed over agents, and gradients are clipped per agent, so agent i's update is the one it
would make training alone (Adam is element-wise, so the stacked optimiser changes nothing).
Absent slots (mask False) contribute no loss; a slot absent at o_{t+1} bootstraps 0, since
its critic has no observation to value there.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch
from torch import nn

from ..nn.agents import gaussian_entropy
from .losses import gae_advantages
from .diagnostics import action_spread, explained_variance
from .segment import Segment, bootstrap_rows, episode_flags, segment_returns
from .vd_config import uses_paper_update
from .vd_ppo import PPOLearnerBase, _adam, build_agents

__all__ = ["IndependentPPO", "per_agent_mean", "clip_grad_norm_per_agent_"]


def per_agent_mean(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """(T,B,N) values, (T,B,N) bool weight -> (N,) mean over each agent's weighted rows
    (0 for an agent with none)."""
    w = weight.to(x.dtype)
    return (x * w).sum((0, 1)) / w.sum((0, 1)).clamp(min=1.0)


@torch.no_grad()
def clip_grad_norm_per_agent_(params: list[nn.Parameter], max_norm: float) -> torch.Tensor:
    """Clip each agent's gradient (its slice along the leading agent axis of every parameter)
    to L2 norm ``max_norm``; returns the per-agent norms before clipping.

    A global clip would let one agent's large gradient shrink everybody's step, coupling
    learners that are meant to be independent. Same formula as ``clip_grad_norm_``."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return torch.zeros(1)
    sq = sum(g.reshape(g.shape[0], -1).pow(2).sum(1) for g in grads)
    norms = sq.sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))
    return norms


class IndependentPPO(PPOLearnerBase):
    """N independent PPO learners (actors and critics stacked over the agent axis).

    Same acting and bookkeeping interface as :class:`svmix.algos.vd_ppo.VDPPO`
    (act / update / parameter_counts / checkpoint_state), so rollout and protocol need no
    special case. ``config`` is a learner config (hidden, lrs, gamma, clip_eps, epochs, ...).
    """

    def __init__(self, config, num_agents: int, obs_dim: int, state_dim: int) -> None:
        super().__init__()
        self.config = config
        self.num_agents, self.obs_dim, self.state_dim = num_agents, obs_dim, state_dim
        c = config
        self.actor, self.critic = build_agents(c, num_agents, obs_dim)
        self.actor_opt = _adam(self.actor.parameters(), c.lr_actor)
        self.value_opt = _adam(self.critic.parameters(), c.lr_value)
        # Per-agent statistics: each critic has its own targets (its own bootstrap).
        self._setup_value_norm((num_agents,))

    # -- acting -------------------------------------------------------------------------

    # -- learning -----------------------------------------------------------------------
    def returns(self, seg: Segment) -> torch.Tensor:
        """G (T,B,N): the segment's global return, bootstrapped per agent from its own
        detached V_i(o_{i,t+1}) (0 where the slot is empty at t+1)."""
        c = self.config
        t, b, n = seg.mask.shape
        need = bootstrap_rows(seg, c.bootstrap_truncation)
        next_v = torch.zeros(t, b, n)
        if bool(need.any()):
            with torch.no_grad():
                v = self.critic(seg.next_obs[need])
                next_v[need] = torch.where(seg.next_mask[need], v, 0.0)

        def per_agent(x: torch.Tensor) -> torch.Tensor:  # (T,B) -> (T,B*N), agent fastest
            return x.unsqueeze(-1).expand(t, b, n).reshape(t, b * n)

        # Fold the agent axis into the env axis: each (env, agent) pair is one return
        # column under the same flags, so the learner's own segment_returns applies as is
        # (it reads only these four fields).
        view = SimpleNamespace(rewards=per_agent(seg.rewards),
                               terminated=per_agent(seg.terminated),
                               truncated=per_agent(seg.truncated), valid=per_agent(seg.valid))
        g = segment_returns(view, next_v.reshape(t, b * n), c.gamma, c.bootstrap_truncation)
        return g.reshape(t, b, n)

    def update(self, seg: Segment) -> dict[str, float]:
        """One update (the paper's full-batch epochs, or minibatches; see
        :func:`svmix.algos.vd_ppo.uses_paper_update`), every agent on its own advantage and
        ratio; logs include explained_variance (first epoch) and action_spread."""
        present = seg.mask & seg.valid.unsqueeze(-1)
        spread = action_spread(self.actor, seg.obs, present)
        logs = (self._paper_update(seg) if uses_paper_update(self.config)
                else self._minibatch_update(seg))
        logs["action_spread"] = spread
        return logs

    def _paper_update(self, seg: Segment) -> dict[str, float]:
        """N_epoch full-batch epochs, every agent on its own advantage and ratio."""
        c = self.config
        present = seg.mask & seg.valid.unsqueeze(-1)  # (T,B,N)
        logs: dict[str, list[float]] = {k: [] for k in (
            "actor_loss", "value_loss", "clip_fraction", "approx_kl", "entropy", "mean_std",
            "actor_grad_norm", "value_grad_norm")}
        ev = float("nan")
        for epoch in range(c.epochs):
            g = self.returns(seg)
            adv = g - self.critic(seg.obs)
            v_loss_i = per_agent_mean(0.5 * adv.pow(2), present)  # (N,)
            if epoch == 0:
                ev = explained_variance(g - adv.detach(), g, present)
            a = adv.detach()
            if c.normalise_advantages:
                mu = per_agent_mean(a, present)
                sd = per_agent_mean((a - mu).pow(2), present).sqrt()
                a = (a - mu) / (sd + 1e-8)
            mean, std = self.actor(seg.obs)
            dist = torch.distributions.Normal(mean, std)
            logp = (dist.log_prob(seg.actions) if self.actor.squash is None
                    else self.actor.log_prob_from(mean, std, seg.actions))
            log_ratio = (logp - seg.logp).masked_fill(~present, 0.0)
            ratio = log_ratio.exp()
            surrogate = torch.minimum(ratio * a, ratio.clamp(1 - c.clip_eps, 1 + c.clip_eps) * a)
            pi_loss_i = -per_agent_mean(surrogate, present)
            entropy_i = per_agent_mean(dist.entropy(), present)
            # Sum over agents: agent i's gradient is exactly that of its own loss.
            a_loss = (pi_loss_i - c.entropy_coef * entropy_i).sum()
            v_loss = v_loss_i.sum()

            self._step_and_log(logs, a_loss, v_loss, pi_loss_i, v_loss_i, entropy_i, ratio,
                               log_ratio, std, present)
        out = {k: float(np.mean(v)) for k, v in logs.items()}
        out["explained_variance"] = ev
        return out

    def _targets(self, seg: Segment) -> tuple[torch.Tensor, torch.Tensor]:
        """(advantages, returns), each (T,B,N), in reward units, from the current critics
        without gradient: each agent bootstraps from its own V_i (0 where its slot is empty
        at t+1); GAE or the segment return, per ``config.advantage``."""
        c = self.config
        t, b, n = seg.mask.shape
        need = bootstrap_rows(seg, c.bootstrap_truncation)
        stop, cut = episode_flags(seg, c.bootstrap_truncation)
        with torch.no_grad():
            values = self._denorm(self.critic(seg.obs))
            next_v = torch.zeros(t, b, n)
            if bool(need.any()):
                v = self._denorm(self.critic(seg.next_obs[need]))
                next_v[need] = torch.where(seg.next_mask[need], v, 0.0)

        def cols(x: torch.Tensor) -> torch.Tensor:  # (T,B) -> (T,B*N), agent fastest
            return x.unsqueeze(-1).expand(t, b, n).reshape(t, b * n)

        if c.advantage == "gae":
            adv = gae_advantages(cols(seg.rewards), values.reshape(t, b * n),
                                 next_v.reshape(t, b * n), cols(stop), c.gamma, c.gae_lambda,
                                 truncated=cols(cut)).reshape(t, b, n)
        else:
            view = SimpleNamespace(rewards=cols(seg.rewards), terminated=cols(seg.terminated),
                                   truncated=cols(seg.truncated), valid=cols(seg.valid))
            g = segment_returns(view, next_v.reshape(t, b * n), c.gamma, c.bootstrap_truncation)
            adv = g.reshape(t, b, n) - values
        return adv, adv + values

    def _minibatch_update(self, seg: Segment) -> dict[str, float]:
        """N_epoch epochs, each: targets from the current critics (ValueNorm statistics
        updated per agent), then ``minibatches`` steps on random disjoint subsets of the
        valid rows; losses per agent over its present samples, gradients clipped per agent."""
        c = self.config
        t, b, n = seg.mask.shape
        present = seg.mask & seg.valid.unsqueeze(-1)
        n_rows = t * b
        obs_r = seg.obs.reshape(n_rows, n, -1)
        act_r = seg.actions.reshape(n_rows, n)
        logp_old_r = seg.logp.reshape(n_rows, n)
        present_r = present.reshape(n_rows, n)
        rows = seg.valid.reshape(-1).nonzero().squeeze(1)
        logs: dict[str, list[float]] = {k: [] for k in (
            "actor_loss", "value_loss", "clip_fraction", "approx_kl", "entropy", "mean_std",
            "actor_grad_norm", "value_grad_norm")}
        ev = float("nan")
        for epoch in range(c.epochs):
            adv, ret = self._targets(seg)
            if epoch == 0:
                ev = explained_variance(ret - adv, ret, present)
            if self.value_normalizer is not None:
                self.value_normalizer.update(ret, present)
                target = self.value_normalizer.normalize(ret)
            else:
                target = ret
            a = adv
            if c.normalise_advantages:
                mu = per_agent_mean(a, present)
                sd = per_agent_mean((a - mu).pow(2), present).sqrt()
                a = (a - mu) / (sd + 1e-8)
            target_r, adv_r = target.reshape(n_rows, n), a.reshape(n_rows, n)
            for mb in rows[torch.randperm(rows.numel())].chunk(c.minibatches):
                w = present_r[mb][None]  # (1, R, N)
                v = self.critic(obs_r[mb])
                v_loss_i = per_agent_mean((0.5 * (target_r[mb] - v).pow(2))[None], w)
                mean, std = self.actor(obs_r[mb])
                log_ratio = (self.actor.log_prob_from(mean, std, act_r[mb])
                             - logp_old_r[mb]).masked_fill(~w[0], 0.0)
                ratio = log_ratio.exp()
                am = adv_r[mb]
                surrogate = torch.minimum(ratio * am, ratio.clamp(1 - c.clip_eps, 1 + c.clip_eps) * am)
                pi_loss_i = -per_agent_mean(surrogate[None], w)
                entropy_i = per_agent_mean(gaussian_entropy(std)[None], w)
                a_loss = (pi_loss_i - c.entropy_coef * entropy_i).sum()
                self._step_and_log(logs, a_loss, v_loss_i.sum(), pi_loss_i, v_loss_i, entropy_i,
                                   ratio, log_ratio, std, w[0])
        out = {k: float(np.mean(v)) for k, v in logs.items()}
        out["explained_variance"] = ev
        return out

    def _step_and_log(self, logs, a_loss, v_loss, pi_loss_i, v_loss_i, entropy_i, ratio,
                      log_ratio, std, present) -> None:
        """One actor and one critic step, each agent's gradient clipped on its own, and the
        round's logs (means over agents, so the scale matches one learner's); shared by both
        update paths."""
        c = self.config
        self.actor_opt.zero_grad(set_to_none=True)
        a_loss.backward()
        a_norm = clip_grad_norm_per_agent_(list(self.actor.parameters()), c.max_grad_norm)
        self.actor_opt.step()
        self.value_opt.zero_grad(set_to_none=True)
        v_loss.backward()
        v_norm = clip_grad_norm_per_agent_(list(self.critic.parameters()), c.max_grad_norm)
        self.value_opt.step()
        with torch.no_grad():
            m = present.to(ratio.dtype)
            n_present = m.sum().clamp(min=1.0)
            clipped = ((ratio - 1.0).abs() > c.clip_eps).to(ratio.dtype)
            logs["actor_loss"].append(float(pi_loss_i.mean()))
            logs["value_loss"].append(float(v_loss_i.mean()))
            logs["clip_fraction"].append(float((clipped * m).sum() / n_present))
            logs["approx_kl"].append(float((((ratio - 1.0) - log_ratio) * m).sum() / n_present))
            logs["entropy"].append(float(entropy_i.mean()))
            logs["mean_std"].append(float((std * m).sum() / n_present))
            logs["actor_grad_norm"].append(float(a_norm.mean()))
            logs["value_grad_norm"].append(float(v_norm.mean()))

    # -- bookkeeping --------------------------------------------------------------------
