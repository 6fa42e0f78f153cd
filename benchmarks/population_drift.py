"""How far a population member drifts from its solo run (issue 12's equivalence check).

Trains seeds 0..S-1 solo and as one population of S, ``--episodes`` training episodes each
(test every ``--eval-every``), and compares the test-U trajectories: the largest
|U_member - U_solo| at each evaluation point against the seed-to-seed spread (std over the
solo runs) there. Batched matrix products round differently in the last bits, and an RL run
amplifies such differences once it visits different states, so the trajectories may part;
the check is that they stay within the spread.

    python benchmarks/population_drift.py --algo svmix --preset paper --out docs/results/population-equivalence
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from svmix.algos.presets import resolve
from svmix.experiments.population import train_population
from svmix.experiments.protocol import ProtocolConfig, train


def _curve(run: Path) -> dict[int, float]:
    by_ep: dict[int, list[float]] = {}
    with open(run / "metrics.csv") as f:
        for r in csv.DictReader(f):
            by_ep.setdefault(int(r["episode"]), []).append(float(r["utility"]))
    return {e: float(np.mean(u)) for e, u in sorted(by_ep.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="svmix")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--scenario", default="figureeight1")
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--eval-every", type=int, default=10)
    ap.add_argument("--out", default=None, help="folder for drift-<algo>-<preset>.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    seeds = list(range(a.members))
    lc = resolve(a.preset, a.algo)
    pcs = [ProtocolConfig(scenario=a.scenario, algo=a.algo, seed=s, episodes=a.episodes,
                          eval_every=a.eval_every) for s in seeds]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for pc in pcs:
            train(pc, lc, runs_dir=root / "solo", progress=False, tensorboard=False)
        train_population([(pc, lc) for pc in pcs], runs_dir=root / "pop", progress=False,
                         checkpoint_every=a.eval_every)
        solo = [_curve(root / "solo" / a.scenario / a.algo / f"seed{s}") for s in seeds]
        pop = [_curve(root / "pop" / a.scenario / a.algo / f"seed{s}") for s in seeds]
    rows = []
    for e in solo[0]:
        diffs = [abs(p[e] - s[e]) for p, s in zip(pop, solo)]
        spread = float(np.std([s[e] for s in solo]))
        lo, hi = min(s[e] for s in solo), max(s[e] for s in solo)
        rows.append({"episode": e, "max_abs_diff": max(diffs), "seed_spread_std": spread,
                     "within_spread": max(diffs) <= spread,
                     "solo_u": [s[e] for s in solo], "member_u": [p[e] for p in pop],
                     "members_within_solo_range": all(lo <= p[e] <= hi for p in pop)})
        print(f"episode {e:4d}: max |U_member - U_solo| {max(diffs):.2e}   seed-to-seed std "
              f"{spread:.2e}   {'within' if max(diffs) <= spread else 'OUTSIDE'} the spread")
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"drift-{a.algo}-{a.preset}.json").write_text(json.dumps(
            {"algo": a.algo, "preset": a.preset, "scenario": a.scenario, "seeds": seeds,
             "episodes": a.episodes, "rows": rows,
             "command": f"python benchmarks/population_drift.py --algo {a.algo} --preset "
                        f"{a.preset} --members {a.members} --episodes {a.episodes} --out "
                        f"{a.out}"}, indent=1))


if __name__ == "__main__":
    main()
