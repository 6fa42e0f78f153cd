"""`svmix reproduce`: the paper's experiment as a sweep, then the report."""

from __future__ import annotations

import argparse
import dataclasses
import time

from .sweep import _plan_text, add_runner_args, options_from_args, sigterm_as_interrupt
from .argtypes import DefaultsFormatter


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "reproduce", formatter_class=DefaultsFormatter,
        help="the paper's experiment (sweep + report)",
        description="SVMIX, QMIX, MGAN, FIRL and IDM (+ VDN, IPPO, MAPPO with --extended), "
                    "10 seeds on Figure Eight and 5 on Merge, 300 episodes, tests every 10; "
                    "then `svmix report`. Stopped and started again, it resumes.")
    p.add_argument("--scenario", default=None,
                   help="which experiment: figureeight1, merge1 (their latest versions), a "
                        "versioned ID of either (figureeight1-v1 reruns the results made on "
                        "it) or all (default: figureeight1; with --study: none)")
    p.add_argument("--quick", action="store_true",
                   help="reduced size: 3 seeds x 60 episodes (~8 min on 2 cores for figureeight1); the report says so everywhere")
    p.add_argument("--extended", action="store_true", help="add VDN, IPPO and MAPPO")
    p.add_argument("--algos", default=None,
                   help="run only these methods of the experiment (comma list, e.g. "
                        "vdn,ippo,mappo): to add references to a finished run, or to rerun "
                        "one method")
    p.add_argument("--study", choices=["sgnn"], default=None,
                   help="the SGNN hyperparameter study (p, K, F) on figureeight1")
    p.add_argument("--seeds", type=int, default=None, help="override the number of seeds")
    p.add_argument("--episodes", type=int, default=None, help="override training episodes")
    p.add_argument("--preset", choices=("paper", "tuned"), default="paper",
                   help="learner preset of every run (default paper); tuned runs default to "
                        "their own runs dir (runs/reproduce-tuned)")
    p.add_argument("--out", default=None, help="report folder (default: RUNS_DIR/report)")
    p.add_argument("--no-report", action="store_true", help="run the sweep only")
    p.add_argument("--dry-run", action="store_true", help="list the runs; run nothing")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_runner_args(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from .common import emit
    from ..experiments.sweep import reproduce as rp
    from ..experiments.report.build import build_report, format_result
    from ..experiments.sweep.runner import format_summary, run_sweep

    scen = args.scenario or (None if args.study else "figureeight1")
    scenarios = list(rp.SCENARIOS) if scen == "all" else ([rp.check_scenario(scen)] if scen
                                                         else [])
    size = rp.QUICK if args.quick else rp.FULL
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
        size = dataclasses.replace(size, seeds={s: args.seeds for s in rp.SCENARIOS},
                                   study_seeds=args.seeds)
    if args.episodes is not None:
        if args.episodes < 0:
            raise ValueError(f"--episodes must be >= 0, got {args.episodes}")
        size = dataclasses.replace(size, episodes=args.episodes)
    algos = rp.parse_algos(args.algos) if args.algos is not None else None
    if algos and not scenarios:
        raise ValueError("--algos picks methods of a --scenario experiment; the SGNN study "
                         "trains SVMIX only")
    cells = rp.paper_cells(scenarios, size, args.extended, algos) if scenarios else []
    if args.study == "sgnn":
        cells += rp.sgnn_study_cells(size)
    if args.preset != "paper":
        cells = [dataclasses.replace(c, fixed=(*c.fixed, ("preset", args.preset)))
                 for c in cells]
    if args.quick:
        reduced = rp.quick_note(size, scenarios or ["figureeight1"])
    elif rp.departs_from_protocol(size, scenarios, args.study == "sgnn"):
        reduced = rp.override_note(size, scenarios, args.study == "sgnn")
    else:
        reduced = None
    runs_dir = args.runs_dir or ("runs/reproduce-quick" if args.quick else "runs/reproduce")
    if args.preset != "paper" and not args.runs_dir:
        runs_dir += f"-{args.preset}"
    opts = options_from_args(args, runs_dir, note=reduced)
    t0 = time.monotonic()
    with sigterm_as_interrupt():
        summary = run_sweep(cells, opts)
    result = {"sweep": summary, "wall_s": round(time.monotonic() - t0, 1), "reduced": reduced}
    text = [format_summary(summary) if not opts.dry_run else
            _plan_text(summary).replace("sweep plan:", "reproduce plan:", 1)]
    if not opts.dry_run and not args.no_report:
        out = args.out or f"{runs_dir}/report"
        cmd = "svmix reproduce " + " ".join(
            x for x in [f"--scenario {scen}" if scen else "", "--quick" if args.quick else "",
                        "--extended" if args.extended else "",
                        f"--algos {','.join(algos)}" if algos else "",
                        f"--preset {args.preset}" if args.preset != "paper" else "",
                        f"--study {args.study}" if args.study else ""] if x)
        title = ("svmix reproduction: " + (", ".join(scenarios) or "SGNN study")
                 + (" (REDUCED)" if reduced else ""))
        rep = build_report(runs_dir, out, reduced=reduced, title=title, command=cmd,
                           claims=True)
        result["report"] = rep
        text.append(format_result(rep))
    text.append(f"wall time: {result['wall_s']:.0f} s")
    emit(result, args.json, "\n".join(text))
    return 0 if not summary["failed"] and not summary["interrupted"] else 1
