"""Chaos test of the sweep: kill -9 the sweep or one of its workers at random moments, start
the same sweep command again after each kill, and check that the runs end equal to those of
an uninterrupted sweep. Then a failed checkpoint write (ENOSPC, as a full disk gives) and a
resume from the checkpoint before it.

    PYTHONPATH=. python benchmarks/chaos_sweep.py                 # 2 algos x 2 seeds x 12 ep, 20 kills
    PYTHONPATH=. python benchmarks/chaos_sweep.py --kills 5 --horizon 20 --episodes 6

Kill moments are drawn uniformly in [--min-delay, --max-delay] seconds after the sweep
command starts (--rng seeds them). The target is the sweep process or, when a run folder's
lock names a live worker (an `svmix train` / `svmix population` child, maybe orphaned by an
earlier kill of its sweep), that worker, at even odds. A killed sweep's workers go on by
themselves (they run in their own sessions); the next sweep leaves their runs to them
("running elsewhere"). At the end the script waits until no run folder is locked, runs the
sweep until every run is finished, and compares every run folder with the reference:
metrics.csv and train.csv byte for byte, final.pt tensor by tensor (policy, optimisers, RNG
states, counters other than wall time, the recorded rows).

Prints a summary and writes it as JSON with --json-out.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from svmix.registry import resolve  # noqa: E402  (run folders carry the versioned ID)


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"]
                                     if env.get("PYTHONPATH") else "")
    env.pop("SVMIX_FAULT_CHECKPOINT_ENOSPC_AT", None)
    return env


def sweep_argv(a, runs_dir: Path) -> list[str]:
    fix = ["--fix", f"test_episodes={a.test_episodes}", "--fix", f"eval_every={a.eval_every}",
           "--fix", "no_tensorboard=true"]
    if a.horizon:
        fix += ["--fix", f"horizon={a.horizon}"]
    return [sys.executable, "-m", "svmix", "sweep", "--scenarios", a.scenario, "--algos",
            a.algos, "--seeds", a.seeds, "--episodes", str(a.episodes), *fix, "--workers",
            str(a.workers), "--population", str(a.population), "--no-progress",
            "--runs-dir", str(runs_dir)]


def run_dirs(runs_dir: Path) -> list[Path]:
    return sorted(p.parent for p in runs_dir.rglob("config.yaml")
                  if "_sweep" not in p.parts and not any(q.startswith(".") for q in
                                                          p.relative_to(runs_dir).parts))


def lock_holders(runs_dir: Path) -> list[int]:
    from svmix.experiments import run_lock
    pids = []
    for lk in runs_dir.rglob(".lock"):
        who = run_lock.holder(lk.parent)
        if who and who.get("pid"):
            pids.append(int(who["pid"]))
    return sorted(set(pids))


def all_final(runs_dir: Path, expected: int) -> bool:
    fins = list(runs_dir.rglob("checkpoints/final.pt"))
    return len(fins) >= expected


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    try:  # a zombie child of ours is not alive
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


def _equal(a, b, path="") -> list[str]:
    import torch
    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        ok = (isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor)
              and a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b))
        return [] if ok else [path]
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path} (keys)"]
        return [d for k in a for d in _equal(a[k], b[k], f"{path}/{k}")]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return [f"{path} (length)"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _equal(x, y, f"{path}[{i}]")]
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return []
    return [] if a == b else [path]


def compare(ref: Path, other: Path) -> tuple[int, list[str]]:
    """(runs compared, differences)."""
    from svmix.experiments import checkpoints
    diffs, n = [], 0
    for r in run_dirs(ref):
        rel = r.relative_to(ref)
        o = other / rel
        n += 1
        for name in ("metrics.csv", "train.csv"):
            if not (o / name).is_file() or (o / name).read_bytes() != (r / name).read_bytes():
                diffs.append(f"{rel}/{name}")
        try:
            ca = checkpoints.load(r / "checkpoints" / "final.pt")
            cb = checkpoints.load(o / "checkpoints" / "final.pt")
        except Exception as exc:  # noqa: BLE001 - a report, not a crash
            diffs.append(f"{rel}/final.pt: {exc}")
            continue
        for ck in (ca, cb):
            ck["counters"].pop("wall_s", None)
            ck.pop("config", None)  # provenance: times, commands, the resume history
        diffs += [f"{rel}/final.pt{d}" for d in _equal(ca, cb)]
    return n, diffs


def chaos_round(a, rng, runs_dir: Path, expected: int, kills_left: int) -> dict:
    argv = sweep_argv(a, runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    log = open(runs_dir / "chaos-sweeps.log", "a")
    kills = {"sweep": 0, "worker": 0}
    starts = 0
    attempts = 0
    while sum(kills.values()) < kills_left and attempts < kills_left * 5:
        attempts += 1
        starts += 1
        proc = subprocess.Popen(argv, stdout=log, stderr=log, env=_env())
        delay = rng.uniform(a.min_delay, a.max_delay)
        t_end = time.monotonic() + delay
        while time.monotonic() < t_end and proc.poll() is None:
            time.sleep(0.05)
        workers = [p for p in lock_holders(runs_dir) if _alive(p)]
        target = "worker" if workers and rng.random() < 0.5 else "sweep"
        if target == "sweep" and proc.poll() is not None:
            target = "worker" if workers else None
        if target == "worker":
            pid = rng.choice(workers)
            try:
                os.kill(pid, signal.SIGKILL)
                kills["worker"] += 1
            except ProcessLookupError:
                pass
        elif target == "sweep":
            proc.send_signal(signal.SIGKILL)
            kills["sweep"] += 1
        if target is None and all_final(runs_dir, expected):
            break  # nothing left to kill: every run is finished
        if target == "worker":
            # the sweep notices, retries or gives up; either way it is killed or ends soon
            time.sleep(rng.uniform(0, a.max_delay / 2))
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
                kills["sweep"] += 1
        proc.wait()
    # The orphans of killed sweeps finish their runs; then the sweep finishes the rest.
    t0 = time.monotonic()
    while [p for p in lock_holders(runs_dir) if _alive(p)] and time.monotonic() - t0 < 1800:
        time.sleep(0.5)
    finals = 0
    while not all_final(runs_dir, expected) and finals < 5:
        finals += 1
        starts += 1
        subprocess.run(argv, stdout=log, stderr=log, env=_env())
    log.close()
    return {"kills": kills, "kills_total": sum(kills.values()), "sweep_starts": starts,
            "final_sweeps": finals}


def chaos(a, ref: Path, root: Path, expected: int) -> dict:
    """Rounds of chaos_round, each on a fresh runs dir, until --kills kills were dealt (the
    runs of a round may all finish before that); every round is compared with the
    reference."""
    rng = random.Random(a.rng)
    out = {"kills": {"sweep": 0, "worker": 0}, "sweep_starts": 0, "final_sweeps": 0,
           "rounds": 0, "runs_compared": 0, "differences": []}
    while (out["kills"]["sweep"] + out["kills"]["worker"] < a.kills
           and out["rounds"] < a.kills):
        out["rounds"] += 1
        d = root / f"round{out['rounds']}"
        left = a.kills - out["kills"]["sweep"] - out["kills"]["worker"]
        r = chaos_round(a, rng, d, expected, left)
        for k in ("sweep", "worker"):
            out["kills"][k] += r["kills"][k]
        out["sweep_starts"] += r["sweep_starts"]
        out["final_sweeps"] += r["final_sweeps"]
        n, diffs = compare(ref, d)
        out["runs_compared"] += n
        out["differences"] += [f"round{out['rounds']}: {x}" for x in diffs]
    out["kills_total"] = out["kills"]["sweep"] + out["kills"]["worker"]
    return out


def fault_injection(a, ref: Path, work: Path) -> dict:
    """A solo run whose checkpoint write at episode --fault-at fails with ENOSPC; resumed, it
    must end equal to the same run made uninterrupted."""
    from svmix.experiments import checkpoints
    algo = a.algos.split(",")[0]
    seed = int(a.seeds.split("-")[0].split(",")[0])
    argv = [sys.executable, "-m", "svmix", "train", "--scenario", a.scenario, "--algo", algo,
            "--seed", str(seed), "--episodes", str(a.episodes), "--test-episodes",
            str(a.test_episodes), "--eval-every", str(a.eval_every), "--no-tensorboard",
            "--no-progress"]
    if a.horizon:
        argv += ["--horizon", str(a.horizon)]
    argv += ["--runs-dir", str(work)]
    clean = work / "uninterrupted"
    subprocess.run([*argv[:-1], str(clean)], check=True, capture_output=True, env=_env())
    env = _env()
    env[checkpoints.FAULT_ENV] = str(a.fault_at)
    first = subprocess.run(argv, capture_output=True, text=True, env=env)
    run = work / resolve(a.scenario) / algo / f"seed{seed}"
    kept = checkpoints.load(run / "checkpoints" / "latest.pt")["counters"]["episodes"]
    second = subprocess.run([*argv, "--resume"], capture_output=True, text=True, env=_env())
    n, diffs = compare_one(clean / resolve(a.scenario) / algo / f"seed{seed}", run)
    return {"first_rc": first.returncode,
            "first_error": (first.stderr.strip().splitlines() or [""])[-1],
            "kept_episode": kept, "resume_rc": second.returncode,
            "resume_said": [ln for ln in second.stderr.splitlines() if "resum" in ln][:1],
            "differences": diffs}


def compare_one(ref_run: Path, run: Path) -> tuple[int, list[str]]:
    tmp_a, tmp_b = Path(tempfile.mkdtemp()), Path(tempfile.mkdtemp())
    try:
        shutil.copytree(ref_run, tmp_a / "x")
        shutil.copytree(run, tmp_b / "x")
        return compare(tmp_a, tmp_b)
    finally:
        shutil.rmtree(tmp_a, ignore_errors=True)
        shutil.rmtree(tmp_b, ignore_errors=True)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="figureeight1")
    p.add_argument("--algos", default="svmix,vdn")
    p.add_argument("--seeds", default="0-1")
    p.add_argument("--episodes", type=int, default=12)
    p.add_argument("--horizon", type=int, default=None, help="default: the scenario's")
    p.add_argument("--test-episodes", type=int, default=2)
    p.add_argument("--eval-every", type=int, default=4)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--population", type=int, default=1,
                   help="members per population job (1: one `svmix train` per run). A "
                        "member is not bitwise its solo run, so with S > 1 a restart that "
                        "packs the unfinished runs differently can change the numbers")
    p.add_argument("--kills", type=int, default=20)
    p.add_argument("--min-delay", type=float, default=0.5)
    p.add_argument("--max-delay", type=float, default=6.0)
    p.add_argument("--fault-at", type=int, default=5, help="episode whose checkpoint fails")
    p.add_argument("--rng", type=int, default=0)
    p.add_argument("--work", default=None, help="working folder (default: a temporary one)")
    p.add_argument("--json-out", default=None)
    a = p.parse_args(argv)
    work = Path(a.work or tempfile.mkdtemp(prefix="svmix-chaos-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    ref = work / "reference"
    subprocess.run(sweep_argv(a, ref), check=True, env=_env(), stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    expected = len(run_dirs(ref))
    t_ref = time.monotonic() - t0
    res = chaos(a, ref, work / "chaos", expected)
    n, diffs = res["runs_compared"], res["differences"]
    res["reference_s"] = round(t_ref, 1)
    res["fault_injection"] = fault_injection(a, ref, work / "fault")
    res["wall_s"] = round(time.monotonic() - t0, 1)
    res["work"] = str(work)
    fi = res["fault_injection"]
    print(f"chaos sweep ({a.algos} x seeds {a.seeds} x {a.episodes} episodes, {a.workers} "
          f"workers, populations of {a.population}): {res['kills_total']} kills survived ({res['kills']['sweep']} of the "
          f"sweep, {res['kills']['worker']} of a worker) in {res['rounds']} round(s), "
          f"{res['sweep_starts']} sweep starts; "
          f"{n} runs compared with an uninterrupted sweep: {len(diffs)} differences")
    for d in diffs[:20]:
        print(f"  differs: {d}")
    print(f"failed checkpoint write at episode {a.fault_at}: exit {fi['first_rc']} "
          f"({fi['first_error']}); latest.pt kept at episode {fi['kept_episode']}; resumed: "
          f"exit {fi['resume_rc']}; {len(fi['differences'])} differences from the reference")
    print(f"wall time {res['wall_s']:.0f} s (reference sweep {t_ref:.0f} s); files in {work}")
    if a.json_out:
        Path(a.json_out).write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    r = main()
    ok = (not r["differences"] and not r["fault_injection"]["differences"]
          and r["fault_injection"]["resume_rc"] == 0)
    sys.exit(0 if ok else 1)
