"""Provenance in config.yaml / summary.json, `train --config` reruns a run, `--dry-run`
prints the config.yaml the run writes."""

import json

import yaml

from svmix import __version__
from svmix.cli import main

QUICK = ["--horizon", "20", "--no-progress", "--no-tensorboard", "--episodes", "2",
         "--eval-every", "1", "--test-episodes", "2", "--lr-actor", "0.002"]


def _run(root, algo="svmix", seed=0):
    return root / "figureeight1-v2" / algo / f"seed{seed}"


def test_provenance_recorded(tmp_path, capsys):
    assert main(["train", "--runs-dir", str(tmp_path), *QUICK]) == 0
    cfg = yaml.safe_load((_run(tmp_path) / "config.yaml").read_text())
    prov = cfg["provenance"]
    assert prov["svmix_version"] == __version__
    for key in ("git_commit", "git_dirty", "python", "torch", "numpy", "numba", "sumo",
                "command", "started_utc", "host_cpus"):
        assert key in prov, key
    assert prov["torch"].startswith("2.") and prov["numpy"] and prov["host_cpus"] >= 1
    assert prov["command"].startswith("svmix train --runs-dir ") and "--lr-actor 0.002" in \
        prov["command"]
    summary = json.loads((_run(tmp_path) / "summary.json").read_text())
    assert summary["provenance"]["started_utc"] == prov["started_utc"]
    assert summary["provenance"]["finished_utc"] >= prov["started_utc"]


def test_config_file_reruns_the_run_and_dry_run_is_that_file(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["train", "--runs-dir", str(a), *QUICK]) == 0
    capsys.readouterr()
    cfg_file = _run(a) / "config.yaml"
    # --dry-run with the same flags prints the same YAML (provenance times aside)
    assert main(["train", "--runs-dir", str(a), "--dry-run", *QUICK]) == 0
    dry = yaml.safe_load(capsys.readouterr().out)
    saved = yaml.safe_load(cfg_file.read_text())
    for d in (dry, saved):
        for k in ("started_utc", "command"):
            d["provenance"].pop(k)
    assert dry == saved
    # the saved config alone reruns the run: the same test results
    assert main(["train", "--config", str(cfg_file), "--runs-dir", str(b), "--no-progress",
                 "--no-tensorboard"]) == 0
    assert (_run(b) / "metrics.csv").read_text() == (_run(a) / "metrics.csv").read_text()
    # a flag given with --config wins over the file
    assert main(["train", "--config", str(cfg_file), "--runs-dir", str(b), "--seed", "3",
                 "--dry-run", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["config"]["protocol"]["seed"] == 3
    assert out["config"]["protocol"]["horizon"] == 20
    assert out["config"]["learner"]["lr_actor"] == 0.002
