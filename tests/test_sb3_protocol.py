"""benchmarks/sb3_protocol.py: SB3 PPO trained and tested under the paper's protocol, as a run
folder the report reads."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3", reason="pip install 'svmix[sb3]' to test SB3")

from svmix.algos.presets import resolve  # noqa: E402
from svmix.experiments import protocol, run_lock, runs  # noqa: E402
from svmix.experiments.report.data import discover  # noqa: E402

_SPEC = importlib.util.spec_from_file_location(
    "sb3_protocol", Path(__file__).resolve().parents[1] / "benchmarks" / "sb3_protocol.py")
sb3_protocol = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(sb3_protocol)

QUICK = ["--scenario", "figureeight1", "--episodes", "2", "--eval-every", "1", "--horizon", "30"]


@pytest.fixture(scope="module")
def sb3_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("sb3")
    assert sb3_protocol.main([*QUICK, "--seeds", "0", "--runs-dir", str(d)]) == 0
    return d


def test_a_run_is_a_run_folder_tested_on_the_protocols_schedule(sb3_runs):
    folder = sb3_runs / "figureeight1-v2" / "sb3_ppo" / "seed0"
    rows = runs.read_csv(folder / "metrics.csv")
    # tests before training and after each of the 2 episodes, 5 episodes each
    assert [int(r["episode"]) for r in rows] == [0] * 5 + [1] * 5 + [2] * 5
    assert all(int(r["length"]) <= 30 for r in rows)
    summary = runs.read_json(folder / "summary.json")
    assert summary["episodes"] == 2 and summary["evaluations"] == 3
    assert summary["env_steps"] == 60  # 2 episodes of the 30-step horizon, no collision
    cfg = runs.read_config(folder / "config.yaml")
    assert cfg["protocol"]["algo"] == "sb3_ppo" and cfg["learner"]["n_steps"] == 2048


def test_its_tests_use_the_same_traffic_as_svmix_runs_of_the_seed(tmp_path, monkeypatch):
    """With the tested actions replaced by IDM's, every evaluation of the SB3 run must score
    what svmix's IDM run of the same seed scores there: the same test episodes."""
    monkeypatch.setattr(sb3_protocol._DeterministicSB3, "act", lambda self, obs, **kw: (None, None))
    assert sb3_protocol.main([*QUICK, "--seeds", "3", "--runs-dir", str(tmp_path / "sb3")]) == 0
    pc = protocol.ProtocolConfig(scenario="figureeight1", algo="idm", seed=3, episodes=2,
                                 eval_every=1, horizon=30)
    mine = protocol.train(pc, resolve("paper", "idm"), runs_dir=tmp_path / "idm",
                          progress=False, tensorboard=False)
    idm_rows = runs.read_csv(Path(mine["run_dir"]) / "metrics.csv")
    sb3_rows = runs.read_csv(tmp_path / "sb3" / "figureeight1-v2" / "sb3_ppo" / "seed3"
                             / "metrics.csv")
    assert len(sb3_rows) == len(idm_rows) == 15
    assert [r["utility"] for r in sb3_rows] == [r["utility"] for r in idm_rows]
    assert len({r["utility"] for r in sb3_rows}) > 3  # the evaluations' traffic differs


def test_the_reports_discovery_reads_it_as_a_run_of_its_benchmark(sb3_runs):
    (run,) = discover(sb3_runs)
    assert run.algo == "sb3_ppo" and run.scenario == "figureeight1-v2" and run.seed == 0
    assert any("horizon 30" in d for d in run.departures())  # a quick run says so


def test_a_finished_run_is_skipped_and_a_written_one_refused(sb3_runs, capsys):
    folder = sb3_runs / "figureeight1-v2" / "sb3_ppo" / "seed0"
    before = (folder / "metrics.csv").read_text()
    assert sb3_protocol.main([*QUICK, "--seeds", "0", "--runs-dir", str(sb3_runs)]) == 0
    assert "finished already, skipped" in capsys.readouterr().out
    assert (folder / "metrics.csv").read_text() == before
    busy = sb3_runs / "figureeight1-v2" / "sb3_ppo" / "seed1"
    with run_lock.acquire(busy):
        assert sb3_protocol.main([*QUICK, "--seeds", "1", "--runs-dir", str(sb3_runs)]) == 2
    assert run_lock.IN_USE_PHRASE in capsys.readouterr().err
    assert not (busy / "metrics.csv").exists()


def test_bad_seeds_are_named(capsys):
    assert sb3_protocol.main(["--seeds", "a-b", "--runs-dir", "x"]) == 2
    assert "--seeds 'a-b' is invalid" in capsys.readouterr().err


def test_the_report_tables_it_as_a_finished_method_named_sb3_ppo(sb3_runs, tmp_path):
    from svmix.experiments.report import tables as report_tables
    (run,) = discover(sb3_runs)
    assert run.finished and not any("unfinished" in p for p in run.problems())
    assert report_tables.is_plain(run.variant)
    assert report_tables.label(run.variant) == "SB3 PPO"
    # without its summary.json (the runner's last write) the same folder is unfinished
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(sb3_runs, copy)
    (copy / "figureeight1-v2" / "sb3_ppo" / "seed0" / "summary.json").unlink()
    (half,) = discover(copy)
    assert not half.finished
    assert "unfinished: no summary.json" in half.problems()


class _Killed(Exception):
    pass


def test_a_run_killed_midway_resumes_from_its_last_test(tmp_path, monkeypatch):
    args = ["--scenario", "figureeight1", "--episodes", "4", "--eval-every", "1",
            "--horizon", "30", "--seeds", "0", "--runs-dir", str(tmp_path)]
    folder = tmp_path / "figureeight1-v2" / "sb3_ppo" / "seed0"
    real_tests = protocol.run_tests

    def dies_at_the_fourth_test(policy, env, seed, index):
        if index == 3:  # episode 3 trained, its test not run: the last checkpoint is episode 2's
            raise _Killed
        return real_tests(policy, env, seed, index)

    monkeypatch.setattr(protocol, "run_tests", dies_at_the_fourth_test)
    with pytest.raises(_Killed):
        sb3_protocol.main(args)
    assert not (folder / "summary.json").exists()
    kept = runs.read_csv(folder / "metrics.csv")
    assert [int(r["episode"]) for r in kept] == [0] * 5 + [1] * 5 + [2] * 5
    saved = runs.read_json(folder / "sb3_checkpoint" / "state.json")
    assert saved["episodes"] == 2 and saved["evals"] == 3 and saved["env_steps"] == 60

    # mark the checkpoint's parameters: a resume that started from a fresh model loses the mark
    import torch
    from stable_baselines3 import PPO
    ckpt = folder / "sb3_checkpoint" / "model.zip"
    marked = PPO.load(ckpt, device="cpu")
    with torch.no_grad():
        marked.policy.action_net.bias.add_(0.25)
    mark = marked.policy.action_net.bias.clone()
    marked.save(ckpt)

    monkeypatch.setattr(protocol, "run_tests", real_tests)
    assert sb3_protocol.main(args) == 0
    rows = runs.read_csv(folder / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == [0] * 5 + [1] * 5 + [2] * 5 + [3] * 5 + [4] * 5
    assert rows[:15] == kept  # what the first start tested stays as it was
    summary = runs.read_json(folder / "summary.json")
    assert summary["episodes"] == 4 and summary["evaluations"] == 5
    assert summary["env_steps"] == 120 and summary["starts"] == 2
    # 120 env steps x 7 sub-envs is under SB3's 2,048-step rollout: no update after the resume,
    # so the last saved model is the loaded one, mark included
    final = PPO.load(ckpt, device="cpu")
    assert torch.equal(final.policy.action_net.bias, mark)
