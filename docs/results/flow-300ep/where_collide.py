"""Where the figure-eight learners' test collisions happen: rear-end or on the crossing, and at
which step. Fresh test episodes of every run's final checkpoint (the test seed of evaluation
index 10,000, as `svmix eval` uses), deterministic actions.

    python docs/results/flow-300ep/where_collide.py RUNS/tuned [--episodes 10]
"""

import argparse
import collections
from pathlib import Path

import numpy as np

from svmix.experiments.protocol import eval_seed, load_run


def collisions(run: Path, episodes: int) -> tuple[list[tuple[str, int]], int]:
    """([(kind, step)] of the collided episodes, number of episodes) of one run."""
    pc, env, policy, _ = load_run(run, "final", episodes)
    try:
        env.kernel.seed(eval_seed(pc.seed, 10_000))
        obs, _, _ = env.reset()
        pending = np.ones(episodes, dtype=bool)
        out = []
        while pending.any():
            obs, _, _, term, trunc, info = env.step(policy.act(obs, deterministic=True)[0])
            for b in np.flatnonzero(term & pending):
                kind = "crossing" if info["conflict"][b] else "rear-end" if info["rear_end"][b] else "other"
                out.append((kind, int(info["t"][b])))
            pending &= ~(term | trunc)
    finally:
        env.close()
    return out, episodes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs_dir", type=Path)
    ap.add_argument("--episodes", type=int, default=10)
    a = ap.parse_args()
    by_algo = collections.defaultdict(lambda: ([], 0))
    for run in sorted((a.runs_dir / "figureeight1").glob("*/seed*")):
        if run.parent.name == "idm" or not (run / "checkpoints" / "final.pt").is_file():
            continue
        hits, n = collisions(run, a.episodes)
        old_hits, old_n = by_algo[run.parent.name]
        by_algo[run.parent.name] = (old_hits + hits, old_n + n)
    for algo, (hits, n) in by_algo.items():
        kinds = collections.Counter(k for k, _ in hits)
        print(f"{algo}: {len(hits)} of {n} episodes collided ({dict(kinds)}); "
              f"steps {sorted(t for _, t in hits)}")


if __name__ == "__main__":
    main()
