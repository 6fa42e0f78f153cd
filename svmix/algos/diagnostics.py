"""Learner diagnostics logged with every update (train.csv, TensorBoard ``train/``).

The PPO loss itself reports approx_kl and clip_fraction (:func:`svmix.algos.losses.ppo_clip_loss`)
and the learners the gradient norms before clipping; these two summarise the value path and
how far apart the agents act.
"""

from __future__ import annotations

import torch

from ..nn.agents import GaussianActor

__all__ = ["explained_variance", "action_spread"]


def explained_variance(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> float:
    """1 - Var(target - pred) / Var(target) over the weighted entries (nan if Var(target)=0)."""
    w = weight.to(torch.bool)
    t, p = target[w].double(), pred[w].double()
    if t.numel() < 2:
        return float("nan")
    var = t.var(unbiased=False)
    return float("nan") if float(var) == 0.0 else float(1.0 - (t - p).var(unbiased=False) / var)


@torch.no_grad()
def action_spread(actor: GaussianActor, obs: torch.Tensor, present: torch.Tensor) -> float:
    """Std across agents of each agent's mean executed action over the batch (0 when every
    agent acts alike; large when independent actors have drifted apart)."""
    mean, _ = actor(obs)
    a = actor.to_env(mean)
    w = present.to(a.dtype)
    per_agent = (a * w).reshape(-1, a.shape[-1]).sum(0) / w.reshape(-1, a.shape[-1]).sum(0).clamp(min=1.0)
    seen = w.reshape(-1, a.shape[-1]).sum(0) > 0
    return float(per_agent[seen].std(unbiased=False)) if int(seen.sum()) > 1 else 0.0
