"""`svmix report RUNS_DIR --out report/`: tables, figures and results.csv from run folders."""

from __future__ import annotations

import argparse
from .argtypes import DefaultsFormatter


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "report", formatter_class=DefaultsFormatter,
        help="report.md, figures and results.csv from run folders",
        description="Build the paper-style report from the run folders under RUNS_DIR "
                    "(found by globbing; a sweep manifest adds the runs it expected).")
    p.add_argument("runs_dir", metavar="RUNS_DIR")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--reduced", default=None, metavar="NOTE",
                   help="mark every caption as reduced with NOTE (reproduce --quick runs "
                        "are marked automatically from the sweep manifest)")
    p.add_argument("--bootstrap-reps", type=int, default=2000,
                   help="bootstrap resamples for the IQM confidence intervals")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from .common import emit
    from ..experiments.report import build_report, format_result
    from ..experiments.runs import check_writable_dir
    if args.bootstrap_reps < 1:
        raise ValueError(f"--bootstrap-reps must be >= 1, got {args.bootstrap_reps}")
    check_writable_dir(args.out, "--out")
    res = build_report(args.runs_dir, args.out, reduced=args.reduced,
                       bootstrap_reps=args.bootstrap_reps, seed=args.seed,
                       command=f"svmix report {args.runs_dir} --out {args.out}")
    emit(res, args.json, format_result(res))
    return 0
