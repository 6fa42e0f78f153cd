"""Microseconds per VecEnv.step (and reset) at small B, this tree against another checkout.

Population training steps S per-member VecEnvs of B = 1 each in a Python loop, so the fixed
cost of one call matters more than its cost per env. Each tree is timed in its own
subprocess (its own import of svmix), the trees alternating round by round so that both see
the same machine load; the median over rounds is printed. Random actions (clipped by the
env), auto-reset on, native backend.

    git worktree add /tmp/envold <old commit>
    nice -n 10 python benchmarks/bench_env_step.py --old /tmp/envold
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def _measure(scenarios: list[str], sizes: list[int], steps: int, blocks: int) -> dict:
    """In the subprocess: {scenario/B: (us per step, us per reset)} for the svmix on the path."""
    import numpy as np

    import svmix
    out = {}
    for name in scenarios:
        for B in sizes:
            env = svmix.make_vec_env(name, num_envs=B, seed=0)
            env.reset(seed=0)
            rng = np.random.default_rng(0)
            pool = [rng.normal(0.0, 1.5, (B, env.num_agents)) for _ in range(64)]
            for i in range(200):  # warm-up (compiles, caches)
                env.step(pool[i % 64])
            per_step = []
            for _ in range(blocks):
                t0 = time.perf_counter()
                for i in range(steps):
                    env.step(pool[i % 64])
                per_step.append((time.perf_counter() - t0) / steps * 1e6)
            per_reset = []
            for _ in range(blocks):
                t0 = time.perf_counter()
                for _ in range(20):
                    env.reset()
                per_reset.append((time.perf_counter() - t0) / 20 * 1e6)
            out[f"{name}/{B}"] = (statistics.median(per_step), statistics.median(per_reset))
    return {"file": svmix.__file__, "times": out}


def _run_tree(tree: Path, args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    code = (f"import json, sys; sys.path.insert(0, {str(HERE / 'benchmarks')!r}); "
            f"from bench_env_step import _measure; "
            f"print(json.dumps(_measure({args.scenarios!r}, {args.sizes!r}, {args.steps}, "
            f"{args.blocks})))")
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=tree, check=True,
                         capture_output=True, text=True)
    got = json.loads(res.stdout.strip().splitlines()[-1])
    if not Path(got["file"]).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"the subprocess imported svmix from {got['file']}, not from {tree}")
    return got["times"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True, help="checkout of the code to compare")
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--sizes", default="1,4,16")
    ap.add_argument("--steps", type=int, default=500, help="steps per timed block")
    ap.add_argument("--blocks", type=int, default=7, help="timed blocks per round")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    args.scenarios = args.scenarios.split(",")
    args.sizes = [int(s) for s in args.sizes.split(",")]
    rounds = {"old": [], "new": []}
    for _ in range(args.rounds):
        rounds["old"].append(_run_tree(args.old, args))
        rounds["new"].append(_run_tree(HERE, args))
    print(f"{'scenario':<14}{'B':>4}{'old step us':>13}{'new step us':>13}{'ratio':>7}"
          f"{'old reset us':>14}{'new reset us':>14}")
    for key in rounds["old"][0]:
        name, B = key.split("/")
        med = {t: [statistics.median(r[key][i] for r in rounds[t]) for i in (0, 1)]
               for t in rounds}
        print(f"{name:<14}{B:>4}{med['old'][0]:>13.1f}{med['new'][0]:>13.1f}"
              f"{med['old'][0] / med['new'][0]:>7.2f}{med['old'][1]:>14.1f}"
              f"{med['new'][1]:>14.1f}")


if __name__ == "__main__":
    main()
