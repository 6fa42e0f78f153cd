"""Space-time speed picture of the merge's main road, native beside SUMO (issue 10).

    python benchmarks/merge_space_time.py --out docs/parity/merge1-space-time.png [--seed 0]

One human-only merge1 episode per backend; every main-road vehicle's (time, position) each
second, coloured by its speed. The Flow-faithful picture: stop-and-go bands sent upstream by
each ramp vehicle (about every 36 s), and from ~200 s a 5-8 m/s queue reaching the entry.
"""

from __future__ import annotations

import argparse

import numpy as np


def trace(backend: str, seed: int, horizon: int | None):
    import svmix
    from svmix.backends import make_kernel
    over = {} if horizon is None else {"horizon_steps": horizon}
    sc = svmix.get_scenario("merge1", **over)
    k = make_kernel(sc, 1, seed, backend)
    t_s, x_s, v_s = [], [], []
    merge_x = k.road.merge_x  # SUMO's is past the junction's internal lane
    try:
        for t in range(sc.horizon_steps):
            k.step(None)
            main = k.alive[0] & ~k.on_ramp[0]
            x_s.append(k.x[0][main])
            v_s.append(k.v[0][main])
            t_s.append(np.full(int(main.sum()), (t + 1) * sc.dt_s))
    finally:
        k.close()
    return sc, merge_x, np.concatenate(t_s), np.concatenate(x_s), np.concatenate(v_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="PNG file to write")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=None, help="MDP steps (default: L = 750)")
    a = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, backend, title in zip(axes, ("native", "sumo"), ("native", "SUMO (Flow-faithful)")):
        sc, merge_x, t, x, v = trace(backend, a.seed, a.horizon)
        im = ax.scatter(t, x, c=v, s=1.5, cmap="RdYlGn", vmin=0, vmax=sc.speed_limit_mps,
                        rasterized=True)
        ax.axhline(merge_x, color="k", lw=0.6, ls="--")
        ax.set_title(title)
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("position along the main road (m); dashed: merge")
    fig.suptitle(f"merge1 main road, human-only, seed {a.seed}: speed of every vehicle each second")
    fig.colorbar(im, ax=axes, label="speed (m/s)")
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
