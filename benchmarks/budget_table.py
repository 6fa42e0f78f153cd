"""The checkpoint table of a long-budget study: each method's test U after e training
episodes (mean ± std across seeds), its final U's IQM with a 95 % bootstrap CI, its
collided tests (all, and over the late window), and on the merge the vehicles out of the
network and still waiting at the end of the final tests.

It reads run folders (a runs dir, as ``svmix report`` does) and the ``results.csv`` a
report exported (one row per test episode, with a ``run`` column), so that a committed
study's methods and a later method's run folders land in one table, computed one way:

    python benchmarks/budget_table.py docs/results/figureeight1-1500ep-tuned/results.csv \\
        docs/results/figureeight1-1500ep-tuned/sb3_ppo --at 300,600,900,1200,1500 --late 90

``--late W``: the late window is the evaluations after the last W training episodes (the
final evaluation included). A run that did not reach the last ``--at`` episode is refused
by name: its row would mix seeds of different lengths.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from svmix.experiments.report.data import METRIC_FLOATS, Run, canonical, discover  # noqa: E402
from svmix.experiments.report.tables import label, method_sort_key, seed_value  # noqa: E402
from svmix.experiments.report.stats import mean_std, stratified_bootstrap_ci  # noqa: E402


def runs_from_results_csv(path: Path) -> list[Run]:
    """One Run (metrics only) per ``run`` value of an exported results.csv."""
    by_run: dict[str, Run] = {}
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = {"scenario", "algo", "seed", "episode", "utility", "run"} - set(
            reader.fieldnames or [])
        if missing:
            raise SystemExit(f"{path}: not a report's results.csv (no column "
                             f"{', '.join(sorted(missing))})")
        for row in reader:
            run = by_run.get(row["run"])
            if run is None:
                variant = canonical(row.get("variant") or row["algo"])
                run = by_run[row["run"]] = Run(rel=row["run"], scenario=row["scenario"],
                                               algo=row["algo"], seed=int(row["seed"]),
                                               variant=variant, finished=True)
            rec = {"episode": int(float(row["episode"]))}
            for key in METRIC_FLOATS:
                text = row.get(key, "")
                rec[key] = float(text) if text not in ("", None) else float("nan")
            run.metrics.append(rec)
    return list(by_run.values())


def load(sources: list[str]) -> list[Run]:
    runs: list[Run] = []
    for src in sources:
        p = Path(src)
        if p.is_file() and p.suffix == ".csv":
            runs += runs_from_results_csv(p)
        elif p.is_dir():
            runs += [r for r in discover(p) if r.metrics]
        else:
            raise SystemExit(f"{src}: neither a results.csv nor a runs dir")
    return runs


def _collided(run: Run, since: int) -> tuple[int, int, int, int]:
    """(collided, tests) over all evaluations and over those at episode >= since."""
    all_c = sum(1 for m in run.metrics if m["collided"] > 0)
    late = [m for m in run.metrics if m["episode"] >= since]
    return all_c, len(run.metrics), sum(1 for m in late if m["collided"] > 0), len(late)


def method_row(runs: list[Run], at: list[int], late: int, merge: bool) -> dict:
    last = at[-1]
    short = [r.rel for r in runs if seed_value(r, last) is None]
    if short:
        raise SystemExit(f"runs without a test at episode {last}: {', '.join(short)}")
    finals = [seed_value(r, last) for r in runs]
    point, lo, hi = stratified_bootstrap_ci([finals])
    coll = [_collided(r, last - late) for r in runs]
    row = {"label": label(runs[0].variant), "n": len(runs),
           "cells": [mean_std([seed_value(r, e) for r in runs if seed_value(r, e) is not None])
                     for e in at],
           "iqm": (point, lo, hi), "finals": finals,
           "collided": tuple(sum(c[i] for c in coll) for i in range(4)),
           "collided_seeds": [r.seed for r, c in zip(runs, coll) if c[0]]}
    if merge:
        row["out_waiting"] = (float(np.mean([seed_value(r, last, "exited") for r in runs])),
                              float(np.mean([seed_value(r, last, "waiting_end") for r in runs])))
    return row


def markdown(scenario: str, rows: list[dict], at: list[int], late: int, merge: bool) -> str:
    head = ["method", "seeds"] + [f"{e:,}" for e in at] + [
        f"IQM at {at[-1]:,} [95 % CI]", f"collided tests, all / episodes {at[-1] - late:,}–{at[-1]:,}"]
    if merge:
        head.append("vehicles out / waiting at the end")
    lines = [f"**{scenario}**", "", "| " + " | ".join(head) + " |",
             "|" + "---|" * 2 + "---:|" * (len(head) - 2)]
    for r in rows:
        # one seed has no spread to show (its std is undefined, not zero)
        cells = [f"{m:.3f}" if n < 2 else f"{m:.3f} ± {s:.3f}" for m, s, n in r["cells"]]
        p, lo, hi = r["iqm"]
        c_all, n_all, c_late, n_late = r["collided"]
        hit = r["collided_seeds"]
        who = (f" (seed{'s' if len(hit) > 1 else ''} {', '.join(map(str, hit))})" if hit
               else "")
        line = [r["label"], str(r["n"])] + cells + [
            f"{p:.3f} [{lo:.3f}, {hi:.3f}]", f"{c_all} of {n_all:,}{who} / {c_late} of {n_late}"]
        if merge:
            line.append(f"{r['out_waiting'][0]:.1f} / {r['out_waiting'][1]:.1f}")
        lines.append("| " + " | ".join(line) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="+", help="results.csv files and runs dirs")
    ap.add_argument("--at", default="300,600,900,1200,1500",
                    help="training episodes of the columns (comma-separated)")
    ap.add_argument("--late", type=int, default=90,
                    help="the late window: the last LATE training episodes")
    args = ap.parse_args(argv)
    try:
        at = sorted(int(x) for x in args.at.split(","))
    except ValueError:
        ap.error(f"--at {args.at!r} is invalid: use episodes such as 300,600")
    if args.late < 0:
        ap.error(f"--late {args.late} is invalid: a window of >= 0 episodes")
    runs = load(args.sources)
    if not runs:
        raise SystemExit("no runs with test results in " + ", ".join(args.sources))
    by_scen: dict[str, dict[str, list[Run]]] = {}
    for r in runs:
        by_scen.setdefault(r.scenario, {}).setdefault(r.variant, []).append(r)
    for scen, groups in sorted(by_scen.items()):
        merge = scen.startswith("merge")
        rows = [method_row(sorted(g, key=lambda r: r.seed or 0), at, args.late, merge)
                for _, g in sorted(groups.items(), key=lambda kv: method_sort_key(kv[0]))]
        print(markdown(scen, rows, at, args.late, merge))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
