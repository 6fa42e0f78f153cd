"""Run-folder safety: a failed start leaves nothing, --overwrite keeps the old run until the
new one has a checkpoint, checkpoints are atomic and frequent, resume is exact (TensorBoard
included), a finished run is left alone, Ctrl-C says how to resume."""

import hashlib
import shlex

import pytest
import torch

from svmix.cli import main
from svmix.experiments import protocol, runs

QUICK = ["--horizon", "20", "--no-progress", "--test-episodes", "2"]


def _train(root, *extra, episodes=2, every=2):
    return main(["train", "--episodes", str(episodes), "--eval-every", str(every),
                 "--runs-dir", str(root), *QUICK, *extra])


def _run(root):
    return root / "figureeight1-v2" / "svmix" / "seed0"


def _digest(folder):
    """Content hash of every file under a folder (names included)."""
    h = hashlib.sha256()
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(folder)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def test_failed_start_leaves_nothing(tmp_path, capsys):
    assert _train(tmp_path, "--shift", "bogus", "--no-tensorboard") == 2
    assert _train(tmp_path, "--scenario", "nosuch", "--no-tensorboard") == 2
    assert not any(tmp_path.iterdir())  # no runs/<scenario>/<algo>/seed0 left behind
    capsys.readouterr()
    assert _train(tmp_path, "--no-tensorboard") == 0  # the corrected command just works


def test_overwrite_keeps_the_old_run_until_the_new_one_checkpoints(tmp_path, capsys,
                                                                   monkeypatch):
    assert _train(tmp_path, "--no-tensorboard") == 0
    run = _run(tmp_path)
    before = _digest(run)
    # Bad input with --overwrite: refused before the folder is touched.
    assert _train(tmp_path, "--overwrite", "--shift", "bogus") == 2
    assert _digest(run) == before
    # Ctrl-C before the new run's first checkpoint: the old run comes back.
    real = protocol.run_tests

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(protocol, "run_tests", interrupted)
    capsys.readouterr()
    assert _train(tmp_path, "--overwrite", "--seed", "0", "--lr-actor", "0.01") == 130
    assert "nothing was kept" in capsys.readouterr().err
    assert _digest(run) == before
    assert sorted(p.name for p in run.parent.iterdir()) == ["seed0"]
    # A new run replaces it; the old one is gone once the new one has its checkpoint.
    monkeypatch.setattr(protocol, "run_tests", real)
    assert _train(tmp_path, "--overwrite", "--lr-actor", "0.01", "--no-tensorboard") == 0
    assert sorted(p.name for p in run.parent.iterdir()) == ["seed0"]
    assert runs.read_config(run / "config.yaml")["learner"]["lr_actor"] == 0.01


def test_checkpoints_are_atomic(tmp_path, monkeypatch):
    path = tmp_path / "latest.pt"
    runs.save_checkpoint({"a": 1}, path)
    real_save = torch.save

    def torn(obj, f):  # writes half a file, then the process "dies"
        real_save(obj, f)
        with open(f, "r+b") as fh:
            fh.truncate(10)
        raise OSError("disk full")
    monkeypatch.setattr(torch, "save", torn)
    with pytest.raises(OSError):
        runs.save_checkpoint({"a": 2}, path)
    from svmix.experiments import checkpoints
    assert checkpoints.load(path) == {"a": 1}
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))


def test_ctrl_c_keeps_a_checkpoint_and_prints_the_resume_command(tmp_path, capsys,
                                                                  monkeypatch):
    # Reference: 4 episodes straight through.
    ref = tmp_path / "ref"
    assert _train(ref, "--no-tensorboard", episodes=4, every=10) == 0
    # The same run stopped by Ctrl-C during episode 3 (between evaluations).
    from svmix.algos import rollout
    real_round = rollout.train_round
    calls = {"n": 0}

    def stop_third(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real_round(*a, **k)
    monkeypatch.setattr(protocol, "train_round", stop_third)
    root = tmp_path / "b"
    capsys.readouterr()
    assert _train(root, "--no-tensorboard", "--checkpoint-every", "1", episodes=4,
                  every=10) == 130
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "after 2 training episodes" in err and "latest.pt" in err
    ck = torch.load(_run(root) / "checkpoints" / "latest.pt", weights_only=False)
    assert ck["counters"]["episodes"] == 2
    monkeypatch.setattr(protocol, "train_round", real_round)
    cmd = shlex.split(err.split("resume with: ", 1)[1])
    assert cmd[:3] == ["svmix", "train", "--resume"]
    assert main(cmd[1:] + ["--no-progress", "--no-tensorboard"]) == 0
    assert (_run(root) / "metrics.csv").read_text() == (_run(ref) / "metrics.csv").read_text()
    a = torch.load(_run(ref) / "checkpoints" / "final.pt", weights_only=False)["policy"]["model"]
    b = torch.load(_run(root) / "checkpoints" / "final.pt", weights_only=False)["policy"]["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_tensorboard_keeps_the_resume_point(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    assert _train(tmp_path, episodes=2, every=2) == 0
    assert _train(tmp_path, "--resume", episodes=4, every=2) == 0
    acc = EventAccumulator(str(_run(tmp_path) / "tb"))
    acc.Reload()
    steps = sorted({e.step for e in acc.Scalars("test/utility")})
    assert steps == [0, 2, 4]
    assert sorted({e.step for e in acc.Scalars("train/return")}) == [1, 2, 3, 4]


def test_resuming_a_finished_run_changes_nothing(tmp_path, capsys):
    assert _train(tmp_path, "--no-tensorboard") == 0
    before = _digest(_run(tmp_path))
    capsys.readouterr()
    assert _train(tmp_path, "--resume", "--no-tensorboard") == 0
    assert "already finished" in capsys.readouterr().err
    assert _digest(_run(tmp_path)) == before


def test_config_only_folder_suggests_overwrite(tmp_path, capsys):
    run = _run(tmp_path)
    run.mkdir(parents=True)
    (run / "config.yaml").write_text("protocol: {}\n")  # an early Ctrl-C of an old version
    for extra in ((), ("--resume",)):
        assert _train(tmp_path, *extra, "--no-tensorboard") == 2
        err = capsys.readouterr().err
        assert "no checkpoint" in err and "--overwrite" in err
    assert _train(tmp_path, "--overwrite", "--no-tensorboard") == 0
    assert (run / "checkpoints" / "final.pt").is_file()


def test_kill_of_a_real_process_keeps_its_checkpoint(tmp_path):
    """SIGTERM to a running `python -m svmix train` stops it like Ctrl-C: exit 130, the
    checkpoint kept and the resume command on its last stderr line."""
    import signal
    import subprocess
    import sys
    import time
    latest = _run(tmp_path) / "checkpoints" / "latest.pt"
    proc = subprocess.Popen([sys.executable, "-m", "svmix", "train", "--episodes", "100000",
                             "--eval-every", "1000", "--runs-dir", str(tmp_path), *QUICK,
                             "--no-tensorboard"], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not latest.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        time.sleep(1.0)  # a few training episodes
        proc.send_signal(signal.SIGTERM)
        err = proc.communicate(timeout=60)[1]
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "interrupted: kept" in last and "resume with: svmix train --resume" in last
    n = torch.load(latest, weights_only=False)["counters"]["episodes"]
    assert f"after {n} training episodes" in last


def test_ctrl_c_before_the_first_checkpoint_leaves_nothing(tmp_path, capsys, monkeypatch):
    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(protocol, "run_tests", interrupted)
    root = tmp_path / "new-runs"
    assert _train(root, "--no-tensorboard") == 130
    assert "nothing was kept" in capsys.readouterr().err
    assert not root.exists()


def test_checkpoint_every_n_episodes(tmp_path, monkeypatch):
    saved = []
    real = runs.save_checkpoint

    def record(obj, path, **kw):
        saved.append((path.name, obj["counters"]["episodes"]))
        real(obj, path, **kw)
    monkeypatch.setattr(runs, "save_checkpoint", record)
    assert _train(tmp_path, "--no-tensorboard", "--checkpoint-every", "2", episodes=5,
                  every=4) == 0
    # evaluations at 0, 4, 5 (the end); every 2 episodes in between; final.pt last
    assert saved == [("latest.pt", 0), ("latest.pt", 2), ("latest.pt", 4), ("latest.pt", 5),
                     ("final.pt", 5)]
    assert not list(_run(tmp_path).rglob("*.tmp"))


def test_a_run_of_another_library_is_finished_by_its_summary_and_a_svmix_run_by_final_pt(
        tmp_path):
    from svmix.experiments.runs import external_library, is_finished
    ours, theirs = {"learner": {"algo": "svmix"}}, {"learner": {"library": "lib 1.0"}}
    assert external_library(ours) is None and external_library(theirs) == "lib 1.0"
    (tmp_path / "summary.json").write_text("{}")
    # a svmix run with a summary but no final checkpoint is not finished; the other is
    assert not is_finished(tmp_path, ours) and is_finished(tmp_path, theirs)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "final.pt").write_text("x")
    assert is_finished(tmp_path, ours)
    (tmp_path / "summary.json").unlink()
    assert is_finished(tmp_path, ours) and is_finished(tmp_path, {"learner": "not a dict"})
