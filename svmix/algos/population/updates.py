"""One PPO update of every member of a population (the solo updates over a member axis).

:func:`update_population` is, member by member, what ``learner.update(segment)`` does for
the member's solo learner: :meth:`svmix.algos.vd_ppo.VDPPO._paper_update` /
``_minibatch_update`` for the value-decomposition learners (svmix, qmix, vdn, mgan, mappo),
:meth:`svmix.algos.ippo.IndependentPPO._paper_update` / ``_minibatch_update`` for ippo and
firl, with the same losses, clips, targets and random draws (each member's RES edges and
minibatch permutations come from its own generator, in its solo run's order). Every sum
that makes a loss or a statistic runs within a member; the members' losses are summed only
so that one backward pass gives each member its own gradient.
"""

from __future__ import annotations

from types import SimpleNamespace

import torch

from ...nn.agents import gaussian_entropy
from ..losses import gae_advantages
from ..segment import bootstrap_rows, episode_flags, segment_returns
from ..vd_config import uses_paper_update
from .flat import clip_groups_, clip_members_
from .stats import agent_mean, member_ev, member_mean

__all__ = ["update_population"]

_LOG_KEYS = ("actor_loss", "value_loss", "clip_fraction", "approx_kl", "entropy", "mean_std",
             "actor_grad_norm", "value_grad_norm")
_FIELDS = ("obs", "state", "mask", "actions", "logp", "rewards", "terminated", "truncated",
           "next_obs", "next_state", "next_mask", "valid")


class _Batch:
    """The members' segments stacked: every field (P, T, B, ...), plus the folded views the
    solo return functions take (members side by side as extra env columns)."""

    def __init__(self, segs: list) -> None:
        for f in _FIELDS:  # one member (a solo run): a view, not a stacked copy
            setattr(self, f, getattr(segs[0], f).unsqueeze(0) if len(segs) == 1 else
                    torch.stack([getattr(s, f) for s in segs]))
        self.P, self.T, self.B = self.rewards.shape
        self.N = self.mask.shape[-1]
        self.TB = self.T * self.B

    def fold(self, x: torch.Tensor) -> torch.Tensor:
        """(P, T, B, ...) -> (T, P*B*...): each member's env (and agent) columns side by side."""
        return x.transpose(0, 1).reshape(self.T, -1)

    def unfold(self, y: torch.Tensor, *tail: int) -> torch.Tensor:
        return y.reshape(self.T, self.P, self.B, *tail).transpose(0, 1)

    def flags(self, per_agent: bool) -> SimpleNamespace:
        """terminated/truncated/valid/rewards folded (per agent: repeated over N)."""
        def f(x):
            if per_agent:
                x = x.unsqueeze(-1).expand(*x.shape, self.N)
            return self.fold(x)
        return SimpleNamespace(rewards=f(self.rewards), terminated=f(self.terminated),
                               truncated=f(self.truncated), valid=f(self.valid))

    def rows(self, name: str) -> torch.Tensor:
        x = getattr(self, name)
        return x.reshape(self.P, self.TB, *x.shape[3:])


def _bootstrap_gather(b: _Batch, bt: bool):
    """Per member, the (t, b) rows whose return reads V(o_{t+1}), in the solo order
    (row-major), padded to the longest: (need (P,T,B), positions (P, M), ok (P, M), n (P,))."""
    need = b.unfold(bootstrap_rows(SimpleNamespace(**vars(b.flags(False))), bt).reshape(b.T, -1))
    flat = need.reshape(b.P, b.TB)
    n = flat.sum(1)
    m = int(n.max())
    pos = torch.argsort((~flat).to(torch.int8), dim=1, stable=True)[:, :m]
    ok = torch.arange(m)[None, :] < n[:, None]
    return need, pos, ok, n


def _gather_rows(x: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
    """x (P, R, ...) at positions (P, M) -> (P, M, ...)."""
    idx = pos.reshape(*pos.shape, *([1] * (x.dim() - 2))).expand(*pos.shape, *x.shape[2:])
    return torch.gather(x, 1, idx)


def _scatter_rows(shape, pos, ok, v) -> torch.Tensor:
    """zeros(shape (P, R, ...)) with v (P, M, ...) written at pos where ok."""
    out = torch.zeros(shape)
    okb = ok.reshape(*ok.shape, *([1] * (v.dim() - 2)))
    v = torch.where(okb, v, 0.0)
    idx = pos.reshape(*pos.shape, *([1] * (v.dim() - 2))).expand_as(v)
    return out.scatter_(1, idx, v) if v.numel() else out


def _bcast(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return x.reshape(-1, *([1] * (like.dim() - 1)))


def _normalise_per_member(a: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    mu = member_mean(a, w)
    sd = member_mean((a - _bcast(mu, a)).pow(2), w).sqrt()
    return (a - _bcast(mu, a)) / (_bcast(sd, a) + 1e-8)


def _normalise_per_agent(a: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    def b(s):
        return s.reshape(s.shape[0], *([1] * (a.dim() - 2)), s.shape[-1])
    mu = agent_mean(a, w)
    sd = agent_mean((a - b(mu)).pow(2), w).sqrt()
    return (a - b(mu)) / (b(sd) + 1e-8)


def _action_spread(L, theta_a, b: _Batch) -> list[float]:
    """diagnostics.action_spread of every member."""
    with torch.no_grad():
        mean, _ = L.policy(theta_a, b.rows("obs"))
        a = L.actor_t.to_env(mean)
        w = (b.mask & b.valid.unsqueeze(-1)).reshape(b.P, b.TB, b.N).to(a.dtype)
        cnt = w.sum(1)
        per_agent = (a * w).sum(1) / cnt.clamp(min=1.0)
        seen = (cnt > 0).to(a.dtype)
        ns = seen.sum(1)
        mu = (per_agent * seen).sum(1) / ns.clamp(min=1.0)
        sd = (((per_agent - mu[:, None]) ** 2 * seen).sum(1) / ns.clamp(min=1.0)).sqrt()
        return torch.where(ns > 1, sd, 0.0).tolist()


class _Stepper:
    """One actor step and one value step for the members in ``ids`` (gradient clipped per
    member, or per member and agent for the independent learners), and their logs."""

    def __init__(self, L, ids: torch.Tensor) -> None:
        self.L, self.ids = L, ids
        self.logs: dict[str, list[torch.Tensor]] = {k: [] for k in _LOG_KEYS}

    def params(self):
        """Leaves holding the members' current parameters (aliases of the stacked tensors
        when every member updates; the step writes those in place after the backward)."""
        L, ids = self.L, self.ids
        a = [t.detach().requires_grad_(True) for t in L.actor.select(ids)]
        v = [t.detach().requires_grad_(True) for t in L.value.select(ids)]
        return a, v

    def step(self, theta_a, theta_v, a_loss, v_loss, stepping: torch.Tensor | None = None):
        """a_loss, v_loss: sums of the members' losses; ``stepping`` (len(ids),) bool: the
        members that take this step (a member with no rows in a minibatch does not)."""
        L, ids = self.L, self.ids
        inputs = [*theta_a, *theta_v]
        grads = torch.autograd.grad([a_loss, v_loss], inputs, allow_unused=True)
        grads = [torch.zeros_like(x) if g is None else g for x, g in zip(inputs, grads)]
        ga, gv = grads[:len(theta_a)], grads[len(theta_a):]
        clip = L.max_grad_norm[ids]
        if L.independent:
            a_norm, v_norm = clip_groups_(ga, clip).mean(1), clip_groups_(gv, clip).mean(1)
        else:
            a_norm, v_norm = clip_members_(ga, clip), clip_members_(gv, clip)
        if stepping is not None and not bool(stepping.all()):
            ga, gv = [g[stepping] for g in ga], [g[stepping] for g in gv]
            ids = ids[stepping]
        L.actor_opt.step(ga, ids)
        L.value_opt.step(gv, ids)
        return a_norm, v_norm

    def log(self, stepping=None, **values: torch.Tensor) -> None:
        for k, v in values.items():
            v = v.detach().to(torch.float64)
            if stepping is not None:
                v = torch.where(stepping, v, float("nan"))
            self.logs[k].append(v)

    def result(self, ev: list[float], spread: list[float]) -> list[dict[str, float]]:
        stacked = {k: torch.stack(v, 1) for k, v in self.logs.items()}  # (P, steps)
        out = []
        for i in range(len(self.ids)):
            d = {k: float(torch.nanmean(s[i])) for k, s in stacked.items()}
            d["explained_variance"] = ev[i]
            d["action_spread"] = spread[i]
            out.append(d)
        return out


def _clip_terms(L, ids, diff, adv, weight, joint: bool):
    """PPO clip loss per member (losses.ppo_clip_loss): diff (P, ..., N) the log-ratios of
    the present agents (0 for absent ones), adv (P, ...), weight (P, ...) rows for the
    joint ratio, (P, ..., N) per agent."""
    eps = L.clip_eps[ids]
    if joint:
        log_ratio = diff.sum(-1)
    else:
        log_ratio = diff
        if adv.dim() < diff.dim():
            adv = adv.unsqueeze(-1)
    e = _bcast(eps, log_ratio)
    ratio = log_ratio.exp()
    surrogate = torch.minimum(ratio * adv, ratio.clamp(1.0 - e, 1.0 + e) * adv)
    loss = -member_mean(surrogate, weight)
    with torch.no_grad():
        clipped = ((ratio - 1.0).abs() > e).to(ratio.dtype)
        clip_fraction = member_mean(clipped, weight)
        approx_kl = member_mean((ratio - 1.0) - log_ratio, weight)
    return loss, clip_fraction, approx_kl


def update_population(L, ids: torch.Tensor, segs: list) -> list[dict[str, float]]:
    b = _Batch(segs)
    spread = _action_spread(L, L.actor.select(ids), b)
    if L.independent:
        fn = _ind_paper if uses_paper_update(L.config) else _ind_minibatch
    else:
        fn = _vd_paper if uses_paper_update(L.config) else _vd_minibatch
    stepper, ev = fn(L, ids, b)
    return stepper.result(ev, spread)


# -- value decomposition ----------------------------------------------------------------
def _vd_inputs(b: _Batch, pos):
    obs_all = torch.cat([b.rows("obs"), _gather_rows(b.rows("next_obs"), pos)], 1)
    state_all = torch.cat([b.rows("state"), _gather_rows(b.rows("next_state"), pos)], 1)
    mask_all = torch.cat([b.rows("mask"), _gather_rows(b.rows("next_mask"), pos)], 1)
    return obs_all, state_all, mask_all


def _vd_targets(L, b, v_all, pos, ok):
    """(values (P,T,B), next values (P,T,B)) from a forward over the rows and their
    bootstrap rows."""
    values = v_all[:, :b.TB].reshape(b.P, b.T, b.B)
    nxt = _scatter_rows((b.P, b.TB), pos, ok, v_all[:, b.TB:].detach()).reshape(b.P, b.T, b.B)
    return values, nxt


def _vd_paper(L, ids, b: _Batch):
    c = L.config
    need, pos, ok, n_boot = _bootstrap_gather(b, c.bootstrap_truncation)
    obs_all, state_all, mask_all = _vd_inputs(b, pos)
    rows = (b.TB + n_boot).tolist()
    valid = b.valid
    present = b.mask & valid.unsqueeze(-1)
    st = _Stepper(L, ids)
    ev: list[float] = []
    for epoch in range(c.epochs):
        theta_a, theta_v = st.params()
        v_all = L.v_tot(theta_v, ids, obs_all, state_all, mask_all, rows)
        values, nxt = _vd_targets(L, b, v_all, pos, ok)
        g = b.unfold(segment_returns(b.flags(False), b.fold(nxt), c.gamma,
                                     c.bootstrap_truncation))
        adv = g - values
        v_loss = member_mean(0.5 * adv.pow(2), valid)
        if epoch == 0:
            ev = member_ev(g - adv.detach(), g, valid)
        actor_adv = adv.detach()
        if c.normalise_advantages:
            actor_adv = _normalise_per_member(actor_adv, valid)
        mean, std = L.policy(theta_a, b.rows("obs"))
        mean, std = mean.reshape(b.mask.shape), std.reshape(b.mask.shape)
        logp = L.actor_t.log_prob_from(mean, std, b.actions)
        diff = (logp - b.logp).masked_fill(~b.mask, 0.0)
        joint = not c.per_agent_ratio
        weight = valid if joint else b.mask & valid.unsqueeze(-1)
        pi_loss, cf, kl = _clip_terms(L, ids, diff, actor_adv, weight, joint)
        m = present.to(std.dtype)
        entropy = member_mean(gaussian_entropy(std), m)
        a_loss = (pi_loss - L.entropy_coef[ids] * entropy).sum()
        a_norm, v_norm = st.step(theta_a, theta_v, a_loss, v_loss.sum())
        st.log(actor_loss=pi_loss, value_loss=v_loss, clip_fraction=cf, approx_kl=kl,
               entropy=entropy, mean_std=member_mean(std.detach(), m),
               actor_grad_norm=a_norm, value_grad_norm=v_norm)
    return st, ev


def _minibatches(L, ids, valid_rows: torch.Tensor, k: int):
    """Per member, its valid rows in its own random order, cut into ``k`` chunks as the solo
    update cuts them (torch.chunk); returns a list of (positions (P, M), ok (P, M))."""
    chunks = []
    for i, member in enumerate(ids.tolist()):
        rows = valid_rows[i].nonzero().squeeze(1)
        perm = rows[torch.randperm(rows.numel(), generator=L.generators[member])]
        chunks.append(perm.chunk(k))
    out = []
    for j in range(max(len(ch) for ch in chunks)):
        parts = [ch[j] if j < len(ch) else torch.zeros(0, dtype=torch.long) for ch in chunks]
        m = max(p.numel() for p in parts)
        pos = torch.zeros(len(parts), m, dtype=torch.long)
        ok = torch.zeros(len(parts), m, dtype=torch.bool)
        for i, p in enumerate(parts):
            pos[i, :p.numel()] = p
            ok[i, :p.numel()] = True
        out.append((pos, ok))
    return out


def _vd_minibatch(L, ids, b: _Batch):
    c = L.config
    need, pos, ok, n_boot = _bootstrap_gather(b, c.bootstrap_truncation)
    stop, cut = episode_flags(b.flags(False), c.bootstrap_truncation)
    obs_all, state_all, mask_all = _vd_inputs(b, pos)
    rows = (b.TB + n_boot).tolist()
    valid = b.valid
    obs_r, state_r, mask_r = b.rows("obs"), b.rows("state"), b.rows("mask")
    act_r, logp_old_r = b.rows("actions"), b.rows("logp")
    st = _Stepper(L, ids)
    ev: list[float] = []
    vn = L.value_norm
    for epoch in range(c.epochs):
        with torch.no_grad():
            v_all = L.v_tot(L.value.select(ids), ids, obs_all, state_all, mask_all, rows)
            if vn is not None:
                v_all = vn.denormalize(ids, v_all)
            values, nxt = _vd_targets(L, b, v_all, pos, ok)
            if c.advantage == "gae":
                adv = b.unfold(gae_advantages(b.fold(b.rewards), b.fold(values), b.fold(nxt),
                                              stop, c.gamma, c.gae_lambda, truncated=cut))
            else:
                adv = b.unfold(segment_returns(b.flags(False), b.fold(nxt), c.gamma,
                                               c.bootstrap_truncation)) - values
            ret = adv + values
            if epoch == 0:
                ev = member_ev(values, ret, valid)
            if vn is not None:
                vn.update(ids, ret, valid)
                target = vn.normalize(ids, ret)
            else:
                target = ret
            actor_adv = _normalise_per_member(adv, valid) if c.normalise_advantages else adv
            target_r, adv_r = target.reshape(b.P, b.TB), actor_adv.reshape(b.P, b.TB)
        for mpos, mok in _minibatches(L, ids, valid.reshape(b.P, b.TB), c.minibatches):
            stepping = mok.any(1)
            theta_a, theta_v = st.params()
            sizes = mok.sum(1).tolist()
            o, s_, msk = (_gather_rows(x, mpos) for x in (obs_r, state_r, mask_r))
            v_mb = L.v_tot(theta_v, ids, o, s_, msk, sizes)
            v_loss = member_mean(0.5 * (_gather_rows(target_r, mpos) - v_mb).pow(2), mok)
            mean, std = L.policy(theta_a, o)
            logp = L.actor_t.log_prob_from(mean, std, _gather_rows(act_r, mpos))
            diff = (logp - _gather_rows(logp_old_r, mpos)).masked_fill(~msk, 0.0)
            joint = not c.per_agent_ratio
            weight = mok if joint else msk & mok.unsqueeze(-1)
            pi_loss, cf, kl = _clip_terms(L, ids, diff, _gather_rows(adv_r, mpos),
                                          weight, joint)
            m = (msk & mok.unsqueeze(-1)).to(std.dtype)
            entropy = member_mean(gaussian_entropy(std), m)
            a_loss = (pi_loss - L.entropy_coef[ids] * entropy).sum()
            a_norm, v_norm = st.step(theta_a, theta_v, a_loss, v_loss.sum(), stepping)
            st.log(stepping, actor_loss=pi_loss, value_loss=v_loss, clip_fraction=cf,
                   approx_kl=kl, entropy=entropy, mean_std=member_mean(std.detach(), m),
                   actor_grad_norm=a_norm, value_grad_norm=v_norm)
    return st, ev


# -- independent learners (ippo, firl) --------------------------------------------------
def _ind_next_values(L, ids, theta_v, b: _Batch, pos, ok, denorm: bool):
    """(P, T, B, N) detached V_i(o_{i,t+1}) at the bootstrap rows (0 where the slot is
    empty at t+1), 0 elsewhere."""
    with torch.no_grad():
        v = L.critic(theta_v, _gather_rows(b.rows("next_obs"), pos))
        if denorm:
            v = L.value_norm.denormalize(ids, v)
        v = torch.where(_gather_rows(b.rows("next_mask"), pos), v, 0.0)
        return _scatter_rows((b.P, b.TB, b.N), pos, ok, v).reshape(b.P, b.T, b.B, b.N)


def _ind_returns(c, b: _Batch, next_v: torch.Tensor) -> torch.Tensor:
    g = segment_returns(b.flags(True), b.fold(next_v), c.gamma, c.bootstrap_truncation)
    return b.unfold(g, b.N)


def _ind_step_logs(st, stepping, pi_i, v_i, ent_i, ratio, log_ratio, std, present, a_norm,
                   v_norm, eps):
    with torch.no_grad():
        m = present.to(ratio.dtype)
        e = _bcast(eps, ratio)
        clipped = ((ratio - 1.0).abs() > e).to(ratio.dtype)
        st.log(stepping, actor_loss=pi_i.mean(1), value_loss=v_i.mean(1),
               clip_fraction=member_mean(clipped, m),
               approx_kl=member_mean((ratio - 1.0) - log_ratio, m),
               entropy=ent_i.mean(1), mean_std=member_mean(std, m),
               actor_grad_norm=a_norm, value_grad_norm=v_norm)


def _ind_paper(L, ids, b: _Batch):
    c = L.config
    need, pos, ok, _ = _bootstrap_gather(b, c.bootstrap_truncation)
    present = b.mask & b.valid.unsqueeze(-1)
    st = _Stepper(L, ids)
    ev: list[float] = []
    for epoch in range(c.epochs):
        theta_a, theta_v = st.params()
        g = _ind_returns(c, b, _ind_next_values(L, ids, [t.detach() for t in theta_v], b, pos, ok, False))
        adv = g - L.critic(theta_v, b.obs.reshape(b.P, b.TB, b.N, -1)).reshape(b.mask.shape)
        v_i = agent_mean(0.5 * adv.pow(2), present)
        if epoch == 0:
            ev = member_ev(g - adv.detach(), g, present)
        a = adv.detach()
        if c.normalise_advantages:
            a = _normalise_per_agent(a, present)
        mean, std = L.policy(theta_a, b.rows("obs"))
        mean, std = mean.reshape(b.mask.shape), std.reshape(b.mask.shape)
        logp = L.actor_t.log_prob_from(mean, std, b.actions)
        log_ratio = (logp - b.logp).masked_fill(~present, 0.0)
        ratio = log_ratio.exp()
        e = _bcast(L.clip_eps[ids], ratio)
        surrogate = torch.minimum(ratio * a, ratio.clamp(1 - e, 1 + e) * a)
        pi_i = -agent_mean(surrogate, present)
        ent_i = agent_mean(gaussian_entropy(std), present)
        a_loss = (pi_i - L.entropy_coef[ids][:, None] * ent_i).sum()
        a_norm, v_norm = st.step(theta_a, theta_v, a_loss, v_i.sum())
        _ind_step_logs(st, None, pi_i, v_i, ent_i, ratio, log_ratio, std.detach(), present,
                       a_norm, v_norm, L.clip_eps[ids])
    return st, ev


def _ind_minibatch(L, ids, b: _Batch):
    c = L.config
    need, pos, ok, _ = _bootstrap_gather(b, c.bootstrap_truncation)
    stop, cut = episode_flags(b.flags(True), c.bootstrap_truncation)
    present = b.mask & b.valid.unsqueeze(-1)
    obs_r, act_r, logp_old_r = b.rows("obs"), b.rows("actions"), b.rows("logp")
    present_r = present.reshape(b.P, b.TB, b.N)
    vn = L.value_norm
    st = _Stepper(L, ids)
    ev: list[float] = []
    for epoch in range(c.epochs):
        with torch.no_grad():
            theta_v = L.value.select(ids)
            values = L.critic(theta_v, obs_r).reshape(b.mask.shape)
            if vn is not None:
                values = vn.denormalize(ids, values)
            next_v = _ind_next_values(L, ids, theta_v, b, pos, ok, vn is not None)
            if c.advantage == "gae":
                adv = b.unfold(gae_advantages(b.flags(True).rewards, b.fold(values),
                                              b.fold(next_v), stop, c.gamma, c.gae_lambda,
                                              truncated=cut), b.N)
            else:
                adv = _ind_returns(c, b, next_v) - values
            ret = adv + values
            if epoch == 0:
                ev = member_ev(ret - adv, ret, present)
            if vn is not None:
                vn.update(ids, ret, present)
                target = vn.normalize(ids, ret)
            else:
                target = ret
            a = _normalise_per_agent(adv, present) if c.normalise_advantages else adv
            target_r, adv_r = target.reshape(b.P, b.TB, b.N), a.reshape(b.P, b.TB, b.N)
        for mpos, mok in _minibatches(L, ids, b.valid.reshape(b.P, b.TB), c.minibatches):
            stepping = mok.any(1)
            theta_a, theta_v = st.params()
            w = _gather_rows(present_r, mpos) & mok.unsqueeze(-1)
            o = _gather_rows(obs_r, mpos)
            v = L.critic(theta_v, o)
            v_i = agent_mean(0.5 * (_gather_rows(target_r, mpos) - v).pow(2), w)
            mean, std = L.policy(theta_a, o)
            log_ratio = (L.actor_t.log_prob_from(mean, std, _gather_rows(act_r, mpos))
                         - _gather_rows(logp_old_r, mpos)).masked_fill(~w, 0.0)
            ratio = log_ratio.exp()
            am = _gather_rows(adv_r, mpos)
            e = _bcast(L.clip_eps[ids], ratio)
            surrogate = torch.minimum(ratio * am, ratio.clamp(1 - e, 1 + e) * am)
            pi_i = -agent_mean(surrogate, w)
            ent_i = agent_mean(gaussian_entropy(std), w)
            a_loss = (pi_i - L.entropy_coef[ids][:, None] * ent_i).sum()
            a_norm, v_norm = st.step(theta_a, theta_v, a_loss, v_i.sum(), stepping)
            _ind_step_logs(st, stepping, pi_i, v_i, ent_i, ratio, log_ratio, std.detach(), w,
                           a_norm, v_norm, L.clip_eps[ids])
    return st, ev
