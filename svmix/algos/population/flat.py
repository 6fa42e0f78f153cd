"""A population's parameters, stacked member-first, and the optimiser over them.

Every member of a population is a solo learner (:mod:`svmix.algos.registry`), built with its
own seed exactly as ``svmix train`` builds it; :class:`Stacked` stacks the members'
parameters, so that each parameter of the population is one contiguous (P, *shape) tensor
(per-agent weights (P, N, in, out) then fold into P*N matrices with no copy). Forward passes
take the tensors by name (:meth:`Stacked.views`), one backward pass covers every member, and
:class:`StackedAdam` steps them all with a few kernels per parameter, whatever P is. Members
never mix: every reduction here is per member (per-member learning rates, step counts and
gradient clips included).
"""

from __future__ import annotations

import torch
from torch import nn

from ..adam import fused_kernel_available

__all__ = ["Stacked", "StackedAdam", "clip_members_", "clip_groups_"]


class Stacked:
    """One (P, *shape) tensor per parameter of the members' modules.

    Args:
        names: parameter names, in the order of the members' parameter lists.
        members: P lists of tensors (one member's parameters, in ``names`` order).
    """

    def __init__(self, names: list[str], members: list[list[torch.Tensor]]) -> None:
        self.names = list(names)
        self.size = len(members)
        self.tensors = [torch.stack([m[i].detach().float() for m in members]).contiguous()
                        for i in range(len(names))]

    @classmethod
    def of(cls, named_per_member: list[list[tuple[str, nn.Parameter]]]) -> "Stacked":
        names = [n for n, _ in named_per_member[0]]
        return cls(names, [[p for _, p in m] for m in named_per_member])

    def numel_per_member(self) -> int:
        return sum(t[0].numel() for t in self.tensors)

    def select(self, ids: torch.Tensor) -> list[torch.Tensor]:
        """The rows of members ``ids``: the tensors themselves when ids is every member in
        order (no copy), else copies."""
        if self.is_all(ids):
            return list(self.tensors)
        return [t.index_select(0, ids) for t in self.tensors]

    def is_all(self, ids: torch.Tensor | list[int]) -> bool:
        # compared as Python ints: acting asks once per env step, and two tensor ops and a
        # sync cost more than the step's own small forward pass
        ids = ids.tolist() if isinstance(ids, torch.Tensor) else list(ids)
        return len(ids) == self.size and ids == list(range(self.size))

    def write(self, ids: torch.Tensor, values: list[torch.Tensor]) -> None:
        with torch.no_grad():
            for t, v in zip(self.tensors, values):
                if v is not t:
                    t.index_copy_(0, ids, v)

    def views(self, tensors: list[torch.Tensor]) -> dict[str, torch.Tensor]:
        return dict(zip(self.names, tensors))

    def member(self, k: int) -> list[torch.Tensor]:
        return [t[k].clone() for t in self.tensors]

    def set_member(self, k: int, values: list[torch.Tensor]) -> None:
        with torch.no_grad():
            for t, v in zip(self.tensors, values):
                t[k] = v.detach().float()

    def finite(self) -> torch.Tensor:
        """(P,) bool: members whose parameters are all finite."""
        ok = torch.ones(self.size, dtype=torch.bool)
        for t in self.tensors:
            ok &= torch.isfinite(t).reshape(self.size, -1).all(1)
        return ok


def _per_member(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return x.reshape(-1, *([1] * (like.dim() - 1)))


@torch.no_grad()
def clip_members_(grads: list[torch.Tensor], max_norm: torch.Tensor) -> torch.Tensor:
    """Clip each member's gradient (all its parameters together) to L2 norm ``max_norm``
    (P,) in place, as ``nn.utils.clip_grad_norm_`` clips one learner; returns the norms
    before clipping (P,)."""
    if grads and grads[0].shape[0] == 1:  # a population of one: fused per-tensor norms
        norms = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads))).reshape(1)
        scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
        torch._foreach_mul_(grads, scale.reshape(()))
        return norms
    sq = sum(g.reshape(g.shape[0], -1).pow(2).sum(1) for g in grads)
    norms = sq.sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(_per_member(scale, g))
    return norms


@torch.no_grad()
def clip_groups_(grads: list[torch.Tensor], max_norm: torch.Tensor) -> torch.Tensor:
    """Clip each (member, agent) slice to ``max_norm`` (P,): the agent is the axis after the
    member axis in every parameter (the independent learners' per-agent clip,
    :func:`svmix.algos.ippo.clip_grad_norm_per_agent_`); returns the (P, G) norms before."""
    sq = sum(g.reshape(g.shape[0], g.shape[1], -1).pow(2).sum(-1) for g in grads)
    norms = sq.sqrt()
    scale = (max_norm[:, None] / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(*scale.shape, *([1] * (g.dim() - 2))))
    return norms


class StackedAdam:
    """Adam (torch.optim.Adam's update rule: betas 0.9/0.999, eps 1e-8, no weight decay)
    over :class:`Stacked` parameters, with a learning rate and a step count per member.

    :meth:`step` updates only the members it is given: a member that takes no step keeps
    its parameters and moments exactly.
    """

    def __init__(self, params: Stacked, lr: torch.Tensor,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.params = params
        self.lr = lr.to(torch.float64)
        self.beta1, self.beta2 = betas
        self.eps = eps
        self.exp_avg = [torch.zeros_like(t) for t in params.tensors]
        self.exp_avg_sq = [torch.zeros_like(t) for t in params.tensors]
        self.steps = torch.zeros(params.size, dtype=torch.float64)
        self._fused_steps: list[torch.Tensor] | None = None  # a population of one's, fused

    @torch.no_grad()
    def step(self, grads: list[torch.Tensor], ids: torch.Tensor) -> None:
        """One step of members ``ids`` with their gradients (len(ids), *shape) per parameter."""
        if ids.numel() == 0:
            return
        everyone = self.params.is_all(ids)
        if everyone and self.params.size == 1:
            self._step_one(grads)
            return
        self.steps[ids] += 1
        t = self.steps[ids]
        step_size = (self.lr[ids] / (1 - self.beta1 ** t)).float()
        bc2_sqrt = (1 - self.beta2 ** t).sqrt().float()
        for p, m_all, v_all, g in zip(self.params.tensors, self.exp_avg, self.exp_avg_sq, grads):
            m = m_all if everyone else m_all.index_select(0, ids)
            v = v_all if everyone else v_all.index_select(0, ids)
            m.lerp_(g, 1 - self.beta1)
            v.mul_(self.beta2).addcmul_(g, g, value=1 - self.beta2)
            denom = (v.sqrt() / _per_member(bc2_sqrt, v)).add_(self.eps)
            update = _per_member(step_size, m) * (m / denom)  # addcdiv's order
            if everyone:
                p.sub_(update)
            else:
                p.index_copy_(0, ids, p.index_select(0, ids) - update)
                m_all.index_copy_(0, ids, m)
                v_all.index_copy_(0, ids, v)

    def _step_one(self, grads: list[torch.Tensor]) -> None:
        """A population of one (a solo run): the same rule in one call over all parameters
        (per-tensor calls cost more than the arithmetic on these small networks). torch's
        fused Adam kernel where it exists, the one the solo learner's FusedAdam calls, so a
        population of one steps as its solo run does, to the bit; else foreach calls."""
        self.steps += 1
        t = float(self.steps[0])
        if fused_kernel_available():
            # the kernel reads one float32 step tensor per parameter, as torch keeps them
            steps = self._fused_steps
            if steps is None or float(steps[0]) != t - 1:  # the first step, or moments loaded
                steps = self._fused_steps = [torch.full((), t, dtype=torch.float32)
                                             for _ in self.params.tensors]
            else:
                torch._foreach_add_(steps, 1.0)
            torch._fused_adam_(
                self.params.tensors, grads, self.exp_avg, self.exp_avg_sq, [], steps,
                amsgrad=False, lr=float(self.lr[0]), beta1=self.beta1, beta2=self.beta2,
                weight_decay=0.0, eps=self.eps, maximize=False, grad_scale=None,
                found_inf=None)
            return
        step_size = float(self.lr[0]) / (1 - self.beta1 ** t)
        bc2_sqrt = (1 - self.beta2 ** t) ** 0.5
        params = self.params.tensors
        torch._foreach_lerp_(self.exp_avg, grads, 1 - self.beta1)
        torch._foreach_mul_(self.exp_avg_sq, self.beta2)
        torch._foreach_addcmul_(self.exp_avg_sq, grads, grads, value=1 - self.beta2)
        denom = torch._foreach_sqrt(self.exp_avg_sq)
        torch._foreach_div_(denom, bc2_sqrt)
        torch._foreach_add_(denom, self.eps)
        torch._foreach_addcdiv_(params, self.exp_avg, denom, value=-step_size)

    # -- one member's torch.optim.Adam state (checkpoints in the solo format) -----------
    def member_state(self, k: int) -> dict[int, dict]:
        if self.steps[k] == 0:
            return {}
        step = torch.tensor(float(self.steps[k]))
        return {i: {"step": step.clone(), "exp_avg": m[k].clone(), "exp_avg_sq": v[k].clone()}
                for i, (m, v) in enumerate(zip(self.exp_avg, self.exp_avg_sq))}

    def load_member_state(self, k: int, state: dict) -> None:
        """From a torch Adam state dict's ``state`` (parameter index -> moments); a
        parameter without state (never had a gradient) gets zero moments."""
        steps = [float(st["step"]) for st in state.values()]
        self.steps[k] = max(steps) if steps else 0
        with torch.no_grad():
            for i, (m, v) in enumerate(zip(self.exp_avg, self.exp_avg_sq)):
                st = state.get(i)
                m[k] = 0 if st is None else st["exp_avg"]
                v[k] = 0 if st is None else st["exp_avg_sq"]
