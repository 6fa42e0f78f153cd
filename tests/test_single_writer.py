"""One writer per run folder, and checkpoints that a kill, a full disk or a crafted file
cannot turn into a lost or a hijacked run.

- a second writer is refused at once (one line, exit 2, nothing changed) and the lock dies
  with its holder (kill -9);
- checkpoints go through unique temporary names; the last N are kept; --resume falls back
  to the newest that reads back whole (truncated or hash-mismatched latest.pt) and still
  ends equal to an uninterrupted run; a failed write (ENOSPC) keeps the previous one;
- a checkpoint is read weights-only: a pickle payload is refused and never runs;
- sweeps and populations leave a locked cell to the process that writes it.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from svmix.cli import main
from svmix.experiments import checkpoints, protocol, run_lock, runs

QUICK = ["--horizon", "20", "--no-progress", "--test-episodes", "2", "--no-tensorboard"]
ROOT = Path(__file__).resolve().parents[1]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"]
                                     if env.get("PYTHONPATH") else "")
    return env


def _train(root, *extra, episodes=4, every=10):
    return main(["train", "--episodes", str(episodes), "--eval-every", str(every),
                 "--runs-dir", str(root), *QUICK, *extra])


def _run(root, algo="svmix", seed=0):
    return root / "figureeight1-v2" / algo / f"seed{seed}"


def _digest(folder):
    h = hashlib.sha256()
    for f in sorted(p for p in folder.rglob("*") if p.is_file() and p.name != ".lock"):
        h.update(str(f.relative_to(folder)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _hold_lock(path):
    """A process that holds the run folder's lock until killed."""
    code = ("import sys, time\nfrom svmix.experiments import run_lock\n"
            "lk = run_lock.acquire(sys.argv[1], ['train', '--fake-holder'])\n"
            "print('locked', flush=True)\ntime.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE,
                            text=True, env=_env())
    assert proc.stdout.readline().strip() == "locked"
    return proc


def _same_final(a, b):
    ca = checkpoints.load(a / "checkpoints" / "final.pt")
    cb = checkpoints.load(b / "checkpoints" / "final.pt")
    ma, mb = ca["policy"]["model"], cb["policy"]["model"]
    return (ma.keys() == mb.keys() and all(torch.equal(ma[k], mb[k]) for k in ma)
            and ca["metric_rows"] == cb["metric_rows"] and ca["train_rows"] == cb["train_rows"]
            and (a / "metrics.csv").read_text() == (b / "metrics.csv").read_text())


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """4 episodes straight through, checkpoint every episode."""
    root = tmp_path_factory.mktemp("ref")
    assert _train(root) == 0
    return _run(root)


def _interrupted_at(tmp_path, monkeypatch, n_round=3):
    """A run stopped by Ctrl-C in its n-th training round (latest.pt after n-1 episodes)."""
    from svmix.algos import rollout
    real = rollout.train_round
    calls = {"n": 0}

    def stop(*a, **k):
        calls["n"] += 1
        if calls["n"] == n_round:
            raise KeyboardInterrupt
        return real(*a, **k)
    monkeypatch.setattr(protocol, "train_round", stop)
    assert _train(tmp_path) == 130
    monkeypatch.setattr(protocol, "train_round", real)
    return _run(tmp_path)


# -- the lock --------------------------------------------------------------------------------

def test_second_writer_is_refused_and_kill_9_releases_the_lock(tmp_path, capsys):
    assert _train(tmp_path, episodes=2) == 0
    run = _run(tmp_path)
    before = _digest(run)
    holder = _hold_lock(run)
    try:
        capsys.readouterr()
        for extra in (["--resume"], ["--overwrite"], []):
            assert _train(tmp_path, *extra, episodes=4) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1, err
            assert "is in use" in err[0] and f"PID {holder.pid}" in err[0]
            assert "since" in err[0] and "--fake-holder" in err[0]
        assert _digest(run) == before  # the lock file aside, nothing changed
        assert run_lock.holder(run)["pid"] == holder.pid
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert run_lock.holder(run) is None  # the kernel dropped it with the process
    assert (run / ".lock").exists()  # a file left behind, no longer a lock
    assert _train(tmp_path, "--resume", episodes=4) == 0
    assert not (run / ".lock").exists()
    assert checkpoints.load(run / "checkpoints" / "final.pt")["counters"]["episodes"] == 4


def test_lock_is_refused_across_processes_and_readers_change_nothing(tmp_path):
    run = tmp_path / "r" / "seed0"
    lk = run_lock.acquire(run, ["train"])
    try:
        assert lk.created_folder and run.is_dir()
        code = ("import sys\nfrom svmix.experiments import run_lock\n"
                "try:\n    run_lock.acquire(sys.argv[1])\nexcept run_lock.RunLocked as e:\n"
                "    print(e); sys.exit(2)\n")
        out = subprocess.run([sys.executable, "-c", code, str(run)], capture_output=True,
                             text=True, env=_env())
        assert out.returncode == 2 and f"PID {os.getpid()}" in out.stdout
        assert run_lock.holder(run)["pid"] == os.getpid()
    finally:
        lk.release(cleanup=True)
    assert not (tmp_path / "r").exists()  # it created both folders: both gone
    assert run_lock.holder(run) is None


# -- writing checkpoints ---------------------------------------------------------------------

def test_temporary_names_are_unique_and_the_last_n_are_kept(tmp_path, monkeypatch):
    seen = []
    real = torch.save

    def spy(obj, f, *a, **k):
        seen.append(Path(f).name)
        return real(obj, f, *a, **k)
    monkeypatch.setattr(torch, "save", spy)
    path = tmp_path / "latest.pt"
    for ep in range(5):
        checkpoints.save({"counters": {"episodes": ep}, "w": torch.full((3,), float(ep))},
                         path, keep=3)
    assert len(set(seen)) == 5
    assert all(n.startswith(".ckpt-") and n.endswith(".tmp") and f".{os.getpid()}." in n
               for n in seen)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "ckpt-000002.pt", "ckpt-000003.pt", "ckpt-000004.pt", "latest.pt"]
    assert checkpoints.load(path)["counters"]["episodes"] == 4
    assert os.path.samefile(path, tmp_path / "ckpt-000004.pt")


def test_resume_falls_back_from_a_truncated_latest(tmp_path, monkeypatch, capsys, reference):
    run = _interrupted_at(tmp_path, monkeypatch)
    ck = run / "checkpoints"
    assert sorted(p.name for p in ck.iterdir()) == ["ckpt-000001.pt", "ckpt-000002.pt",
                                                    "latest.pt"]
    with open(ck / "latest.pt", "r+b") as f:  # a torn file (and its ckpt-000002.pt name)
        f.truncate(1000)
    capsys.readouterr()
    assert _train(tmp_path, "--resume") == 0
    err = capsys.readouterr().err
    assert "latest.pt: not a whole checkpoint" in err
    assert "resuming from" in err and "ckpt-000001.pt instead (episode 1)" in err
    assert _same_final(run, reference)


def test_resume_falls_back_from_a_hash_mismatch(tmp_path, monkeypatch, capsys, reference):
    run = _interrupted_at(tmp_path, monkeypatch)
    latest = run / "checkpoints" / "latest.pt"
    data = torch.load(latest, weights_only=True)
    k = next(iter(data["policy"]["model"]))
    data["policy"]["model"][k] = data["policy"]["model"][k] + 1.0  # the hash is now wrong
    torch.save(data, latest)
    with pytest.raises(checkpoints.CheckpointError, match="content hash does not match"):
        checkpoints.load(latest)
    capsys.readouterr()
    assert _train(tmp_path, "--resume") == 0
    assert "ckpt-000001.pt instead (episode 1)" in capsys.readouterr().err
    assert _same_final(run, reference)


def test_a_failed_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch, capsys,
                                                      reference):
    monkeypatch.setenv(checkpoints.FAULT_ENV, "3")
    monkeypatch.setattr(checkpoints, "_fault_done", False)
    capsys.readouterr()
    assert _train(tmp_path) == 2  # a full disk: a one-line error
    err = capsys.readouterr().err.strip().splitlines()
    assert "No space left on device" in err[-1]
    run = _run(tmp_path)
    ck = run / "checkpoints"
    assert checkpoints.load(ck / "latest.pt")["counters"]["episodes"] == 2
    assert not [p for p in ck.iterdir() if p.name.endswith(".tmp")]
    assert _train(tmp_path, "--resume") == 0
    assert _same_final(run, reference)


# -- reading checkpoints ---------------------------------------------------------------------

class _Payload:
    """Unpickled, it would create a file."""

    def __init__(self, target):
        self.target = str(target)

    def __reduce__(self):
        return (open, (self.target, "w"))


def test_a_pickle_payload_is_refused_and_never_runs(tmp_path, capsys, reference):
    import shutil
    marker = tmp_path / "PWNED"
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    good = checkpoints.load(run / "checkpoints" / "final.pt")
    torch.save({**good, "extra": _Payload(marker)}, run / "checkpoints" / "final.pt")
    with pytest.raises(checkpoints.CheckpointError) as exc:
        checkpoints.load(run / "checkpoints" / "final.pt")
    msg = str(exc.value)
    assert "\n" not in msg and "refused" in msg and "io.open" in msg
    assert not marker.exists()
    capsys.readouterr()
    assert main(["eval", "--run", str(run), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "refused" in err[0] and "nothing in the file was run" in err[0]
    assert not marker.exists()


def test_checkpoints_hold_plain_data_only(reference):
    ck = torch.load(reference / "checkpoints" / "latest.pt", weights_only=True)
    assert checkpoints.META in ck
    assert isinstance(ck["rng"]["numpy"], dict) and isinstance(ck["rng"]["numpy"]["key"],
                                                               torch.Tensor)
    with pytest.raises(TypeError, match="not plain data"):
        checkpoints.plain({"x": object()})


def test_a_checkpoint_of_the_previous_format_still_loads(tmp_path):
    import numpy as np
    np.random.seed(3)
    st = np.random.get_state()
    torch.save({"counters": {"episodes": 1}, "rng": {"numpy": st}}, tmp_path / "old.pt")
    d = checkpoints.load(tmp_path / "old.pt")
    back = checkpoints.numpy_state_from_plain(d["rng"]["numpy"])
    assert back[0] == st[0] and (back[1] == st[1]).all() and back[2:] == st[2:]
    plain = checkpoints.numpy_state_from_plain(checkpoints.numpy_state_to_plain(st))
    assert (plain[1] == st[1]).all() and plain[1].dtype == np.uint32 and plain[2:] == st[2:]


# -- populations and sweeps ------------------------------------------------------------------

def test_a_population_leaves_a_locked_member_out(tmp_path, capsys):
    busy = _run(tmp_path, seed=1)
    holder = _hold_lock(busy)
    try:
        capsys.readouterr()
        rc = main(["train", "--seeds", "0,1", "--episodes", "2", "--eval-every", "2",
                   "--runs-dir", str(tmp_path), *QUICK])
        out = capsys.readouterr()
        assert rc == 0
        assert "member left out of its population" in out.err and "is in use" in out.err
        assert f"left out {busy}" in out.out
        assert (_run(tmp_path, seed=0) / "checkpoints" / "final.pt").is_file()
        assert sorted(p.name for p in busy.iterdir()) == [".lock"]  # untouched
    finally:
        holder.kill()
        holder.wait()


def test_a_sweep_skips_a_cell_that_is_running_elsewhere(tmp_path):
    from svmix.experiments.sweep.runner import SweepOptions, run_sweep
    from svmix.experiments.sweep.grid import Grid
    fake = [sys.executable, str(ROOT / "tests" / "fixtures" / "fake_trainer.py")]
    cells = Grid(["figureeight1"], ["svmix"], [0, 1], 10, {}, {}).cells()
    busy = tmp_path / "figureeight1-v2" / "svmix" / "seed1"
    holder = _hold_lock(busy)
    try:
        s = run_sweep(cells, SweepOptions(runs_dir=tmp_path, workers=1, trainer_cmd=fake,
                                          progress=False, run_name_flag=False))
    finally:
        holder.kill()
        holder.wait()
    status = {r["key"]: r["status"] for r in s["runs"]}
    assert sorted(status.values()) == ["done", "running elsewhere"]
    assert s["running_elsewhere"] == 1 and s["failed"] == 0
    assert not (busy / "checkpoints").exists()


@pytest.mark.slow
def test_two_identical_sweeps_at_once_end_as_one_clean_sweep(tmp_path):
    """Two `svmix sweep` commands on one runs dir at once: every cell is trained once, and
    every run equals the run of a sweep alone."""
    args = ["sweep", "--scenarios", "figureeight1", "--algos", "svmix,vdn", "--seeds", "0-1",
            "--episodes", "3", "--fix", "horizon=20", "--fix", "test_episodes=2",
            "--fix", "eval_every=2", "--fix", "no_tensorboard=true", "--workers", "2",
            "--population", "1", "--no-progress", "--json"]

    def start(root):
        return subprocess.Popen([sys.executable, "-m", "svmix", *args, "--runs-dir",
                                 str(root)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=_env())
    a, b = start(tmp_path / "shared"), start(tmp_path / "shared")
    outs = [p.communicate(timeout=900) for p in (a, b)]
    assert a.returncode == 0 and b.returncode == 0, outs
    # whichever sweep lost a race saw "running elsewhere", never a failure
    sums = [json.loads(o[0]) for o in outs]
    assert all(s["failed"] == 0 for s in sums)
    clean = start(tmp_path / "clean")
    out = clean.communicate(timeout=900)
    assert clean.returncode == 0, out
    for algo in ("svmix", "vdn"):
        for seed in (0, 1):
            x = tmp_path / "shared" / "figureeight1-v2" / algo / f"seed{seed}"
            y = tmp_path / "clean" / "figureeight1-v2" / algo / f"seed{seed}"
            assert _same_final(x, y), (algo, seed)


@pytest.mark.slow
def test_chaos_sweep_short(tmp_path):
    """benchmarks/chaos_sweep.py, short: kill -9 of the sweep or a worker at random moments,
    the same sweep after each; every run equal to an uninterrupted sweep's; a failed
    checkpoint write resumed from the checkpoint before it."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import chaos_sweep
    r = chaos_sweep.main(["--kills", "4", "--horizon", "20", "--episodes", "6",
                          "--min-delay", "1", "--max-delay", "4", "--work", str(tmp_path)])
    assert r["kills_total"] == 4 and r["runs_compared"] == 4 * r["rounds"]
    assert r["differences"] == []
    fi = r["fault_injection"]
    assert fi["first_rc"] == 2 and "No space left" in fi["first_error"]
    assert fi["resume_rc"] == 0 and fi["differences"] == []


def test_readers_say_a_run_is_being_written(tmp_path, reference):
    import shutil
    from svmix.experiments.report.data import discover
    run = tmp_path / "figureeight1-v2" / "svmix" / "seed0"
    shutil.copytree(reference, run)
    holder = _hold_lock(run)
    try:
        (r,) = discover(tmp_path)
        assert any("still being written" in p and f"PID {holder.pid}" in p
                   for p in r.problems())
        res = protocol.evaluate_checkpoint(run, episodes=1)
        assert f"PID {holder.pid}" in res["being_written"]
    finally:
        holder.kill()
        holder.wait()
    (r,) = discover(tmp_path)
    assert not any("being written" in p for p in r.problems())
