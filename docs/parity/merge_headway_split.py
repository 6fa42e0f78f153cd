"""merge1's headway penalty (alpha * D of eq. 2, per step, averaged over the episode), split
by whose gap it is: the agents' (commanded RL cars), the other RL cars' and the humans', with
the agents' gaps to their leaders. Native beside the SUMO backend.

    python docs/parity/merge_headway_split.py --seeds 0-4 --policies const,random

prints one markdown row per backend / policy, means over the seeds. It tells whether a
gap in U between the backends comes from the commanded cars closing up or from the traffic
around them queueing (SUMO rows need svmix[sumo])."""

from __future__ import annotations

import argparse

import numpy as np

import svmix
from svmix.commands.parity import _actions, parse_seeds


def episode(backend: str, policy: str, seed: int) -> dict[str, float]:
    sc = svmix.get_scenario("merge1")
    env = svmix.make_vec_env(sc, backend=backend, seed=seed, auto_reset=False)
    env.reset(seed)
    k = env.kernel
    rng = np.random.default_rng(10_000 + seed)  # the draws of `svmix parity`
    pen = {"agents": 0.0, "other RL": 0.0, "humans": 0.0}
    gaps: list[float] = []
    try:
        for _ in range(sc.horizon_steps):
            _, _, _, term, trunc, info = env.step(_actions(policy, env, rng))
            agents = {int(i) for i in k.agent_vehicle[0] if i >= 0}
            for m in np.flatnonzero(k.alive[0]):
                lead = k.leader[0, m]
                if lead < 0:
                    continue
                d = max(sc.desired_gap_m - float(np.hypot(*(k.xy[0, lead] - k.xy[0, m]))), 0.0)
                kind = ("agents" if m in agents else "other RL") if k.is_rl[0, m] else "humans"
                pen[kind] += d
                if kind == "agents":
                    gaps.append(float(k.gap[0, m]))
            if term[0] or trunc[0]:
                u = float(info["episode_utility"][0])
                break
    finally:
        env.close()
    out = {key: val * sc.penalty_coef / sc.horizon_steps for key, val in pen.items()}
    g = np.array(gaps)
    out.update(U=u, gap_p10=float(np.percentile(g, 10)), gap_median=float(np.median(g)),
               share_under_3m=float((g < 3.0).mean()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--policies", default="const,random")
    ap.add_argument("--backends", default="native,sumo")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    keys = ("U", "agents", "other RL", "humans", "gap_p10", "gap_median", "share_under_3m")
    print("| policy | backend | U | penalty: agents | other RL | humans "
          "| agents' gap p10 / median (m) | agents' gaps < 3 m |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for policy in args.policies.split(","):
        for backend in args.backends.split(","):
            rows = [episode(backend, policy, s) for s in seeds]
            m = {key: float(np.mean([r[key] for r in rows])) for key in keys}
            print(f"| {policy} | {backend} | {m['U']:.3f} | {m['agents']:.3f} | "
                  f"{m['other RL']:.3f} | {m['humans']:.3f} | {m['gap_p10']:.1f} / "
                  f"{m['gap_median']:.1f} | {100 * m['share_under_3m']:.1f} % |")


if __name__ == "__main__":
    main()
