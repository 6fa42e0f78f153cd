"""`svmix eval`: re-evaluate a run's checkpoint with mean actions mu_i."""

from __future__ import annotations

import argparse

from ..cli import CLIError, emit
from ..experiments import protocol


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("eval", help="re-evaluate a run folder's checkpoint",
                              description="Run fresh test episodes with a saved policy.")
    p.add_argument("--run", required=True, help="run folder runs/<scenario>/<algo>/seed<k>")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--checkpoint", choices=("final", "latest"), default="final")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise CLIError(f"--episodes={args.episodes} is invalid: must be >= 1")
    r = protocol.evaluate_checkpoint(args.run, episodes=args.episodes, checkpoint=args.checkpoint)
    text = (f"{r['run_dir']} [{r['checkpoint']}, {r['episodes_trained']} training episodes]: "
            f"test U {r['utility_mean']:.4f} +- {r['utility_std']:.4f} over {args.episodes} "
            f"episodes, collision rate {r['collision_rate']:.2f}, mean speed "
            f"{r['mean_speed']:.2f} m/s")
    emit(r, args.json, text)
    return 0
