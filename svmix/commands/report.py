"""`svmix report RUNS_DIR --out report/`: tables, figures and results.csv from run folders."""

from __future__ import annotations

import argparse
from .argtypes import DefaultsFormatter


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "report", formatter_class=DefaultsFormatter,
        help="report.md, figures and results.csv from run folders",
        description="Build the paper-style report from the run folders under RUNS_DIR "
                    "(found by globbing; a sweep manifest adds the runs it expected). "
                    "Several RUNS_DIRs (e.g. one per preset): a report each in OUT/<label>/ "
                    "and the claims table with a column per label in OUT/report.md and "
                    "OUT/claims.md.")
    p.add_argument("runs_dir", metavar="RUNS_DIR", nargs="+")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--reduced", default=None, metavar="NOTE",
                   help="mark every caption with NOTE, how the runs depart from the paper's "
                        "protocol (headed REDUCED RUN if it says 'reduced', else OFF THE "
                        "PAPER'S PROTOCOL); `svmix reproduce` runs are marked automatically "
                        "from the sweep manifest")
    p.add_argument("--bootstrap-reps", type=int, default=2000,
                   help="bootstrap resamples for the IQM confidence intervals")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    p.add_argument("--claims", action="store_true",
                   help="put the paper's claims table (verdicts by the rules in "
                        "svmix/experiments/claims.py) at the top of report.md and in "
                        "claims.md; always on with several RUNS_DIRs")
    p.add_argument("--label", action="append", default=None, metavar="NAME",
                   help="the claims column of a RUNS_DIR, once per RUNS_DIR in order "
                        "(default: the folder's name)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from .common import emit
    from ..experiments.report.build import build_report, format_result
    from ..experiments.report.multi import build_reports, format_multi
    from ..experiments.runs import check_writable_dir
    if args.bootstrap_reps < 1:
        raise ValueError(f"--bootstrap-reps must be >= 1, got {args.bootstrap_reps}")
    check_writable_dir(args.out, "--out")
    dirs = args.runs_dir
    command = (f"svmix report {' '.join(dirs)} --out {args.out}"
               + (" --claims" if args.claims else "")
               + "".join(f" --label {lab}" for lab in args.label or []))
    if len(dirs) > 1:
        res = build_reports(dirs, args.out, labels=args.label, reduced=args.reduced,
                            bootstrap_reps=args.bootstrap_reps, seed=args.seed,
                            command=command)
        emit(res, args.json, format_multi(res))
        return 0
    res = build_report(dirs[0], args.out, reduced=args.reduced,
                       bootstrap_reps=args.bootstrap_reps, seed=args.seed, command=command,
                       claims=args.claims or bool(args.label),
                       claims_label=_one_label(args.label))
    emit(res, args.json, format_result(res))
    return 0


def _one_label(labels: list[str] | None) -> str | None:
    if labels and len(labels) > 1:
        raise ValueError(f"--label given {len(labels)} times for 1 runs dir: give one label "
                         "per runs dir, in the same order")
    return labels[0] if labels else None
