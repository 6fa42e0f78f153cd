"""Returns, advantages and PPO losses as small pure functions (time-major tensors).

Conventions: T time steps, B parallel environments, N agent slots. Step t holds the
transition o_t --a_t--> (r_t, o_{t+1}). ``terminated[t]`` means o_{t+1} is terminal (a
collision): nothing is bootstrapped past it. ``truncated[t]`` means the episode was cut after
step t (horizon) although o_{t+1} is not terminal: the return bootstraps from V(o_{t+1}),
given in ``next_values[t]``, and step t+1 (if any) starts a new episode.
"""

from __future__ import annotations

import torch

__all__ = ["discounted_returns", "gae_advantages", "advantages", "ppo_clip_loss", "value_loss"]


def discounted_returns(
    rewards: torch.Tensor,
    terminated: torch.Tensor,
    next_values: torch.Tensor,
    gamma: float,
    truncated: torch.Tensor | None = None,
) -> torch.Tensor:
    """Bootstrapped discounted returns, computed backwards in time.

    Args:
        rewards: (T, B) r_t.
        terminated: (T, B) bool, o_{t+1} terminal.
        next_values: (T, B) V(o_{t+1}) for each step, or (B,) V(o_T) for the last step only.
            Read only where a bootstrap is needed: the last step and truncated steps.
        gamma: discount factor.
        truncated: (T, B) bool or None, episode cut after step t (bootstrap from next_values[t]).

    Returns:
        (T, B) G_t = r_t + gamma * (1 - terminated_t) * X_t, where X_t = next_values[t] if
        t = T-1 or truncated[t], else G_{t+1}. ``terminated`` wins where both flags are set.

    For one segment j = 1..|B| with no flag set before its end this is the paper's
    G_j = sum_{k=j}^{|B|} gamma^{k-j} r_k + (1 - done) gamma^{|B|-j+1} V(o_{|B|+1}), with
    done = terminated[-1]. (The paper's eq. (advantage_in_batch) writes gamma^{|B|-j}; the n-step return needs
    |B|-j+1, as in the paper's Algorithm 1.) Pass next_values detached: returns are
    regression targets.
    """
    if rewards.dim() != 2:
        raise ValueError(f"rewards must be (T, B), got {tuple(rewards.shape)}")
    t_len = rewards.shape[0]
    if next_values.dim() == 1:
        if truncated is not None and bool(truncated[:-1].any()):
            raise ValueError("truncation before the last step needs next_values of shape (T, B)")
        boot_last = next_values
        next_values = torch.zeros_like(rewards)
        next_values[-1] = boot_last
    if next_values.shape != rewards.shape:
        raise ValueError(f"next_values must be (T, B) or (B,), got {tuple(next_values.shape)}")
    term = terminated.to(torch.bool)
    cut = torch.zeros_like(term) if truncated is None else truncated.to(torch.bool)
    # The recursion is linear, G_t = a_t G_{t+1} + b_t, with a_t in {0, gamma}:
    #   boot_t = (cut_t or t = T-1) and not term_t  ->  b_t = r_t + gamma V_t, a_t = 0
    #   term_t                                      ->  b_t = r_t,             a_t = 0
    #   otherwise                                   ->  b_t = r_t,             a_t = gamma
    # so G_t = sum_{k >= t} gamma^{k-t} [no break in t..k-1] b_k, a masked discount matrix.
    last = torch.zeros_like(term)
    last[-1] = True
    boot = (cut | last) & ~term
    # where, not multiply: next_values that are not read may hold anything (nan included).
    b = rewards + torch.where(boot, gamma * next_values, torch.zeros((), dtype=rewards.dtype))
    brk = (term | cut | last).to(torch.int64)  # a_t = 0: G_t does not read G_{t+1}
    n_env = rewards.shape[1]
    # Blocks of L steps keep the (L, L, B) mask small; one block for T <= L (N_batch = 256).
    L = max(8, min(256, int((2**22 // max(n_env, 1)) ** 0.5)))
    gpow, upper, carry_disc = _discount_tables(float(gamma), L, rewards.dtype, rewards.device)
    returns = torch.empty_like(rewards)
    carry = None  # G at the first step of the following block
    for s in range((t_len - 1) // L * L, -1, -L):
        e = min(s + L, t_len)
        n = e - s
        # seg[t] = number of breaks strictly before t within the block; t and k >= t are in
        # the same unbroken run iff seg[k] == seg[t].
        cb = brk[s:e].cumsum(0)
        seg = cb - brk[s:e]
        disc = gpow[:n, :n].unsqueeze(-1) * (
            upper[:n, :n].unsqueeze(-1) & (seg.unsqueeze(0) == seg.unsqueeze(1))
        ).to(rewards.dtype)  # (t, k, B)
        g = (disc * b[s:e].unsqueeze(0)).sum(1)
        if carry is not None:
            # G_t reads G_e iff no break in t..e-1: seg[t] == total breaks in the block.
            run = (seg == cb[-1:]).to(rewards.dtype)
            g = g + run * carry_disc * carry  # blocks before the last one are full (n = L)
        returns[s:e] = g
        carry = g[0]
    return returns


_DISCOUNT_TABLES: dict = {}


def _discount_tables(gamma: float, L: int, dtype: torch.dtype, device) -> tuple:
    """(gamma^(k-t) for k >= t (L, L), k >= t (L, L) bool, gamma^(L-t) (L, 1)), cached."""
    key = (gamma, L, dtype, str(device))
    if key not in _DISCOUNT_TABLES:
        g = torch.tensor(gamma, dtype=dtype, device=device)
        idx = torch.arange(L, device=device)
        diff = idx[None, :] - idx[:, None]  # k - t
        gpow = g.pow(diff.clamp(min=0).to(dtype))
        carry_disc = g.pow(torch.arange(L, 0, -1, device=device).to(dtype)).unsqueeze(-1)
        _DISCOUNT_TABLES[key] = (gpow, diff >= 0, carry_disc)
    return _DISCOUNT_TABLES[key]


def gae_advantages(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    gamma: float,
    lam: float,
    truncated: torch.Tensor | None = None,
) -> torch.Tensor:
    """Generalised advantage estimation, GAE(gamma, lambda), with the flags of
    :func:`discounted_returns`.

    Args:
        rewards: (T, C) r_t (C columns: envs, or env x agent pairs).
        values: (T, C) V(o_t), detached.
        next_values: (T, C) V(o_{t+1}), read only where a bootstrap is needed (the last step
            and truncated steps, as in :func:`discounted_returns`); elsewhere V(o_{t+1}) is
            ``values[t+1]`` of the same column.
        terminated, truncated: (T, C) bool, as in :func:`discounted_returns`.
        gamma, lam: discount and GAE lambda in [0, 1].

    Returns:
        (T, C) A_t = sum_k (gamma lam)^(k-t) delta_k over the unbroken run from t, with
        delta_t = r_t + gamma (1 - terminated_t) V(o_{t+1}) - V(o_t). With lam = 1 this is
        exactly ``discounted_returns(...) - values`` (the paper's segment advantage); with
        lam = 0 the one-step TD error. The regression target of the value path is A + V.
    """
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"lam={lam!r} is invalid: must be in [0, 1]")
    term = terminated.to(torch.bool)
    cut = torch.zeros_like(term) if truncated is None else truncated.to(torch.bool)
    last = torch.zeros_like(term)
    last[-1] = True
    brk = term | cut | last  # A_t does not read A_{t+1}
    zero = torch.zeros((), dtype=rewards.dtype)
    succ = torch.cat([values[1:], torch.zeros_like(values[:1])])  # V(o_{t+1}) inside a run
    v_next = torch.where(brk, next_values, succ)
    # where, not multiply: bootstrap values that are not read may hold anything (nan included).
    delta = rewards + torch.where(term, zero, gamma * v_next) - values
    carry = (~brk).to(rewards.dtype) * (gamma * lam)
    adv = torch.empty_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = delta[t] + carry[t] * running
        adv[t] = running
    return adv


def advantages(returns: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
    """A = G - V, any matching shapes, e.g. (T, B). Keeps V's graph so ``value_loss`` can use it."""
    return returns - values


def _masked_mean(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return x.mean()
    m = mask.to(x.dtype)
    return (x * m).sum() / m.sum().clamp(min=1.0)


def ppo_clip_loss(
    logp_new: torch.Tensor,
    logp_old: torch.Tensor,
    advantages: torch.Tensor,
    agent_mask: torch.Tensor,
    eps: float = 0.2,
    joint: bool = True,
    sample_mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """PPO clipped surrogate loss.

    Args:
        logp_new: (T, B, N) log pi_i(a_i | o_i) under the current policy (with grad).
        logp_old: (T, B, N) the same under the policy that collected the data.
        advantages: (T, B) A_t; detached here, the policy loss must not train the critic.
        agent_mask: (T, B, N) bool, present agents.
        eps: clip range.
        joint: ratio of the joint policy, rho = exp(sum_i mask_i (logp_new - logp_old))
            (paper eq. (eq12); absent agents contribute a factor 1). If False, one ratio per agent
            and the loss is averaged over present agents.
        sample_mask: (T, B) bool or None, valid samples (padding steps are False).

    Returns:
        loss: scalar, -mean(min(rho A, clip(rho, 1-eps, 1+eps) A)) over valid samples
            (and present agents when joint=False).
        info: detached scalars ``clip_fraction`` (share of ratios outside [1-eps, 1+eps]) and
            ``approx_kl`` (mean of (rho - 1) - log rho, an unbiased non-negative estimate of
            KL(old || new), for the joint policy when joint=True).
    """
    agent_mask = agent_mask.to(torch.bool)
    adv = advantages.detach()
    diff = (logp_new - logp_old.detach()).masked_fill(~agent_mask, 0.0)
    if joint:
        log_ratio = diff.sum(-1)  # (T, B)
        weight = None if sample_mask is None else sample_mask
    else:
        log_ratio = diff  # (T, B, N)
        adv = adv.unsqueeze(-1)
        weight = agent_mask if sample_mask is None else agent_mask & sample_mask.to(torch.bool).unsqueeze(-1)
    ratio = log_ratio.exp()
    surrogate = torch.minimum(ratio * adv, ratio.clamp(1.0 - eps, 1.0 + eps) * adv)
    loss = -_masked_mean(surrogate, weight)
    with torch.no_grad():
        clipped = ((ratio - 1.0).abs() > eps).to(ratio.dtype)
        info = {
            "clip_fraction": _masked_mean(clipped, weight),
            "approx_kl": _masked_mean((ratio - 1.0) - log_ratio, weight),
        }
    return loss, info


def value_loss(advantages: torch.Tensor, sample_mask: torch.Tensor | None = None) -> torch.Tensor:
    """mean(1/2 A^2) over valid samples (paper eq. (eq11)); advantages (T, B) carry V's gradient."""
    return _masked_mean(0.5 * advantages.pow(2), sample_mask)
