"""Running normalisation of value targets (ValueNorm, as in MAPPO; Yu et al. 2022).

The value path predicts targets in normalised units, (G - mu) / sigma, with mu and sigma the
running mean and standard deviation of the returns seen so far; the learner denormalises the
predictions wherever it needs values in reward units (bootstraps, advantages). Returns of
figureeight run 5-40 while a freshly initialised critic outputs O(1): normalised targets keep
the regression and its gradients O(1) from the first update.

Statistics are exponential moving averages of the mean and the mean square with a debiasing
weight (so early estimates are not pulled towards the zero initialisation); ``beta`` close to 1
makes them close to a plain running average. ``shape`` is the shape of one statistic: () for
one scalar value (V_tot), (N,) for per-agent critics; a leading population axis can be added
the same way. Statistics are buffers: checkpoints carry them; optimisers never see them.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ValueNorm"]


class ValueNorm(nn.Module):
    """normalize(x) = (x - mu) / sigma, denormalize(y) = y * sigma + mu, update(x) moves mu, sigma.

    Args:
        shape: shape of the statistic (the trailing dims of the values it normalises).
        beta: EMA weight of the old statistics (MAPPO: 0.99999).
        eps: floor of the variance and of the debiasing weight.
    """

    def __init__(self, shape: tuple[int, ...] = (), beta: float = 0.99999, eps: float = 1e-5) -> None:
        super().__init__()
        if not 0.0 < beta < 1.0:
            raise ValueError(f"beta={beta!r} is invalid: must be in (0, 1)")
        self.beta, self.eps = float(beta), float(eps)
        self.register_buffer("running_mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("running_mean_sq", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("debiasing_term", torch.zeros(shape, dtype=torch.float64))

    def mean_std(self) -> tuple[torch.Tensor, torch.Tensor]:
        w = self.debiasing_term.clamp(min=self.eps)
        mean = self.running_mean / w
        var = (self.running_mean_sq / w - mean.pow(2)).clamp(min=self.eps)
        return mean.float(), var.sqrt().float()

    @torch.no_grad()
    def update(self, x: torch.Tensor, weight: torch.Tensor | None = None) -> None:
        """Fold a batch in: x (..., *shape); weight (...,) or x's shape, bool or float
        (e.g. valid samples / present agents); statistics are per element of ``shape``."""
        x = x.detach().to(torch.float64)
        k = self.running_mean.dim()
        if weight is None:
            weight = torch.ones(x.shape)
        w = weight.to(torch.float64).expand(x.shape) if weight.dim() == x.dim() else \
            weight.to(torch.float64).reshape(*weight.shape, *([1] * k)).expand(x.shape)
        dims = tuple(range(x.dim() - k))
        total = w.sum(dims)
        if bool((total == 0).all()):
            return
        safe = total.clamp(min=1e-12)
        batch_mean = (x * w).sum(dims) / safe
        batch_sq = (x.pow(2) * w).sum(dims) / safe
        # An element with no samples in this batch keeps its statistics.
        b = torch.where(total > 0, torch.tensor(self.beta, dtype=torch.float64),
                        torch.ones((), dtype=torch.float64))
        self.running_mean.mul_(b).add_(batch_mean * (1 - b))
        self.running_mean_sq.mul_(b).add_(batch_sq * (1 - b))
        self.debiasing_term.mul_(b).add_(1 - b)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.mean_std()
        return (x - mean) / std

    def denormalize(self, y: torch.Tensor) -> torch.Tensor:
        mean, std = self.mean_std()
        return y * std + mean
