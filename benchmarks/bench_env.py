"""Env-steps/s of the full MDP as a markdown table for the README.

    python benchmarks/bench_env.py [--steps 100] [--repeats 3] [--batch 1,64,1024]

The same measurement as `svmix bench` (svmix.bench.run_bench); progress goes to stderr, the
table alone to stdout, so `> table.md` captures just the table.
"""

from __future__ import annotations

import argparse

from svmix.bench import DEFAULT_BATCHES, DEFAULT_SCENARIOS, format_table, run_bench


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS))
    p.add_argument("--batch", default=",".join(map(str, DEFAULT_BATCHES)))
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup", type=int, default=50)
    a = p.parse_args()
    r = run_bench(a.scenarios.split(","), [int(b) for b in a.batch.split(",")], steps=a.steps,
                  repeats=a.repeats, warmup=a.warmup, progress=True)
    print(format_table(r, markdown=True))


if __name__ == "__main__":
    main()
