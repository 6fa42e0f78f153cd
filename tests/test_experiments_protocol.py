"""The protocol and the run folders, through the `svmix train` / `svmix eval` commands."""

import csv
import json

import pytest
import torch

from svmix.cli import main
from svmix.registry import get_scenario, resolve

QUICK = ["--horizon", "30", "--no-progress", "--no-tensorboard"]


def _train(tmp_path, *extra, algo="svmix", scenario="figureeight1", episodes=3, every=1):
    argv = ["train", "--scenario", scenario, "--algo", algo, "--seed", "0", "--episodes",
            str(episodes), "--eval-every", str(every), "--runs-dir", str(tmp_path), *QUICK, *extra]
    return main(argv)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_short_run_writes_the_run_folder(tmp_path, capsys):
    argv = ["train", "--episodes", "3", "--eval-every", "2", "--runs-dir", str(tmp_path),
            "--horizon", "30", "--no-progress", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    run = tmp_path / "figureeight1-v2" / "svmix" / "seed0"
    for name in ("config.yaml", "metrics.csv", "train.csv", "curve.png", "summary.json",
                 "checkpoints/latest.pt", "checkpoints/final.pt"):
        assert (run / name).is_file(), name
    assert any((run / "tb").iterdir())
    rows = _rows(run / "metrics.csv")
    assert list(rows[0])[:6] == ["episode", "test_index", "utility", "mean_speed", "collided",
                                 "length"]
    # evaluated before training, after 2 episodes, and at the end (episode 3): 5 tests each
    assert [int(r["episode"]) for r in rows] == [0] * 5 + [2] * 5 + [3] * 5
    assert [int(r["test_index"]) for r in rows[:5]] == list(range(5))
    assert all(int(r["length"]) == 30 for r in rows)
    train = _rows(run / "train.csv")
    assert [int(r["episode"]) for r in train] == [1, 2, 3]
    for col in ("return", "utility", "value_loss", "actor_loss", "clip_fraction", "entropy",
                "mean_std"):
        assert col in train[0]
    assert summary["episodes_trained"] == 3 and summary["comm_overhead_per_update"] == 7 * 4 * 256
    cfg = (run / "config.yaml").read_text()
    assert "horizon_steps: 30" in cfg and "keep_prob: 0.7" in cfg


def test_resume_equals_uninterrupted_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(a, episodes=4, every=2) == 0
    assert _train(b, episodes=2, every=2) == 0
    assert _train(b, "--resume", episodes=4, every=2) == 0
    ra, rb = (p / "figureeight1-v2" / "svmix" / "seed0" for p in (a, b))
    assert (ra / "metrics.csv").read_text() == (rb / "metrics.csv").read_text()
    ta, tb = _rows(ra / "train.csv"), _rows(rb / "train.csv")
    assert [r["return"] for r in ta] == [r["return"] for r in tb]
    pa = torch.load(ra / "checkpoints" / "final.pt", weights_only=False)["policy"]["model"]
    pb = torch.load(rb / "checkpoints" / "final.pt", weights_only=False)["policy"]["model"]
    assert pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)


def test_existing_run_is_not_overwritten(tmp_path, capsys):
    assert _train(tmp_path, episodes=1) == 0
    marker = tmp_path / "figureeight1-v2" / "svmix" / "seed0" / "metrics.csv"
    before = marker.read_text()
    capsys.readouterr()
    assert _train(tmp_path, episodes=1) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert marker.read_text() == before
    assert _train(tmp_path, "--overwrite", episodes=1) == 0


def test_resume_without_checkpoint_is_a_clear_error(tmp_path, capsys):
    assert _train(tmp_path, "--resume", episodes=1) == 2
    assert "cannot resume" in capsys.readouterr().err


def test_dry_run_prints_parameter_counts(tmp_path, capsys):
    import yaml
    assert main(["train", "--dry-run", "--runs-dir", str(tmp_path), "--filters", "16"]) == 0
    cfg = yaml.safe_load(capsys.readouterr().out)  # valid YAML, the config.yaml to be
    assert cfg["parameter_counts"] == {"actor_per_agent": 4930, "critic_per_agent": 4865,
                                       "agent_total": 9795, "mixer": cfg["parameter_counts"]["mixer"]}
    assert cfg["parameter_counts"]["mixer"] > 0 and cfg["learner"]["num_filters"] == 16
    assert isinstance(cfg["learner"]["hidden"], list)
    assert not (tmp_path / "figureeight1").exists()
    assert main(["train", "--dry-run", "--json", "--algo", "vdn"]) == 0
    counts = json.loads(capsys.readouterr().out)["parameter_counts"]
    assert counts["mixer"] == 0 and counts["agent_total"] == 9795


@pytest.mark.parametrize("scenario", ["figureeight1", "merge1"])
@pytest.mark.parametrize("algo", ["svmix", "qmix", "vdn", "mgan", "idm"])
def test_every_algo_smoke_runs(tmp_path, algo, scenario, capsys):
    argv = ["train", "--scenario", scenario, "--algo", algo, "--episodes", "1", "--eval-every",
            "1", "--test-episodes", "2", "--runs-dir", str(tmp_path), "--horizon", "12",
            "--batch", "8", "--epochs", "1", "--no-progress", "--no-tensorboard", "--json"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    run = tmp_path / resolve(scenario) / algo / "seed0"
    rows = _rows(run / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == [0, 0, 1, 1]
    assert (run / "train.csv").is_file() and (run / "checkpoints" / "final.pt").is_file()
    assert s["algo"] == algo
    assert main(["eval", "--run", str(run), "--episodes", "2", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["episodes"]) == 2 and r["episodes"][0]["length"] <= 12


def test_bad_arguments_are_user_errors(tmp_path, capsys):
    assert main(["train", "--episodes", "-1", "--runs-dir", str(tmp_path)]) == 2
    assert "episodes" in capsys.readouterr().err
    assert main(["eval", "--run", str(tmp_path / "nope")]) == 2
