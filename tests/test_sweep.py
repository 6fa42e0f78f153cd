"""svmix sweep: grids, local workers, skip / resume after a kill, retry, and the Ray path.

The runner is driven with tests/fixtures/fake_trainer.py (the trainer's run-folder contract
in milliseconds); one test runs the real `svmix train` on a tiny run when it works.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from svmix.commands import sweep as sweep_cmd
from svmix.experiments.sweep import runner as sw
from svmix.experiments.sweep import grid as sg
from svmix.experiments.sweep.reproduce import FULL, paper_cells, sgnn_study_cells

FAKE = Path(__file__).parent / "fixtures" / "fake_trainer.py"
FAKE_CMD = [sys.executable, str(FAKE)]


def _parse(argv):
    parser = argparse.ArgumentParser()
    sweep_cmd.add_parser(parser.add_subparsers())
    return parser.parse_args(["sweep", *argv])


def _calls(log: Path) -> list[list[str]]:
    if not log.exists():
        return []
    return [json.loads(line)["argv"] for line in log.read_text().splitlines()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by the sweep) counts as gone
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _opts(tmp_path, **kw) -> sw.SweepOptions:
    return sw.SweepOptions(runs_dir=tmp_path / "runs", workers=2, trainer_cmd=FAKE_CMD,
                           progress=False, run_name_flag=False, **kw)


@pytest.fixture
def fake_env(tmp_path, monkeypatch):
    log = tmp_path / "calls.jsonl"
    monkeypatch.setenv("FAKE_TRAINER_LOG", str(log))
    for v in ("FAKE_FAIL_ONCE", "FAKE_FAIL_ALWAYS", "FAKE_HANG_SEED"):
        monkeypatch.delenv(v, raising=False)
    return log


# --- grids --------------------------------------------------------------------------------

def test_parse_seeds_forms():
    assert sg.parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert sg.parse_seeds("0,2,5") == [0, 2, 5]
    assert sg.parse_seeds(3) == [0, 1, 2]
    assert sg.parse_seeds("1-2,7") == [1, 2, 7]
    with pytest.raises(ValueError, match="seeds"):
        sg.parse_seeds("a-b")


def test_grid_expands_cartesian_and_names_swept_params():
    g = sg.Grid(["figureeight1"], ["svmix", "qmix"], [0, 1], 10,
                {"keep_prob": [0.1, 0.3]}, {"eval_every": 5})
    cells = g.cells()
    assert len(cells) == 2 * 2 * 2
    keys = {c.key for c in cells}
    assert "figureeight1-v2/svmix-keep_prob=0.1/seed0" in keys
    assert "figureeight1-v2/qmix-keep_prob=0.3/seed1" in keys
    assert sg.parse_run_name("svmix-keep_prob=0.3+order=3") == (
        "svmix", {"keep_prob": 0.3, "order": 3})


def test_yaml_grid_with_subgrids_unites_duplicates(tmp_path):
    f = tmp_path / "grid.yaml"
    f.write_text("episodes: 20\nscenarios: [figureeight1]\nalgos: [svmix]\nseeds: 0-1\n"
                 "fixed: {eval_every: 10}\n"
                 "grids:\n  - {set: {keep_prob: [0.5, 0.7], order: [3]}}\n"
                 "  - {set: {keep_prob: [0.7], order: [2, 3]}}\n")
    grids, _ = sg.load_grid_file(f)
    cells = sg.unite(grids)
    names = sorted({c.run_name for c in cells})
    # (0.7, 3) appears in both sub-grids but is one set of runs
    assert names == ["svmix-keep_prob=0.5+order=3", "svmix-keep_prob=0.7+order=2",
                     "svmix-keep_prob=0.7+order=3"]
    assert len(cells) == 3 * 2
    with pytest.raises(ValueError, match="unknown keys"):
        sg.grids_from_mapping({"episodes": 1, "bogus": 1})


def test_reproduce_grids_follow_the_protocol():
    cells = paper_cells(["figureeight1", "merge1"], FULL)
    fe = [c for c in cells if c.scenario == "figureeight1-v2"]
    assert len(fe) == 5 * 10 and len(cells) - len(fe) == 5 * 5
    assert all(c.episodes == 300 and dict(c.fixed)["eval_every"] == 10 for c in cells)
    study = sgnn_study_cells(FULL)
    # 5 p values + 5 K values + 5 F values, minus the shared (0.7, 3, 32) counted 3x -> 13
    assert len({c.run_name for c in study}) == 13 and len(study) == 13 * 5


def test_train_argv_modes_and_layout(tmp_path):
    spec = sg.RunSpec("figureeight1", "svmix", 2, 30, (("keep_prob", 0.5),),
                      (("eval_every", 10), ("no_progress", True)))
    lay = sw.Layout(tmp_path, run_name_flag=False)
    # No --run-name in the trainer: the cell gets a runs dir of its own
    assert lay.run_dir(spec) == (tmp_path / "variants" / "svmix-keep_prob=0.5" /
                                 "figureeight1-v2" / "svmix" / "seed2")
    argv = sw.train_argv(spec, lay, "partial")
    assert argv[-1] == "--resume" and "--no-progress" in argv
    assert argv[argv.index("--keep-prob") + 1] == "0.5"
    assert sw.train_argv(spec, lay, "stale")[-1] == "--overwrite"
    lay2 = sw.Layout(tmp_path, run_name_flag=True)
    assert lay2.run_dir(spec) == tmp_path / "figureeight1-v2" / "svmix-keep_prob=0.5" / "seed2"
    assert "--run-name" in sw.train_argv(spec, lay2, "new")


# --- local workers ------------------------------------------------------------------------

def test_sweep_two_runs_local_workers(tmp_path, fake_env):
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1], 20).cells()
    summary = sw.run_sweep(cells, _opts(tmp_path))
    assert (summary["done"], summary["failed"], summary["skipped"]) == (2, 0, 0)
    for k in (0, 1):
        d = tmp_path / "runs" / "figureeight1-v2" / "svmix" / f"seed{k}"
        assert (d / "checkpoints" / "final.pt").is_file()
        assert (d / "metrics.csv").read_text().count("\n") == 1 + 3 * 5
    manifest = json.loads((tmp_path / "runs" / sw.MANIFEST).read_text())
    assert set(manifest["runs"]) == {"figureeight1-v2/svmix/seed0", "figureeight1-v2/svmix/seed1"}
    # a second start skips both: nothing is run again
    n_calls = len(_calls(fake_env))
    again = sw.run_sweep(cells, _opts(tmp_path))
    assert again["skipped"] == 2 and len(_calls(fake_env)) == n_calls


def test_failed_run_is_retried_once_and_others_complete(tmp_path, fake_env, monkeypatch):
    monkeypatch.setenv("FAKE_FAIL_ONCE", "qmix")
    monkeypatch.setenv("FAKE_FAIL_ALWAYS", "mgan")
    cells = sg.Grid(["figureeight1"], ["svmix", "qmix", "mgan"], [0], 10).cells()
    summary = sw.run_sweep(cells, _opts(tmp_path))
    by = {r["key"].split("/")[1]: r for r in summary["runs"]}
    assert by["svmix"]["status"] == "done" and by["svmix"]["attempts"] == 1
    assert by["qmix"]["status"] == "done" and by["qmix"]["attempts"] == 2  # retried once
    assert by["mgan"]["status"] == "failed" and by["mgan"]["attempts"] == 2  # never a third
    assert "exit 3" in by["mgan"]["error"] and "failing on purpose" in by["mgan"]["log_tail"]
    assert summary["failed"] == 1 and summary["done"] == 2
    assert "failed: figureeight1-v2/mgan/seed0" in sw.format_summary(summary)
    assert sum(1 for c in _calls(fake_env) if "mgan" in c) == 2


def test_cli_sweep_exit_code_and_json(tmp_path, fake_env, monkeypatch, capsys):
    monkeypatch.setenv("FAKE_FAIL_ALWAYS", "qmix")
    args = _parse(["--scenarios", "figureeight1", "--algos", "svmix,qmix", "--seeds", "0",
                   "--episodes", "10", "--runs-dir", str(tmp_path / "runs"), "--workers", "2",
                   "--trainer-cmd", " ".join(FAKE_CMD), "--no-progress", "--json"])
    assert sweep_cmd.run(args) == 1
    out = json.loads(capsys.readouterr().out)
    assert (out["done"], out["failed"]) == (1, 1)


def test_cli_sweep_needs_a_grid(tmp_path):
    args = _parse(["--algos", "svmix"])
    with pytest.raises(ValueError, match="--scenarios"):
        sweep_cmd.run(args)


def test_killed_sweep_resumes_without_redoing_finished_run(tmp_path, fake_env):
    """Seed 0 finishes; seed 1 hangs after its first checkpoint; the sweep is killed
    (SIGTERM) and started again: seed 1 resumes, seed 0 is not touched."""
    runs = tmp_path / "runs"
    argv = ["--scenarios", "figureeight1", "--algos", "svmix", "--seeds", "0-1",
            "--episodes", "20", "--runs-dir", str(runs), "--workers", "2",
            "--trainer-cmd", " ".join(FAKE_CMD), "--no-progress", "--json"]
    code = ("import sys; from tests.test_sweep import _parse; from svmix.commands import "
            "sweep; sys.exit(sweep.run(_parse(sys.argv[1:])))")
    env = {**os.environ, "FAKE_HANG_SEED": "1"}
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen([sys.executable, "-c", code, *argv], cwd=root, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    s0 = runs / "figureeight1-v2" / "svmix" / "seed0"
    s1 = runs / "figureeight1-v2" / "svmix" / "seed1"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (
            (s0 / "checkpoints" / "final.pt").is_file()
            and (s1 / "checkpoints" / "latest.pt").is_file()):
        time.sleep(0.05)
    assert (s0 / "checkpoints" / "final.pt").is_file(), proc.stderr
    # let seed 0's trainer exit on its own, so the kill hits only the hanging run
    calls = [json.loads(line) for line in fake_env.read_text().splitlines()]
    pid0 = next(c["pid"] for c in calls if c["argv"][c["argv"].index("--seed") + 1] == "0")
    while time.monotonic() < deadline and _alive(pid0):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    first = json.loads(out)
    assert (first["interrupted"], first["done"]) == (1, 1), first
    assert not (s1 / "checkpoints" / "final.pt").exists()
    # no orphaned trainer: the hanging child was stopped with the sweep
    pids = [json.loads(line)["pid"] for line in fake_env.read_text().splitlines()]
    time.sleep(0.2)
    assert not any(_alive(pid) for pid in pids)
    mtimes = {p: p.stat().st_mtime_ns for p in s0.rglob("*") if p.is_file()}
    n_calls = len(_calls(fake_env))

    args = _parse(argv)  # started again, without the hang
    assert sweep_cmd.run(args) == 0
    calls = _calls(fake_env)[n_calls:]
    assert len(calls) == 1 and "--resume" in calls[0]
    assert calls[0][calls[0].index("--seed") + 1] == "1"
    assert {p: p.stat().st_mtime_ns for p in s0.rglob("*") if p.is_file()} == mtimes
    assert (s1 / "checkpoints" / "final.pt").is_file()


def test_stale_folder_without_checkpoint_is_overwritten(tmp_path, fake_env):
    d = tmp_path / "runs" / "figureeight1-v2" / "svmix" / "seed0"
    d.mkdir(parents=True)
    (d / "config.yaml").write_text("half: written\n")
    cells = sg.Grid(["figureeight1"], ["svmix"], [0], 10).cells()
    summary = sw.run_sweep(cells, _opts(tmp_path))
    assert summary["done"] == 1 and summary["runs"][0]["modes"] == ["overwrite"]
    assert "--overwrite" in _calls(fake_env)[0]


def test_dry_run_lists_states(tmp_path, fake_env):
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1], 10).cells()
    sw.run_sweep(cells[:1], _opts(tmp_path))
    plan = sw.run_sweep(cells, _opts(tmp_path, dry_run=True))
    assert [r["state"] for r in plan["runs"]] == ["final", "new"]
    assert plan["skipped"] == 1 and plan["fresh"] == 1


# --- the real trainer and Ray -------------------------------------------------------------

def _real_trainer_ok() -> str | None:
    try:
        out = subprocess.run([*sw.DEFAULT_TRAINER, "--help"], capture_output=True, text=True,
                             timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"svmix train --help failed: {exc}"
    if out.returncode != 0 or "--episodes" not in out.stdout:
        return f"svmix train is not available: {out.stderr.strip()[-200:]}"
    return None


def test_sweep_one_real_tiny_run(tmp_path):
    why = _real_trainer_ok()
    if why:
        pytest.skip(why)
    cells = sg.Grid(["figureeight1"], ["svmix"], [0], 2,
                    fixed={"eval_every": 1, "test_episodes": 1, "horizon": 20,
                           "no_progress": True, "no_tensorboard": True}).cells()
    opts = sw.SweepOptions(runs_dir=tmp_path / "runs", workers=1, progress=False,
                           run_name_flag=False, run_timeout_s=300)
    summary = sw.run_sweep(cells, opts)
    assert summary["done"] == 1, summary
    d = tmp_path / "runs" / "figureeight1-v2" / "svmix" / "seed0"
    header = (d / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"episode", "test_index", "utility", "mean_speed", "collided"} <= set(header)


def test_ray_runs_two_tiny_runs(tmp_path, fake_env):
    ray = pytest.importorskip(
        "ray", reason="Ray is not installed: pip install 'svmix[ray]' to test --ray")
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1], 10).cells()
    try:
        summary = sw.run_sweep(cells, _opts(tmp_path, use_ray=True))
    finally:
        ray.shutdown()
    assert summary["backend"] == "ray" and summary["done"] == 2, summary
    for k in (0, 1):
        assert (tmp_path / "runs" / "figureeight1-v2" / "svmix" / f"seed{k}" / "checkpoints" /
                "final.pt").is_file()
    assert len(_calls(fake_env)) == 2


def test_cli_grid_file_with_command_line_override(tmp_path, capsys):
    f = tmp_path / "grid.yaml"
    f.write_text(f"runs_dir: {tmp_path / 'r'}\nepisodes: 300\nscenarios: figureeight1\n"
                 "algos: [svmix, qmix]\nseeds: 2\nfixed: {eval_every: 10}\n")
    args = _parse(["--config", str(f), "--episodes", "20", "--fix", "test_episodes=2",
                   "--dry-run", "--json", "--trainer-cmd", " ".join(FAKE_CMD)])
    assert sweep_cmd.run(args) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["total"] == 4 and plan["runs_dir"] == str(tmp_path / "r")
    argv = plan["runs"][0]["argv"]
    assert argv[argv.index("--episodes") + 1] == "20"  # the command line wins
    assert argv[argv.index("--eval-every") + 1] == "10"
    assert argv[argv.index("--test-episodes") + 1] == "2"
    bad = _parse(["--scenarios", "figureight1", "--algos", "svmix", "--seeds", "0",
                  "--episodes", "1"])
    with pytest.raises(ValueError, match="is unknown: must be one of"):
        sweep_cmd.run(bad)
