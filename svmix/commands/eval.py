"""`svmix eval`: re-evaluate a run's checkpoint on fresh test episodes."""

from __future__ import annotations

import argparse

from .common import emit
from .argtypes import DefaultsFormatter, nonnegative_int, positive_int


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "eval", formatter_class=DefaultsFormatter,
        help="re-evaluate a run folder's checkpoint",
        description="Run fresh test episodes with a saved policy (mean actions mu_i unless "
                    "--stochastic). The test traffic is reproducible: seeded from the run's "
                    "seed and an index no training-time evaluation uses, or from --seed.")
    p.add_argument("--run", required=True, help="run folder runs/<scenario>/<algo>/seed<k>")
    p.add_argument("--episodes", type=positive_int, default=5, help="test episodes")
    p.add_argument("--checkpoint", choices=("final", "latest"), default="final")
    p.add_argument("--seed", type=nonnegative_int, default=None,
                   help="seed of the test traffic (default: from the run's seed)")
    p.add_argument("--backend", choices=("native", "sumo"), default=None,
                   help="simulator (default: the run's own)")
    p.add_argument("--scenario", default=None,
                   help="another version of the run's benchmark to drive the policy on "
                        "(e.g. figureeight1-v2 for a policy trained on figureeight1-v1; "
                        "default: the run's own)")
    p.add_argument("--stochastic", action="store_true",
                   help="sample actions from the policy instead of taking its means")
    p.add_argument("--threads", type=positive_int, default=1,
                   help="torch threads (the networks are tiny: more threads only add overhead)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..experiments import flow_table
    if flow_table.is_flow_run(args.run):  # a `svmix flow-table` run: its own evaluation
        r = flow_table.evaluate_run(args.run, args.episodes, args.seed)
        emit(r, args.json, f"{r['run_dir']} [{r['algo']}, iteration {r['iteration']}/"
             f"{r['iterations']}, {r['env_steps']:,} env steps]: mean speed "
             f"{r['mean_speed']:.2f} m/s (human {r['human_mean_speed']:.2f} m/s on the same "
             f"{args.episodes} episodes)")
        return 0
    import torch  # here, not at import: building the parser must not load torch
    from ..experiments import protocol
    torch.set_num_threads(args.threads)
    r = protocol.evaluate_checkpoint(args.run, episodes=args.episodes,
                                     checkpoint=args.checkpoint, seed=args.seed,
                                     backend=args.backend, stochastic=args.stochastic,
                                     scenario=args.scenario)
    mode = "sampled actions" if args.stochastic else "mean actions"
    text = (f"{r['run_dir']} [{r['checkpoint']}, {r['episodes_trained']} training episodes, "
            f"{r['scenario']}, {r['backend']}, {mode}]: test U {r['utility_mean']:.4f} +- "
            f"{r['utility_std']:.4f} over {args.episodes} episodes, collision rate "
            f"{r['collision_rate']:.2f}, mean speed {r['mean_speed']:.2f} m/s (Flow's "
            f"metric); U's terms: speed {r['speed_term']:.4f}, headway penalty "
            f"{r['headway_penalty']:.4f}")
    if r["scenario"].startswith("merge"):
        text += (f"; {r['exited']:.1f} vehicles left the network and {r['waiting_end']:.1f} "
                 "were waiting to enter at the end, per episode")
    if r.get("being_written"):
        text += (f"\nnote: the run is still being written ({r['being_written']}); this is "
                 f"its {r['checkpoint']}.pt as of now")
    emit(r, args.json, text)
    return 0
