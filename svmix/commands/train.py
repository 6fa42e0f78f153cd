"""`svmix train`: one training run under the paper's protocol, into a run folder."""

from __future__ import annotations

import argparse
import dataclasses
import sys

import torch

from ..algos.presets import PRESETS, resolve
from ..algos.registry import LearnerConfig, algo_names
from ..cli import CLIError, emit
from ..experiments import protocol

# CLI flag -> LearnerConfig field, for the hyperparameters exposed on the command line.
_LEARNER_FLAGS = {
    "lr_actor": float, "lr_value": float, "batch": int, "epochs": int, "filters": int,
    "order": int, "keep_prob": float, "gamma": float, "clip_eps": float, "max_grad_norm": float,
    "embed_dim": int, "entropy_coef": float, "log_std_init": float, "shift": str,
    "tau": int, "minibatches": int, "advantage": str, "gae_lambda": float,
    "action_dist": str, "firl_graph": str,
}
_FIELD = {"batch": "batch_size", "filters": "num_filters"}
# On/off switches: a bare flag means on; "--flag off" switches a preset's value off.
_SWITCHES = ("per_agent_ratio", "bootstrap_truncation", "normalize_advantages",
             "share_parameters", "value_norm", "normalise_shift", "agent_id_input")


def _on_off(text: str) -> bool:
    t = text.strip().lower()
    if t in ("on", "true", "1", "yes"):
        return True
    if t in ("off", "false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected on or off, got {text!r}")


def add_parser(subparsers) -> None:
    d = LearnerConfig()
    p = subparsers.add_parser(
        "train", help="train one method on one scenario (paper protocol)",
        description="Train and evaluate one run; writes runs/<scenario>/<algo>/seed<k>/.")
    p.add_argument("--scenario", default="figureeight1", help="preset, e.g. figureeight1, merge1")
    # Every registered mixer is an algo of the VD learner, plus ippo/firl/mappo/idm.
    p.add_argument("--algo", default="svmix", choices=algo_names())
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=300, help="training episodes N_episode")
    p.add_argument("--runs-dir", default="runs", help="root of the run folders")
    p.add_argument("--num-envs", type=int, default=1, help="episodes in parallel (paper: 1)")
    p.add_argument("--eval-every", type=int, default=10)
    p.add_argument("--test-episodes", type=int, default=5)
    p.add_argument("--horizon", type=int, default=None, help="override the scenario horizon L")
    p.add_argument("--backend", choices=("native", "sumo"), default="native",
                   help="simulator (sumo needs svmix[sumo]; default native)")
    p.add_argument("--resume", action="store_true", help="continue from checkpoints/latest.pt")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument("--dry-run", action="store_true",
                   help="print the resolved config and parameter counts, then exit")
    p.add_argument("--threads", type=int, default=1,
                   help="torch.set_num_threads (default 1: the networks are tiny, more threads only add overhead)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-tensorboard", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--preset", choices=PRESETS, default="paper",
                   help="named learner hyperparameters (README 'Learner presets'): paper = the "
                        "paper as written (default), tuned = standard PPO practice; the flags "
                        "below override single values")
    g = p.add_argument_group("learner hyperparameters (defaults: the preset's values)")
    for flag, typ in _LEARNER_FLAGS.items():
        field = _FIELD.get(flag, flag)
        g.add_argument("--" + flag.replace("_", "-"), type=typ, default=None,
                       help=f"{field} (paper preset: {getattr(d, field)})")
    helps = {"per_agent_ratio": "per-agent PPO ratios (paper: the joint ratio)",
             "bootstrap_truncation": "bootstrap V_tot at the horizon (paper: done at t=T)",
             "normalize_advantages": "normalise advantages per batch",
             "share_parameters": "one actor/critic for all agents (paper: per agent)",
             "value_norm": "ValueNorm-normalised value targets",
             "normalise_shift": "SGNN shift divided by the number of present agents",
             "agent_id_input": "append the slot one-hot to actor/critic inputs"}
    for name in _SWITCHES:
        g.add_argument("--" + name.replace("_", "-"), type=_on_off, nargs="?", const=True,
                       default=None, metavar="on|off", help=helps[name])
    p.set_defaults(func=run)


def _configs(args) -> tuple[protocol.ProtocolConfig, LearnerConfig]:
    pc = protocol.ProtocolConfig(
        scenario=args.scenario, algo=args.algo, seed=args.seed, episodes=args.episodes,
        num_envs=args.num_envs, eval_every=args.eval_every, test_episodes=args.test_episodes,
        horizon=args.horizon, backend=args.backend)
    kw = {_FIELD.get(f, f): getattr(args, f) for f in _LEARNER_FLAGS if getattr(args, f) is not None}
    kw.update({f: getattr(args, f) for f in _SWITCHES if getattr(args, f) is not None})
    lc = resolve(args.preset, args.algo, kw)
    return pc, lc


def _fmt_config(cfg: dict) -> str:
    lines = []
    for section, vals in cfg.items():
        lines.append(f"{section}:")
        for k, v in vals.items():
            lines.append(f"  {k}: {v}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        pc, lc = _configs(args)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    if args.dry_run:
        env = protocol.build_env(pc, pc.num_envs, seed=pc.seed)
        policy = protocol.build_policy(pc, lc, env)
        cfg = protocol.resolved_config(pc, lc, env, policy)
        counts = policy.parameter_counts()
        text = (_fmt_config(cfg) + "\nparameters:\n"
                f"  actor per agent: {counts['actor_per_agent']}\n"
                f"  critic per agent: {counts['critic_per_agent']}\n"
                f"  total per agent: {counts['agent_total']}\n"
                f"  mixer: {counts['mixer']}")
        emit({"config": cfg, "parameter_counts": counts}, args.json, text)
        return 0
    if args.resume and args.overwrite:
        raise CLIError("--resume and --overwrite exclude each other")
    if args.resume and not args.json:
        print("resuming: the run's own config.yaml is used; only --episodes is taken from the "
              "command line", file=sys.stderr)
    if not args.json and not args.resume:
        print("learner config: " + ", ".join(
            f"{k}={v}" for k, v in dataclasses.asdict(lc).items()) if pc.algo != "idm" else
            "algo idm: no learner")
    s = protocol.train(pc, lc, runs_dir=args.runs_dir, resume=args.resume,
                       overwrite=args.overwrite, progress=not args.no_progress,
                       tensorboard=not args.no_tensorboard)
    text = (f"{s['algo']} on {s['scenario']} seed {s['seed']}: {s['episodes_trained']} training "
            f"episodes, final test U {s['final_test_utility_mean']:.4f} +- "
            f"{s['final_test_utility_std']:.4f} (episode {s['final_episode']}), collision rate "
            f"{s['final_collision_rate']:.2f}, wall time {s['wall_s']:.1f} s\n"
            f"run folder: {s['run_dir']} (curve.png, metrics.csv, train.csv)")
    emit(s, args.json, text)
    return 0
