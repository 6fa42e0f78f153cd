"""`svmix population`: train several runs, each given as its own `svmix train` arguments, in
one process (the form `svmix sweep` and `svmix reproduce` hand their cells over in).

The members file is JSON: ``{"members": [["--scenario", "figureeight1", "--algo", "svmix",
"--seed", "0", "--runs-dir", "runs", ...], ...]}``; each member is exactly the run that
`svmix train` with those arguments would make (its own --runs-dir, --resume or --overwrite).
Members of one shape share one population; the others form populations of their own.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .argtypes import DefaultsFormatter, positive_int
from .common import CLIError, OneLineParser, emit

#: `svmix train` options a member may not use (they concern the whole process)
_PROCESS_FLAGS = ("seeds", "population", "dry_run", "threads", "no_progress", "json",
                  "no_tensorboard", "checkpoint_every", "keep_checkpoints")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "population", formatter_class=DefaultsFormatter,
        help="train several runs (each given as svmix train arguments) in one process",
        description="Train the members listed in a JSON file together: members of one shape "
                    "(same scenario, algo and network shapes; learning rates, clip and the "
                    "SGNN's p may differ) share one batched population. Each member writes "
                    "the run folder `svmix train` with its arguments would write.")
    p.add_argument("--members", required=True, metavar="FILE",
                   help='JSON {"members": [[svmix train arguments], ...]}')
    p.add_argument("--population", type=positive_int, default=None, metavar="S",
                   help="at most S members per population (default: a whole shape group)")
    p.add_argument("--checkpoint-every", type=positive_int, default=1, metavar="N",
                   help="write each member's checkpoints/latest.pt every N training episodes")
    p.add_argument("--keep-checkpoints", type=positive_int, default=2, metavar="N",
                   help="keep each member's N newest checkpoints to resume from")
    p.add_argument("--threads", type=positive_int, default=1, help="torch threads")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summaries as JSON")
    p.set_defaults(func=run)


def _member_argvs(path: str) -> list[list[str]]:
    f = Path(path)
    if not f.is_file():
        raise CLIError(f"--members {path}: no such file")
    try:
        data = json.loads(f.read_text())
    except (OSError, ValueError) as exc:
        raise CLIError(f"--members {path}: not readable JSON ({exc})") from None
    members = data.get("members") if isinstance(data, dict) else None
    if (not isinstance(members, list) or not members
            or not all(isinstance(m, list) and all(isinstance(a, str) for a in m)
                       for m in members)):
        raise CLIError(f"--members {path}: expected {{\"members\": [[\"--flag\", \"value\", "
                       "...], ...]}} with at least one member")
    return members


def member_specs(argvs: list[list[str]]):
    """Each member's train arguments -> MemberSpec, checked as `svmix train` checks them."""
    from ..experiments.population import MemberSpec
    from . import train

    root = OneLineParser(prog="svmix")
    sub = root.add_subparsers(dest="command")
    train.add_parser(sub)
    specs = []
    for i, argv in enumerate(argvs):
        try:
            args = root.parse_args(["train", *argv])
        except SystemExit:
            raise CLIError(f"member {i}: invalid svmix train arguments {argv}") from None
        given = train.explicit_flags(args._parser, argv)
        bad = sorted(set(given) & set(_PROCESS_FLAGS))
        if bad:
            raise CLIError(f"member {i}: --{bad[0].replace('_', '-')} is a process option, "
                           "not a member's")
        if args.resume and args.overwrite:
            raise CLIError(f"member {i}: --resume and --overwrite exclude each other")
        try:
            pc, lc = train._checked_configs(args, given)
        except CLIError as exc:
            raise CLIError(f"member {i}: {exc}") from None
        specs.append(MemberSpec(pc, lc, args.runs_dir, args.resume, args.overwrite,
                                args.episodes if args.resume else None))
    return specs


def run(args: argparse.Namespace) -> int:
    import torch

    from ..experiments.population import train_population
    from .sweep import sigterm_as_interrupt
    torch.set_num_threads(args.threads)
    specs = member_specs(_member_argvs(args.members))
    with sigterm_as_interrupt():
        try:
            out = train_population(specs, progress=not args.no_progress,
                                   checkpoint_every=args.checkpoint_every,
                                   argv=getattr(args, "_argv", None),
                                   population_size=args.population,
                                   keep_checkpoints=args.keep_checkpoints)
        except (FileExistsError, FileNotFoundError, NotADirectoryError) as exc:
            raise CLIError(str(exc)) from None
    lines = [f"FAILED {s['run_dir']}: {s['failed']}" if "failed" in s else
             f"left out {s['run_dir']}: {s['running_elsewhere']}" if "running_elsewhere" in s
             else
             f"{s['algo']} {s['scenario']} seed {s['seed']}: final test U "
             f"{s['final_test_utility_mean']:.4f}  ({s['run_dir']})" for s in out]
    emit({"members": out}, args.json, "\n".join(lines))
    return 1 if any("failed" in s for s in out) else 0
