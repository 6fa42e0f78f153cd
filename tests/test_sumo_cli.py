"""Every command that runs episodes takes --backend sumo unchanged (skipped without SUMO)."""

import json

import pytest

pytest.importorskip("libsumo", reason="SUMO not installed: pip install 'svmix[sumo]'")

from svmix.cli import main  # noqa: E402


def test_train_on_sumo_writes_a_run(tmp_path, capsys):
    rc = main(["train", "--backend", "sumo", "--scenario", "figureeight1", "--episodes", "1",
               "--horizon", "20", "--eval-every", "1", "--test-episodes", "1",
               "--runs-dir", str(tmp_path), "--no-progress", "--no-tensorboard", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["env_steps"] == 20 and out["final_collision_rate"] == 0.0
    cfg = (tmp_path / "figureeight1-v2" / "svmix" / "seed0" / "config.yaml").read_text()
    assert "backend: sumo" in cfg


def test_baseline_on_sumo(capsys):
    rc = main(["baseline", "--backend", "sumo", "--scenario", "merge1", "--episodes", "1",
               "--horizon", "30", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["collisions"] == 0 and 0.0 < r["utility_mean"] <= 1.0
