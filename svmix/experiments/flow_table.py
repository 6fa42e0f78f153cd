"""Flow's benchmark table (Vinitsky et al., CoRL 2018, Table 1) on the native simulator.

Each (benchmark, algo, seed) run trains a centralised policy (svmix.envs.central) with ARS,
ES or PPO for a fraction of Flow's budget (500 iterations x 50 rollouts), into its own
folder ``<runs-dir>/<benchmark>/<algo>/seed<k>/``:

    config.yaml    what the run is (benchmark, algo, seed, budget, plan, learner config)
    curve.csv      one row per iteration: env_steps, mean_speed (Flow's metric over the
                   iteration's rollouts), returns, collision rate, wall time
    checkpoint/    arrays.npz + state.json (plain arrays and JSON: the learner, its
                   Generator's state); written after every iteration, so a stopped run
                   resumes where it was and repeats the uninterrupted one
    summary.json   the final policy on 10 fresh test episodes beside the human (IDM) baseline
                   on the same episodes; written last: its presence marks the run finished

The table (table.md, table.csv) and the learning curves (curves.png) are built from the
summaries. Merge evaluations also report the outflow (vehicles per hour leaving the network)
and the mean speed with every vehicle still waiting to enter counted at 0.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

BENCHMARKS = ("figureeight0", "figureeight1", "figureeight2", "merge0", "merge1", "merge2")
#: the merges whose reward counts the vehicles waiting to enter (svmix.registry): not in
#: Flow's table; compared with Flow's numbers of the merge they vary
QUEUE_BENCHMARKS = ("merge0-queue-v1", "merge1-queue-v1", "merge2-queue-v1")
ALGOS = ("ars", "es", "ppo")
FLOW_ITERATIONS = 500
FLOW_ROLLOUTS = 50
EVAL_EPISODES = 10
#: test episodes of the SUMO cross-check (each benchmark's best policy on the SUMO backend)
SUMO_EPISODES = 5
#: traffic seed of the test episodes (every run, and the human baseline, sees the same ones;
#: training draws its seeds from the run's Generator)
EVAL_SEED = 20181029

#: Flow's Table 1 (mean speed, m/s): human, ARS, ES, TRPO, PPO, and its best/human ratio
FLOW_TABLE: dict[str, dict[str, float | None]] = {
    "figureeight0": {"human": 4.18, "ars": 7.31, "es": 6.87, "trpo": 8.26, "ppo": None,
                     "ratio": 1.98},
    "figureeight1": {"human": 4.18, "ars": 6.43, "es": None, "trpo": 5.61, "ppo": None,
                     "ratio": 1.54},
    "figureeight2": {"human": 4.18, "ars": 5.70, "es": 5.96, "trpo": 5.03, "ppo": None,
                     "ratio": 1.43},
    "merge0": {"human": 7.39, "ars": 11.3, "es": 13.31, "trpo": 14.95, "ppo": 13.66,
               "ratio": 2.02},
    "merge1": {"human": 7.39, "ars": 11.06, "es": 17.29, "trpo": 13.74, "ppo": 14.61,
               "ratio": 2.34},
    "merge2": {"human": 7.39, "ars": 11.5, "es": 17.36, "trpo": 14.14, "ppo": 14.54,
               "ratio": 2.35},
}

def flow_row(benchmark: str) -> dict[str, float | None]:
    """Flow's Table 1 row of a benchmark (a queue version: the merge it varies)."""
    from ..registry import family
    return FLOW_TABLE[family(benchmark).removesuffix("-queue")]


CSV_COLUMNS = ("benchmark", "algo", "seeds", "env_steps", "mean_speed", "human_mean_speed",
               "ratio", "flow_ratio", "sumo_mean_speed", "exited", "human_exited",
               "waiting_end", "human_waiting_end", "wall_s")


# -- parsing the command's values ---------------------------------------------------------
def parse_names(text: str, allowed: tuple[str, ...], what: str) -> list[str]:
    """'a,b' -> ['a', 'b'], each one of ``allowed`` (order kept, duplicates dropped)."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if not names:
        raise ValueError(f"--{what} is empty: give some of {','.join(allowed)}")
    bad = [n for n in names if n not in allowed]
    if bad:
        raise ValueError(f"--{what} {','.join(bad)} unknown: must be among "
                         f"{','.join(allowed)}")
    return list(dict.fromkeys(names))


def parse_budget(text: str) -> float:
    try:
        f = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"--budget {text!r} is not a number (a fraction of Flow's "
                         f"{FLOW_ITERATIONS} iterations x {FLOW_ROLLOUTS} rollouts, e.g. "
                         "0.05)") from None
    if not (math.isfinite(f) and 0 < f <= 1):
        raise ValueError(f"--budget {text} is invalid: must be a fraction in (0, 1]")
    return f


# -- the plan of a run --------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    iterations: int
    rollouts: int  #: episodes per iteration

    def env_steps(self, horizon: int) -> int:
        return self.iterations * self.rollouts * horizon


def plan_for(budget: float) -> Plan:
    """Flow's 500 iterations x 50 rollouts scaled by ``budget``: the iterations scale first;
    below one iteration, the rollouts of the single one (at least 2, an even number: the
    antithetic pairs of ARS and ES)."""
    total = FLOW_ITERATIONS * FLOW_ROLLOUTS * budget
    iterations = max(1, int(round(FLOW_ITERATIONS * budget)))
    rollouts = int(round(total / iterations))
    rollouts = min(FLOW_ROLLOUTS, max(2, rollouts + rollouts % 2))
    return Plan(iterations, rollouts)


def horizon_of(benchmark: str) -> int:
    from ..registry import get_scenario
    return get_scenario(benchmark).horizon_steps


def build_learner(algo: str, benchmark: str, seed: int, plan: Plan,
                  env_fn: Callable[[int], Any] | None = None):
    from ..envs.central import CentralVecEnv
    if env_fn is None:
        def env_fn(B, _b=benchmark):
            return CentralVecEnv(_b, B)
    half = plan.rollouts // 2
    if algo == "ars":
        from ..algos.ars import ARS, ARSConfig
        return ARS(env_fn, ARSConfig(directions=half, top_directions=max(1, half // 2)),
                   seed=seed)
    if algo == "es":
        from ..algos.es import ES, ESConfig
        return ES(env_fn, ESConfig(pairs=half), seed=seed)
    if algo == "ppo":
        import torch
        torch.set_num_threads(1)
        from ..algos.central_ppo import CentralPPO, CentralPPOConfig
        return CentralPPO(env_fn, CentralPPOConfig(rollouts=plan.rollouts), seed=seed)
    raise ValueError(f"algo={algo!r} is unknown: must be one of {','.join(ALGOS)}")


# -- checkpoints --------------------------------------------------------------------------
def save_checkpoint(folder: Path, learner, extra: dict[str, Any]) -> None:
    arrays, meta = learner.state()
    meta = {**meta, **extra}
    folder.mkdir(parents=True, exist_ok=True)
    tmp_a, tmp_m = folder / "arrays.tmp.npz", folder / "state.tmp.json"
    np.savez(tmp_a, **arrays)
    tmp_m.write_text(json.dumps(meta))
    os.replace(tmp_a, folder / "arrays.npz")
    os.replace(tmp_m, folder / "state.json")


def load_checkpoint(folder: Path, learner) -> dict[str, Any] | None:
    a, m = folder / "arrays.npz", folder / "state.json"
    if not (a.is_file() and m.is_file()):
        return None
    meta = json.loads(m.read_text())
    with np.load(a, allow_pickle=False) as arrays:
        learner.load(dict(arrays), meta)
    return meta


# -- evaluation ---------------------------------------------------------------------------
def evaluate(benchmark: str, act: Callable | None, episodes: int = EVAL_EPISODES,
             seed: int = EVAL_SEED, backend: str = "native") -> dict[str, Any]:
    """``episodes`` test episodes (one batched env, traffic seed ``seed``) with the policy
    ``act`` (None: every vehicle human, the IDM baseline): Flow's metric and, on the merge,
    exits, vehicles waiting at the end, outflow and the speed with waiting vehicles at 0.
    ``backend="sumo"``: the same on SUMO (one process per episode)."""
    from ..algos.blackbox import rollout
    from ..envs.central import CentralVecEnv
    env = CentralVecEnv(benchmark, episodes, backend=backend)
    try:
        r = rollout(env, act if act is not None else (lambda obs: None), seed, extras=True)
        sc = env.scenario
        out: dict[str, Any] = {
            "episodes": episodes, "seed": seed,
            "mean_speed": float(r["mean_speed"].mean()),
            "mean_speed_std": float(r["mean_speed"].std()),
            "mean_speed_episodes": r["mean_speed"].tolist(),
            "return_mean": float(r["ret"].mean()),
            "collision_rate": float(r["collided"].mean())}
        if env.relative:
            dur_h = r["steps"] * sc.dt_s / 3600.0
            out.update(exited=float(r["exited"].mean()),
                       waiting_end=float(r["waiting_end"].mean()),
                       outflow_vph=float(np.mean(r["exited"] / np.maximum(dur_h, 1e-9))),
                       speed_waiting_at_0=float(r["speed_wait0"].mean()))
        return out
    finally:
        env.close()


def human_baseline(runs_dir: Path, benchmark: str) -> dict[str, Any]:
    """The IDM baseline on the test episodes, cached in <runs-dir>/<benchmark>/human.json."""
    f = runs_dir / benchmark / "human.json"
    if f.is_file():
        h = json.loads(f.read_text())
        if h.get("seed") == EVAL_SEED and h.get("episodes") == EVAL_EPISODES:
            return h
    h = evaluate(benchmark, None)
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(json.dumps(h, indent=1))
    return h


# -- the SUMO cross-check ----------------------------------------------------------------
def best_run(runs_dir: Path, benchmark: str, algos, seeds) -> tuple[str, int, dict] | None:
    """(algo, seed, summary) of the finished run with the highest test speed."""
    best = None
    for a in algos:
        for s in seeds:
            f = run_dir(runs_dir, benchmark, a, s) / "summary.json"
            if f.is_file():
                sm = json.loads(f.read_text())
                if best is None or sm["mean_speed"] > best[2]["mean_speed"]:
                    best = (a, s, sm)
    return best


def _load_learner(folder: Path):
    import yaml
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    plan = Plan(int(cfg["iterations"]), int(cfg["rollouts_per_iteration"]))
    learner = build_learner(cfg["algo"], cfg["benchmark"], int(cfg["seed"]), plan)
    load_checkpoint(folder / "checkpoint", learner)
    return learner


def sumo_check(runs_dir: Path, benchmark: str, algos, seeds,
               episodes: int = SUMO_EPISODES) -> dict[str, Any] | None:
    """The benchmark's best policy (highest native test speed) and the human baseline on
    ``episodes`` SUMO test episodes, beside the native numbers; cached in
    <runs-dir>/<benchmark>/sumo.json (redone when the best run changes)."""
    runs_dir = Path(runs_dir)
    best = best_run(runs_dir, benchmark, algos, seeds)
    if best is None:
        return None
    algo, seed, sm = best
    f = runs_dir / benchmark / "sumo.json"
    if f.is_file():
        old = json.loads(f.read_text())
        if (old.get("algo"), old.get("seed"), old.get("episodes"),
                old.get("native_mean_speed")) == (algo, seed, episodes, sm["mean_speed"]):
            return old
    t0 = time.perf_counter()
    learner = _load_learner(run_dir(runs_dir, benchmark, algo, seed))
    try:
        ev = evaluate(benchmark, learner.act, episodes, EVAL_SEED, backend="sumo")
    finally:
        learner.close()
    human = evaluate(benchmark, None, episodes, EVAL_SEED, backend="sumo")
    out = {"benchmark": benchmark, "algo": algo, "seed": seed, "episodes": episodes,
           "seed_traffic": EVAL_SEED, "native_mean_speed": sm["mean_speed"],
           "native_human_mean_speed": sm["human_mean_speed"],
           "sumo_mean_speed": ev["mean_speed"], "sumo_human_mean_speed": human["mean_speed"],
           "eval": ev, "human": human, "wall_s": time.perf_counter() - t0}
    f.write_text(json.dumps(out, indent=1))
    return out


# -- one run ------------------------------------------------------------------------------
def run_dir(runs_dir: Path, benchmark: str, algo: str, seed: int) -> Path:
    return Path(runs_dir) / benchmark / algo / f"seed{seed}"


def run_config(benchmark: str, algo: str, seed: int, budget: float) -> dict[str, Any]:
    plan = plan_for(budget)
    return {"benchmark": benchmark, "algo": algo, "seed": seed, "budget": budget,
            "iterations": plan.iterations, "rollouts_per_iteration": plan.rollouts,
            "horizon": horizon_of(benchmark),
            "planned_env_steps": plan.env_steps(horizon_of(benchmark)),
            "eval_episodes": EVAL_EPISODES, "eval_seed": EVAL_SEED}


def run_status(folder: Path, cfg: dict[str, Any]) -> tuple[str, int]:
    """('done' | 'resume' | 'new', iterations done). A folder made for another budget is an
    error (one line), not silently mixed."""
    cf = folder / "config.yaml"
    if not cf.is_file():
        return "new", 0
    import yaml
    old = yaml.safe_load(cf.read_text()) or {}
    for key in ("benchmark", "algo", "seed", "budget", "iterations", "rollouts_per_iteration"):
        if old.get(key) != cfg[key]:
            raise ValueError(f"{folder} holds a run with {key}={old.get(key)!r}, not "
                             f"{cfg[key]!r}: use another --runs-dir")
    if (folder / "summary.json").is_file():
        return "done", cfg["iterations"]
    st = folder / "checkpoint" / "state.json"
    if st.is_file():
        return "resume", int(json.loads(st.read_text())["iteration"])
    return "new", 0


_CURVE = ("iteration", "env_steps", "mean_speed", "return_mean", "return_max",
          "collision_rate", "wall_s")


def train_run(runs_dir: Path, benchmark: str, algo: str, seed: int, budget: float,
              progress: Callable[[dict[str, Any]], None] | None = None,
              stop_after: int | None = None) -> dict[str, Any] | None:
    """Train (or resume) one run, then evaluate it; returns its summary (None if
    ``stop_after`` iterations stopped it early: the checkpoint stays for a resume)."""
    import yaml
    runs_dir = Path(runs_dir)
    folder = run_dir(runs_dir, benchmark, algo, seed)
    cfg = run_config(benchmark, algo, seed, budget)
    status, _ = run_status(folder, cfg)
    if status == "done":
        return json.loads((folder / "summary.json").read_text())
    plan = plan_for(budget)
    learner = build_learner(algo, benchmark, seed, plan)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        meta = load_checkpoint(folder / "checkpoint", learner) if status == "resume" else None
        wall_before = float(meta.get("wall_s", 0.0)) if meta else 0.0
        timing_before = meta.get("timing", {}) if meta else {}
        if meta is None:
            full = {**cfg, "learner": _learner_config(learner)}
            (folder / "config.yaml").write_text(yaml.safe_dump(full, sort_keys=False))
        rows = _read_curve(folder / "curve.csv", learner.iteration)
        t_start = time.perf_counter()
        done_here = 0
        while learner.iteration < plan.iterations:
            if stop_after is not None and done_here >= stop_after:
                return None
            row = learner.train_iteration()
            done_here += 1
            wall = wall_before + time.perf_counter() - t_start
            row["wall_s"] = wall
            rows.append({k: row[k] for k in _CURVE})
            _write_curve(folder / "curve.csv", rows)
            timing = {k: timing_before.get(k, 0.0) + v for k, v in learner.timing.items()}
            save_checkpoint(folder / "checkpoint", learner, {"wall_s": wall, "timing": timing})
            if progress is not None:
                progress({"benchmark": benchmark, "algo": algo, "seed": seed, **row,
                          "iterations": plan.iterations, "new_steps": row["env_steps"]})
        t_eval = time.perf_counter()
        ev = evaluate(benchmark, learner.act)
        human = human_baseline(runs_dir, benchmark)
        eval_s = time.perf_counter() - t_eval
        train_wall = wall_before + (t_eval - t_start)
        timing = {k: timing_before.get(k, 0.0) + v for k, v in learner.timing.items()}
        summary = {**cfg, "env_steps": learner.env_steps, "train_wall_s": train_wall,
                   "eval_wall_s": eval_s, "wall_s": train_wall + eval_s,
                   "timing_s": timing, "eval": ev, "human": human,
                   "mean_speed": ev["mean_speed"], "human_mean_speed": human["mean_speed"],
                   "ratio": ev["mean_speed"] / human["mean_speed"]
                   if human["mean_speed"] > 0 else None,
                   "final_train_mean_speed": rows[-1]["mean_speed"] if rows else None}
        tmp = folder / "summary.tmp.json"
        tmp.write_text(json.dumps(summary, indent=1))
        os.replace(tmp, folder / "summary.json")
        return summary
    finally:
        learner.close()


def _learner_config(learner) -> dict[str, Any]:
    _, meta = learner.state()
    return {"name": learner.name, **meta.get("config", {})}


def _read_curve(path: Path, upto: int) -> list[dict[str, Any]]:
    """The curve rows of iterations <= upto (rows past the checkpoint are redone)."""
    if not path.is_file() or upto == 0:
        return []
    with path.open() as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    for r in rows:
        r["iteration"], r["env_steps"] = int(r["iteration"]), int(r["env_steps"])
    return [r for r in rows if r["iteration"] <= upto]


def _write_curve(path: Path, rows: list[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=_CURVE)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


# -- the whole table ----------------------------------------------------------------------
def runs_of(benchmarks, algos, seeds) -> list[tuple[str, str, int]]:
    return [(b, a, s) for b in benchmarks for a in algos for s in seeds]


class Progress:
    """One line on stderr per iteration: runs done, env-steps/s, ETA of the whole table."""

    def __init__(self, total_steps: int, runs: int, stream=sys.stderr):
        self.total, self.runs, self.stream = total_steps, runs, stream
        self.done_steps = 0
        self.runs_done = 0
        self.t0 = time.perf_counter()
        self._last: dict[tuple, int] = {}

    def __call__(self, r: dict[str, Any]) -> None:
        key = (r["benchmark"], r["algo"], r["seed"])
        self.done_steps += r["env_steps"] - self._last.get(key, r.get("start_steps", 0))
        self._last[key] = r["env_steps"]
        el = time.perf_counter() - self.t0
        rate = self.done_steps / el if el > 0 else 0.0
        left = max(self.total - self.done_steps, 0)
        eta = left / rate if rate > 0 else float("nan")
        print(f"[{self.runs_done}/{self.runs} runs] {r['benchmark']} {r['algo']} seed "
              f"{r['seed']}: iteration {r['iteration']}/{r['iterations']}, speed "
              f"{r['mean_speed']:.2f} m/s, {rate:,.0f} env-steps/s, ETA {_fmt_s(eta)}",
              file=self.stream, flush=True)

    def start(self, key: tuple, steps: int) -> None:
        self._last[key] = steps

    def finished(self) -> None:
        self.runs_done += 1


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _worker(job):
    runs_dir, b, a, s, budget = job
    t = time.perf_counter()
    summary = train_run(Path(runs_dir), b, a, s, budget)
    return (b, a, s), summary, time.perf_counter() - t


def run_table(benchmarks, algos, seeds, budget: float, runs_dir: Path, out: Path,
              workers: int = 1, stream=sys.stderr, train: bool = True,
              sumo: bool = False) -> dict[str, Any]:
    """Train what is unfinished (unless not ``train``), run the SUMO cross-check if ``sumo``,
    then write table.md, table.csv and curves.png to ``out`` from the finished runs."""
    runs_dir, out = Path(runs_dir), Path(out)
    if not train:
        return _finish(runs_dir, out, benchmarks, algos, seeds, sumo, stream)
    jobs = runs_of(benchmarks, algos, seeds)
    total = 0
    pending = []
    prog = Progress(0, len(jobs), stream)
    for b, a, s in jobs:
        cfg = run_config(b, a, s, budget)
        st, it = run_status(run_dir(runs_dir, b, a, s), cfg)
        if st == "done":
            prog.finished()
            continue
        per_it = cfg["planned_env_steps"] // cfg["iterations"]
        total += cfg["planned_env_steps"] - it * per_it
        prog.start((b, a, s), it * per_it)
        pending.append((b, a, s))
    prog.total = total
    t0 = time.perf_counter()
    if workers <= 1 or len(pending) <= 1:
        for b, a, s in pending:
            train_run(runs_dir, b, a, s, budget, progress=prog)
            prog.finished()
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed
        import multiprocessing as mp
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
            futs = [ex.submit(_worker, (str(runs_dir), b, a, s, budget)) for b, a, s in pending]
            for f in as_completed(futs):
                (b, a, s), summary, dt = f.result()
                prog.finished()
                el = time.perf_counter() - t0
                print(f"[{prog.runs_done}/{prog.runs} runs] {b} {a} seed {s} finished in "
                      f"{dt:.0f} s: {summary['mean_speed']:.2f} m/s "
                      f"({summary['env_steps']:,} env steps); {el:.0f} s elapsed",
                      file=stream, flush=True)
    return _finish(runs_dir, out, benchmarks, algos, seeds, sumo, stream)


def _finish(runs_dir, out, benchmarks, algos, seeds, sumo, stream):
    if sumo:
        for b in benchmarks:
            t = time.perf_counter()
            r = sumo_check(runs_dir, b, algos, seeds)
            if r is not None:
                print(f"SUMO cross-check {b} ({r['algo']} seed {r['seed']}): "
                      f"{r['sumo_mean_speed']:.2f} m/s on SUMO, {r['native_mean_speed']:.2f} "
                      f"native; human {r['sumo_human_mean_speed']:.2f} / "
                      f"{r['native_human_mean_speed']:.2f} "
                      f"({time.perf_counter() - t:.0f} s)", file=stream, flush=True)
    return write_table(runs_dir, out, benchmarks, algos, seeds)


def collect(runs_dir: Path, benchmarks, algos, seeds) -> list[dict[str, Any]]:
    """One row per (benchmark, algo) over its finished seeds (table.csv's columns)."""
    rows = []
    for b in benchmarks:
        merge = b.startswith("merge")
        for a in algos:
            sums = []
            for s in seeds:
                f = run_dir(runs_dir, b, a, s) / "summary.json"
                if f.is_file():
                    sums.append(json.loads(f.read_text()))
            if not sums:
                continue
            mean = lambda key, src=None: float(np.mean([(x[src] if src else x)[key]  # noqa: E731
                                                         for x in sums]))
            ms, hs = mean("mean_speed"), mean("human_mean_speed")
            row = {"benchmark": b, "algo": a, "seeds": len(sums),
                   "env_steps": int(round(mean("env_steps"))),
                   "mean_speed": round(ms, 3), "human_mean_speed": round(hs, 3),
                   "ratio": round(ms / hs, 3) if hs > 0 else "",
                   "flow_ratio": flow_row(b)["ratio"], "sumo_mean_speed": "",
                   "exited": round(mean("exited", "eval"), 1) if merge else "",
                   "human_exited": round(mean("exited", "human"), 1) if merge else "",
                   "waiting_end": round(mean("waiting_end", "eval"), 1) if merge else "",
                   "human_waiting_end": round(mean("waiting_end", "human"), 1) if merge else "",
                   "wall_s": round(mean("wall_s"), 1)}
            row["_std"] = float(np.std([x["mean_speed"] for x in sums]))
            if merge:
                row["_outflow"] = mean("outflow_vph", "eval")
                row["_human_outflow"] = mean("outflow_vph", "human")
                row["_speed0"] = mean("speed_waiting_at_0", "eval")
                row["_human_speed0"] = mean("speed_waiting_at_0", "human")
            row["_collisions"] = mean("collision_rate", "eval")
            sf = runs_dir / b / "sumo.json"
            if sf.is_file():
                sumo = json.loads(sf.read_text())
                if sumo["algo"] == a and sumo["seed"] in seeds:
                    row["sumo_mean_speed"] = round(sumo["sumo_mean_speed"], 3)
                    row["_sumo"] = sumo
            rows.append(row)
    return rows


def write_table(runs_dir: Path, out: Path, benchmarks, algos, seeds) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    rows = collect(runs_dir, benchmarks, algos, seeds)
    with (out / "table.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (out / "table.md").write_text(table_markdown(rows, benchmarks))
    curves = plot_curves(runs_dir, out / "curves.png", benchmarks, algos, seeds)
    return {"rows": [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows],
            "table_md": str(out / "table.md"), "table_csv": str(out / "table.csv"),
            "curves_png": curves}


def _f(x, fmt="{:.2f}") -> str:
    return "–" if x is None or x == "" else fmt.format(x)


def exits_note(r: dict[str, Any]) -> str:
    """'fewer exits than human (-x%)' where a merge policy lets fewer vehicles through
    (more than 5 % fewer), marked as Flow's metric fooled where its speed beats the human's."""
    ex, hx = r.get("exited"), r.get("human_exited")
    if ex in (None, "") or not hx:
        return ""
    d = (ex - hx) / hx
    if d < -0.05:
        return (f"**fewer exits than human ({d:+.0%})**"
                + (": a speed above the human's with fewer vehicles let through (Flow's "
                   "metric fooled)" if r["mean_speed"] > r["human_mean_speed"] else ""))
    return f"exits {d:+.0%} vs human"


def table_markdown(rows: list[dict[str, Any]], benchmarks) -> str:
    by = {(r["benchmark"], r["algo"]): r for r in rows}
    lines = ["# Flow's benchmarks on the native simulator", "",
             "Mean speed of all vehicles over a test episode (m/s; Flow's metric), the mean "
             f"of the seeds' final policies, each on the same {EVAL_EPISODES} test episodes "
             "as the human (IDM) baseline. Flow's numbers: Vinitsky et al. (CoRL 2018), "
             "Table 1, 500 iterations x 50 rollouts on SUMO.", "",
             "| benchmark | Flow human | Flow ARS | Flow ES | Flow TRPO | Flow PPO | Flow best/human "
             "| human | ARS | ES | PPO | best/human | env steps (per run) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for b in benchmarks:
        fl = flow_row(b)
        ours = [by.get((b, a)) for a in ALGOS]
        if not any(ours):
            continue
        human = next(r["human_mean_speed"] for r in ours if r)
        cells = [_f(r["mean_speed"]) + (f" ± {r['_std']:.2f}" if r and r["seeds"] > 1 else "")
                 if r else "–" for r in ours]
        best = max((r["mean_speed"] for r in ours if r), default=None)
        steps = ", ".join(f"{a} {r['env_steps']:,}" for a, r in zip(ALGOS, ours) if r)
        lines.append(f"| {b} | {_f(fl['human'])} | {_f(fl['ars'])} | {_f(fl['es'])} | "
                     f"{_f(fl['trpo'])} | {_f(fl['ppo'])} | {_f(fl['ratio'])} | {_f(human)} | "
                     f"{' | '.join(cells)} | {_f(best / human if best and human else None)} | "
                     f"{steps} |")
    lines += ["", "Per row: the seeds' mean test speed against the human baseline, beside "
              "Flow's best/human ratio; on the merge the vehicles that left the network and "
              "those still waiting to enter at the end, per episode (human in brackets). "
              "Fewer exits than the humans' are marked: a speed above the human's with "
              "fewer exits comes from vehicles held out of the network, which Flow's metric "
              "does not see.", "",
              "| benchmark | algo | seeds | speed | human | ratio | Flow's ratio | exited "
              "(human) | waiting at the end (human) | note |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        merge = r["benchmark"].startswith("merge")
        lines.append(f"| {r['benchmark']} | {r['algo']} | {r['seeds']} | "
                     f"{_f(r['mean_speed'])} | {_f(r['human_mean_speed'])} | "
                     f"{_f(r['ratio'])} | {_f(r['flow_ratio'])} | "
                     + (f"{r['exited']} ({r['human_exited']}) | {r['waiting_end']} "
                        f"({r['human_waiting_end']}) | {exits_note(r)} |" if merge
                        else "– | – | |"))
    merge_rows = [r for r in rows if r["benchmark"].startswith("merge")]
    if merge_rows:
        lines += ["", "Merge, measures a policy cannot raise by holding vehicles out of the "
                  "network: the outflow (vehicles per hour leaving it) and the mean speed with "
                  "every vehicle still waiting to enter counted at 0; exits and waiting "
                  "vehicles per episode.", "",
                  "| benchmark | algo | outflow (veh/h) | human outflow | speed, waiting at 0 "
                  "| human | exited | human exited | waiting at the end | human waiting | "
                  "collision rate |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in merge_rows:
            lines.append(f"| {r['benchmark']} | {r['algo']} | {r['_outflow']:.0f} | "
                         f"{r['_human_outflow']:.0f} | {r['_speed0']:.2f} | "
                         f"{r['_human_speed0']:.2f} | {r['exited']} | {r['human_exited']} | "
                         f"{r['waiting_end']} | {r['human_waiting_end']} | "
                         f"{r['_collisions']:.2f} |")
    sumo_rows = [r for r in rows if "_sumo" in r]
    if sumo_rows:
        lines += ["", f"SUMO cross-check: each benchmark's best run (highest native test "
                  f"speed) and the human baseline on {SUMO_EPISODES} SUMO test episodes, "
                  f"beside the native {EVAL_EPISODES}.", "",
                  "| benchmark | run | native | SUMO | SUMO / native | native human | SUMO human "
                  "| SUMO ratio | SUMO exited (human) | SUMO waiting (human) |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in sumo_rows:
            sm = r["_sumo"]
            ev, hu = sm["eval"], sm["human"]
            ex = (f"{ev['exited']:.1f} ({hu['exited']:.1f}) | {ev['waiting_end']:.1f} "
                  f"({hu['waiting_end']:.1f})") if "exited" in ev else "– | –"
            lines.append(f"| {r['benchmark']} | {sm['algo']} seed {sm['seed']} | "
                         f"{sm['native_mean_speed']:.2f} | {sm['sumo_mean_speed']:.2f} | "
                         f"{sm['sumo_mean_speed'] / sm['native_mean_speed']:.2f} | "
                         f"{sm['native_human_mean_speed']:.2f} | "
                         f"{sm['sumo_human_mean_speed']:.2f} | "
                         f"{sm['sumo_mean_speed'] / sm['sumo_human_mean_speed']:.2f} | {ex} |")
    lines += ["", "| benchmark | algo | seeds | env steps | wall time per run (s) |",
              "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['benchmark']} | {r['algo']} | {r['seeds']} | {r['env_steps']:,} "
                     f"| {r['wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


def plot_curves(runs_dir: Path, path: Path, benchmarks, algos, seeds) -> str | None:
    """Speed vs env steps (log x), one panel per benchmark, a line per algo (mean over the
    seeds' curves), the human baseline dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = []
    for b in benchmarks:
        lines = {}
        for a in algos:
            curves = []
            for s in seeds:
                f = run_dir(runs_dir, b, a, s) / "curve.csv"
                if f.is_file():
                    c = _read_curve(f, 10 ** 12)
                    if c:
                        curves.append(c)
            if curves:
                n = min(len(c) for c in curves)
                x = np.mean([[r["env_steps"] for r in c[:n]] for c in curves], axis=0)
                y = np.mean([[r["mean_speed"] for r in c[:n]] for c in curves], axis=0)
                lines[a] = (x, y)
        if lines:
            panels.append((b, lines))
    if not panels:
        return None
    cols = min(3, len(panels))
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, (b, lines) in zip(axes.ravel(), panels):
        for a, (x, y) in lines.items():
            ax.plot(x, y, marker="." if len(x) < 30 else None, label=a)
        h = runs_dir / b / "human.json"
        if h.is_file():
            ax.axhline(json.loads(h.read_text())["mean_speed"], color="k", ls="--", lw=1,
                       label="human (test)")
        ax.set_xscale("log")
        ax.set_title(b)
        ax.set_xlabel("env steps")
        ax.set_ylabel("mean speed (m/s)")
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def dry_run_lines(benchmarks, algos, seeds, budget: float, runs_dir: Path) -> list[str]:
    plan = plan_for(budget)
    out = [f"budget {budget:g} of Flow's {FLOW_ITERATIONS} x {FLOW_ROLLOUTS}: "
           f"{plan.iterations} iteration(s) x {plan.rollouts} rollouts per run"]
    for b, a, s in runs_of(benchmarks, algos, seeds):
        cfg = run_config(b, a, s, budget)
        st, it = run_status(run_dir(runs_dir, b, a, s), cfg)
        out.append(f"{run_dir(runs_dir, b, a, s)}: {st}"
                   + (f" (at iteration {it}/{cfg['iterations']})" if st == "resume" else "")
                   + f", {cfg['planned_env_steps']:,} env steps")
    return out


__all__ = ["BENCHMARKS", "QUEUE_BENCHMARKS", "ALGOS", "FLOW_TABLE", "CSV_COLUMNS", "Plan", "plan_for",
           "parse_names", "parse_budget", "build_learner", "evaluate", "train_run",
           "run_table", "write_table", "collect", "dry_run_lines"]


def is_flow_run(folder: Path) -> bool:
    """A flow-table run folder (as opposed to a `svmix train` one)."""
    folder = Path(folder)
    return (folder / "checkpoint" / "state.json").is_file() and (folder / "curve.csv").is_file()


def evaluate_run(folder: Path, episodes: int = EVAL_EPISODES,
                 seed: int | None = None) -> dict[str, Any]:
    """A flow-table run's checkpointed policy on ``episodes`` test episodes (traffic seed
    ``seed``, default the table's), beside the human baseline on the same episodes."""
    import yaml
    folder = Path(folder)
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    plan = Plan(int(cfg["iterations"]), int(cfg["rollouts_per_iteration"]))
    learner = build_learner(cfg["algo"], cfg["benchmark"], int(cfg["seed"]), plan)
    try:
        meta = load_checkpoint(folder / "checkpoint", learner)
        seed = EVAL_SEED if seed is None else seed
        ev = evaluate(cfg["benchmark"], learner.act, episodes, seed)
        human = evaluate(cfg["benchmark"], None, episodes, seed)
    finally:
        learner.close()
    return {"run_dir": str(folder), "benchmark": cfg["benchmark"], "algo": cfg["algo"],
            "iteration": meta["iteration"], "iterations": cfg["iterations"],
            "env_steps": meta["env_steps"], "episodes": episodes, "seed": seed,
            "mean_speed": ev["mean_speed"], "human_mean_speed": human["mean_speed"],
            "eval": ev, "human": human}
