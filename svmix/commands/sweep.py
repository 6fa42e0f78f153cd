"""`svmix sweep`: a grid of `svmix train` runs on local workers or Ray (see
svmix/experiments/sweep.py for the skip / resume / retry rules)."""

from __future__ import annotations

import argparse
import shlex
import signal
from contextlib import contextmanager
from typing import Any
from .argtypes import DefaultsFormatter


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep", formatter_class=DefaultsFormatter,
        help="run a grid of training runs (scenario x algo x seed x hyperparameters)",
        description="Run every cell of a grid as an ordinary `svmix train` run folder. "
                    "Finished runs are skipped and unfinished ones resumed, so the same "
                    "command continues a stopped sweep.")
    add_grid_args(p)
    add_runner_args(p)
    p.add_argument("--dry-run", action="store_true",
                   help="list the cells, their state and trainer command; run nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)
    return p


def add_grid_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("grid (command line, or --config; the command line fills gaps)")
    g.add_argument("--config", metavar="GRID.yaml", help="grid file (see sweep_grid.py)")
    g.add_argument("--scenarios", help="comma list, e.g. figureeight1,merge1")
    g.add_argument("--algos", help="comma list, e.g. svmix,qmix,mgan,firl,idm")
    g.add_argument("--seeds", help="seed range or list: 0-9 or 0,3,5 (a grid file may also give a count)")
    g.add_argument("--episodes", type=int, help="training episodes per run")
    g.add_argument("--set", action="append", default=[], metavar="NAME=V1,V2",
                   help="swept hyperparameter (repeatable; every combination; named in the "
                        "run folder), e.g. --set keep_prob=0.1,0.3")
    g.add_argument("--preset", choices=("paper", "tuned"), default=None,
                   help="learner preset of every cell (README 'Learner presets'); a non-paper "
                        "preset is part of the run folder name (qmix-preset=tuned), so it "
                        "never mixes with paper runs; --set preset=paper,tuned sweeps both")
    g.add_argument("--fix", action="append", default=[], metavar="NAME=V",
                   help="hyperparameter passed to every run as --NAME V, e.g. --fix "
                        "eval_every=10")


def add_runner_args(p: argparse.ArgumentParser) -> None:
    r = p.add_argument_group("runner")
    r.add_argument("--runs-dir", default=None, help="where run folders go (default: runs)")
    r.add_argument("--workers", type=int, default=0,
                   help="parallel runs (default: the number of cores)")
    r.add_argument("--ray", action="store_true", help="run cells as Ray tasks (svmix[ray])")
    r.add_argument("--ray-address", default=None,
                   help="join this Ray cluster (e.g. auto or ray://host:10001); default: "
                        "start a local Ray instance")
    r.add_argument("--retries", type=int, default=1, help="retries of a failed run (default 1)")
    r.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="kill (and count as failed) a run attempt after S seconds (a "
                        "population job's attempt is one attempt of all its runs)")
    r.add_argument("--population", type=int, default=None, metavar="S",
                   help="train up to S cells that differ only in seed, learning rates, clip, "
                        "entropy coefficient or p in one `svmix population` process "
                        "(default: the cells spread over the workers, at most 16); 1: one "
                        "`svmix train` process per cell. SUMO and IDM cells always run alone")
    r.add_argument("--trainer-cmd", default=None,
                   help="command that trains one run (default: python -m svmix.cli train); "
                        "the cell's flags are appended")
    r.add_argument("--population-cmd", default=None,
                   help="command that trains a members file (default: python -m svmix.cli "
                        "population, or none with a custom --trainer-cmd: then every cell "
                        "runs alone); `--members FILE` is appended")
    r.add_argument("--keep-checkpoints", type=int, default=None, metavar="N",
                   help="checkpoints each run keeps to resume from (default: the trainer's, 2)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def cells_from_args(args: argparse.Namespace) -> tuple[list, str]:
    """(cells, runs_dir) from the grid flags and/or the grid file."""
    from ..experiments.sweep import grid as sg
    cli: dict[str, Any] = {}
    for k in ("scenarios", "algos", "seeds", "episodes"):
        if getattr(args, k) is not None:
            cli[k] = getattr(args, k)
    sets = sg.parse_assignments(args.set)
    preset = getattr(args, "preset", None)
    if preset is not None:
        if "preset" in sets:
            raise ValueError("give the preset once: --preset or --set preset=...")
        if preset != "paper":
            sets["preset"] = [preset]
    fixed = {k: v[0] if len(v) == 1 else ",".join(map(str, v))
             for k, v in sg.parse_assignments(args.fix).items()}
    if args.config:
        if sets:
            cli["set"] = sets
        if fixed:
            cli["fixed"] = fixed
        # Command-line values override the file's top level (sub-grids still override both).
        import yaml
        from pathlib import Path
        path = Path(args.config)
        if not path.is_file():
            raise FileNotFoundError(f"grid file not found: {path}")
        raw = yaml.safe_load(path.read_text()) or {}
        if not isinstance(raw, dict):
            raise ValueError("grid file: expected a mapping at the top level")
        for k, v in cli.items():
            if k == "fixed":
                raw["fixed"] = {**(raw.get("fixed") or {}), **v}
            else:
                raw[k] = v
        grids = sg.grids_from_mapping(raw)
        runs_dir = args.runs_dir or raw.get("runs_dir") or "runs"
    else:
        missing = [f"--{k}" for k in ("scenarios", "algos", "seeds", "episodes") if k not in cli]
        if missing:
            raise ValueError(f"give {', '.join(missing)} (or a grid file with --config)")
        grids = [sg.Grid(sg.parse_list(cli["scenarios"]), sg.parse_list(cli["algos"]),
                         sg.parse_seeds(cli["seeds"]), int(cli["episodes"]), sets, fixed)]
        runs_dir = args.runs_dir or "runs"
    _check_scenarios(grids)
    return sg.unite(grids), runs_dir


def _check_scenarios(grids) -> None:
    """A misspelt scenario would fail every one of its runs twice; say so once, up front."""
    from ..registry import resolve
    for g in grids:
        for s in g.scenarios:
            resolve(s)


def options_from_args(args: argparse.Namespace, runs_dir: str, note: str | None = None):
    from pathlib import Path
    from ..experiments.sweep.runner import DEFAULT_TRAINER, SweepOptions
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    if args.retries < 0:
        raise ValueError(f"--retries must be >= 0, got {args.retries}")
    if args.population is not None and args.population < 1:
        raise ValueError(f"--population must be >= 1, got {args.population}")
    keep = getattr(args, "keep_checkpoints", None)
    if keep is not None and keep < 1:
        raise ValueError(f"--keep-checkpoints must be >= 1, got {keep}")
    from ..experiments.runs import check_writable_dir
    check_writable_dir(runs_dir, "--runs-dir")
    trainer = shlex.split(args.trainer_cmd) if args.trainer_cmd else list(DEFAULT_TRAINER)
    return SweepOptions(runs_dir=Path(runs_dir), workers=args.workers, trainer_cmd=trainer,
                        retries=args.retries, run_timeout_s=args.run_timeout,
                        use_ray=args.ray or bool(args.ray_address),
                        ray_address=args.ray_address, note=note,
                        progress=not args.no_progress,
                        dry_run=bool(getattr(args, "dry_run", False)),
                        population=args.population, keep_checkpoints=keep,
                        population_cmd=(shlex.split(args.population_cmd)
                                        if args.population_cmd else None))


@contextmanager
def sigterm_as_interrupt():
    """A `kill` of the sweep stops it the way Ctrl-C does: children stopped, summary
    written, so the next start resumes cleanly."""
    def handler(signum, frame):
        raise KeyboardInterrupt
    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. called from a test thread)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run(args: argparse.Namespace) -> int:
    from ..experiments.sweep.runner import format_summary, run_sweep
    cells, runs_dir = cells_from_args(args)
    opts = options_from_args(args, runs_dir)
    with sigterm_as_interrupt():
        summary = run_sweep(cells, opts)
    text = format_summary(summary) if not opts.dry_run else _plan_text(summary)
    _emit(summary, args.json, text)
    return 0 if not summary["failed"] and not summary["interrupted"] else 1


def _plan_text(summary: dict[str, Any]) -> str:
    lines = [f"sweep plan: {summary['total']} runs in {summary['runs_dir']} "
             f"({summary['skipped']} finished, {summary['resume']} to resume, "
             f"{summary['fresh']} new, {summary['overwrite']} to restart; "
             f"{summary['jobs']} jobs, populations of up to {summary['population']})"]
    for r in summary["runs"]:
        cmd = " ".join(r["argv"]) if r["argv"] else "(finished: skip)"
        job = (f"job {r['job']}" + (f" ({r['members']} members)" if r["members"] > 1 else "")
               if r["job"] is not None else "")
        lines.append(f"  {r['state']:8s} {r['key']} {job}: {cmd}")
    return "\n".join(lines)


def _emit(result: dict[str, Any], as_json: bool, text: str) -> None:
    from .common import emit
    emit(result, as_json, text)
