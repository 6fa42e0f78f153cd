"""Microseconds per VecEnv.step (and reset) at small B, this tree against another checkout.

Population training steps S per-member VecEnvs of B = 1 each in a Python loop, so the fixed
cost of one call matters more than its cost per env. Each tree is timed in fresh processes
of its own (its own import of svmix): per round and configuration one process of each, back
to back, the order alternating, so that both see the same machine load. Printed: the median
over rounds of each process's median timed block and, in brackets, the best block of all
(the least disturbed by other jobs). Random actions (clipped by the env), auto-reset on,
native backend.

    git worktree add ../svmix-old <old commit>
    nice -n 10 python benchmarks/bench_env_step.py --old ../svmix-old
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
    """In the subprocess: {scenario/B: (median, best) us per step, (median, best) us per
    reset} over the timed blocks, for the svmix on the path."""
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
            out[f"{name}/{B}"] = (statistics.median(per_step), min(per_step),
                                  statistics.median(per_reset), min(per_reset))
    return {"file": svmix.__file__, "times": out}


def _run_tree(tree: Path, scenario: str, B: int, args) -> list[float]:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    code = (f"import json, sys; sys.path.insert(0, {str(HERE / 'benchmarks')!r}); "
            f"from bench_env_step import _measure; "
            f"print(json.dumps(_measure([{scenario!r}], [{B}], {args.steps}, {args.blocks})))")
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=tree, check=True,
                         capture_output=True, text=True)
    got = json.loads(res.stdout.strip().splitlines()[-1])
    if not Path(got["file"]).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"the subprocess imported svmix from {got['file']}, not from {tree}")
    return got["times"][f"{scenario}/{B}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True, help="checkout of the code to compare")
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--sizes", default="1,4,16")
    ap.add_argument("--steps", type=int, default=300, help="steps per timed block")
    ap.add_argument("--blocks", type=int, default=15, help="timed blocks per process")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    configs = [(s, int(b)) for s in args.scenarios.split(",") for b in args.sizes.split(",")]
    trees = {"old": args.old, "new": HERE}
    res = {(c, t): [] for c in configs for t in trees}
    for r in range(args.rounds):  # old and new back to back per configuration, order alternating
        for c in configs:
            for t in (("old", "new") if r % 2 == 0 else ("new", "old")):
                res[c, t].append(_run_tree(trees[t], *c, args))
    print("us per call: median over rounds of each process's median block (best block)")
    print(f"{'scenario':<14}{'B':>4}{'old step':>16}{'new step':>16}{'ratio':>7}"
          f"{'old reset':>16}{'new reset':>16}")

    def cell(c, t, i):
        med = statistics.median(x[i] for x in res[c, t])
        return med, min(x[i + 1] for x in res[c, t])

    for c in configs:
        (os_, ob), (ns, nb) = cell(c, "old", 0), cell(c, "new", 0)
        (orr, orb), (nr, nrb) = cell(c, "old", 2), cell(c, "new", 2)
        print(f"{c[0]:<14}{c[1]:>4}{os_:>9.1f} ({ob:4.1f}){ns:>9.1f} ({nb:4.1f}){os_ / ns:>7.2f}"
              f"{orr:>9.1f} ({orb:4.1f}){nr:>9.1f} ({nrb:4.1f})")


if __name__ == "__main__":
    main()
