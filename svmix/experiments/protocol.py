"""The paper's protocol: train N_episode episodes, test with mu_i every 10.

Evaluation happens once before training (episode 0) and whenever the number of training
episodes crosses a multiple of ``eval_every`` (and at the end): ``test_episodes`` episodes,
run in parallel on a separate env that is reseeded from (seed, evaluation index), so every
method sees the same test traffic at the same evaluation point and evaluation consumes no
training randomness. Evaluation points are episode boundaries, so the checkpoint written there
(model, optimisers, RNG states of torch / numpy / the env kernel, counters, CSV rows) is enough
for ``resume`` to reproduce an uninterrupted run exactly.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..algos.idm import IDMPolicy
from ..algos.rollout import evaluate, train_round
from ..algos import registry
from ..algos.registry import LearnerConfig
from ..algos.vd_config import VDPPOConfig
from ..envs.vec import make_vec_env
from .. import registry as benchmarks
from . import checkpoints, provenance, run_lock, runs

__all__ = ["ALGOS", "ProtocolConfig", "build_env", "build_policy", "eval_seed", "run_tests",
           "train", "evaluate_checkpoint"]

#: --algo choices when this module was imported; validation reads the registry live, so a
#: mixer registered later is accepted too.
ALGOS = registry.algo_names()


@dataclass(frozen=True)
class ProtocolConfig:
    """What is trained where, and how it is evaluated (the paper's defaults, Section V)."""

    scenario: str = "figureeight1"
    algo: str = "svmix"
    seed: int = 0
    episodes: int = 300  #: N_episode training episodes
    num_envs: int = 1  #: B episodes in parallel per round (the paper: 1)
    eval_every: int = 10  #: training episodes between evaluations
    test_episodes: int = 5  #: test episodes per evaluation (actions mu_i)
    horizon: int | None = None  #: override the scenario's horizon L (quick runs)
    backend: str = "native"  #: simulator: "native" or "sumo" (svmix[sumo])
    #: the benchmark's variant fields this run sets (``svmix train --set FIELD=VALUE``)
    scenario_overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} is invalid: must be an integer >= 0")
        if self.algo not in registry.algo_names():
            raise ValueError(f"algo={self.algo!r} is invalid: must be one of "
                             f"{registry.algo_names()}")
        for name in ("episodes", "num_envs", "eval_every", "test_episodes"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < (0 if name == "episodes" else 1):
                raise ValueError(f"{name}={v!r} is invalid: must be an integer >= "
                                 f"{0 if name == 'episodes' else 1}")
        if self.backend not in ("native", "sumo"):
            raise ValueError(f"backend={self.backend!r} is invalid: must be 'native' or 'sumo'")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"horizon={self.horizon!r} is invalid: must be >= 1")
        if not isinstance(self.scenario_overrides, dict):
            raise ValueError(f"scenario_overrides={self.scenario_overrides!r} is invalid: "
                             "must be a mapping of scenario fields to values")
        # the full versioned ID, so that run folders, configs and reports name it
        object.__setattr__(self, "scenario", benchmarks.resolve(self.scenario))
        benchmarks.check_variants(self.scenario, self.scenario_overrides)
        benchmarks.get_scenario(self.scenario, **self.overrides())  # a bad value fails here

    def overrides(self) -> dict[str, Any]:
        """The scenario fields this run changes (the horizon last: --horizon wins)."""
        out = dict(self.scenario_overrides)
        if self.horizon is not None:
            out["horizon_steps"] = int(self.horizon)
        return out


def build_env(pc: ProtocolConfig, num_envs: int, seed: int | None, **kw: Any):
    """The run's env; ``kw`` (make_vec_env arguments, scenario fields included) wins over
    the run's own scenario overrides."""
    return make_vec_env(pc.scenario, num_envs=num_envs, seed=seed, backend=pc.backend,
                        **{**pc.overrides(), **kw})


def build_policy(pc: ProtocolConfig, lc: VDPPOConfig, env):
    """The learner the registry gives for ``lc.algo`` (IDMPolicy for idm)."""
    if pc.algo == "idm":
        return IDMPolicy()
    return registry.build_learner(lc, env.num_agents, env.obs_dim, env.state_dim)


def eval_seed(seed: int, index: int) -> int:
    """Seed of the test env at evaluation ``index`` of the run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, index, 0x7E57]).generate_state(1)[0])


def run_tests(policy, eval_env, seed: int, index: int) -> list[dict]:
    """The protocol's test episodes at evaluation ``index`` of the run seeded ``seed``: every
    env of ``eval_env`` once, on that evaluation's traffic, with ``policy.act``'s
    deterministic actions (anything with svmix's learners' ``act`` method: a third-party
    policy is tested on the same traffic this way)."""
    eval_env.kernel.seed(eval_seed(seed, index))
    return evaluate(lambda obs: policy.act(obs, deterministic=True)[0], eval_env)


def idm_reference(pc: ProtocolConfig, eval_env, evals: int) -> dict:
    """The IDM baseline on the test traffic of a run's first and last evaluations (every
    vehicle on IDM): the reference line of its curve, recorded in summary.json."""
    indices = sorted({0, max(evals - 1, 0)})
    recs = []
    for i in indices:
        eval_env.kernel.seed(eval_seed(pc.seed, i))
        recs += evaluate(lambda obs: None, eval_env)
    u = np.array([r["utility"] for r in recs])
    return {"utility_mean": float(u.mean()), "utility_std": float(u.std()),
            "episodes": len(recs), "evaluations": indices}


def resolved_config(pc: ProtocolConfig, lc: VDPPOConfig, env, policy=None) -> dict:
    """The run's config.yaml; with ``policy``, also its communication accounting (and, for
    firl, the ``firl`` section with tau and the counted N_para)."""
    cfg = {"protocol": dataclasses.asdict(pc)}
    if pc.algo != "idm":
        cfg["learner"] = dataclasses.asdict(lc)
    cfg["scenario"] = {"id": pc.scenario, "label": benchmarks.label(env.scenario),
                       "variants": benchmarks.variant_fields(env.scenario),
                       "type": type(env.scenario).__name__,
                       **dataclasses.asdict(env.scenario)}
    cfg["env"] = {"num_agents": env.num_agents, "obs_dim": env.obs_dim,
                  "state_dim": env.state_dim, "horizon": env.horizon}
    if policy is not None:
        cfg["parameter_counts"] = policy.parameter_counts()
        comm = registry.communication_overhead(policy, env.num_agents)
        if comm:
            cfg["communication"] = comm
        if "n_para" in comm:
            cfg["firl"] = {"tau": comm["tau"], "n_para": comm["n_para"]}
    return cfg


def protocol_of_config(cfg: dict) -> dict:
    """The protocol section of a run config, naming the benchmark version it ran on: the one
    it records, or, for a run made before versions existed, the version its recorded fields
    match (with the variants it set). A one-line ValueError when that version is gone."""
    proto = dict(cfg["protocol"])
    recorded = cfg.get("scenario")
    if not isinstance(recorded, dict):
        return proto
    commit = (cfg.get("provenance") or {}).get("git_commit")
    fields = {k: v for k, v in recorded.items() if k not in ("id", "label", "variants")}
    vid = benchmarks.version_of_recorded(fields, commit)
    proto["scenario"] = vid
    if "id" not in recorded:  # made before versions: its variants from its fields
        proto["scenario_overrides"] = {**benchmarks.overrides_of_recorded(fields, vid),
                                       **(proto.get("scenario_overrides") or {})}
        proto["scenario_overrides"].pop("horizon_steps", None)  # --horizon records it
    return proto


def configs_from_dict(cfg: dict) -> tuple[ProtocolConfig, LearnerConfig]:
    pc = ProtocolConfig(**protocol_of_config(cfg))
    lc = LearnerConfig.from_dict(cfg.get("learner", {"algo": "svmix"}))
    return pc, lc


def _rng_state(env) -> dict:
    """Every random stream the run draws from, as plain values (a weights-only load)."""
    return {"torch": torch.get_rng_state(),
            "numpy": checkpoints.numpy_state_to_plain(np.random.get_state()),
            "env": checkpoints.plain(env.kernel.rng.bit_generator.state)}


def _set_rng_state(env, st: dict) -> None:
    torch.set_rng_state(st["torch"])
    np.random.set_state(checkpoints.numpy_state_from_plain(st["numpy"]))
    env.kernel.rng.bit_generator.state = st["env"]


def _summary(pc: ProtocolConfig, policy, env, metric_rows, counters, wall_s) -> dict:
    last = [r for r in metric_rows if r["episode"] == metric_rows[-1]["episode"]]
    u = np.array([r["utility"] for r in last])
    out = {
        "scenario": pc.scenario, "algo": pc.algo, "seed": pc.seed,
        "episodes_trained": counters["episodes"], "env_steps": counters["env_steps"],
        "final_episode": last[0]["episode"],
        "final_test_utility_mean": float(u.mean()), "final_test_utility_std": float(u.std()),
        "final_collision_rate": float(np.mean([r["collided"] for r in last])),
        "final_mean_speed": float(np.mean([r["mean_speed"] for r in last])),
        "wall_s": float(wall_s),
        "parameter_counts": policy.parameter_counts(),
    }
    # from the built learner: N*N_epoch*N_batch (value decomposition, mappo), what FIRL's
    # consensus sent (firl, with n_para and tau), 0 (ippo); nothing for idm
    out.update(registry.communication_overhead(policy, env.num_agents))
    return out


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during training; the message names the checkpoint kept and the
    command that resumes from it."""


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def resume_command(pc: ProtocolConfig, runs_dir: str | Path) -> str:
    import shlex
    return (f"svmix train --resume --runs-dir {shlex.quote(str(runs_dir))} --scenario "
            f"{pc.scenario} --algo {pc.algo} --seed {pc.seed}")


def _load_checkpoint(path: Path) -> dict:
    """A checkpoint read weights-only and checked whole (one-line CheckpointError if not)."""
    return checkpoints.load(path)


def _load_resumable(path: Path) -> dict:
    """The newest checkpoint of run folder ``path`` that reads back whole, saying which one
    when latest.pt itself could not be used."""
    ck, f, problems = checkpoints.load_resumable(path / "checkpoints")
    if problems:
        _say(f"{'; '.join(problems)}; resuming from {f} instead (episode "
             f"{int(ck['counters']['episodes'])})")
    return ck


def _take_lock(path: Path, overwrite: bool, resume: bool, argv) -> tuple:
    """(lock, state): the run folder's writer lock, its state checked before (nothing
    touched when refused) and again once the lock is held."""
    run_lock.check_free(path)
    runs.check_start(path, overwrite=overwrite, resume=resume)
    lock = run_lock.acquire(path, argv)
    try:
        state = runs.check_start(path, overwrite=overwrite, resume=resume)
        checkpoints.remove_stale_temporaries(path)
        checkpoints.remove_stale_temporaries(path / "checkpoints")
    except BaseException:
        lock.release(cleanup=True)
        raise
    return lock, state


@dataclass
class ResumePoint:
    """What a resumed run starts from: its own configs (the episode target replaced when
    extending), its config.yaml, its newest checkpoint that reads back whole, and its
    summary when it is finished with nothing left to do (else None)."""

    pc: ProtocolConfig
    lc: Any
    old_cfg: dict
    ck: dict
    finished_summary: dict | None


def read_resume_point(path: Path, state: str, resume_episodes: int | None) -> ResumePoint:
    """The resume point of run folder ``path`` (``state`` as runs.check_start returned it);
    a one-line ValueError naming the folder when its config cannot be read."""
    try:
        old_cfg = runs.read_config(path / "config.yaml")
        saved_pc, lc = configs_from_dict(old_cfg)
    except (OSError, KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"cannot resume: {path / 'config.yaml'} is missing or not a run "
                         f"config ({exc})") from None
    except ValueError as exc:  # made on a benchmark version svmix no longer has
        raise ValueError(f"cannot resume {path}: {exc}") from None
    pc = dataclasses.replace(saved_pc, episodes=saved_pc.episodes if resume_episodes is None
                             else resume_episodes)
    ck = _load_resumable(path)
    finished = None
    if state == "finished" and int(ck["counters"]["episodes"]) >= pc.episodes:
        finished = {**runs.read_json(path / "summary.json"), "run_dir": str(path),
                    "already_finished": True}
    return ResumePoint(pc, lc, old_cfg, ck, finished)


def record_provenance(cfg: dict, resume: bool, old_cfg: dict, ck: dict | None, argv) -> None:
    """Put the run's provenance into its config ``cfg``: a fresh start records how it was
    started; a resume keeps the start's record and appends itself to ``resumed``."""
    if resume and old_cfg.get("provenance"):
        cfg["provenance"] = old_cfg["provenance"]
        cfg["resumed"] = list(old_cfg.get("resumed") or []) + [
            {"command": provenance.command_line(argv), "at_utc": provenance.now(),
             "from_episode": int(ck["counters"]["episodes"]), **provenance.git_state()}]
    else:
        cfg["provenance"] = provenance.collect(argv)
        if resume:  # a run started by a version that recorded none
            cfg["provenance"]["note"] = "recorded when resumed; the start was not recorded"


def write_run_files(path: Path, name: str, policy, rng: dict, counters: dict,
                    metric_rows: list, train_rows: list, cfg: dict, keep: int) -> None:
    """A run folder's CSVs and its checkpoint ``name`` (latest.pt keeps the ``keep`` newest;
    final.pt is one file): what resume and eval read back."""
    runs.write_csv(path / "metrics.csv", runs.METRIC_COLUMNS, metric_rows)
    runs.write_csv(path / "train.csv", runs.TRAIN_COLUMNS, train_rows)
    runs.save_checkpoint({"policy": policy.checkpoint_state(), "rng": rng,
                          "counters": dict(counters), "metric_rows": metric_rows,
                          "train_rows": train_rows, "config": cfg},
                         path / "checkpoints" / name, keep=keep if name == "latest.pt" else None)


def write_summary(pc: ProtocolConfig, policy, env, eval_env, path: Path, metric_rows: list,
                  counters: dict, cfg: dict, **extra: Any) -> dict:
    """A finished run's curve.png and summary.json (with IDM's score on the same test
    traffic for a learner, and ``extra`` after the run folder); returns the summary."""
    idm = None if pc.algo == "idm" else idm_reference(pc, eval_env, counters["evals"])
    runs.plot_curve(metric_rows, path / "curve.png",
                    f"{pc.algo} on {pc.scenario}, seed {pc.seed}", idm)
    summary = _summary(pc, policy, env, metric_rows, counters, counters["wall_s"])
    if idm is not None:
        summary["idm_reference"] = idm
    summary["run_dir"] = str(path)
    summary.update(extra)
    summary["provenance"] = {**cfg["provenance"], "finished_utc": provenance.now()}
    if cfg.get("resumed"):
        summary["resumed"] = cfg["resumed"]
    runs.write_json(path / "summary.json", summary)
    return summary


def train(
    pc: ProtocolConfig,
    lc: VDPPOConfig,
    runs_dir: str | Path = "runs",
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    tensorboard: bool = True,
    checkpoint_every: int = 1,
    resume_episodes: int | None = None,
    argv: list[str] | None = None,
    keep_checkpoints: int = checkpoints.DEFAULT_KEEP,
) -> dict:
    """Run (or resume) one training run; returns its summary dict (also in summary.json).

    Everything is validated and the envs and the policy are built before the run folder is
    touched; a start that fails before its first checkpoint leaves the disk as it was (an
    ``overwrite``-n old run comes back). ``latest.pt`` is written every ``checkpoint_every``
    training episodes (at the end of the round that reaches them) and at every evaluation;
    the ``keep_checkpoints`` newest are kept, and ``resume`` falls back to the newest that
    reads back whole. The folder's writer lock (run_lock.py) is held throughout: a second
    writer is refused before anything changes.

    On resume, the run's own config.yaml is used; the target episode count is
    ``resume_episodes`` if given (to extend a run), else the run's own. A finished run that
    has nothing left to do is reported and left as it is.
    """
    if not isinstance(checkpoint_every, int) or checkpoint_every < 1:
        raise ValueError(f"checkpoint_every={checkpoint_every!r} is invalid: must be an "
                         "integer >= 1")
    if not isinstance(keep_checkpoints, int) or keep_checkpoints < 1:
        raise ValueError(f"keep_checkpoints={keep_checkpoints!r} is invalid: must be an "
                         "integer >= 1")
    path = runs.run_dir(runs_dir, pc.scenario, pc.algo, pc.seed)
    runs.check_writable_dir(runs_dir, "--runs-dir")
    lock, state = _take_lock(path, overwrite, resume, argv)
    try:
        return _train_locked(pc, lc, runs_dir, resume, overwrite, progress, tensorboard,
                             checkpoint_every, resume_episodes, argv, keep_checkpoints, path,
                             lock, state)
    finally:
        lock.release(cleanup=True)  # removes only folders it created that are still empty


def _train_locked(pc, lc, runs_dir, resume, overwrite, progress, tensorboard,
                  checkpoint_every, resume_episodes, argv, keep_checkpoints, path, lock,
                  state) -> dict:
    ck = None
    old_cfg: dict = {}
    if resume:
        point = read_resume_point(path, state, resume_episodes)
        pc, lc, old_cfg, ck = point.pc, point.lc, point.old_cfg, point.ck
        if point.finished_summary is not None:
            done = int(ck["counters"]["episodes"])
            _say(f"run {path} is already finished ({done} training episodes); nothing was "
                 f"changed (pass --episodes N with N > {done} to extend it)")
            return point.finished_summary
    lc = registry.as_learner_config(lc)
    if pc.algo != "idm" and lc.algo != pc.algo:
        lc = dataclasses.replace(lc, algo=pc.algo)

    torch.manual_seed(pc.seed)
    np.random.seed(pc.seed % 2**32)
    env = build_env(pc, pc.num_envs, seed=pc.seed)
    if pc.algo != "idm":  # a squashed policy's bounds are the env's acceleration bounds
        lc = dataclasses.replace(lc, action_low=float(env.scenario.rl_accel_min_mps2),
                                 action_high=float(env.scenario.rl_accel_max_mps2))
    eval_env = None
    try:
        eval_env = build_env(pc, pc.test_episodes, seed=None)
        return _train_built(pc, lc, env, eval_env, path, state, ck, old_cfg, runs_dir, resume,
                            overwrite, progress, tensorboard, checkpoint_every, argv,
                            keep_checkpoints, lock.created_folder)
    finally:  # SUMO kernels hold worker processes
        env.close()
        if eval_env is not None:
            eval_env.close()


def _train_built(pc, lc, env, eval_env, path, state, ck, old_cfg, runs_dir, resume, overwrite,
                 progress, tensorboard, checkpoint_every, argv,
                 keep_checkpoints=checkpoints.DEFAULT_KEEP, created=False) -> dict:
    """train() once its inputs are checked and its envs built: the policy, the folder, the
    loop."""
    policy = build_policy(pc, lc, env)
    cfg = resolved_config(pc, lc, env, policy)
    if resume:
        _say(f"resuming {path} after {ck['counters']['episodes']} training episodes, to "
             f"{pc.episodes} (the run's own config.yaml is used; only --episodes is taken "
             "from the command line)")
    record_provenance(cfg, resume, old_cfg, ck, argv)

    folder = runs.RunFolder(path, created=created)
    if not resume:
        folder.begin(replace=state != "absent")
    kept: dict[str, Any] = {"episode": None if ck is None else int(ck["counters"]["episodes"])}
    writer = None
    bar = None
    try:
        runs.write_config(path / "config.yaml", cfg)
        metric_rows: list[dict] = []
        train_rows: list[dict] = []
        counters = {"episodes": 0, "env_steps": 0, "evals": 0, "wall_s": 0.0}
        if ck is not None:
            policy.load_checkpoint_state(ck["policy"])
            _set_rng_state(env, ck["rng"])
            counters = dict(ck["counters"])
            metric_rows, train_rows = ck["metric_rows"], ck["train_rows"]

        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            # Events a killed run wrote after its checkpoint (steps > its episode count) are
            # dropped; those at the checkpoint's own step were part of it and stay.
            writer = SummaryWriter(str(path / "tb"),
                                   purge_step=counters["episodes"] + 1 if resume else None)

        t0 = time.perf_counter()
        wall_before = counters["wall_s"]

        def checkpoint(name: str) -> None:
            counters["wall_s"] = wall_before + time.perf_counter() - t0
            write_run_files(path, name, policy, _rng_state(env), counters, metric_rows,
                            train_rows, cfg, keep_checkpoints)
            if name == "latest.pt":
                kept["episode"] = counters["episodes"]
                folder.commit()  # the new run is safe on disk: the replaced one can go

        def run_eval() -> float:
            recs = run_tests(policy, eval_env, pc.seed, counters["evals"])
            for i, r in enumerate(recs):
                metric_rows.append({"episode": counters["episodes"], "test_index": i, **r})
            counters["evals"] += 1
            u = float(np.mean([r["utility"] for r in recs]))
            if writer is not None:
                e = counters["episodes"]
                writer.add_scalar("test/utility", u, e)
                writer.add_scalar("test/collision_rate",
                                  float(np.mean([r["collided"] for r in recs])), e)
                writer.add_scalar("test/mean_speed",
                                  float(np.mean([r["mean_speed"] for r in recs])), e)
            checkpoint("latest.pt")
            return u

        last_u = float("nan")
        if counters["evals"] == 0:
            last_u = run_eval()
        elif metric_rows:
            last_u = float(np.mean([r["utility"] for r in metric_rows
                                    if r["episode"] == metric_rows[-1]["episode"]]))

        from tqdm import tqdm

        bar = tqdm(total=pc.episodes, initial=min(counters["episodes"], pc.episodes), unit="ep",
                   file=sys.stderr, disable=not progress, dynamic_ncols=True)
        steps_this_session = 0
        while counters["episodes"] < pc.episodes:
            before = counters["episodes"]
            if isinstance(policy, IDMPolicy):
                # Nothing to learn: jump to the next evaluation point.
                counters["episodes"] = min(pc.episodes,
                                           (before // pc.eval_every + 1) * pc.eval_every)
            else:
                episodes, updates, steps = train_round(policy, env)
                counters["env_steps"] += steps
                steps_this_session += steps
                mean_up = {k: float(np.mean([u[k] for u in updates])) for k in updates[0]}
                for ep in episodes:
                    counters["episodes"] += 1
                    row = {"episode": counters["episodes"], "env_steps": counters["env_steps"],
                           **ep, **mean_up, "updates": len(updates)}
                    train_rows.append(row)
                    if writer is not None:
                        for k in ("return", "utility", "collided", "actor_loss", "value_loss",
                                  "clip_fraction", "entropy", "mean_std", *runs.DIAGNOSTICS):
                            if k in row:
                                writer.add_scalar(f"train/{k}", row[k], counters["episodes"])
            crossed = counters["episodes"] // pc.eval_every > before // pc.eval_every
            if crossed or counters["episodes"] >= pc.episodes:
                last_u = run_eval()
            elif counters["episodes"] // checkpoint_every > before // checkpoint_every:
                checkpoint("latest.pt")
            bar.update(min(counters["episodes"], pc.episodes) - min(before, pc.episodes))
            sps = steps_this_session / max(time.perf_counter() - t0, 1e-9)
            bar.set_postfix(test_U=f"{last_u:.3f}", steps_per_s=f"{sps:.0f}")
        bar.close()
        if writer is not None:
            writer.close()
            writer = None

        if counters["evals"] == 0:
            run_eval()
        checkpoint("final.pt")
        return write_summary(pc, policy, env, eval_env, path, metric_rows, counters, cfg,
                             steps_per_s_this_session=steps_this_session
                             / max(time.perf_counter() - t0, 1e-9))
    except BaseException as exc:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        if kept["episode"] is None:
            folder.rollback()  # nothing of the new run worth keeping: as it was before
        if isinstance(exc, KeyboardInterrupt):
            if kept["episode"] is None:
                what = ("stopped before the first checkpoint: nothing was kept"
                        + (" (the replaced run is back in place)" if overwrite else ""))
                raise Interrupted(what) from None
            # the signal may land between the checkpoint's rename and kept's update: name
            # the episode of the file that is actually on disk
            episode = _episode_on_disk(path / "checkpoints" / "latest.pt", kept["episode"])
            raise Interrupted(
                f"kept {path / 'checkpoints' / 'latest.pt'} (after {episode} training "
                f"episodes); resume with: {resume_command(pc, runs_dir)}") from None
        raise


def _episode_on_disk(latest: Path, fallback: int) -> int:
    """Training episodes recorded in the checkpoint file `latest` (fallback if unreadable)."""
    try:
        return int(checkpoints.load(latest)["counters"]["episodes"])
    except Exception:  # noqa: BLE001 - a message detail, never worth a second error
        return fallback


def _other_version(pc: ProtocolConfig, scenario: str, path: Path) -> ProtocolConfig:
    """The run's config on another version of its benchmark (same vehicles and agents, so
    the policy's inputs and outputs fit); a one-line ValueError for any other benchmark."""
    vid = benchmarks.resolve(scenario)
    own = benchmarks.VERSIONS[pc.scenario][0].name
    if benchmarks.VERSIONS[vid][0].name != own:
        raise ValueError(f"--scenario {scenario}: run {path} was trained on {pc.scenario}; "
                         f"a policy can only be driven on another version of {own}")
    return dataclasses.replace(pc, scenario=vid)


def load_run(run: str | Path, checkpoint: str = "final", num_envs: int = 1,
             backend: str | None = None, scenario: str | None = None, **env_kw: Any):
    """(pc, env, policy, checkpoint dict) of a run folder: its config, a fresh ``num_envs``
    env (on ``backend`` if given, else the run's; on benchmark version ``scenario`` if
    given, else the run's: another version of the same benchmark, e.g. a policy trained on
    figureeight1-v1 driven on figureeight1-v2; ``env_kw`` to make_vec_env), the policy with
    the checkpoint loaded."""
    path = Path(run)
    cfg_path = path / "config.yaml"
    if not cfg_path.is_file():
        raise FileNotFoundError(f"--run {path}: not a run folder (no config.yaml)")
    ck_path = path / "checkpoints" / f"{checkpoint}.pt"
    if not ck_path.is_file():
        raise FileNotFoundError(f"--run {path}: no checkpoint checkpoints/{checkpoint}.pt"
                                + (" (unfinished run: try --checkpoint latest)"
                                   if checkpoint == "final" else ""))
    try:
        pc, lc = configs_from_dict(runs.read_config(cfg_path))
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"--run {path}: config.yaml is not a run config ({exc})") from None
    except ValueError as exc:  # made on a benchmark version svmix no longer has
        raise ValueError(f"--run {path}: {exc}") from None
    if backend is not None:
        pc = dataclasses.replace(pc, backend=backend)
    if scenario is not None:
        pc = _other_version(pc, scenario, path)
    env = build_env(pc, num_envs, seed=None, **env_kw)
    policy = build_policy(pc, lc, env)
    ck = _load_checkpoint(ck_path)
    policy.load_checkpoint_state(ck["policy"])
    return pc, env, policy, ck


def evaluate_checkpoint(run: str | Path, episodes: int = 5, checkpoint: str = "final",
                        seed_index: int = 10_000, seed: int | None = None,
                        backend: str | None = None, stochastic: bool = False,
                        scenario: str | None = None) -> dict:
    """Re-evaluate a run's checkpoint on ``episodes`` fresh test episodes.

    The test env is seeded from (run seed, ``seed_index``), an index no training-time
    evaluation uses, so the numbers are fresh traffic but reproducible; ``seed`` seeds it
    directly instead. Actions are the means mu_i unless ``stochastic`` (sampled, as in
    training). ``backend`` evaluates on another simulator than the run's, ``scenario`` on
    another version of its benchmark.
    """
    path = Path(run)
    pc, env, policy, ck = load_run(path, checkpoint, episodes, backend, scenario)
    try:
        test_seed = eval_seed(pc.seed, seed_index) if seed is None else seed
        env.kernel.seed(test_seed)
        torch.manual_seed(test_seed)  # the sampled actions of --stochastic
        recs = evaluate(lambda obs: policy.act(obs, deterministic=not stochastic)[0], env)
    finally:
        env.close()
    u = np.array([r["utility"] for r in recs])
    who = run_lock.holder(path)
    return {"run_dir": str(path), "checkpoint": checkpoint,
            "being_written": run_lock.describe(who) if who is not None else None,
            "episodes_trained": ck["counters"]["episodes"], "episodes": recs,
            "backend": pc.backend, "seed": seed, "stochastic": stochastic,
            "utility_mean": float(u.mean()), "utility_std": float(u.std()),
            "collision_rate": float(np.mean([r["collided"] for r in recs])),
            "mean_speed": float(np.mean([r["mean_speed"] for r in recs])),
            "scenario": pc.scenario,
            **{k: float(np.mean([r[k] for r in recs]))
               for k in ("speed_term", "headway_penalty", "exited", "waiting_end")}}
