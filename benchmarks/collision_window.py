"""Collided tests and training episodes over a window of episodes, per method, for one or more
runs folders side by side (a variant against the runs it departs from).

For each runs folder (layout SCENARIO/METHOD/seedN, as `svmix reproduce` and
`svmix train --seeds` write it) and each method in it: the tests in ``metrics.csv`` and the
training episodes in ``train.csv`` whose episode lies in the window (default 210-300, the
protocol's last 10 evaluations), how many collided, which seeds did, and each seed's final
test U (its mean over the tests of its last evaluation).

    python benchmarks/collision_window.py RUNS/fe1-v2-tuned=tuned RUNS/fe1-penalty=penalty --episodes 210-300
    python benchmarks/collision_window.py RUNS/fe1-penalty --json
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _final_u(tests: list[dict]) -> float | None:
    if not tests:
        return None
    last = max(int(r["episode"]) for r in tests)
    us = [float(r["utility"]) for r in tests if int(r["episode"]) == last]
    return sum(us) / len(us)


def method_rows(runs_dir: Path, lo: int, hi: int, label: str) -> list[dict]:
    """One dict per (scenario, method) of ``runs_dir``: collided tests and training episodes
    in [lo, hi], the seeds that collided (with their counts), the final U of every seed."""
    out = []
    for method in sorted(p for p in runs_dir.glob("*/*") if p.is_dir() and not
                         p.parent.name.startswith("_")):
        seeds = sorted((p for p in method.glob("seed*") if (p / "metrics.csv").is_file()),
                       key=lambda p: int(p.name[4:]) if p.name[4:].isdigit() else -1)
        if not seeds:
            continue
        row = {"label": label, "scenario": method.parent.name, "method": method.name,
               "seeds": len(seeds), "tests": 0, "collided_tests": 0, "train_episodes": 0,
               "collided_train": 0, "colliding_seeds": {}, "final_u": {}}
        for s in seeds:
            tests = _rows(s / "metrics.csv")
            win = [r for r in tests if lo <= int(r["episode"]) <= hi]
            hit = sum(int(float(r["collided"])) for r in win)
            row["tests"] += len(win)
            row["collided_tests"] += hit
            if hit:
                row["colliding_seeds"][s.name] = hit
            row["final_u"][s.name] = _final_u(tests)
            if (s / "train.csv").is_file():
                train = [r for r in _rows(s / "train.csv") if lo <= int(r["episode"]) <= hi]
                row["train_episodes"] += len(train)
                row["collided_train"] += sum(int(float(r["collided"])) for r in train)
        out.append(row)
    return out


def _window(text: str) -> tuple[int, int]:
    try:
        lo, hi = (int(x) for x in text.split("-"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FIRST-LAST episodes, e.g. 210-300, got "
                                         f"{text!r}") from None
    if lo > hi:
        raise argparse.ArgumentTypeError(f"the window {text!r} is empty: {lo} > {hi}")
    return lo, hi


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", metavar="DIR[=LABEL]", help="runs folders")
    ap.add_argument("--episodes", type=_window, default=(210, 300), metavar="FIRST-LAST")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    rows = []
    for spec in args.runs:
        path, _, label = spec.partition("=")
        d = Path(path)
        if not d.is_dir():
            print(f"collision_window: {path}: no such folder", file=sys.stderr)
            return 2
        found = method_rows(d, *args.episodes, label or d.name)
        if not found:
            print(f"collision_window: {path}: no runs (SCENARIO/METHOD/seedN/metrics.csv)",
                  file=sys.stderr)
            return 2
        rows += found
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    lo, hi = args.episodes
    print(f"| runs | method | seeds | collided tests, {lo}-{hi} | seeds that collide | "
          f"collided training episodes | final U per seed |")
    print("|---|---|---:|---:|---|---:|---|")
    for r in rows:
        pct = 100 * r["collided_tests"] / max(r["tests"], 1)
        seeds = ", ".join(f"{k[4:]} ({v})" for k, v in r["colliding_seeds"].items()) or "none"
        us = " ".join("-" if u is None else f"{u:.3f}" for u in r["final_u"].values())
        print(f"| {r['label']} | {r['method']} | {r['seeds']} | {r['collided_tests']} / "
              f"{r['tests']} ({pct:.1f} %) | {seeds} | {r['collided_train']} / "
              f"{r['train_episodes']} | {us} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
