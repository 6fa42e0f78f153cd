"""A run folder as the training drivers write it: its writer lock, the resume point read
back from it, its provenance, its CSVs and checkpoints, its summary (shared by the solo
driver, :mod:`.protocol`, and populations, :mod:`.population`)."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..algos import registry
from . import checkpoints, provenance, run_lock, runs
from .config import ProtocolConfig, configs_from_dict, idm_reference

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
