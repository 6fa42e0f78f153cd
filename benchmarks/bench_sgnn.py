"""SGNN sampled filter: the dense-adjacency formula it replaced vs the pair formula, side by side.

Times forward+backward (median of repeats, the two alternating, one thread) of the RES graph
filter for the solo SGNN (R rows) and for a population of P members (P*R rows' worth of columns), with the same
0/1 edge draws fed to both formulas, and checks they agree to float rounding.

    python benchmarks/bench_sgnn.py [--rows 257] [--members 10] [--repeats 15]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from svmix.nn.sgnn import SGNN, res_filter


def dense_filter(v0, kept, taps, kind, scale=None):
    """The former formula: every pair written to (i, j) and (j, i) of a dense (K, N, N, C)
    adjacency by one index_select, then per order a multiply and a sum over j."""
    n, cols = v0.shape[0], v0.shape[1:]
    order, n_pairs = kept.shape[0], kept.shape[1]
    pairs = torch.triu_indices(n, n, offset=1)
    idx = torch.full((n * n,), n_pairs, dtype=torch.long)
    p = torch.arange(n_pairs)
    idx[pairs[0] * n + pairs[1]] = p
    idx[pairs[1] * n + pairs[0]] = p
    padded = torch.cat([kept, kept.new_zeros((order, 1) + tuple(cols))], 1)
    adj = padded.index_select(1, idx).view(order, n, n, *cols)
    vk = v0
    u = vk * taps[0]
    for k in range(order):
        a = adj[k]
        av = (a * vk.unsqueeze(0)).sum(1)
        vk = av + vk if kind == "adjacency" else a.sum(1) * vk - av
        if scale is not None:
            vk = vk / scale
        u = u + vk * taps[k + 1]
    return u


def case(lead: tuple, n: int, f: int, order: int, kind: str, gen: torch.Generator):
    """Inputs of one filter call: v0 (N, *lead, F) expanded from (N, *lead), kept, taps."""
    n_pairs = n * (n - 1) // 2
    values = torch.randn((n,) + lead, generator=gen).requires_grad_(True)
    taps = torch.randn((order + 1,) + lead[:-1] + (1, f), generator=gen).requires_grad_(True)
    kept = (torch.rand((order, n_pairs) + lead + (f,), generator=gen) < 0.7).float()
    return values, taps, kept


def run(formula, values, taps, kept, kind, f):
    v0 = values[..., None].expand(*values.shape, f)
    u = formula(v0, kept, list(taps), kind)
    u.square().sum().backward()
    return u.detach()


def timed(formulas, values, taps, kept, kind, f, repeats):
    """Median seconds of each formula, the formulas alternating repeat by repeat so that a
    change in the machine's load hits them alike."""
    times = [[] for _ in formulas]
    for _ in range(repeats):
        for formula, ts in zip(formulas, times):
            values.grad = taps.grad = None
            t = time.perf_counter()
            run(formula, values, taps, kept, kind, f)
            ts.append(time.perf_counter() - t)
    return [statistics.median(ts) for ts in times]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=257)
    ap.add_argument("--members", type=int, default=10)
    ap.add_argument("--agents", type=int, default=7)
    ap.add_argument("--filters", type=int, default=32)
    ap.add_argument("--order", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=15)
    a = ap.parse_args()
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(0)
    print(f"N={a.agents} F={a.filters} K={a.order} rows={a.rows}, forward+backward, "
          f"median of {a.repeats}, 1 thread")
    for label, lead in (("solo", (a.rows,)), (f"population P={a.members}", (a.members, a.rows))):
        for kind in ("adjacency", "laplacian"):
            values, taps, kept = case(lead, a.agents, a.filters, a.order, kind, gen)
            out = {}
            for name, formula in (("dense", dense_filter), ("pairs", res_filter)):
                values.grad = taps.grad = None
                u = run(formula, values, taps, kept, kind, a.filters)
                out[name] = (u, values.grad.clone(), taps.grad.clone())
            err = max(float(((x - y).abs().max() / y.abs().max()))
                      for x, y in zip(out["pairs"], out["dense"]))
            t_dense, t_pairs = timed((dense_filter, res_filter), values, taps, kept, kind,
                                     a.filters, a.repeats)
            print(f"{label:>18} {kind:>9}: dense {t_dense * 1e3:7.2f} ms  pairs "
                  f"{t_pairs * 1e3:7.2f} ms  speed-up {t_dense / t_pairs:4.1f}x  "
                  f"max rel diff {err:.1e}")
    # The whole module (draw + filter + readout), forward+backward, for scale.
    sgnn = SGNN(a.agents, a.filters, a.order)
    x = torch.randn(a.rows, a.agents)
    times = []
    for _ in range(a.repeats):
        t = time.perf_counter()
        sgnn(x, generator=gen).sum().backward()
        times.append(time.perf_counter() - t)
    print(f"solo SGNN module forward+backward (pairs): {statistics.median(times) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
