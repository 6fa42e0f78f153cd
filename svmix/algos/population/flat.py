"""A population's parameters as one (P, D) tensor per optimiser, and the optimiser over it.

Every member of a population is a solo learner (:mod:`svmix.algos.registry`), built with its
own seed exactly as ``svmix train`` builds it; :class:`FlatLayout` packs the members'
parameters into one row each, so the whole population's actor (or value path) is a single
tensor. Forward passes take named (P, *shape) views of it (:meth:`FlatLayout.views`), one
gradient covers every member, and :class:`FlatAdam` steps all of them with a handful of
kernels, whatever P is. Members never mix: each row is one member's, every operation here is
per row (per-member learning rates, step counts and gradient clips included).
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["FlatLayout", "FlatAdam", "clip_rows_", "clip_groups_"]


class FlatLayout:
    """Names, shapes and offsets of a module's parameters inside one flat row.

    Args:
        named: (name, shape) in the order of ``module.named_parameters()``.
    """

    def __init__(self, named: list[tuple[str, torch.Size]]) -> None:
        self.names = [n for n, _ in named]
        self.shapes = [torch.Size(s) for _, s in named]
        self.sizes = [math.prod(s) for s in self.shapes]
        self.offsets = [0]
        for s in self.sizes:
            self.offsets.append(self.offsets[-1] + s)
        self.size = self.offsets[-1]

    @classmethod
    def of(cls, params: list[tuple[str, nn.Parameter]]) -> "FlatLayout":
        return cls([(n, p.shape) for n, p in params])

    def pack(self, members: list[list[torch.Tensor]]) -> torch.Tensor:
        """P lists of tensors (each in layout order) -> (P, D) float32."""
        return torch.stack([torch.cat([t.detach().reshape(-1).float() for t in ts])
                            if ts else torch.zeros(0) for ts in members])

    def views(self, flat: torch.Tensor) -> dict[str, torch.Tensor]:
        """(P, D) -> {name: (P, *shape)} views sharing flat's storage (and its autograd)."""
        p = flat.shape[0]
        return {n: flat[:, a:a + s].view(p, *shape) for n, shape, a, s in
                zip(self.names, self.shapes, self.offsets, self.sizes)}

    def unpack_row(self, row: torch.Tensor) -> list[torch.Tensor]:
        """(D,) -> tensors of the layout's shapes (copies)."""
        return [row[a:a + s].reshape(shape).clone() for shape, a, s in
                zip(self.shapes, self.offsets, self.sizes)]


@torch.no_grad()
def clip_rows_(grad: torch.Tensor, max_norm: torch.Tensor) -> torch.Tensor:
    """Clip each row of ``grad`` (P, D) to L2 norm ``max_norm`` (P,) in place, as
    ``nn.utils.clip_grad_norm_`` clips one learner's parameters; returns the norms before."""
    norms = grad.norm(dim=1)
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    grad.mul_(scale[:, None])
    return norms


@torch.no_grad()
def clip_groups_(grad: torch.Tensor, layout: FlatLayout, max_norm: torch.Tensor) -> torch.Tensor:
    """Clip each (member, agent) slice to ``max_norm`` (P,): the agent is the leading axis
    of every parameter (the independent learners' per-agent clip,
    :func:`svmix.algos.ippo.clip_grad_norm_per_agent_`); returns the (P, G) norms before."""
    views = layout.views(grad)
    sq = None
    for v in views.values():
        s = v.reshape(v.shape[0], v.shape[1], -1).pow(2).sum(-1)
        sq = s if sq is None else sq + s
    norms = sq.sqrt()
    scale = (max_norm[:, None] / (norms + 1e-6)).clamp(max=1.0)
    for v in views.values():
        v.mul_(scale.view(*scale.shape, *([1] * (v.dim() - 2))))
    return norms


class FlatAdam:
    """Adam (Kingma & Ba; torch.optim.Adam's update rule, betas 0.9/0.999, eps 1e-8) over a
    (P, D) parameter tensor, with a learning rate and a step count per member.

    :meth:`step` updates only the members it is given: a member whose segment is not ready
    keeps its parameters and moments exactly.
    """

    def __init__(self, num_members: int, size: int, lr: torch.Tensor,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.lr = lr.to(torch.float64)
        self.beta1, self.beta2 = betas
        self.eps = eps
        self.exp_avg = torch.zeros(num_members, size)
        self.exp_avg_sq = torch.zeros(num_members, size)
        self.steps = torch.zeros(num_members, dtype=torch.float64)

    @torch.no_grad()
    def step(self, params: torch.Tensor, grad: torch.Tensor, idx: torch.Tensor) -> None:
        """params (P, D) updated in place at rows ``idx`` with ``grad`` (len(idx), D)."""
        self.steps[idx] += 1
        t = self.steps[idx]
        m = self.exp_avg[idx].lerp_(grad, 1 - self.beta1)
        v = self.exp_avg_sq[idx].mul_(self.beta2).addcmul_(grad, grad, value=1 - self.beta2)
        step_size = (self.lr[idx] / (1 - self.beta1 ** t)).float()[:, None]
        bc2_sqrt = (1 - self.beta2 ** t).sqrt().float()[:, None]
        denom = (v.sqrt() / bc2_sqrt).add_(self.eps)
        params[idx] = params[idx] - step_size * (m / denom)  # addcdiv's order
        self.exp_avg[idx] = m
        self.exp_avg_sq[idx] = v

    # -- torch.optim.Adam state of one member (checkpoints in the solo format) -----------
    def member_state(self, k: int, layout: FlatLayout) -> dict[int, dict]:
        if self.steps[k] == 0:
            return {}
        m, v = layout.unpack_row(self.exp_avg[k]), layout.unpack_row(self.exp_avg_sq[k])
        step = torch.tensor(float(self.steps[k]))
        return {i: {"step": step.clone(), "exp_avg": m[i], "exp_avg_sq": v[i]}
                for i in range(len(m))}

    def load_member_state(self, k: int, layout: FlatLayout, state: dict, params: list) -> None:
        """From a torch Adam state dict's ``state`` (param index -> moments)."""
        if not state:
            self.steps[k] = 0
            self.exp_avg[k] = 0
            self.exp_avg_sq[k] = 0
            return
        ms, vs, steps = [], [], set()
        for i, p in enumerate(params):
            st = state.get(i)
            if st is None:  # a parameter that never had a gradient (mappo's unused critics)
                ms.append(torch.zeros_like(p))
                vs.append(torch.zeros_like(p))
            else:
                ms.append(st["exp_avg"])
                vs.append(st["exp_avg_sq"])
                steps.add(float(st["step"]))
        self.exp_avg[k] = layout.pack([ms])[0]
        self.exp_avg_sq[k] = layout.pack([vs])[0]
        self.steps[k] = max(steps)
