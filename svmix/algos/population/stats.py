"""Per-member reductions and the population's ValueNorm, the member axis first.

Every reduction here runs over all axes but the first (or the first and the last, for
per-agent statistics), so members never share a statistic."""

from __future__ import annotations

import torch

__all__ = ["member_mean", "agent_mean", "member_ev", "PopValueNorm"]


def member_mean(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """(P, ...) values, (P, ...) bool/float weight -> (P,) weighted means (0 where none)."""
    w = w.to(x.dtype)
    dims = tuple(range(1, x.dim()))
    return (x * w).sum(dims) / w.sum(dims).clamp(min=1.0)


def agent_mean(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """(P, ..., N), weight of the same shape -> (P, N) per-agent means (ippo's per_agent_mean)."""
    w = w.to(x.dtype)
    dims = tuple(range(1, x.dim() - 1))
    return (x * w).sum(dims) / w.sum(dims).clamp(min=1.0)


def member_ev(pred: torch.Tensor, target: torch.Tensor, w: torch.Tensor) -> list[float]:
    """Explained variance per member (diagnostics.explained_variance of each row)."""
    out = []
    for p, t, m in zip(pred.double(), target.double(), w.to(torch.bool)):
        tt, pp = t[m], p[m]
        if tt.numel() < 2:
            out.append(float("nan"))
            continue
        var = tt.var(unbiased=False)
        out.append(float("nan") if float(var) == 0.0 else
                   float(1.0 - (tt - pp).var(unbiased=False) / var))
    return out


class PopValueNorm:
    """:class:`svmix.nn.value_norm.ValueNorm` for P members: statistics (P, *shape), the
    same float64 arithmetic; ``update``/``normalize``/``denormalize`` act on the members
    ``ids`` of x (len(ids), ..., *shape)."""

    def __init__(self, members: int, shape: tuple[int, ...], beta: float = 0.99999,
                 eps: float = 1e-5) -> None:
        self.shape, self.beta, self.eps = tuple(shape), float(beta), float(eps)
        z = torch.zeros((members, *shape), dtype=torch.float64)
        self.running_mean, self.running_mean_sq, self.debiasing_term = z.clone(), z.clone(), z

    def _bcast(self, s: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        k = len(self.shape)
        return s.reshape(s.shape[0], *([1] * (x.dim() - 1 - k)), *s.shape[1:])

    def mean_std(self, ids) -> tuple[torch.Tensor, torch.Tensor]:
        w = self.debiasing_term[ids].clamp(min=self.eps)
        mean = self.running_mean[ids] / w
        var = (self.running_mean_sq[ids] / w - mean.pow(2)).clamp(min=self.eps)
        return mean.float(), var.sqrt().float()

    @torch.no_grad()
    def update(self, ids, x: torch.Tensor, weight: torch.Tensor) -> None:
        x = x.detach().to(torch.float64)
        w = weight.to(torch.float64).expand(x.shape)
        k = len(self.shape)
        dims = tuple(range(1, x.dim() - k))
        total = w.sum(dims)
        safe = total.clamp(min=1e-12)
        batch_mean = (x * w).sum(dims) / safe
        batch_sq = (x.pow(2) * w).sum(dims) / safe
        b = torch.where(total > 0, torch.tensor(self.beta, dtype=torch.float64),
                        torch.ones((), dtype=torch.float64))
        self.running_mean[ids] = self.running_mean[ids] * b + batch_mean * (1 - b)
        self.running_mean_sq[ids] = self.running_mean_sq[ids] * b + batch_sq * (1 - b)
        self.debiasing_term[ids] = self.debiasing_term[ids] * b + (1 - b)

    def normalize(self, ids, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.mean_std(ids)
        return (x - self._bcast(mean, x)) / self._bcast(std, x)

    def denormalize(self, ids, y: torch.Tensor) -> torch.Tensor:
        mean, std = self.mean_std(ids)
        return y * self._bcast(std, y) + self._bcast(mean, y)

    # one member's statistics <-> its solo ValueNorm module (checkpoints)
    def export(self, k: int, module) -> None:
        module.running_mean.copy_(self.running_mean[k])
        module.running_mean_sq.copy_(self.running_mean_sq[k])
        module.debiasing_term.copy_(self.debiasing_term[k])

    def load(self, k: int, module) -> None:
        self.running_mean[k] = module.running_mean
        self.running_mean_sq[k] = module.running_mean_sq
        self.debiasing_term[k] = module.debiasing_term
