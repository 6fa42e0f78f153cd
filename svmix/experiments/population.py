"""The paper's protocol for a population: S runs trained together, one run folder each.

:func:`train_population` is :func:`svmix.experiments.protocol.train` for several
(ProtocolConfig, LearnerConfig) members at once. Members are grouped by shape
(:func:`group_members`); each group is one :class:`~svmix.algos.population.PopulationLearner`
whose members step in lock-step rounds (:mod:`svmix.algos.population.rollout`). Every member
writes the ordinary run folder ``<runs>/<scenario>/<algo>/seed<k>/`` (config.yaml with a
``population`` entry, metrics.csv, train.csv, checkpoints in the solo format, curve.png,
summary.json), so ``report``, ``eval`` and ``--resume`` (solo or population) read it as any
run. A member whose parameters or losses stop being finite is stopped and marked
(``failed.json`` beside its last good checkpoint); the others go on.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..algos import registry
from ..algos.population import PopulationLearner, population_evaluate, population_round
from ..algos.population.learner import shape_key
from . import checkpoints, provenance, run_lock, runs
from .config import ProtocolConfig, build_env, build_policy, eval_seed, resolved_config
from .run_files import (Interrupted, _take_lock, read_resume_point, record_provenance,
                        write_run_files, write_summary)

__all__ = ["MemberSpec", "build_member", "group_members", "train_population", "MemberFailed",
           "LOCKED_ELSEWHERE"]

#: the summary key of a member left out because another process writes its folder
LOCKED_ELSEWHERE = "running_elsewhere"

_PROTOCOL_SHAPE = ("scenario", "algo", "num_envs", "test_episodes", "horizon", "backend")


@dataclasses.dataclass(frozen=True)
class MemberSpec:
    """One member: its configs, the root of its run folder, and how to start it (a fresh
    run, ``resume`` from its latest checkpoint, or ``overwrite`` an old run)."""

    pc: ProtocolConfig
    lc: Any
    runs_dir: str | Path = "runs"
    resume: bool = False
    overwrite: bool = False
    #: with resume: train to this many episodes (None: the run's own count)
    resume_episodes: int | None = None


class MemberFailed(RuntimeError):
    """A member's numbers stopped being finite."""


def build_member(pc: ProtocolConfig, lc) -> tuple[Any, Any, Any, torch.Generator]:
    """(env, learner config, solo learner, generator) of a member, seeded and built exactly
    as protocol.train builds the solo run of ``pc.seed``: the generator holds the torch
    stream the solo run continues with once its learner is built."""
    torch.manual_seed(pc.seed)
    np.random.seed(pc.seed % 2**32)
    env = build_env(pc, pc.num_envs, seed=pc.seed)
    lc = dataclasses.replace(registry.as_learner_config(lc), algo=pc.algo,
                             action_low=float(env.scenario.rl_accel_min_mps2),
                             action_high=float(env.scenario.rl_accel_max_mps2))
    policy = build_policy(pc, lc, env)
    gen = torch.Generator()
    gen.set_state(torch.get_rng_state())
    return env, lc, policy, gen


def group_members(specs: list[tuple[ProtocolConfig, Any]]) -> list[list[int]]:
    """Indices of ``specs`` grouped so that each group can share one population: the same
    scenario and scenario overrides, algo, env width, test episodes, horizon, and every
    learner setting that fixes a shape or the update's control flow (``shape_key``; learning
    rates, clip, entropy coefficient and the SGNN's p may differ). Order is kept within and
    across groups."""
    groups: dict[tuple, list[int]] = {}
    for i, (pc, lc) in enumerate(specs):
        key = (tuple(getattr(pc, f) for f in _PROTOCOL_SHAPE),
               tuple(sorted((k, repr(v)) for k, v in pc.scenario_overrides.items())),
               shape_key(registry.as_learner_config(lc)) if pc.algo != "idm" else ())
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class _Member:
    """One member's run: its envs, folder, rows, counters and checkpoints."""

    def __init__(self, pc: ProtocolConfig, lc, runs_dir, resume: bool, overwrite: bool,
                 argv, resume_episodes: int | None = None,
                 keep_checkpoints: int = checkpoints.DEFAULT_KEEP) -> None:
        self.path = runs.run_dir(runs_dir, pc.scenario, pc.algo, pc.seed)
        self.keep = keep_checkpoints
        self.lock = None
        runs.check_writable_dir(runs_dir, "--runs-dir")
        self.lock, self.state = _take_lock(self.path, overwrite, resume, argv)
        try:
            self._init_locked(pc, lc, resume, argv, resume_episodes)
        except BaseException:
            self.release()
            raise

    def release(self) -> None:
        """Let go of the folder's lock (removing a folder it created that stayed empty)."""
        if self.lock is not None:
            self.lock.release(cleanup=True)
            self.lock = None

    def _init_locked(self, pc, lc, resume, argv, resume_episodes) -> None:
        self.ck = None
        self.old_cfg: dict = {}
        self.finished_summary = None
        self.resume = resume
        if resume:
            point = read_resume_point(self.path, self.state, resume_episodes)
            pc, lc, self.old_cfg, self.ck = point.pc, point.lc, point.old_cfg, point.ck
            self.finished_summary = point.finished_summary
        lc = registry.as_learner_config(lc)
        if lc.algo != pc.algo:
            lc = dataclasses.replace(lc, algo=pc.algo)
        self.pc, self.lc, self.argv = pc, lc, argv

    def build(self) -> tuple[Any, torch.Generator]:
        """Envs and the solo learner, seeded as protocol.train seeds a solo run; returns
        (solo learner, the generator that carries its torch stream from here on)."""
        self.env, self.lc, policy, gen = build_member(self.pc, self.lc)
        self.np_state = np.random.get_state()
        self.eval_env = build_env(self.pc, self.pc.test_episodes, seed=None)
        return policy, gen

    def open(self, policy, population: dict) -> None:
        """Write config.yaml and take over the folder (nothing is touched before)."""
        cfg = resolved_config(self.pc, self.lc, self.env, policy)
        record_provenance(cfg, self.resume, self.old_cfg, self.ck, self.argv)
        cfg["population"] = population
        self.cfg = cfg
        self.folder = runs.RunFolder(self.path, created=self.lock.created_folder)
        if not self.resume:
            self.folder.begin(replace=self.state != "absent")
        runs.write_config(self.path / "config.yaml", cfg)
        self.counters = {"episodes": 0, "env_steps": 0, "evals": 0, "wall_s": 0.0}
        self.metric_rows: list[dict] = []
        self.train_rows: list[dict] = []
        self.kept = None if self.ck is None else int(self.ck["counters"]["episodes"])
        self.failed: str | None = None
        self.t0 = time.perf_counter()
        self.wall_before = 0.0

    def restore(self, L: PopulationLearner, k: int) -> None:
        ck = self.ck
        L.load_member(k, ck["policy"])
        L.generators[k].set_state(ck["rng"]["torch"])
        self.np_state = checkpoints.numpy_state_from_plain(ck["rng"]["numpy"])
        self.env.kernel.rng.bit_generator.state = ck["rng"]["env"]
        self.counters = dict(ck["counters"])
        self.wall_before = self.counters["wall_s"]
        self.metric_rows, self.train_rows = ck["metric_rows"], ck["train_rows"]

    def checkpoint(self, L: PopulationLearner, k: int, name: str) -> None:
        self.counters["wall_s"] = self.wall_before + time.perf_counter() - self.t0
        rng = {"torch": L.generators[k].get_state(),
               "numpy": checkpoints.numpy_state_to_plain(self.np_state),
               "env": checkpoints.plain(self.env.kernel.rng.bit_generator.state)}
        write_run_files(self.path, name, L.member(k), rng, self.counters, self.metric_rows,
                        self.train_rows, self.cfg, self.keep)
        if name == "latest.pt":
            self.kept = self.counters["episodes"]
            self.folder.commit()

    def record_eval(self, recs: list[dict]) -> None:
        for i, r in enumerate(recs):
            self.metric_rows.append({"episode": self.counters["episodes"], "test_index": i, **r})
        self.counters["evals"] += 1

    def record_round(self, episodes, updates, steps) -> None:
        self.counters["env_steps"] += steps
        mean_up = {k: float(np.mean([u[k] for u in updates])) for k in updates[0]}
        for ep in episodes:
            self.counters["episodes"] += 1
            self.train_rows.append({"episode": self.counters["episodes"],
                                    "env_steps": self.counters["env_steps"], **ep, **mean_up,
                                    "updates": len(updates)})

    def fail(self, reason: str) -> None:
        self.failed = reason
        runs.write_json(self.path / "failed.json",
                        {"reason": reason, "episodes_trained": self.counters["episodes"],
                         "last_checkpoint_episode": self.kept, "at_utc": provenance.now()})
        _say(f"member {self.path} stopped: {reason}; its last good checkpoint is kept "
             f"(episode {self.kept}); the other members go on")

    def finish(self, L: PopulationLearner, k: int) -> dict:
        self.checkpoint(L, k, "final.pt")
        return write_summary(self.pc, L.member(k), self.env, self.eval_env, self.path,
                             self.metric_rows, self.counters, self.cfg,
                             population=self.cfg["population"])

    def close(self) -> None:
        for e in (getattr(self, "env", None), getattr(self, "eval_env", None)):
            if e is not None:
                e.close()
        self.release()


def _bad_logs(updates: list[dict]) -> str | None:
    for u in updates:
        for key in ("actor_loss", "value_loss"):
            if key in u and not np.isfinite(u[key]):
                return f"{key} is {u[key]}"
    return None


def train_population(specs: list, runs_dir: str | Path = "runs", resume: bool = False,
                     overwrite: bool = False, progress: bool = True, checkpoint_every: int = 1,
                     argv: list[str] | None = None, population_size: int | None = None,
                     keep_checkpoints: int = checkpoints.DEFAULT_KEEP) -> list[dict]:
    """Train every member of ``specs`` (:class:`MemberSpec`, or (ProtocolConfig,
    LearnerConfig) pairs that take ``runs_dir``, ``resume`` and ``overwrite`` from the
    arguments; native backend, learner algos) as populations of at most
    ``population_size`` members (a whole shape group at once if None); returns one summary
    per spec, in order (a failed member's is ``{"run_dir", "failed": reason}``).

    Every member's inputs and folder are checked before any folder is touched (the rules of
    a solo start: a run that exists needs resume or overwrite), and each member holds its
    folder's writer lock while it trains. A member whose folder another process is writing
    is left out with a message; its summary is ``{"run_dir", "running_elsewhere": who}``."""
    specs = [s if isinstance(s, MemberSpec) else MemberSpec(s[0], s[1], runs_dir, resume,
                                                               overwrite) for s in specs]
    if population_size is not None and (not isinstance(population_size, int)
                                        or population_size < 1):
        raise ValueError(f"population_size={population_size!r} is invalid: must be an "
                         "integer >= 1")
    if not isinstance(checkpoint_every, int) or checkpoint_every < 1:
        raise ValueError(f"checkpoint_every={checkpoint_every!r} is invalid: must be an "
                         "integer >= 1")
    for sp in specs:
        pc = sp.pc
        if pc.backend != "native":
            raise ValueError("population training runs on the native backend only (SUMO "
                             "allows one simulation per process); train SUMO runs solo")
        if pc.algo == "idm":
            raise ValueError("idm has no learner to batch; run it with svmix train --algo idm")
    seen: dict[Path, int] = {}
    for i, sp in enumerate(specs):
        path = runs.run_dir(sp.runs_dir, sp.pc.scenario, sp.pc.algo, sp.pc.seed)
        if path in seen:
            raise ValueError(f"specs {seen[path]} and {i} write the same run folder {path}")
        seen[path] = i
    if any(sp.resume and sp.overwrite for sp in specs):
        raise ValueError("resume and overwrite exclude each other")
    if not isinstance(keep_checkpoints, int) or keep_checkpoints < 1:
        raise ValueError(f"keep_checkpoints={keep_checkpoints!r} is invalid: must be an "
                         "integer >= 1")
    # Every member's folder is checked before any is touched (a refused start changes
    # nothing), then each one's lock is taken.
    for sp in specs:
        path = runs.run_dir(sp.runs_dir, sp.pc.scenario, sp.pc.algo, sp.pc.seed)
        if run_lock.holder(path) is None:
            runs.check_start(path, overwrite=sp.overwrite, resume=sp.resume)
    members: list[_Member | None] = []
    out: list[dict | None] = []
    try:
        for sp in specs:
            try:
                m = _Member(sp.pc, sp.lc, sp.runs_dir, sp.resume, sp.overwrite, argv,
                            sp.resume_episodes, keep_checkpoints)
            except run_lock.RunLocked as exc:
                _say(f"member left out of its population: {exc}")
                members.append(None)
                out.append({"run_dir": str(exc.path),
                            LOCKED_ELSEWHERE: run_lock.describe(exc.info)})
                continue
            members.append(m)
            out.append(m.finished_summary)
    except BaseException:
        for m in members:
            if m is not None:
                m.release()
        raise
    for m in members:
        if m is not None and m.finished_summary is not None:
            m.release()
            _say(f"run {m.path} is already finished; nothing was changed")
    todo = [i for i, m in enumerate(members) if m is not None and m.finished_summary is None]
    groups = group_members([(members[i].pc, members[i].lc) for i in todo])
    chunks = []
    for g in groups:
        g = [todo[j] for j in g]
        size = population_size or len(g)
        chunks += [g[a:a + size] for a in range(0, len(g), size)]
    try:
        for chunk in chunks:
            for i, s in zip(chunk, _train_chunk([members[i] for i in chunk], progress,
                                                checkpoint_every)):
                out[i] = s
    finally:
        for i in todo:
            members[i].release()
    return out  # type: ignore[return-value]


def _train_chunk(members: list[_Member], progress: bool, checkpoint_every: int
                 ) -> list[dict]:
    built = []
    try:
        built = [m.build() for m in members]
        L = PopulationLearner([b[0] for b in built], [b[1] for b in built])
        seeds = [m.pc.seed for m in members]
        for k, m in enumerate(members):
            m.open(L.solos[k], {"size": len(members), "index": k, "seeds": seeds})
            if m.ck is not None:
                m.restore(L, k)
        return _loop(L, members, progress, checkpoint_every)
    except BaseException as exc:
        for m in members:
            if getattr(m, "folder", None) is not None and m.kept is None:
                m.folder.rollback()
        if isinstance(exc, KeyboardInterrupt):
            kept = [f"{m.path} (episode {m.kept})" for m in members if m.kept is not None]
            raise Interrupted("population stopped; kept the latest checkpoints of "
                              + (", ".join(kept) if kept else "no member")
                              + "; resume with the same command and --resume") from None
        raise
    finally:
        for m in members:
            m.close()


def _loop(L: PopulationLearner, members: list[_Member], progress: bool, checkpoint_every: int
          ) -> list[dict]:
    from tqdm import tqdm

    S = len(members)
    envs = {k: m.env for k, m in enumerate(members)}
    eval_envs = {k: m.eval_env for k, m in enumerate(members)}

    def run_evals(ks: list[int]) -> None:
        for k in ks:
            m = members[k]
            m.eval_env.kernel.seed(eval_seed(m.pc.seed, m.counters["evals"]))
        recs = population_evaluate(L, eval_envs, ks)
        for k in ks:
            members[k].record_eval(recs[k])
            members[k].checkpoint(L, k, "latest.pt")

    run_evals([k for k, m in enumerate(members) if m.counters["evals"] == 0])
    total = sum(m.pc.episodes for m in members)
    done0 = sum(min(m.counters["episodes"], m.pc.episodes) for m in members)
    bar = tqdm(total=total, initial=done0, unit="ep", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)
    t0 = time.perf_counter()
    steps = 0
    try:
        while True:
            live = [k for k, m in enumerate(members)
                    if m.failed is None and m.counters["episodes"] < m.pc.episodes]
            if not live:
                break
            before = {k: members[k].counters["episodes"] for k in live}
            res = population_round(L, envs, live)
            finite = L.finite()
            to_eval = []
            for k in live:
                m = members[k]
                episodes, updates, st = res[k]
                steps += st
                bad = None if bool(finite[k]) else "parameters are not finite"
                bad = bad or _bad_logs(updates)
                if bad:
                    m.fail(bad)
                    continue
                m.record_round(episodes, updates, st)
                e0, e1 = before[k], m.counters["episodes"]
                if e1 // m.pc.eval_every > e0 // m.pc.eval_every or e1 >= m.pc.episodes:
                    to_eval.append(k)
                elif e1 // checkpoint_every > e0 // checkpoint_every:
                    m.checkpoint(L, k, "latest.pt")
            if to_eval:
                run_evals(to_eval)
            done = sum(min(m.counters["episodes"], m.pc.episodes) for m in members)
            bar.update(done - bar.n)
            finished = sum(m.counters["episodes"] >= m.pc.episodes or m.failed is not None
                           for m in members)
            bar.set_postfix(members_done=f"{finished}/{S}",
                            steps_per_s=f"{steps / max(time.perf_counter() - t0, 1e-9):.0f}")
    finally:
        bar.close()
    out = []
    for k, m in enumerate(members):
        if m.failed is not None:
            out.append({"run_dir": str(m.path), "failed": m.failed})
        else:
            out.append(m.finish(L, k))
    return out
