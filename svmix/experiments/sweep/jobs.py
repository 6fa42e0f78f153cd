"""One job of a sweep, run to completion: a `svmix train` process for one cell
(:func:`run_cell`) or a `svmix population` process for several (:func:`run_population_job`).

Both take and return plain data so that they run in a local thread or as a Ray task. Each
job decides from the run folders alone what to start (see :func:`cell_state`), retries a
failed attempt once and reports one result per cell. The live child processes are kept here
so that an interrupted sweep can stop them (:func:`stop_children`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

from .. import run_lock

#: a cell whose folder another live process is writing (its lock is held): not trained here
ELSEWHERE = "running elsewhere"


def cell_state(run_dir: Path) -> str:
    """'final' | 'partial' (resumable) | 'stale' (files, no checkpoint) | 'new'."""
    ck = run_dir / "checkpoints"
    if (ck / "final.pt").is_file():
        return "final"
    if (ck / "latest.pt").is_file():
        return "partial"
    if run_dir.is_dir() and any(not _bookkeeping(p.name) for p in run_dir.iterdir()):
        return "stale"
    return "new"


def _bookkeeping(name: str) -> bool:
    """The writer's lock file and temporary files: not part of a run."""
    return name == run_lock.LOCK_NAME or (name.startswith(".") and name.endswith(".tmp"))


def elsewhere(run_dir: Path, log: Path | None = None, since: int = 0) -> str | None:
    """Who else writes the run folder now (one phrase), or None. With ``log``, a trainer
    that was refused the folder's lock (its words in the log after offset ``since``) counts
    too, even if the other writer has let go since."""
    who = run_lock.holder(run_dir)
    if who is not None:
        return run_lock.describe(who)
    if log is not None:
        try:
            with open(log, "rb") as f:
                f.seek(since)
                text = f.read().decode(errors="replace")
        except OSError:
            return None
        needle = f"{run_dir} {run_lock.IN_USE_PHRASE}"
        for line in text.splitlines():
            if needle in line:
                return line.split(f"{run_lock.IN_USE_PHRASE}: ", 1)[-1].split(";")[0]
    return None


def _log_size(log: Path) -> int:
    try:
        return log.stat().st_size
    except OSError:
        return 0


# Live child processes, so that an interrupted sweep can stop them (threads cannot be killed).
_LIVE: set[subprocess.Popen] = set()
_LIVE_LOCK = threading.Lock()
_STOP = threading.Event()


def run_cell(spec_dict: dict[str, Any], run_dir: str, trainer_argv_by_state: dict[str, list[str]],
             log_path: str, env: dict[str, str] | None, retries: int = 1,
             timeout_s: float | None = None) -> dict[str, Any]:
    """Run one cell to completion (up to 1 + retries attempts); returns a result dict.

    Plain data in and out so that the same function runs in a local thread and as a Ray task.
    `trainer_argv_by_state` maps a cell state ('partial', 'stale', 'new') to the full argv.
    """
    rd = Path(run_dir)
    log = Path(log_path)
    log.parent.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"key": spec_dict["key"], "run_dir": run_dir, "attempts": 0,
                              "modes": [], "status": "failed", "error": None, "wall_s": 0.0}
    t0 = time.monotonic()
    for attempt in range(1 + retries):
        if _STOP.is_set():
            result["status"], result["error"] = "interrupted", "sweep stopped"
            break
        state = cell_state(rd)
        if state == "final":
            result["status"] = "done"
            break
        who = elsewhere(rd)
        if who is not None:  # another sweep (or a user) trains it: not twice
            result["status"], result["error"] = ELSEWHERE, who
            break
        argv = trainer_argv_by_state[state]
        result["attempts"] += 1
        result["modes"].append({"partial": "resume", "stale": "overwrite"}.get(state, "fresh"))
        since = _log_size(log)
        rc, err = _attempt(argv, log, env, timeout_s, attempt)
        if cell_state(rd) != "final" and rc != 0:
            who = elsewhere(rd, log, since)
            if who is not None:
                result["status"], result["error"] = ELSEWHERE, who
                break
        if cell_state(rd) == "final":
            # final.pt is the contract's "finished" (the next sweep would skip this run), so
            # a trainer that fails after writing it is done, with the exit code noted.
            result["status"], result["error"] = "done", None
            if rc != 0:
                result["warning"] = f"exit {rc} after checkpoints/final.pt was written"
            break
        result["error"] = err or (f"exit {rc}" if rc != 0 else
                                  "trainer exited 0 without checkpoints/final.pt")
        if _STOP.is_set():
            result["status"] = "interrupted"
            break
    result["wall_s"] = round(time.monotonic() - t0, 3)
    if result["status"] == "failed":
        result["log_tail"] = _tail(log)
    return result


def member_status(run_dir: Path) -> tuple[str, str | None]:
    """('done', None) | ('failed', reason) | ('unfinished', None), from the folder alone."""
    if (run_dir / "checkpoints" / "final.pt").is_file():
        return "done", None
    failed = run_dir / "failed.json"
    if failed.is_file():
        try:
            reason = json.loads(failed.read_text()).get("reason")
        except (OSError, ValueError, AttributeError):
            reason = None
        return "failed", f"member stopped: {reason or 'see failed.json'}"
    return "unfinished", None


def _mtime(path: Path) -> int | None:
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return None


def run_population_job(cells: list[dict[str, Any]], pop_cmd: list[str], members_path: str,
                       log_path: str, env: dict[str, str] | None, retries: int = 1,
                       timeout_s: float | None = None) -> list[dict[str, Any]]:
    """Run the cells of one population job (`svmix population --members FILE`) to completion;
    returns one result per cell, in the format of :func:`run_cell`.

    `cells`: [{"key", "run_dir", "argv": {state: member train args}}]. Each attempt writes the
    members file from the folders' states (finished members left out, unfinished ones
    resumed), so a retry after a crash or a kill continues every member where its last
    checkpoint is. A member that stopped itself during this job (failed.json: its numbers
    went non-finite) is not retried: it would fail the same way. Plain data in and out, as
    for run_cell, so that it runs in a thread or as a Ray task."""
    log = Path(log_path)
    log.parent.mkdir(parents=True, exist_ok=True)
    mfile = Path(members_path)
    mfile.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    res = {c["key"]: {"key": c["key"], "run_dir": c["run_dir"], "attempts": 0, "modes": [],
                      "status": "failed", "error": None, "wall_s": 0.0,
                      "job": mfile.stem, "job_size": len(cells)} for c in cells}
    stopped: set[str] = set()   # members that wrote failed.json in this job
    away: dict[str, str] = {}   # members another process writes: left to it
    err = None
    for attempt in range(1 + retries):
        if _STOP.is_set():
            break
        todo, argvs = [], []
        for c in cells:
            rd = Path(c["run_dir"])
            state = cell_state(rd)
            if state == "final" or c["key"] in stopped:
                continue
            who = elsewhere(rd)
            if who is not None:
                away[c["key"]] = who
                continue
            away.pop(c["key"], None)
            todo.append(c)
            argvs.append(c["argv"][state])
            r = res[c["key"]]
            r["attempts"] += 1
            r["modes"].append({"partial": "resume", "stale": "overwrite"}.get(state, "fresh"))
        if not todo:
            break
        mfile.write_text(json.dumps({"members": argvs}, indent=1))
        before = {c["key"]: _mtime(Path(c["run_dir"]) / "failed.json") for c in todo}
        since = _log_size(log)
        rc, err = _attempt([*pop_cmd, "--members", str(mfile)], log, env, timeout_s, attempt)
        err = err or (f"population exit {rc}" if rc != 0 else None)
        for c in todo:
            if cell_state(Path(c["run_dir"])) != "final":
                who = elsewhere(Path(c["run_dir"]), log, since)
                if who is not None:
                    away[c["key"]] = who
        for c in todo:
            now = _mtime(Path(c["run_dir"]) / "failed.json")
            if now is not None and now != before[c["key"]]:
                stopped.add(c["key"])
        if all(cell_state(Path(c["run_dir"])) == "final" or c["key"] in away for c in todo):
            break
    wall = round(time.monotonic() - t0, 3)
    tail = None
    for c in cells:
        r = res[c["key"]]
        r["wall_s"] = wall
        status, reason = member_status(Path(c["run_dir"]))
        if status == "done":
            r["status"], r["error"] = "done", None
        elif c["key"] in away:
            r["status"], r["error"] = ELSEWHERE, away[c["key"]]
        elif _STOP.is_set():
            r["status"], r["error"] = "interrupted", "sweep stopped"
        elif status == "failed" and c["key"] in stopped:  # not a failed.json of an old sweep
            r["status"], r["error"] = "failed", reason
        else:
            r["status"] = "failed"
            r["error"] = err or "population exited 0 without this member's checkpoints/final.pt"
            tail = _tail(log) if tail is None else tail
            r["log_tail"] = tail
    return [res[c["key"]] for c in cells]


def run_cell_job(*args) -> list[dict[str, Any]]:
    """run_cell as a job: a list of one result (every job returns a list)."""
    return [run_cell(*args)]


def _attempt(argv: list[str], log: Path, env: dict[str, str] | None,
             timeout_s: float | None, attempt: int) -> tuple[int, str | None]:
    with open(log, "a") as fh:
        fh.write(f"\n=== attempt {attempt + 1} {time.strftime('%Y-%m-%dT%H:%M:%S')}: "
                 f"{' '.join(argv)}\n")
        fh.flush()
        try:
            # Own session: the sweep decides when its children stop (see stop_children),
            # and a terminal's Ctrl-C reaches them only through it.
            proc = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                    start_new_session=True)
        except OSError as exc:
            fh.write(f"cannot start trainer: {exc}\n")
            return 127, f"cannot start trainer: {exc}"
        with _LIVE_LOCK:
            _LIVE.add(proc)
        try:
            rc = proc.wait(timeout=timeout_s)
            return rc, None
        except subprocess.TimeoutExpired:
            _stop_proc(proc)
            return -1, f"timed out after {timeout_s:g} s"
        finally:
            if proc.poll() is None:  # an exception (Ray cancel) while waiting
                _stop_proc(proc)
            with _LIVE_LOCK:
                _LIVE.discard(proc)


def _stop_proc(proc: subprocess.Popen, grace_s: float = 10.0) -> None:
    """SIGINT first (a trainer treats it like Ctrl-C and may save latest.pt), then SIGKILL."""
    for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGKILL, 5.0)):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        try:
            proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            pass


def stop_children() -> None:
    _STOP.set()
    with _LIVE_LOCK:
        procs = list(_LIVE)
    threads = [threading.Thread(target=_stop_proc, args=(p,)) for p in procs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def _tail(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""
