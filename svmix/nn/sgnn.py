"""Stochastic graph neural network (SGNN) over agent values, with Random Edge Sampling (RES).

The underlying graph G+ is the complete graph over the N agent slots with every edge touching
an absent slot removed. Each filter f and each order k draws its own random subgraph of G+
(every undirected edge kept independently with probability p), so that

    V_0 = V,  V_k = S_k V_{k-1},  u_f = sum_{k=0}^{K} h_{fk} V_k,  V'_f = ReLU(u_f),

with S_k = A_k + I ("adjacency") or S_k = diag(A_k 1) - A_k ("laplacian"). Because the draws
are independent, E[u_f] = sum_k h_{fk} S_bar^k V with S_bar = pA + I or pL (the paper's
equations labelled expected_shift, expected_L, expected_A); the tests check exactly that.
A two-layer READOUT maps the N x F features to V_agg in R^N.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .. import paper

__all__ = ["complete_adjacency", "sample_res_adjacency", "expected_shift", "res_filter", "SGNN"]

_SHIFTS = ("adjacency", "laplacian")


def _check_kind(kind: str) -> None:
    if kind not in _SHIFTS:
        raise ValueError(f"shift must be one of {_SHIFTS}, got {kind!r}")


def complete_adjacency(mask: torch.Tensor, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Adjacency of G+: complete graph over present slots, no self loops.

    mask (..., N) bool -> A (..., N, N) of ``dtype`` (default: torch's default dtype).
    """
    m = mask.to(dtype or torch.get_default_dtype())
    n = mask.shape[-1]
    off_diag = 1.0 - torch.eye(n, dtype=m.dtype, device=m.device)
    return m[..., :, None] * m[..., None, :] * off_diag


def sample_res_adjacency(
    mask: torch.Tensor,
    keep_prob: float,
    shape: Sequence[int] = (),
    generator: torch.Generator | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Random Edge Sampling subgraphs of G+.

    Args:
        mask: (..., N) bool, False = absent slot (no edges).
        keep_prob: p, probability of keeping each undirected edge.
        shape: extra independent-draw axes inserted after the batch axes, e.g. (F, K).
        generator: optional torch.Generator on mask's device, for reproducible draws.
        dtype: float dtype of the result (default: torch's default dtype).

    Returns:
        (..., *shape, N, N) float, symmetric 0/1, zero diagonal, zero rows/columns at absent
        slots. One Bernoulli per unordered pair: the upper triangle is drawn and mirrored.
    """
    n = mask.shape[-1]
    batch = tuple(mask.shape[:-1])
    shape = tuple(shape)
    dtype = dtype or torch.get_default_dtype()
    # Only the n(n-1)/2 unordered pairs are drawn (rand < p, turned into 0/1 in place); one
    # small GEMM with a 0/1 (pairs, n*n) matrix writes every kept pair to both (i, j) and
    # (j, i). The draw never depends on the mask, so with a fixed generator the edges among
    # present agents are the same whichever other slots are absent.
    pairs, place = _pair_tables(n, dtype, mask.device)
    kept = torch.rand(batch + shape + (pairs.shape[1],), generator=generator, dtype=dtype,
                      device=mask.device).lt_(keep_prob)
    present = mask.to(torch.bool)
    if not bool(present.all()):
        both = (present[..., pairs[0]] & present[..., pairs[1]]).to(dtype)
        kept.mul_(both.reshape(batch + (1,) * len(shape) + (pairs.shape[1],)))
    return (kept.reshape(-1, pairs.shape[1]) @ place).reshape(batch + shape + (n, n))


_PAIR_TABLES: dict = {}


def _pair_tables(n: int, dtype: torch.dtype, device) -> tuple[torch.Tensor, torch.Tensor]:
    """(pairs (2, P) upper-triangle indices, place (P, n*n) 0/1 with ones at (i,j) and (j,i))."""
    key = (n, dtype, str(device))
    if key not in _PAIR_TABLES:
        pairs = torch.triu_indices(n, n, offset=1, device=device)
        p = pairs.shape[1]
        place = torch.zeros(p, n * n, dtype=dtype, device=device)
        rows = torch.arange(p, device=device)
        place[rows, pairs[0] * n + pairs[1]] = 1.0
        place[rows, pairs[1] * n + pairs[0]] = 1.0
        _PAIR_TABLES[key] = (pairs, place)
    return _PAIR_TABLES[key]


_PAIR_LISTS: dict = {}


def _pair_list(n: int) -> list[tuple[int, int]]:
    """The unordered pairs (a, b), a < b, in upper-triangle order (the order of the draws)."""
    if n not in _PAIR_LISTS:
        _PAIR_LISTS[n] = list(zip(*torch.triu_indices(n, n, offset=1).tolist()))
    return _PAIR_LISTS[n]


def _pair_shift(x: torch.Tensor, kept: torch.Tensor, kind: str) -> torch.Tensor:
    """S x for one draw, x (N, C) contiguous, kept (pairs, C) 0/1 -> (N, C), no autograd.

    Each kept pair {a, b} adds its far end into both ends (A + I) or its difference
    (Laplacian: (L x)_a = sum_b kept_ab (x_a - x_b)), one fused multiply-add per end over the
    long column axis. That reads each pair's row of kept and the two signals once, where a
    dense (N, N, C) adjacency would write and re-read N*N rows, and builds no temporaries
    bigger than one row."""
    out = x.clone() if kind == "adjacency" else torch.zeros_like(x)
    # Row views made once (unbind), not per use: the loop is ~2 N^2 small kernels.
    xs, ks, outs = x.unbind(0), kept.unbind(0), out.unbind(0)
    if kind == "adjacency":
        for p, (a, b) in enumerate(_pair_list(x.shape[0])):
            outs[a].addcmul_(ks[p], xs[b])
            outs[b].addcmul_(ks[p], xs[a])
        return out
    for p, (a, b) in enumerate(_pair_list(x.shape[0])):
        d = xs[a] - xs[b]
        outs[a].addcmul_(ks[p], d)
        outs[b].addcmul_(ks[p], d, value=-1.0)
    return out


class _ResFilter(torch.autograd.Function):
    """u = sum_k h_k V_k with V_k = S_k V_{k-1} / scale, as one autograd node.

    Both shifts (A + I and L) are symmetric and the taps are per column, so the backward pass
    is the same pair shifts applied to the gradient in reverse order (dV_{k-1} = h_{k-1} g +
    S_k dV_k / scale), and dh_k = sum of g * V_k over the axes h_k broadcasts along. One node
    instead of a few per order keeps autograd's temporaries out of the long column axis."""

    @staticmethod
    def forward(ctx, v0, kept, kind, scale, *taps):
        n, cols = v0.shape[0], v0.shape[1:]
        order = kept.shape[0]
        kept = kept.flatten(2)  # (K, pairs, cols); a lone agent has 0 pairs
        signals = [v0]
        u = v0 * taps[0]
        for k in range(order):
            vk = _pair_shift(signals[-1].reshape(n, -1).contiguous(), kept[k], kind).view(n, *cols)
            if scale is not None:
                vk.div_(scale)
            signals.append(vk)
            u.addcmul_(vk, taps[k + 1])
        ctx.kind, ctx.order, ctx.has_scale = kind, order, scale is not None
        ctx.save_for_backward(kept, scale if scale is not None else v0.new_empty(0),
                              *signals, *taps)
        return u

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        order = ctx.order
        kept, scale, *rest = ctx.saved_tensors
        signals, taps = rest[:order + 1], rest[order + 1:]
        n, cols = grad.shape[0], grad.shape[1:]
        grad_taps = [(grad * v).sum_to_size(h.shape) if ctx.needs_input_grad[4 + k] else None
                     for k, (v, h) in enumerate(zip(signals, taps))]
        grad_v = grad * taps[order]
        for k in range(order - 1, -1, -1):
            if ctx.has_scale:
                grad_v = grad_v / scale
            grad_v = _pair_shift(grad_v.reshape(n, -1).contiguous(), kept[k], ctx.kind)
            grad_v = grad_v.view(n, *cols).addcmul_(grad, taps[k])
        return (grad_v, None, None, None, *grad_taps)


def res_filter(v0: torch.Tensor, kept: torch.Tensor, taps: Sequence[torch.Tensor], kind: str,
               scale: torch.Tensor | None = None) -> torch.Tensor:
    """u = sum_k h_k V_k, V_k = S_k V_{k-1}, computed on the unordered pairs of each draw.

    v0 (N, *cols) agent-major signals; kept (K, pairs, *cols) 0/1, already zero for pairs
    that touch an absent slot; taps K+1 tensors broadcastable against (*cols); scale: the
    normalising divisor broadcastable against (*cols), or None (it gets no gradient).
    Returns u (N, *cols). Differentiable in v0 and taps, once (no double backward).
    """
    return _ResFilter.apply(v0, kept, kind, scale, *taps)


def expected_shift(adjacency: torch.Tensor, keep_prob: float, kind: str) -> torch.Tensor:
    """Expected RES shift operator S_bar = E[S_k].

    adjacency (..., N, N) of G+ -> (..., N, N): p A + I for "adjacency", p L = p (diag(A1) - A)
    for "laplacian".
    """
    _check_kind(kind)
    if kind == "adjacency":
        eye = torch.eye(adjacency.shape[-1], dtype=adjacency.dtype, device=adjacency.device)
        return keep_prob * adjacency + eye
    return keep_prob * (torch.diag_embed(adjacency.sum(-1)) - adjacency)


def _shift(adjacency: torch.Tensor, v: torch.Tensor, kind: str) -> torch.Tensor:
    """S v without materialising S; adjacency (..., N, N) broadcast against v (..., N)."""
    av = (adjacency @ v.unsqueeze(-1)).squeeze(-1)
    if kind == "adjacency":
        return av + v
    return adjacency.sum(-1) * v - av


class SGNN(nn.Module):
    """F stochastic graph filters of order K followed by a two-layer READOUT.

    Args:
        num_agents: N (readout input is N*F, so N is fixed).
        num_filters: F.
        order: K.
        keep_prob: RES keep probability p.
        shift: "adjacency" (S = A_k + I) or "laplacian" (S = L_k).
        normalise: divide every shift by n_present (the number of present agents). For any
            graph on n vertices both A + I and L have spectral radius <= n (the complete graph
            attains it), so each shifted signal is no larger than its input and V_K cannot
            grow like (1 + (N-1)p)^K. The divisor depends only on the mask, not on the draw,
            so E[u] = sum_k h_k (S_bar / n)^k V still holds. Off by default (the paper's
            filter); with N = 13 and p = 0.7, unnormalised adjacency shifts scale a constant
            signal by (1 + 12 p)^3 ~ 830x in expectation at order 3.
        readout_hidden: hidden width of the READOUT MLP (Linear-ReLU-Linear).
        sample_in_eval: keep drawing RES subgraphs in eval mode (default, so train and eval
            compute the same stochastic function). If False, eval mode uses the expected shift
            S_bar for every order, i.e. ReLU(E[u]) -- deterministic, but not E[ReLU(u)].
        monotone: constrain filter taps and readout weights to be non-negative (|.|), which
            makes V_agg non-decreasing in each V_i; only valid with shift="adjacency" (the
            Laplacian has negative off-diagonal entries). Not in the paper, off by default.

    Absent agents' inputs are zeroed before filtering and their outputs zeroed after READOUT;
    their feature rows are zero too, so they cannot influence present agents.

    Shapes: values (..., N), mask (..., N) bool -> V_agg (..., N).
    """

    def __init__(
        self,
        num_agents: int,
        num_filters: int = paper.NUM_FILTERS,
        order: int = paper.ORDER,
        keep_prob: float = paper.KEEP_PROB,
        shift: str = "adjacency",
        normalise: bool = False,
        readout_hidden: int = 64,
        sample_in_eval: bool = True,
        monotone: bool = False,
    ) -> None:
        super().__init__()
        _check_kind(shift)
        if not 0.0 <= keep_prob <= 1.0:
            raise ValueError(f"keep_prob must be in [0, 1], got {keep_prob}")
        if order < 0:
            raise ValueError(f"order must be >= 0, got {order}")
        if monotone and shift != "adjacency":
            raise ValueError("monotone=True needs shift='adjacency' (Laplacian shifts are not monotone)")
        self.num_agents = num_agents
        self.num_filters = num_filters
        self.order = order
        self.keep_prob = keep_prob
        self.shift = shift
        self.normalise = normalise
        self.sample_in_eval = sample_in_eval
        self.monotone = monotone
        # Taps start small and symmetric about 0, so about half of the filters pass each sign
        # through the ReLU at initialisation.
        bound = 1.0 / (order + 1) ** 0.5
        self.taps = nn.Parameter(torch.empty(num_filters, order + 1).uniform_(-bound, bound))
        self.readout_in = nn.Linear(num_agents * num_filters, readout_hidden)
        self.readout_out = nn.Linear(readout_hidden, num_agents)

    def filter_taps(self) -> torch.Tensor:
        """h of shape (F, K+1), after the monotone constraint if any."""
        return self.taps.abs() if self.monotone else self.taps

    def _sampling(self) -> bool:
        return self.training or self.sample_in_eval

    def filter(
        self,
        values: torch.Tensor,
        mask: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Graph-filter outputs before the ReLU.

        values (..., N), mask (..., N) bool -> u (..., F, N), u_f = sum_k h_fk S_{f,k:0} V.
        """
        if values.shape[-1] != self.num_agents:
            raise ValueError(f"expected {self.num_agents} agents at dim -1, got {tuple(values.shape)}")
        if mask is None:
            mask = torch.ones(values.shape, dtype=torch.bool, device=values.device)
        mask = mask.expand(values.shape)
        lead = values.shape[:-1]
        n, f = self.num_agents, self.num_filters
        # where, not multiply: padding that holds inf/nan must not leak in as nan.
        v0 = torch.where(mask, values, 0.0).reshape(-1, n)
        m = mask.reshape(-1, n)
        h = self.filter_taps()
        if self._sampling():
            return self._sampled_filter(v0, m, h, generator).reshape(*lead, f, n)
        # p*A of G+ has the expected shift as its shift (p A + I, or p L), at every order.
        adj = (self.keep_prob * complete_adjacency(m, v0.dtype))[:, None]  # (B, 1, N, N)
        if self.normalise:
            scale = m.sum(-1).clamp(min=1).to(v0.dtype)[:, None, None]  # (B,1,1)
        vk = v0[:, None, :].expand(-1, f, -1)  # (B,F,N)
        u = h[:, 0, None] * vk
        for k in range(1, self.order + 1):
            vk = _shift(adj, vk, self.shift)
            if self.normalise:
                vk = vk / scale
            u = u + h[:, k, None] * vk
        return u.reshape(*lead, f, n)

    def _sampled_filter(
        self, v0: torch.Tensor, m: torch.Tensor, h: torch.Tensor, generator: torch.Generator | None
    ) -> torch.Tensor:
        """u (B, F, N) with fresh RES graphs, v0 (B, N) zero at absent slots, m (B, N) bool.

        The same draws as :func:`sample_res_adjacency` (one Bernoulli(p) per unordered pair of
        present slots, per sample, filter and order), laid out (K, pairs, B, F) with signals
        (N, B, F), so that every operation runs over the long B*F axis (see :func:`res_filter`).
        """
        n, f, order = self.num_agents, self.num_filters, self.order
        rows = v0.shape[0]
        dt = v0.dtype
        n_pairs = n * (n - 1) // 2
        # Drawn in place and thresholded in place: kept is the 0/1 float itself, no copies.
        kept = torch.empty((order, n_pairs, rows, f), dtype=dt, device=v0.device)
        if order > 0:
            kept.uniform_(generator=generator).lt_(self.keep_prob)
            if not bool(m.all()):
                pairs, _ = _pair_tables(n, dt, v0.device)
                both = (m[:, pairs[0]] & m[:, pairs[1]]).to(dt).t()  # (P, B)
                kept.mul_(both[None, :, :, None])
        scale = m.sum(-1).clamp(min=1).to(dt)[:, None] if self.normalise else None  # (B, 1)
        vk = v0.t()[:, :, None].expand(n, rows, f)  # (N, B, F)
        u = res_filter(vk, kept, [h[:, k] for k in range(order + 1)], self.shift, scale)
        return u.permute(1, 2, 0)  # (B, F, N)

    def forward(
        self,
        values: torch.Tensor,
        mask: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """values (..., N), mask (..., N) bool -> V_agg (..., N), zero at absent slots."""
        if mask is None:
            mask = torch.ones(values.shape, dtype=torch.bool, device=values.device)
        mask = mask.expand(values.shape)
        features = torch.relu(self.filter(values, mask, generator))  # (..., F, N)
        features = features * mask.unsqueeze(-2)
        # Flatten agent-major so readout input i*F + f is agent i's filter f.
        flat = features.transpose(-1, -2).reshape(*values.shape[:-1], -1)
        w_in, w_out = self.readout_in.weight, self.readout_out.weight
        if self.monotone:
            w_in, w_out = w_in.abs(), w_out.abs()
        hidden = torch.relu(nn.functional.linear(flat, w_in, self.readout_in.bias))
        out = nn.functional.linear(hidden, w_out, self.readout_out.bias)
        return out * mask
