"""svmix sweep --population: which cells share a job, population jobs with the fake trainer
(retry, resume from folder states, a diverged member, a kill), and real population sweeps
whose run folders equal the same cells trained one process per cell."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from svmix.experiments.sweep import runner as sw
from svmix.experiments.sweep import grid as sg
from svmix.experiments.sweep import pack as sp
from svmix.experiments.sweep.progress import Progress, RunWatcher, last_counters

FAKE = Path(__file__).parent / "fixtures" / "fake_trainer.py"
FAKE_CMD = [sys.executable, str(FAKE)]
FAKE_POP = [sys.executable, str(FAKE), "population"]
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def fake_env(tmp_path, monkeypatch):
    log = tmp_path / "calls.jsonl"
    monkeypatch.setenv("FAKE_TRAINER_LOG", str(log))
    for v in ("FAKE_FAIL_ONCE", "FAKE_FAIL_ALWAYS", "FAKE_HANG_SEED", "FAKE_NAN_SEED"):
        monkeypatch.delenv(v, raising=False)
    return log


def _calls(log: Path) -> list[dict]:
    return [json.loads(x) for x in log.read_text().splitlines()] if log.exists() else []


def _opts(tmp_path, **kw) -> sw.SweepOptions:
    kw.setdefault("population_cmd", FAKE_POP)
    return sw.SweepOptions(runs_dir=tmp_path / "runs", workers=2, trainer_cmd=FAKE_CMD,
                           progress=False, run_name_flag=False, **kw)


def _jobs(cells, tmp_path, size):
    _, rows = sw.plan(cells, _opts(tmp_path))
    return sp.pack(rows, size)


def _keys(job) -> list[str]:
    return [r["spec"].key for r in job.rows]


def _seed(argv: list[str]) -> int:
    return int(argv[argv.index("--seed") + 1])


# --- packing ------------------------------------------------------------------------------

def test_cells_share_a_job_across_per_member_fields_not_shape_fields(tmp_path):
    # seeds and p (keep_prob) are per member; K (order) fixes shapes
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1], 10,
                    {"keep_prob": [0.3, 0.7], "order": [2, 3]}).cells()
    jobs = _jobs(cells, tmp_path, 16)
    assert len(jobs) == 2 and all(j.population for j in jobs)
    for j in jobs:
        orders = {dict(r["spec"].params)["order"] for r in j.rows}
        assert len(orders) == 1 and len(j.rows) == 4  # 2 p values x 2 seeds
    # different algos and scenarios never share
    cells = sg.Grid(["figureeight1", "merge1"], ["svmix", "qmix"], [0, 1, 2], 10).cells()
    jobs = _jobs(cells, tmp_path, 16)
    assert sorted(len(j.rows) for j in jobs) == [3, 3, 3, 3]
    assert all(len({(r["spec"].scenario, r["spec"].algo) for r in j.rows}) == 1 for j in jobs)
    # learning rates are per member too; a preset is not
    a = sg.RunSpec("figureeight1", "qmix", 0, 10, (("lr_actor", 1e-3),))
    b = sg.RunSpec("figureeight1", "qmix", 1, 10, (("lr_actor", 3e-4),))
    c = sg.RunSpec("figureeight1", "qmix", 0, 10, (("preset", "tuned"),))
    assert sp.population_key(a) == sp.population_key(b) != sp.population_key(c)


def test_sumo_idm_and_file_cells_run_alone(tmp_path):
    cells = (sg.Grid(["figureeight1"], ["idm", "svmix"], [0, 1], 10).cells()
             + sg.Grid(["figureeight1"], ["qmix"], [0, 1], 10, {},
                       {"backend": "sumo"}).cells())
    jobs = _jobs(cells, tmp_path, 16)
    pops = [j for j in jobs if j.population]
    assert [_keys(j) for j in pops] == [["figureeight1-v2/svmix/seed0", "figureeight1-v2/svmix/seed1"]]
    alone = sorted(k for j in jobs if not j.population for k in _keys(j))
    assert alone == ["figureeight1-v2/idm/seed0", "figureeight1-v2/idm/seed1",
                     "figureeight1-v2/qmix/seed0", "figureeight1-v2/qmix/seed1"]
    # a run folder that is a file: its own `svmix train` reports it, the others still pack
    bad = tmp_path / "runs" / "figureeight1-v2" / "svmix" / "seed1"
    bad.parent.mkdir(parents=True)
    bad.write_text("not a folder")
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1, 2], 10).cells()
    jobs = _jobs(cells, tmp_path, 16)
    assert sorted(len(j.rows) for j in jobs) == [1, 2]
    assert next(j for j in jobs if not j.population).rows[0]["run_dir"] == bad


def test_population_one_is_one_train_process_per_cell_in_order(tmp_path, fake_env):
    cells = sg.Grid(["figureeight1"], ["svmix", "qmix"], [0, 1], 10).cells()
    jobs = _jobs(cells, tmp_path, 1)
    assert [_keys(j) for j in jobs] == [[c.key] for c in cells]
    assert not any(j.population for j in jobs)
    summary = sw.run_sweep(cells, _opts(tmp_path, population=1))
    assert summary["done"] == 4 and summary["population"] == 1
    calls = _calls(fake_env)
    assert len(calls) == 4 and not any("population" in c for c in calls)
    # a custom trainer without a population command: no populations (the old sweep)
    assert sw.population_size(sw.SweepOptions(tmp_path, trainer_cmd=FAKE_CMD), 40, 2) == 1
    assert sw.population_size(sw.SweepOptions(tmp_path), 40, 2) == 16
    assert sw.population_size(sw.SweepOptions(tmp_path), 6, 2) == 3


def test_member_argv_split_and_default_size():
    args = ["--scenario", "figureeight1", "--seed", "3", "--threads", "2", "--no-progress",
            "--checkpoint-every", "5", "--no-tensorboard", "--keep-prob", "0.5"]
    assert sp.member_argv(args) == ["--scenario", "figureeight1", "--seed", "3",
                                    "--keep-prob", "0.5"]
    spec = sg.RunSpec("figureeight1", "svmix", 0, 10, (),
                      (("checkpoint_every", 5), ("no_progress", True), ("threads", 2)))
    assert sp.process_args(spec) == ["--threads", "2", "--checkpoint-every", "5"]
    assert [len(c) for c in sp.split_even(list(range(10)), 4)] == [4, 3, 3]
    assert [len(c) for c in sp.split_even(list(range(10)), 16)] == [10]
    assert sp.default_population(40, 2) == 16 and sp.default_population(5, 2) == 3
    assert sp.default_population(1, 8) == 1


def test_per_member_fields_match_the_population_learner():
    from svmix.algos.population.learner import PER_MEMBER_FIELDS
    assert sp.per_member_fields() == tuple(PER_MEMBER_FIELDS)


# --- population jobs with the fake trainer ------------------------------------------------

def test_population_jobs_train_every_cell_from_its_folder_state(tmp_path, fake_env):
    runs = tmp_path / "runs"
    cells = sg.Grid(["figureeight1"], ["svmix", "qmix"], [0, 1, 2], 20).cells()
    # qmix seed 0 finished, seed 1 has a checkpoint, seed 2 a folder without one
    sw.run_sweep(cells[3:4], _opts(tmp_path, population=1))
    part = runs / "figureeight1-v2" / "qmix" / "seed1"
    (part / "checkpoints").mkdir(parents=True)
    (part / "checkpoints" / "latest.pt").write_text("evals=1")
    (runs / "figureeight1-v2" / "qmix" / "seed2").mkdir(parents=True)
    (runs / "figureeight1-v2" / "qmix" / "seed2" / "config.yaml").write_text("half: written\n")
    n0 = len(_calls(fake_env))
    summary = sw.run_sweep(cells, _opts(tmp_path))
    assert (summary["done"], summary["skipped"], summary["failed"]) == (5, 1, 0), summary
    assert summary["population"] == 3 and len(summary["runs"]) == 6
    pops = [c for c in _calls(fake_env)[n0:] if "population" in c]
    assert len(pops) == 2 and len(_calls(fake_env)) == n0 + 2
    by_algo = {m[m.index("--algo") + 1]: m for p in pops for m in p["population"][:1]}
    assert set(by_algo) == {"svmix", "qmix"}
    qmix = next(p["population"] for p in pops if "qmix" in p["population"][0])
    assert [(_seed(m), m[-1]) for m in qmix] == [(1, "--resume"), (2, "--overwrite")]
    for c in cells:
        d = runs / c.key
        assert (d / "checkpoints" / "final.pt").is_file()
        assert (d / "metrics.csv").read_text().count("\n") == 1 + 3 * 5
    res = {r["key"]: r for r in summary["runs"]}
    assert res["figureeight1-v2/qmix/seed1"]["modes"] == ["resume"]
    assert res["figureeight1-v2/svmix/seed0"]["job_size"] == 3
    members_dir = runs / sw.SWEEP_DIR / "members"
    assert len(list(members_dir.glob("pop-*.json"))) == 2
    # one result per cell in the summary on disk, as before
    last = json.loads((runs / sw.SWEEP_DIR / "last-summary.json").read_text())
    assert sorted(r["key"] for r in last["runs"]) == sorted(c.key for c in cells)


def test_crashed_population_is_retried_with_the_unfinished_members_only(tmp_path, fake_env,
                                                                        monkeypatch):
    monkeypatch.setenv("FAKE_FAIL_ONCE", "svmix")  # every member's first start fails
    cells = sg.Grid(["figureeight1"], ["svmix", "mgan"], [0, 1], 10).cells()
    monkeypatch.setenv("FAKE_FAIL_ALWAYS", "mgan")
    summary = sw.run_sweep(cells, _opts(tmp_path))
    res = {r["key"]: r for r in summary["runs"]}
    assert res["figureeight1-v2/svmix/seed0"]["status"] == "done"
    assert res["figureeight1-v2/svmix/seed0"]["attempts"] == 2
    for k in (0, 1):  # never a third attempt; the log tail says why
        r = res[f"figureeight1-v2/mgan/seed{k}"]
        assert r["status"] == "failed" and r["attempts"] == 2
        assert "population exit 1" in r["error"] and "failing on purpose" in r["log_tail"]
    pops = [c["population"] for c in _calls(fake_env) if "population" in c]
    assert sorted(len(p) for p in pops) == [2, 2, 2, 2]


def test_diverged_member_is_reported_and_the_others_finish(tmp_path, fake_env, monkeypatch):
    monkeypatch.setenv("FAKE_NAN_SEED", "1")
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1, 2], 10).cells()
    summary = sw.run_sweep(cells, _opts(tmp_path))
    res = {r["key"]: r for r in summary["runs"]}
    assert (summary["done"], summary["failed"]) == (2, 1)
    bad = res["figureeight1-v2/svmix/seed1"]
    assert bad["error"] == "member stopped: parameters are not finite"
    assert bad["attempts"] == 1  # it would diverge again: not retried
    assert len([c for c in _calls(fake_env) if "population" in c]) == 1
    assert "failed: figureeight1-v2/svmix/seed1 after 1 attempt(s): member stopped" in \
        sw.format_summary(summary)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except (ProcessLookupError, OSError):
        return False


def test_killed_population_sweep_resumes_only_unfinished_members(tmp_path, fake_env):
    runs = tmp_path / "runs"
    argv = ["--scenarios", "figureeight1", "--algos", "svmix", "--seeds", "0-2",
            "--episodes", "20", "--runs-dir", str(runs), "--workers", "1",
            "--trainer-cmd", " ".join(FAKE_CMD), "--population-cmd", " ".join(FAKE_POP),
            "--no-progress", "--json"]
    code = ("import sys; from tests.test_sweep import _parse; from svmix.commands import "
            "sweep; sys.exit(sweep.run(_parse(sys.argv[1:])))")
    env = {**os.environ, "FAKE_HANG_SEED": "2"}
    proc = subprocess.Popen([sys.executable, "-c", code, *argv], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    d = [runs / "figureeight1-v2" / "svmix" / f"seed{k}" for k in range(3)]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (
            (d[1] / "checkpoints" / "final.pt").is_file()
            and (d[2] / "checkpoints" / "latest.pt").is_file()):
        time.sleep(0.05)
    assert (d[2] / "checkpoints" / "latest.pt").is_file(), proc.stderr
    time.sleep(0.2)  # seed 2's first checkpoint written in full
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    first = json.loads(out)
    assert (first["done"], first["interrupted"]) == (2, 1), first
    assert not any(_alive(c["pid"]) for c in _calls(fake_env))  # the job was stopped
    mtimes = {p: p.stat().st_mtime_ns for k in (0, 1) for p in d[k].rglob("*")}
    n0 = len(_calls(fake_env))
    again = subprocess.run([sys.executable, "-c", code, *argv], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 0, again.stderr
    calls = _calls(fake_env)[n0:]
    # only seed 2 runs again, resumed (alone: one member is a plain `svmix train`)
    assert len(calls) == 1 and _seed(calls[0]["argv"]) == 2 and "--resume" in calls[0]["argv"]
    assert {p: p.stat().st_mtime_ns for k in (0, 1) for p in d[k].rglob("*")} == mtimes
    assert (d[2] / "checkpoints" / "final.pt").is_file()


# --- progress -----------------------------------------------------------------------------

def test_progress_reads_env_steps_and_eta_from_train_csv(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "train.csv").write_text("episode,env_steps,return\n1,100,0.5\n2,200,0.6\n")
    assert last_counters(d / "train.csv") == (2, 200)
    assert last_counters(tmp_path / "nope.csv") is None
    w = RunWatcher({str(d): 10})
    assert w.trained() == (0, 0) and w.episodes_left() == 8
    with open(d / "train.csv", "a") as f:
        f.write("3,300,0.7\n4,400,0.8\n")
    p = Progress(1, enabled=False, watcher=w)
    p.t0 -= 10.0  # as if it had run 10 s
    w.poll(force=True)
    assert w.trained() == (2, 200) and w.episodes_left() == 6
    assert p.steps_per_s() == pytest.approx(20.0, rel=0.05)
    assert p.eta_s() == pytest.approx(30.0, rel=0.05)  # 6 episodes left at 2 per 10 s
    assert "env-steps/s" in p.line() and "0/1 runs" in p.line()


# --- the real trainer ---------------------------------------------------------------------

def _metrics(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def _assert_same_metrics(a: Path, b: Path, tol: float = 1e-5) -> None:
    ra, rb = _metrics(a), _metrics(b)
    assert len(ra) == len(rb) > 0
    for x, y in zip(ra, rb):
        assert x.keys() == y.keys()
        for k in x:
            assert float(x[k]) == pytest.approx(float(y[k]), abs=tol), (a, k)


TINY = {"eval_every": 1, "test_episodes": 1, "horizon": 30}


def test_real_population_job_isolates_a_diverged_member_and_matches_solo(tmp_path):
    """Two real members in one `svmix population` job: one with lr_value 1e30 diverges and
    is reported; the other finishes and equals the same run trained by `svmix train`."""
    from svmix import cli
    cells = sg.Grid(["figureeight1"], ["svmix"], [0], 2, {"lr_value": [0.001, 1e30]},
                    dict(TINY)).cells()
    opts = sw.SweepOptions(runs_dir=tmp_path / "runs", workers=1, progress=False,
                           run_name_flag=False, run_timeout_s=300, population=2)
    summary = sw.run_sweep(cells, opts)
    assert summary["jobs"] == 1, summary
    res = {r["key"]: r for r in summary["runs"]}
    good, bad = (res[c.key] for c in cells)
    assert good["status"] == "done" and good["job_size"] == 2, good
    assert bad["status"] == "failed" and "not finite" in bad["error"], bad
    assert (Path(bad["run_dir"]) / "failed.json").is_file()
    _, rows = sw.plan(cells[:1], opts)
    solo = tmp_path / "solo"
    argv = rows[0]["member_argv"]["new"]
    argv[argv.index("--runs-dir") + 1] = str(solo)
    assert cli.main(["train", *argv, "--no-progress", "--no-tensorboard"]) == 0
    _assert_same_metrics(Path(good["run_dir"]) / "metrics.csv",
                         solo / "figureeight1-v2" / "svmix" / "seed0" / "metrics.csv")


@pytest.mark.slow
def test_real_population_sweep_equals_one_process_per_cell_and_resumes(tmp_path):
    """3 seeds x 2 algos: populations (one job per algo) against --population 1; then one
    member's final checkpoint is removed and the sweep run again: only that cell re-runs."""
    cells = sg.Grid(["figureeight1"], ["svmix", "qmix"], [0, 1, 2], 2, {},
                    {**TINY, "horizon": 50}).cells()
    out = {}
    for size in (3, 1):
        opts = sw.SweepOptions(runs_dir=tmp_path / f"p{size}", workers=2, progress=False,
                               run_name_flag=False, run_timeout_s=600, population=size)
        out[size] = sw.run_sweep(cells, opts)
        assert out[size]["done"] == 6, out[size]
    assert out[3]["jobs"] == 2 and out[1]["jobs"] == 6
    for c in cells:
        _assert_same_metrics(tmp_path / "p3" / c.key / "metrics.csv",
                             tmp_path / "p1" / c.key / "metrics.csv")
    d = tmp_path / "p3" / "figureeight1-v2" / "qmix" / "seed1"
    (d / "checkpoints" / "final.pt").unlink()
    (d / "summary.json").unlink()
    others = [tmp_path / "p3" / c.key for c in cells if c.key != "figureeight1-v2/qmix/seed1"]
    mtimes = {p: p.stat().st_mtime_ns for o in others for p in o.rglob("*")}
    again = sw.run_sweep(cells, sw.SweepOptions(runs_dir=tmp_path / "p3", workers=2,
                                                progress=False, run_name_flag=False))
    assert (again["skipped"], again["done"]) == (5, 1), again
    r = next(x for x in again["runs"] if x["status"] == "done")
    assert r["key"] == "figureeight1-v2/qmix/seed1" and r["modes"] == ["resume"]
    assert (d / "checkpoints" / "final.pt").is_file() and (d / "summary.json").is_file()
    assert {p: p.stat().st_mtime_ns for o in others for p in o.rglob("*")} == mtimes
    _assert_same_metrics(d / "metrics.csv", tmp_path / "p1" / "figureeight1-v2" / "qmix" /
                         "seed1" / "metrics.csv")


def test_ray_runs_a_population_job(tmp_path, fake_env):
    ray = pytest.importorskip(
        "ray", reason="Ray is not installed: pip install 'svmix[ray]' to test --ray")
    cells = sg.Grid(["figureeight1"], ["svmix"], [0, 1, 2], 10).cells()
    try:
        summary = sw.run_sweep(cells, _opts(tmp_path, use_ray=True, population=3))
    finally:
        ray.shutdown()
    assert summary["backend"] == "ray" and summary["done"] == 3, summary
    pops = [c["population"] for c in _calls(fake_env) if "population" in c]
    assert [len(p) for p in pops] == [3]
    assert all((tmp_path / "runs" / c.key / "checkpoints" / "final.pt").is_file()
               for c in cells)
