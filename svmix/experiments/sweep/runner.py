"""Run the cells of a sweep as `svmix train` / `svmix population` subprocesses, on local
workers or on Ray.

Why subprocesses: each cell is exactly the run a user gets from `svmix train` (or, packed
with cells that differ only in per-member fields, the member `svmix population` trains to
the same numbers; see sweep_pack.py), a crash or a leak in one job cannot take the others
down, and the trainer can change without the sweep changing. The commands that start a run
or a population are injectable (`trainer_cmd`, `population_cmd`), which is how the tests
drive the sweep with a tiny fake trainer.

State lives only in the run folders, so a sweep that is stopped and started again decides per
cell: `checkpoints/final.pt` present -> skip; `checkpoints/latest.pt` present -> `--resume`;
a folder with files but no checkpoint -> `--overwrite` (it died before its first save);
otherwise a fresh run; a folder whose writer lock another live process holds (another sweep,
a user's `svmix train`) -> skipped, shown as "running elsewhere", never trained twice. A
failed run is retried once (with the same rule, so a run that saved a
checkpoint before failing resumes) and then reported; it never stops the others. A
population job does the same per member (sweep_jobs.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from .grid import RunSpec
from .jobs import (_STOP, ELSEWHERE, cell_state, elsewhere, run_cell_job,
                         run_population_job, stop_children)
from .pack import Job, default_population, member_argv, pack
from .progress import Progress, RunWatcher

MANIFEST = "sweep-manifest.json"
SWEEP_DIR = "_sweep"          # logs and the last summary, next to the run folders
VARIANTS_DIR = "variants"     # hyperparameter cells when the trainer has no --run-name
DEFAULT_TRAINER = [sys.executable, "-m", "svmix.cli", "train"]
DEFAULT_POPULATION = [sys.executable, "-m", "svmix.cli", "population"]


@dataclass(frozen=True)
class Layout:
    """Where a cell's run folder is and which trainer flags put it there."""

    runs_dir: Path
    run_name_flag: bool  # the trainer accepts --run-name NAME (folder <scenario>/NAME/seed<k>)

    def run_dir(self, spec: RunSpec) -> Path:
        if not spec.params or self.run_name_flag:
            return self.runs_dir / spec.scenario / spec.run_name / f"seed{spec.seed}"
        return self.trainer_runs_dir(spec) / spec.scenario / spec.algo / f"seed{spec.seed}"

    def trainer_runs_dir(self, spec: RunSpec) -> Path:
        # Without --run-name two cells that differ only in a hyperparameter would share
        # <scenario>/<algo>/seed<k>; a runs dir of their own keeps them apart.
        if not spec.params or self.run_name_flag:
            return self.runs_dir
        return self.runs_dir / VARIANTS_DIR / spec.run_name


def trainer_supports(trainer_cmd: Sequence[str], flag: str, timeout_s: float = 60) -> bool:
    """Does `<trainer_cmd> --help` mention `flag`? False when the help cannot be run."""
    try:
        out = subprocess.run([*trainer_cmd, "--help"], capture_output=True, text=True,
                             timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return flag in (out.stdout + out.stderr)


def flag_args(params: dict[str, Any]) -> list[str]:
    """{'keep_prob': 0.5, 'tb': True, 'x': False} -> ['--keep-prob', '0.5', '--tb']: a True
    boolean is a bare switch, a False one is left out (the trainer's default)."""
    out: list[str] = []
    for k, v in params.items():
        flag = "--" + k.replace("_", "-")
        if v is True:
            out.append(flag)
        elif v is False or v is None:
            continue
        else:
            out += [flag, str(v)]
    return out


def train_argv(spec: RunSpec, layout: Layout, state: str) -> list[str]:
    args = ["--scenario", spec.scenario, "--algo", spec.algo, "--seed", str(spec.seed),
            "--episodes", str(spec.episodes), "--runs-dir", str(layout.trainer_runs_dir(spec))]
    if spec.params and layout.run_name_flag:
        args += ["--run-name", spec.run_name]
    args += flag_args(spec.hyperparameters())
    if state == "partial":
        args.append("--resume")
    elif state == "stale":
        args.append("--overwrite")
    return args


def write_manifest(runs_dir: Path, layout: Layout, cells: list[RunSpec],
                   note: str | None = None) -> Path:
    """Record what this sweep expects, merged with earlier sweeps into the same runs dir, so
    that the report can name runs that never produced a folder."""
    path = runs_dir / MANIFEST
    data: dict[str, Any] = {"version": 1, "runs": {}}
    if path.is_file():
        try:
            data = json.loads(path.read_text())
            data.setdefault("runs", {})
        except (OSError, json.JSONDecodeError):
            pass
    for c in cells:
        entry = c.to_dict()
        entry["path"] = layout.run_dir(c).relative_to(runs_dir).as_posix()
        if note:
            entry["note"] = note
        data["runs"][entry["path"]] = entry
    runs_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(path)  # atomic: a killed sweep never leaves half a manifest
    return path


@dataclass
class SweepOptions:
    runs_dir: Path
    workers: int = 0                    # 0: the number of cores
    trainer_cmd: list[str] = field(default_factory=lambda: list(DEFAULT_TRAINER))
    retries: int = 1
    run_timeout_s: float | None = None
    use_ray: bool = False
    ray_address: str | None = None
    note: str | None = None             # e.g. "reduced (--quick)"; copied into the manifest
    run_name_flag: bool | None = None   # None: ask `trainer --help`
    progress: bool = True
    dry_run: bool = False
    #: members per population job; None: spread the cells over the workers (at most 16);
    #: 1: one `svmix train` process per cell
    population: int | None = None
    #: the command that trains a members file; None: `svmix population` when the trainer is
    #: the default one, else no populations (a custom trainer has no population command)
    population_cmd: list[str] | None = None
    #: checkpoints each run keeps (--keep-checkpoints of train / population); None: theirs
    keep_checkpoints: int | None = None

    def process_flags(self) -> list[str]:
        """Options every trainer and population process of the sweep gets."""
        return ([] if self.keep_checkpoints is None
                else ["--keep-checkpoints", str(self.keep_checkpoints)])

    def resolved_population_cmd(self) -> list[str] | None:
        if self.population_cmd:
            return list(self.population_cmd)
        return list(DEFAULT_POPULATION) if self.trainer_cmd == DEFAULT_TRAINER else None


def plan(cells: list[RunSpec], opts: SweepOptions) -> tuple[Layout, list[dict[str, Any]]]:
    """Each cell with its run folder, state and the argv per state (nothing runs)."""
    flag = opts.run_name_flag
    if flag is None:
        flag = any(c.params for c in cells) and trainer_supports(opts.trainer_cmd, "--run-name")
    layout = Layout(Path(opts.runs_dir), bool(flag))
    rows = []
    for c in cells:
        rd = layout.run_dir(c)
        rows.append({"spec": c, "run_dir": rd, "state": cell_state(rd),
                     "argv": {s: [*opts.trainer_cmd, *train_argv(c, layout, s),
                                  *opts.process_flags()]
                              for s in ("partial", "stale", "new")},
                     "member_argv": {s: member_argv(train_argv(c, layout, s))
                                     for s in ("partial", "stale", "new")}})
    return layout, rows


def population_size(opts: SweepOptions, n_cells: int, workers: int) -> int:
    """The members per job this sweep uses (1 when there is no population command)."""
    if opts.population is not None and opts.population < 1:
        raise ValueError(f"--population must be >= 1, got {opts.population}")
    if opts.resolved_population_cmd() is None:
        return 1
    if opts.population is not None:
        return opts.population
    return default_population(n_cells, workers)


def plan_jobs(rows: list[dict[str, Any]], opts: SweepOptions, workers: int) -> list[Job]:
    """The jobs for the unfinished rows."""
    todo = [r for r in rows if r["state"] != "final"]
    return pack(todo, population_size(opts, len(todo), workers))


def _child_env(workers: int) -> dict[str, str]:
    env = dict(os.environ)
    # N workers each running torch with all cores would oversubscribe the CPU N-fold.
    threads = str(max(1, (os.cpu_count() or 1) // max(1, workers)))
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, threads)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def run_sweep(cells: list[RunSpec], opts: SweepOptions,
              on_result: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run every cell; returns the summary {'done','failed','skipped','interrupted','runs'}."""
    if not cells:
        raise ValueError("sweep: the grid has no cells")
    runs_dir = Path(opts.runs_dir)
    workers = opts.workers or (os.cpu_count() or 1)
    layout, rows = plan(cells, opts)
    busy = {}  # cells another live process writes now: left to it
    if not opts.dry_run:
        for r in rows:
            if r["state"] != "final":
                who = elsewhere(r["run_dir"])
                if who is not None:
                    busy[r["spec"].key] = who
    jobs = plan_jobs([r for r in rows if r["spec"].key not in busy], opts, workers)
    size = population_size(opts, sum(r["state"] != "final" for r in rows), workers)
    summary: dict[str, Any] = {"runs_dir": str(runs_dir), "total": len(rows),
                               "workers": workers, "backend": "ray" if opts.use_ray else "local",
                               "run_name_flag": layout.run_name_flag, "population": size,
                               "jobs": len(jobs), "runs": []}
    if opts.dry_run:
        job_of = {r["spec"].key: (i, j) for i, j in enumerate(jobs) for r in j.rows}
        summary["runs"] = []
        for r in rows:
            i, j = job_of.get(r["spec"].key, (None, None))
            argv = None
            if r["state"] != "final":
                argv = r["argv"][r["state"]] if not j.population else [
                    *opts.resolved_population_cmd(), *j.extra, "--no-progress", "--members",
                    f"<{j.name}.json>", "...", *r["member_argv"][r["state"]]]
            summary["runs"].append({"key": r["spec"].key, "run_dir": str(r["run_dir"]),
                                    "state": r["state"], "job": i,
                                    "members": len(j.rows) if j and j.population else 1,
                                    "argv": argv})
        return _count(summary)
    if opts.use_ray:
        _import_ray()  # fail before anything is written
    write_manifest(runs_dir, layout, cells, opts.note)
    logs = runs_dir / SWEEP_DIR / "logs"
    todo = [r for r in rows if r["state"] != "final"]
    prog = Progress(len(rows), workers=workers, enabled=opts.progress,
                    watcher=RunWatcher({str(r["run_dir"]): r["spec"].episodes for r in todo}))
    for r in rows:
        if r["state"] == "final" or r["spec"].key in busy:
            res = {"key": r["spec"].key, "run_dir": str(r["run_dir"]),
                   "status": "skipped" if r["state"] == "final" else ELSEWHERE,
                   "attempts": 0, "modes": [], "error": busy.get(r["spec"].key),
                   "wall_s": 0.0}
            summary["runs"].append(res)
            prog.update(res)
    env = _child_env(workers)
    pop_cmd = opts.resolved_population_cmd()
    calls = []
    for j in jobs:
        if j.population:
            members = [{"key": r["spec"].key, "run_dir": str(r["run_dir"]),
                        "argv": r["member_argv"]} for r in j.rows]
            cmd = [*pop_cmd, *j.extra, *opts.process_flags(), "--no-progress"]
            calls.append((run_population_job, (
                members, cmd, str(runs_dir / SWEEP_DIR / "members" / f"{j.name}.json"),
                str(logs / f"{j.name}.log"), env, opts.retries, opts.run_timeout_s)))
        else:
            r = j.rows[0]
            calls.append((run_cell_job, (
                r["spec"].to_dict(), str(r["run_dir"]), r["argv"],
                str(logs / (r["spec"].key.replace("/", "__") + ".log")), env, opts.retries,
                opts.run_timeout_s)))
    _STOP.clear()
    runner = _run_ray if opts.use_ray else _run_local
    try:
        for results in runner(calls, workers, opts.ray_address):
            for res in results:
                summary["runs"].append(res)
                prog.update(res)
                if on_result:
                    on_result(res)
    except KeyboardInterrupt:
        stop_children()
        summary["interrupted_by_user"] = True
    finally:
        prog.close()
    done_keys = {r["key"] for r in summary["runs"]}
    for r in todo:
        if r["spec"].key not in done_keys:
            # A population stopped mid-way may hold members that finished before the stop:
            # their folders say so.
            fin = cell_state(r["run_dir"]) == "final"
            summary["runs"].append({"key": r["spec"].key, "run_dir": str(r["run_dir"]),
                                    "status": "done" if fin else "interrupted",
                                    "attempts": 0, "modes": [],
                                    "error": None if fin else
                                    "sweep stopped before this run finished",
                                    "wall_s": 0.0})
    _count(summary)
    (runs_dir / SWEEP_DIR).mkdir(parents=True, exist_ok=True)
    (runs_dir / SWEEP_DIR / "last-summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def _count(summary: dict[str, Any]) -> dict[str, Any]:
    for k in ("done", "failed", "skipped", "interrupted"):
        summary[k] = sum(1 for r in summary["runs"] if r.get("status") == k)
    summary["running_elsewhere"] = sum(1 for r in summary["runs"]
                                       if r.get("status") == ELSEWHERE)
    if "state" in (summary["runs"][0] if summary["runs"] else {}):  # a dry run's plan
        for k, s in (("skipped", "final"), ("resume", "partial"), ("fresh", "new"),
                     ("overwrite", "stale")):
            summary[k] = sum(1 for r in summary["runs"] if r["state"] == s)
    return summary


def _run_local(jobs: list[tuple], workers: int, _address: str | None):
    """Threads that each wait on one trainer process: the work is in the processes. `jobs`:
    (function, args) pairs; each yields its list of results."""
    if not jobs:
        return
    pool = ThreadPoolExecutor(max_workers=min(workers, len(jobs)),
                              thread_name_prefix="svmix-sweep")
    try:
        pending = {pool.submit(fn, *a) for fn, a in jobs}
        while pending:
            # A timeout keeps the main thread responsive to Ctrl-C / SIGTERM.
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for f in finished:
                yield f.result()
    finally:
        _STOP.set()  # queued cells must not start once we leave (interrupt or error)
        pool.shutdown(wait=False, cancel_futures=True)


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise ValueError("--ray needs Ray: pip install 'svmix[ray]' (or pip install ray)"
                         ) from exc
    return ray


def _run_ray(jobs: list[tuple], workers: int, address: str | None):
    """One Ray task per job (1 CPU each); run folders must be on a filesystem every node
    sees, since the trainer writes them where it runs."""
    ray = _import_ray()
    if not ray.is_initialized():
        kw: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False}
        if address:
            kw["address"] = address
        else:
            kw["num_cpus"] = workers
            kw["include_dashboard"] = False
        ray.init(**kw)
    # Ray retries a task whose worker died (node lost); the job retries a failed run.
    tasks = {fn: ray.remote(num_cpus=1, max_retries=1)(fn) for fn in {fn for fn, _ in jobs}}
    refs = {tasks[fn].remote(*a): (fn, a) for fn, a in jobs}
    try:
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
            for ref in ready:
                fn, a = refs.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # the task itself crashed, not the trainer
                    cells = (a[0] if fn is run_population_job
                             else [{"key": a[0]["key"], "run_dir": a[1]}])
                    yield [{"key": c["key"], "run_dir": c["run_dir"], "status": "failed",
                            "attempts": 1, "modes": [], "wall_s": 0.0,
                            "error": f"ray task failed: {type(exc).__name__}: {exc}"}
                           for c in cells]
    finally:
        for ref in refs:
            ray.cancel(ref)


def format_summary(summary: dict[str, Any]) -> str:
    pop = summary.get("population", 1)
    lines = [f"sweep: {summary['total']} runs in {summary['runs_dir']} "
             f"({summary['backend']}, {summary['workers']} workers"
             + (f", {summary.get('jobs')} jobs of up to {pop} runs" if pop > 1 else "")
             + "): "
             f"{summary['done']} done, {summary['failed']} failed, "
             f"{summary['skipped']} skipped (already finished)"
             + (f", {summary['running_elsewhere']} running elsewhere (another process "
                "writes them; not trained here)" if summary.get("running_elsewhere") else "")
             + (f", {summary['interrupted']} interrupted" if summary["interrupted"] else "")]
    for r in summary["runs"]:
        if r["status"] in ("failed", "interrupted", ELSEWHERE):
            lines.append(f"  {r['status']}: {r['key']} after {r['attempts']} attempt(s): "
                         f"{r['error']}")
    if summary["failed"]:
        lines.append(f"  logs: {Path(summary['runs_dir']) / SWEEP_DIR / 'logs'}")
    return "\n".join(lines)
