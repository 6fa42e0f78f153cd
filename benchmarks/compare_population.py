"""Training throughput of two versions of svmix side by side: solo learners and populations.

    python benchmarks/compare_population.py main [--algos svmix,qmix] [--sizes 4] [--rounds 3]

For each (scenario, algorithm) it measures, in a fresh subprocess per tree (two versions of
one package cannot share a process), the training env steps per second of a solo learner
and of populations of the given sizes, exactly as ``bench_population.py`` of that tree
measures them (its own ``solo_rate`` and ``population_rate``), alternating old and new
within each round so that both see the same machine load. The table gives the median over
rounds and the ratio new / old; a ratio below 1 means the working tree is slower.

``--cpu-time`` counts seconds of the process's CPU time instead of wall seconds: on a
machine shared with other jobs the wall clock of a training step depends on who else runs,
its CPU time (one thread) much less so.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from compare_commits import ROOT, old_tree

# Runs inside the tree being measured: its own bench_population's rate functions. With
# --cpu-time the benchmark's clock is swapped for the process's CPU clock (the functions
# time with time.perf_counter and nothing else in the process reads it).
_PROBE = ("import json, sys, time, torch\n"
          "sys.path.insert(0, 'benchmarks')\n"
          "if sys.argv[6] == '1': time.perf_counter = time.process_time\n"
          "import bench_population as b\n"
          "torch.set_num_threads(1)\n"
          "scenario, algo, preset, size, episodes = sys.argv[1:6]\n"
          "r = (b.solo_rate(scenario, algo, preset, int(episodes)) if size == 'solo' else\n"
          "     b.population_rate(scenario, algo, preset, int(size), int(episodes)))\n"
          "print(json.dumps(r))")


def _rate(tree: Path, scenario: str, algo: str, preset: str, size: str, episodes: int,
          cpu_time: bool) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", _PROBE, scenario, algo, preset, size,
                          str(episodes), "1" if cpu_time else "0"], cwd=tree, env=env,
                         check=True, capture_output=True, text=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commit", help="the older version (any git revision)")
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--algos", default="svmix,qmix,mgan,firl")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--sizes", default="4", help="population sizes, beside the solo learner")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cpu-time", action="store_true",
                    help="per CPU second on one thread instead of per wall second")
    a = ap.parse_args()
    cases = [(s, al, z) for s in a.scenarios.split(",") for al in a.algos.split(",")
             for z in ["solo", *a.sizes.split(",")]]
    rates = {c: ([], []) for c in cases}
    with old_tree(a.commit) as old:
        for r in range(a.rounds):
            for c in cases:
                for tree, bucket in ((old, rates[c][0]), (ROOT, rates[c][1])):
                    bucket.append(_rate(tree, c[0], c[1], a.preset, c[2], a.episodes,
                                        a.cpu_time))
                print(f"round {r + 1}/{a.rounds} {c}: old {rates[c][0][-1]:,.0f}, "
                      f"new {rates[c][1][-1]:,.0f}", file=sys.stderr, flush=True)
    unit = "env steps / CPU s" if a.cpu_time else "env steps / s"
    print(f"| scenario | algo | members | {a.commit} ({unit}) | working tree | ratio |")
    print("|---|---|---|---:|---:|---:|")
    for (s, al, z), (o, n) in rates.items():
        mo, mn = float(np.median(o)), float(np.median(n))
        print(f"| {s} | {al} | {z} | {mo:,.0f} | {mn:,.0f} | {mn / mo:.3f} |")


if __name__ == "__main__":
    main()
