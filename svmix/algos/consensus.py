"""Consensus over a communication graph: Metropolis-Hastings weights and one mixing step.

For an undirected graph with degrees d_i, the Metropolis-Hastings weights are
W_ij = 1 / (1 + max(d_i, d_j)) on every edge, W_ii = 1 - sum_{j != i} W_ij, 0 elsewhere.
W is symmetric and doubly stochastic, so one step x_i <- sum_j W_ij x_j keeps the mean of
the x_i, and on a connected graph repeated steps converge to that mean (W's second largest
eigenvalue modulus is below 1). Each step needs one message per directed edge: agent j sends
its x_j to every neighbour. A vertex with no edge (an absent slot, or an agent out of range of
everybody) keeps its own value.
"""

from __future__ import annotations

import torch

from .vd_config import FIRL_GRAPHS

__all__ = ["GRAPHS", "metropolis_hastings_weights", "ring_graph", "complete_graph", "mix"]

#: --firl-graph choices: G_t of the V2V range graph, a fixed ring, the complete graph
GRAPHS = FIRL_GRAPHS


def ring_graph(n: int) -> torch.Tensor:
    """(n, n) bool: i ~ i+1 (mod n); no self loops (n = 2: one edge, n = 1: none)."""
    a = torch.zeros(n, n, dtype=torch.bool)
    if n > 1:
        i = torch.arange(n)
        a[i, (i + 1) % n] = True
        a[(i + 1) % n, i] = True
    a.fill_diagonal_(False)
    return a


def complete_graph(n: int) -> torch.Tensor:
    return ~torch.eye(n, dtype=torch.bool)


def metropolis_hastings_weights(adjacency: torch.Tensor) -> torch.Tensor:
    """(N, N) bool adjacency (made symmetric, diagonal ignored) -> (N, N) float64 W."""
    a = adjacency.to(torch.bool)
    a = (a | a.t()) & ~torch.eye(a.shape[0], dtype=torch.bool)
    deg = a.sum(1).to(torch.float64)
    w = torch.where(a, 1.0 / (1.0 + torch.maximum(deg[:, None], deg[None, :])),
                    torch.zeros((), dtype=torch.float64))
    return w + torch.diag(1.0 - w.sum(1))


@torch.no_grad()
def mix(weights: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """x (N, ...) -> (N, ...): row i = sum_j W_ij x_j (in float64, cast back)."""
    flat = x.reshape(x.shape[0], -1).to(torch.float64)
    return (weights @ flat).to(x.dtype).reshape(x.shape)
