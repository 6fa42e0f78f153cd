"""`svmix flow-table`: Flow's benchmark table (Vinitsky et al. 2018, Table 1) on the native
simulator: ARS, ES and centralised PPO on figureeight0/1/2 and merge0/1/2, beside the human
baseline and Flow's own numbers (svmix.experiments.flow_table)."""

from __future__ import annotations

import argparse

from .argtypes import DefaultsFormatter, positive_int, seed_list

# spelt out here so that building the parser imports nothing heavy (tests check they match)
BENCHMARKS = ("figureeight0", "figureeight1", "figureeight2", "merge0", "merge1", "merge2")
QUEUE_BENCHMARKS = ("merge0-queue-v1", "merge1-queue-v1", "merge2-queue-v1")
ALGOS = ("ars", "es", "ppo")


def _names(allowed, what):
    def parse(text: str) -> list[str]:
        names = [t.strip() for t in text.split(",") if t.strip()]
        bad = [n for n in names if n not in allowed]
        if not names or bad:
            raise argparse.ArgumentTypeError(
                f"{text!r}: {'unknown ' + ','.join(bad) if bad else 'empty'}; must be among "
                f"{','.join(allowed)}")
        return list(dict.fromkeys(names))
    parse.__name__ = what
    return parse


def _budget(text: str) -> float:
    import math
    try:
        f = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (a fraction of Flow's "
                                         "500 iterations x 50 rollouts, e.g. 0.05)") from None
    if not (math.isfinite(f) and 0 < f <= 1):
        raise argparse.ArgumentTypeError(f"{text} is invalid: must be a fraction in (0, 1]")
    return f


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "flow-table", formatter_class=DefaultsFormatter,
        help="Flow's benchmark table: ARS, ES, PPO (centralised) vs human, beside Flow's",
        description="Train centralised ARS, ES and PPO policies on Flow's benchmarks for a "
                    "fraction of Flow's budget (500 iterations x 50 rollouts), each run into "
                    "<runs-dir>/<benchmark>/<algo>/seed<k>/ (config.yaml, curve.csv, "
                    "checkpoint/, summary.json; unfinished runs resume), evaluate every final "
                    "policy on 10 test episodes beside the human (IDM) baseline on the same "
                    "episodes, and write table.md, table.csv and curves.png to --out.")
    p.add_argument("--benchmarks", type=_names(BENCHMARKS + QUEUE_BENCHMARKS, "benchmarks"),
                   default=list(BENCHMARKS),
                   help="comma-separated benchmarks (Flow's six; also the merges whose "
                        "reward counts the waiting vehicles, " + ",".join(QUEUE_BENCHMARKS)
                        + ")")
    p.add_argument("--algos", type=_names(ALGOS, "algos"), default=list(ALGOS),
                   help="comma-separated algorithms")
    p.add_argument("--budget", type=_budget, default=1.0, metavar="FRACTION",
                   help="fraction of Flow's 500 iterations x 50 rollouts")
    p.add_argument("--seeds", type=seed_list, default=[0, 1, 2], metavar="LIST",
                   help="seeds, e.g. 0-2 or 0,3")
    p.add_argument("--runs-dir", default="runs/flow-table", help="root of the run folders")
    p.add_argument("--out", default=None,
                   help="folder of table.md, table.csv, curves.png (default: the runs dir)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="runs trained in parallel processes")
    p.add_argument("--sumo-check", action="store_true",
                   help="also evaluate each benchmark's best run and the human baseline on "
                        "5 SUMO test episodes (the sumo_mean_speed column)")
    p.add_argument("--table-only", action="store_true",
                   help="train nothing: write the table from the finished runs")
    p.add_argument("--dry-run", action="store_true",
                   help="list the runs, their state and planned env steps, then exit")
    p.add_argument("--json", action="store_true", help="print the table rows as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    import sys
    from pathlib import Path
    from .common import emit
    from ..experiments import flow_table as ft
    runs = Path(args.runs_dir)
    if args.dry_run:
        print("\n".join(ft.dry_run_lines(args.benchmarks, args.algos, args.seeds, args.budget,
                                         runs)))
        return 0
    out = Path(args.out) if args.out else runs
    r = ft.run_table(args.benchmarks, args.algos, args.seeds, args.budget, runs, out,
                     workers=args.workers, stream=sys.stderr, train=not args.table_only,
                     sumo=args.sumo_check)
    emit(r, args.json, Path(r["table_md"]).read_text().rstrip("\n")
         + f"\n\nwrote {r['table_md']}, {r['table_csv']}, {r['curves_png']}")
    return 0
