"""`svmix train`: one training run under the paper's protocol, into a run folder (or, with
--seeds, several runs trained together as a population, one folder each)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import TYPE_CHECKING

from .common import CLIError, emit
from .argtypes import (DefaultsFormatter, explicit_flags, field_overrides, nonnegative_int,
                       positive_int, seed_list)
from .names import PRESET_NAMES, AlgoChoices

if TYPE_CHECKING:  # torch-heavy: imported where a run needs them (the parser must not)
    from ..algos.registry import LearnerConfig
    from ..experiments import protocol

_DEFAULT_EPISODES = 300  # the paper's N_episode

# The learner fields that have a flag, each named as its field (--batch-size sets
# batch_size); type and default come from the field (svmix.algos.vd_config.LearnerFields,
# torch-free), so each default is written once.
_LEARNER_FIELDS = ("lr_actor", "lr_value", "batch_size", "epochs", "num_filters", "order",
                   "keep_prob", "gamma", "clip_eps", "max_grad_norm", "embed_dim",
                   "entropy_coef", "log_std_init", "shift", "tau", "minibatches", "advantage",
                   "gae_lambda", "action_dist", "firl_graph", "collision_penalty")
# On/off switches: a bare flag means on; "--flag off" switches a preset's value off.
_SWITCHES = ("per_agent_ratio", "bootstrap_truncation", "normalise_advantages",
             "share_parameters", "value_norm", "normalise_shift", "agent_id_input")
# Earlier spellings, still accepted.
_ALIASES = {"batch_size": ("--batch",), "num_filters": ("--filters",),
            "normalise_advantages": ("--normalize-advantages",)}


def _field_types() -> dict[str, type]:
    import dataclasses as dc

    from ..algos.vd_config import LearnerFields
    kinds = {"int": int, "float": float, "str": str, "bool": bool}
    return {f.name: kinds[str(f.type)] for f in dc.fields(LearnerFields)
            if str(f.type) in kinds}


def _on_off(text: str) -> bool:
    t = text.strip().lower()
    if t in ("on", "true", "1", "yes"):
        return True
    if t in ("off", "false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected on or off, got {text!r}")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "train", formatter_class=DefaultsFormatter,
        help="train one method on one scenario (paper protocol)",
        description="Train and evaluate one run; writes runs/<scenario>/<algo>/seed<k>/. "
                    "Nothing is written until every input is checked and the envs and the "
                    "policy are built.")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="a run's config.yaml (or --dry-run output): train that run again; "
                        "flags given as well override it")
    p.add_argument("--scenario", default="figureeight1", help="preset, e.g. figureeight1, merge1")
    # Every registered mixer is an algo of the VD learner, plus ippo/firl/mappo/idm.
    p.add_argument("--algo", default="svmix", choices=AlgoChoices(),
                   help="method (or any other registered mixer's name)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="random seed")
    p.add_argument("--seeds", type=seed_list, default=None, metavar="LIST",
                   help="train several seeds together in this process, e.g. 0-9 or 0,3,7: a "
                        "population whose members are exactly the solo runs of those seeds "
                        "(one run folder each; native backend)")
    p.add_argument("--population", type=positive_int, default=None, metavar="S",
                   help="with --seeds: at most S members per population (default: all)")
    p.add_argument("--episodes", type=nonnegative_int, default=None,
                   help="training episodes N_episode (default 300; with --resume: the run's "
                        "own, a larger value extends it). 0 trains nothing: it builds the "
                        "run, evaluates the untrained policy once (--test-episodes) and "
                        "writes the run folder, a quick check of a setup")
    p.add_argument("--runs-dir", default="runs", help="root of the run folders")
    p.add_argument("--num-envs", type=positive_int, default=1,
                   help="episodes in parallel (paper: 1)")
    p.add_argument("--eval-every", type=positive_int, default=10,
                   help="training episodes between evaluations")
    p.add_argument("--test-episodes", type=positive_int, default=5,
                   help="test episodes per evaluation")
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="override the scenario horizon L")
    p.add_argument("--backend", choices=("native", "sumo"), default="native",
                   help="simulator (sumo needs svmix[sumo])")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   dest="scenario_set",
                   help="a variant of the benchmark for this run, e.g. --set "
                        "rl_protected=false or --set reward=\"distance\" (repeatable; "
                        "recorded in config.yaml; the run folder is the version's, so give "
                        "such runs their own --runs-dir); docs/benchmarks.md lists them")
    p.add_argument("--resume", action="store_true",
                   help="continue from checkpoints/latest.pt (or, if it does not read back "
                        "whole, the newest kept checkpoint that does)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing run folder (the old run is deleted only once the "
                        "new one has its first checkpoint)")
    p.add_argument("--checkpoint-every", type=positive_int, default=1, metavar="N",
                   help="write checkpoints/latest.pt every N training episodes (and at every "
                        "evaluation)")
    p.add_argument("--keep-checkpoints", type=positive_int, default=2, metavar="N",
                   help="keep the N newest checkpoints (latest.pt and the ones before it, "
                        "as checkpoints/ckpt-<episode>.pt) to resume from")
    p.add_argument("--dry-run", action="store_true",
                   help="print the config.yaml this run would write (YAML, parameter counts "
                        "included), then exit")
    p.add_argument("--threads", type=positive_int, default=1,
                   help="torch threads (the networks are tiny: more threads only add overhead)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard events")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--preset", choices=PRESET_NAMES, default="paper",
                   help="named learner hyperparameters (README 'Learner presets'): paper = the "
                        "paper as written, tuned = standard PPO practice; the flags below "
                        "override single values")
    g = p.add_argument_group("learner hyperparameters (defaults: the preset's values)")
    from ..algos.vd_config import LearnerFields
    paper, types = LearnerFields(), _field_types()
    for field in _LEARNER_FIELDS:
        g.add_argument("--" + field.replace("_", "-"), *_ALIASES.get(field, ()), dest=field,
                       type=types[field], default=None,
                       help=f"{field} (paper preset: {getattr(paper, field)})")
    helps = {"per_agent_ratio": "per-agent PPO ratios (paper: the joint ratio)",
             "bootstrap_truncation": "bootstrap V_tot at the horizon (paper: done at t=T)",
             "normalise_advantages": "normalise advantages per batch",
             "share_parameters": "one actor/critic for all agents (paper: per agent)",
             "value_norm": "ValueNorm-normalised value targets",
             "normalise_shift": "SGNN shift divided by the number of present agents",
             "agent_id_input": "append the slot one-hot to actor/critic inputs"}
    for name in _SWITCHES:
        g.add_argument("--" + name.replace("_", "-"), *_ALIASES.get(name, ()), dest=name,
                       type=_on_off, nargs="?", const=True, default=None, metavar="on|off",
                       help=f"{helps[name]} (paper preset: {'on' if getattr(paper, name) else 'off'})")
    p.set_defaults(func=run, _parser=p)


_PROTOCOL_FLAGS = ("scenario", "algo", "seed", "episodes", "num_envs", "eval_every",
                   "test_episodes", "horizon", "backend")


def _from_file(path: str) -> dict:
    from pathlib import Path
    import yaml
    f = Path(path)
    if not f.is_file():
        raise CLIError(f"--config {path}: no such file")
    try:
        cfg = yaml.safe_load(f.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise CLIError(f"--config {path}: not readable YAML ({str(exc).splitlines()[0]})") \
            from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("protocol"), dict):
        raise CLIError(f"--config {path}: not a run config (no 'protocol' section)")
    return cfg


def _configs(args) -> tuple[protocol.ProtocolConfig, LearnerConfig]:
    from ..algos.presets import resolve
    from ..experiments import protocol
    overrides = field_overrides(args.scenario_set)
    _check_scenario_set(args.scenario, overrides)
    pc = protocol.ProtocolConfig(
        scenario=args.scenario, algo=args.algo, seed=args.seed,
        episodes=_DEFAULT_EPISODES if args.episodes is None else args.episodes,
        num_envs=args.num_envs, eval_every=args.eval_every, test_episodes=args.test_episodes,
        horizon=args.horizon, backend=args.backend,
        scenario_overrides=overrides)
    lc = resolve(args.preset, args.algo, _learner_flags(args))
    return pc, lc


def _learner_flags(args) -> dict:
    """The learner values given as flags (LearnerConfig field -> value)."""
    kw = {f: getattr(args, f) for f in _LEARNER_FIELDS if getattr(args, f) is not None}
    kw.update({f: getattr(args, f) for f in _SWITCHES if getattr(args, f) is not None})
    return kw


def _configs_from_file(args, given: set[str]) -> tuple[protocol.ProtocolConfig, LearnerConfig]:
    """--config FILE: the file's protocol and (complete, resolved) learner sections, with
    the flags given on the command line on top."""
    from ..algos.presets import resolve
    from ..algos.registry import LearnerConfig
    from ..experiments import protocol
    from ..experiments.config import protocol_of_config

    cfg = _from_file(args.config)
    proto = protocol_of_config(cfg)
    learner = dict(cfg.get("learner") or {})
    for f in _PROTOCOL_FLAGS:
        if f in given or f not in proto:
            proto[f] = getattr(args, f)
    if proto.get("episodes") is None:
        proto["episodes"] = _DEFAULT_EPISODES
    if "scenario_set" in given:  # --set on top of the file's own overrides
        proto["scenario_overrides"] = {**(proto.get("scenario_overrides") or {}),
                                       **field_overrides(args.scenario_set)}
        _check_scenario_set(proto["scenario"], proto["scenario_overrides"])
    if "preset" in given:  # a preset named on the command line replaces the file's values
        learner = dataclasses.asdict(resolve(args.preset, proto["algo"], _learner_flags(args)))
    learner.update(_learner_flags(args))
    unknown = set(proto) - {f.name for f in dataclasses.fields(protocol.ProtocolConfig)}
    if unknown:
        raise CLIError(f"--config {args.config}: unknown protocol field(s) {sorted(unknown)}")
    pc = protocol.ProtocolConfig(**proto)
    learner["algo"] = pc.algo if pc.algo != "idm" else learner.get("algo", "svmix")
    return pc, LearnerConfig.from_dict(learner)


def _checked_configs(args, given: set[str] | None):
    """_configs or _configs_from_file, a bad value named by its flag (one line)."""
    try:
        if args.config:
            return _configs_from_file(args, set(vars(args)) if given is None else given)
        return _configs(args)
    except (TypeError, ValueError) as exc:
        raise CLIError(_flag_message(str(exc))) from None


def _check_scenario_set(scenario: str, overrides: dict) -> None:
    """A bad --set names --set, not a flag of the field's name."""
    from ..registry import check_variants, get_scenario
    if not overrides:
        return
    try:
        check_variants(scenario, overrides)
        get_scenario(scenario, **overrides)
    except (TypeError, ValueError) as exc:
        raise CLIError(f"--set: {exc}") from None


def _flag_message(msg: str) -> str:
    """'seed=-1 is invalid: ...' -> '--seed -1 is invalid: ...' (the flag a user typed)."""
    name, sep, rest = msg.partition("=")
    if sep and name.isidentifier():
        return f"--{name.replace('_', '-')} {rest}"
    return msg


def _dry_run(args, pc, lc) -> int:
    from ..experiments import protocol, runs
    env = protocol.build_env(pc, pc.num_envs, seed=pc.seed)
    policy = protocol.build_policy(pc, lc, env)
    cfg = protocol.resolved_config(pc, lc, env, policy)
    from ..experiments import provenance
    cfg["provenance"] = provenance.collect(getattr(args, "_argv", None))
    emit({"config": cfg, "parameter_counts": cfg["parameter_counts"]}, args.json,
         runs.config_yaml(cfg).rstrip("\n"))
    return 0


def _run_population(args, pc, lc, argv, given) -> int:
    """--seeds: the solo run of each seed, trained together (svmix.experiments.population)."""
    from ..experiments.population import MemberSpec, train_population
    from .sweep import sigterm_as_interrupt
    if args.seeds is None:
        raise CLIError("--population S needs --seeds LIST (the members)")
    if given is not None and "seed" in given:
        raise CLIError("--seed and --seeds exclude each other")
    if args.dry_run:
        raise CLIError("--dry-run shows one run: use --seed K")
    if pc.backend != "native":
        raise CLIError("--seeds needs the native backend (SUMO runs one simulation per "
                       "process): train SUMO seeds one by one with --seed")
    if pc.algo == "idm":
        raise CLIError("--seeds: idm has no learner to batch; run it with --seed K")
    specs = [MemberSpec(dataclasses.replace(pc, seed=k), lc, args.runs_dir, args.resume,
                        args.overwrite, args.episodes if args.resume else None)
             for k in args.seeds]
    with sigterm_as_interrupt():
        try:
            out = train_population(specs, runs_dir=args.runs_dir, resume=args.resume,
                                   overwrite=args.overwrite, progress=not args.no_progress,
                                   checkpoint_every=args.checkpoint_every, argv=argv,
                                   population_size=args.population,
                                   keep_checkpoints=args.keep_checkpoints)
        except (FileExistsError, FileNotFoundError, NotADirectoryError) as exc:
            raise CLIError(str(exc)) from None
    lines = []
    for s in out:
        if "failed" in s:
            lines.append(f"FAILED {s['run_dir']}: {s['failed']}")
        elif "running_elsewhere" in s:
            lines.append(f"left out {s['run_dir']}: {s['running_elsewhere']}")
        else:
            lines.append(f"seed {s['seed']}: final test U {s['final_test_utility_mean']:.4f} "
                         f"+- {s['final_test_utility_std']:.4f}, collision rate "
                         f"{s['final_collision_rate']:.2f}  ({s['run_dir']})")
    emit(out, args.json, "\n".join(lines))
    return 1 if any("failed" in s for s in out) else 0


def run(args: argparse.Namespace) -> int:
    import torch
    from ..experiments import protocol
    torch.set_num_threads(args.threads)
    if args.resume and args.overwrite:
        raise CLIError("--resume and --overwrite exclude each other")
    argv = getattr(args, "_argv", None)
    given = None
    if argv is not None and getattr(args, "_parser", None) is not None:
        sub = argv[argv.index("train") + 1:] if "train" in argv else argv
        given = explicit_flags(args._parser, sub)
    pc, lc = _checked_configs(args, given)
    if args.seeds is not None or args.population is not None:
        return _run_population(args, pc, lc, argv, given)
    if args.dry_run:
        return _dry_run(args, pc, lc)
    from .sweep import sigterm_as_interrupt
    with sigterm_as_interrupt():  # a `kill` stops it the way Ctrl-C does
        s = protocol.train(pc, lc, runs_dir=args.runs_dir, resume=args.resume,
                           overwrite=args.overwrite, progress=not args.no_progress,
                           tensorboard=not args.no_tensorboard,
                           checkpoint_every=args.checkpoint_every,
                           resume_episodes=args.episodes if args.resume else None, argv=argv,
                           keep_checkpoints=args.keep_checkpoints)
    if s.get("already_finished"):
        emit(s, args.json, f"run folder: {s['run_dir']} (finished; nothing changed)")
        return 0
    text = (f"{s['algo']} on {s['scenario']} seed {s['seed']}: {s['episodes_trained']} training "
            f"episodes, final test U {s['final_test_utility_mean']:.4f} +- "
            f"{s['final_test_utility_std']:.4f} (episode {s['final_episode']}), collision rate "
            f"{s['final_collision_rate']:.2f}, wall time {s['wall_s']:.1f} s\n"
            f"run folder: {s['run_dir']} (curve.png, metrics.csv, train.csv)")
    emit(s, args.json, text)
    return 0
