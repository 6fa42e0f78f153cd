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
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..algos.idm import IDMPolicy
from ..algos.rollout import evaluate, train_round
from ..algos import registry
from ..algos.vd_config import VDPPOConfig
from .. import registry as benchmarks
from . import checkpoints, run_lock, runs
from .config import (ALGOS, ProtocolConfig, build_env, build_policy, configs_from_dict,
                     eval_seed, resolved_config, run_tests)
from .run_files import (Interrupted, _load_checkpoint, _rng_state, _say,
                        _set_rng_state, _take_lock, read_resume_point, record_provenance,
                        resume_command, write_run_files, write_summary)

__all__ = ["ALGOS", "ProtocolConfig", "build_env", "build_policy", "eval_seed", "run_tests",
           "train", "load_run", "evaluate_checkpoint", "Interrupted"]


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
