"""Do the runs whose tests collide act less like a constant? Collided tests against the spread
of the agents' mean actions, per run.

For each run of a ``svmix reproduce`` runs folder (layout SCENARIO/METHOD/seedN), over the
training episodes of a window (default 210–300): the median of ``action_spread`` in
``train.csv`` (the spread across agents of their mean actions, m/s²; 0 for a policy that
commands one acceleration for every car) and whether any test in ``metrics.csv`` collided.
Prints a row per run and, over all runs, P(a colliding run's spread > a clean run's) with a
permutation p-value (one-sided, seeded).

    python benchmarks/collision_vs_spread.py RUNS/fe1-v1-tuned --episodes 210-300
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np


def run_rows(runs_dir: Path, lo: int, hi: int) -> list[dict]:
    rows = []
    for run in sorted(runs_dir.glob("*/*/seed*")):
        if not ((run / "train.csv").is_file() and (run / "metrics.csv").is_file()):
            continue
        spread = [float(r["action_spread"]) for r in csv.DictReader(open(run / "train.csv"))
                  if lo <= int(r["episode"]) <= hi and r.get("action_spread") not in (None, "")]
        tests = [int(float(r["collided"])) for r in csv.DictReader(open(run / "metrics.csv"))
                 if lo <= int(r["episode"]) <= hi]
        if spread and tests:
            rows.append({"run": run.relative_to(runs_dir).as_posix(),
                         "spread": float(np.median(spread)),
                         "collided_tests": int(sum(tests)), "tests": len(tests)})
    return rows


def superiority(a: np.ndarray, b: np.ndarray) -> float:
    """P(x > y) + P(x = y)/2 for x from a, y from b."""
    return float(np.mean(a[:, None] > b[None, :]) + 0.5 * np.mean(a[:, None] == b[None, :]))


def permutation_p(a: np.ndarray, b: np.ndarray, reps: int, seed: int) -> float:
    """One-sided: how often a random split of the pooled values is at least as superior."""
    observed, pooled, rng = superiority(a, b), np.concatenate([a, b]), np.random.default_rng(seed)
    hits = 0
    for _ in range(reps):
        perm = rng.permutation(pooled)
        hits += superiority(perm[:len(a)], perm[len(a):]) >= observed
    return (hits + 1) / (reps + 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs_dir", type=Path)
    p.add_argument("--episodes", default="210-300", help="window of episodes, LO-HI")
    p.add_argument("--reps", type=int, default=20000, help="permutations")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    try:
        lo, hi = (int(x) for x in args.episodes.split("-"))
    except ValueError:
        raise SystemExit(f"--episodes {args.episodes!r} is invalid: expected LO-HI, e.g. 210-300") from None
    if not args.runs_dir.is_dir():
        raise SystemExit(f"{args.runs_dir}: no such runs folder")
    rows = run_rows(args.runs_dir, lo, hi)
    if not rows:
        raise SystemExit(f"{args.runs_dir}: no run with train.csv and metrics.csv in episodes {lo}-{hi}")
    print("| run | median action spread (m/s²) | collided tests |")
    print("|---|---:|---:|")
    for r in rows:
        print(f"| {r['run']} | {r['spread']:.3f} | {r['collided_tests']} / {r['tests']} |")
    hit = np.array([r["spread"] for r in rows if r["collided_tests"]])
    clean = np.array([r["spread"] for r in rows if not r["collided_tests"]])
    if len(hit) == 0 or len(clean) == 0:
        print(f"\n{len(hit)} runs collided, {len(clean)} did not: nothing to compare")
        return 0
    print(f"\nruns with a collided test: {len(hit)}, median spread {np.median(hit):.3f}; "
          f"without: {len(clean)}, median {np.median(clean):.3f}; "
          f"P(spread of a colliding run > a clean run's) = {superiority(hit, clean):.2f}, "
          f"permutation p = {permutation_p(hit, clean, args.reps, args.seed):.2g} "
          f"({args.reps} permutations, one-sided)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
