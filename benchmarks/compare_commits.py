"""Env-steps/s of two versions of svmix side by side: a git commit against the working tree.

    python benchmarks/compare_commits.py 76c0ba1 [--rounds 3] [--steps 100] [--repeats 3]

The commit is checked out into a temporary worktree. Each round runs one `bench_one`
measurement per (scenario, B) for the old tree and then for the new one, each in a fresh
subprocess (two versions of one package cannot share a process), so both see the same
machine load; the table gives the median over rounds of each and their ratio. The compiled
kernels of the new tree are loaded from numba's cache, so run any step once beforehand (the
first round's warm-up would otherwise include compiling).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_PROBE = ("import json, sys; from svmix.bench import bench_one; "
          "r = bench_one(sys.argv[1], int(sys.argv[2]), steps=int(sys.argv[3]), "
          "repeats=int(sys.argv[4])); print(json.dumps(r['env_steps_per_s']))")
# --cpu-time: env-steps per second of this process's CPU time, on one thread. On a shared
# machine the wall clock of a step depends on who else runs; its CPU time much less so.
_PROBE_CPU = ("import json, sys, time, numpy as np, svmix\n"
              "B, steps, reps = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])\n"
              "env = svmix.make_vec_env(sys.argv[1], num_envs=B, seed=0); env.reset(seed=0)\n"
              "a = np.zeros((B, env.num_agents))\n"
              "for _ in range(50): env.step(a)\n"
              "rates = []\n"
              "for _ in range(reps):\n"
              "    t0 = time.process_time()\n"
              "    for _ in range(steps): env.step(a)\n"
              "    rates.append(B * steps / (time.process_time() - t0))\n"
              "print(json.dumps(float(np.median(rates))))")


@contextlib.contextmanager
def old_tree(commit: str) -> Iterator[Path]:
    """``commit`` checked out in a temporary worktree, removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "worktree", "add", "--detach", str(old), commit], cwd=ROOT,
                       check=True, capture_output=True)
        try:
            yield old
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT,
                           check=False, capture_output=True)


def _rate(tree: Path, scenario: str, batch: int, steps: int, repeats: int,
          cpu_time: bool = False) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    if cpu_time:
        env["SVMIX_THREADS"] = "1"
    out = subprocess.run([sys.executable, "-c", _PROBE_CPU if cpu_time else _PROBE, scenario,
                          str(batch), str(steps),
                          str(repeats)], cwd=tree, env=env, check=True, capture_output=True,
                         text=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commit", help="the older version (any git revision)")
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--batch", default="1,64,1024")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cpu-time", action="store_true",
                    help="per CPU second on one thread instead of per wall second")
    a = ap.parse_args()
    cases = [(s, int(b)) for s in a.scenarios.split(",") for b in a.batch.split(",")]
    rates = {c: ([], []) for c in cases}
    with old_tree(a.commit) as old:
        for r in range(a.rounds):
            for c in cases:
                for tree, bucket in ((old, rates[c][0]), (ROOT, rates[c][1])):
                    bucket.append(_rate(tree, *c, a.steps, a.repeats, a.cpu_time))
                print(f"round {r + 1}/{a.rounds} {c}: old {rates[c][0][-1]:,.0f}, "
                      f"new {rates[c][1][-1]:,.0f}", file=sys.stderr)
    print(f"| scenario | B | {a.commit} | working tree | ratio |")
    print("|---|---:|---:|---:|---:|")
    for (s, b), (o, n) in rates.items():
        mo, mn = float(np.median(o)), float(np.median(n))
        print(f"| {s} | {b} | {mo:,.0f} | {mn:,.0f} | {mn / mo:.3f} |")


if __name__ == "__main__":
    main()
