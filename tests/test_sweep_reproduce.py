"""svmix reproduce end to end with the fake trainer: the sweep, then a report marked reduced."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from svmix.commands import reproduce as reproduce_cmd

FAKE = Path(__file__).parent / "fixtures" / "fake_trainer.py"


def _parse(argv):
    parser = argparse.ArgumentParser()
    reproduce_cmd.add_parser(parser.add_subparsers())
    return parser.parse_args(["reproduce", *argv])


def test_reproduce_quick_sweeps_then_reports_reduced(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FAKE_TRAINER_LOG", str(tmp_path / "calls.jsonl"))
    monkeypatch.setenv("FAKE_FAIL_ALWAYS", "firl")  # a method the trainer lacks
    runs = tmp_path / "runs"
    args = _parse(["--scenario", "figureeight1", "--quick", "--seeds", "2", "--episodes", "30",
                   "--runs-dir", str(runs), "--workers", "2", "--no-progress", "--json",
                   "--trainer-cmd", f"{sys.executable} {FAKE}"])
    assert reproduce_cmd.run(args) == 1  # firl failed: reported, the others ran
    res = json.loads(capsys.readouterr().out)
    assert (res["sweep"]["done"], res["sweep"]["failed"]) == (8, 2)
    calls = [json.loads(x)["argv"] for x in (tmp_path / "calls.jsonl").read_text().splitlines()]
    first = calls[0]
    # the paper's horizon and 5 test episodes: only seeds and episodes are cut
    assert "--horizon" not in first and first[first.index("--test-episodes") + 1] == "5"
    md = (runs / "report" / "report.md").read_text()
    assert "REDUCED RUN" in md and "2 seeds, 30 episodes" in md
    # the failed method is named, not dropped
    assert "`figureeight1-v2/firl/seed0` | missing" in md
    assert "failed after 2 attempt(s): exit 3 — fake trainer: failing on purpose" in md
    assert (runs / "report" / "curves_figureeight1-v2.svg").is_file()


def test_reproduce_study_dry_run_lists_the_cells(tmp_path, capsys):
    args = _parse(["--study", "sgnn", "--dry-run", "--runs-dir", str(tmp_path), "--json",
                   "--trainer-cmd", f"{sys.executable} {FAKE}"])
    assert reproduce_cmd.run(args) == 0
    plan = json.loads(capsys.readouterr().out)["sweep"]
    assert plan["total"] == 13 * 5 and plan["fresh"] == 65
    assert not (tmp_path / "sweep-manifest.json").exists()  # a dry run writes nothing


def test_reproduce_packs_the_seeds_of_each_learner_into_populations(tmp_path, capsys):
    """Default trainer: each learner's 10 seeds are one population job, IDM runs alone;
    --population 1 is one `svmix train` per run."""
    args = _parse(["--scenario", "figureeight1", "--dry-run", "--runs-dir", str(tmp_path),
                   "--workers", "2", "--json"])
    assert reproduce_cmd.run(args) == 0
    plan = json.loads(capsys.readouterr().out)["sweep"]
    assert plan["population"] == 16 and plan["jobs"] == 4 + 10
    members = {}
    for r in plan["runs"]:
        members.setdefault(r["key"].split("/")[1], set()).add(r["members"])
        if r["members"] > 1:
            assert "population" in r["argv"] and "--no-progress" not in r["argv"][
                r["argv"].index("--members"):]
    assert members == {"svmix": {10}, "qmix": {10}, "mgan": {10}, "firl": {10}, "idm": {1}}
    args = _parse(["--scenario", "figureeight1", "--dry-run", "--runs-dir", str(tmp_path),
                   "--workers", "2", "--json", "--population", "1"])
    assert reproduce_cmd.run(args) == 0
    plan = json.loads(capsys.readouterr().out)["sweep"]
    assert plan["jobs"] == 50 and all("train" in r["argv"] for r in plan["runs"])


def test_reproduce_algos_runs_only_the_named_methods(tmp_path, capsys):
    """--algos adds references to a finished experiment without touching its other runs:
    the same seeds and protocol, only the methods named."""
    args = _parse(["--scenario", "figureeight1", "--algos", "vdn, mappo,vdn", "--preset",
                   "tuned", "--dry-run", "--runs-dir", str(tmp_path), "--json"])
    assert reproduce_cmd.run(args) == 0
    plan = json.loads(capsys.readouterr().out)["sweep"]
    keys = sorted(r["key"] for r in plan["runs"])
    assert keys == sorted(f"figureeight1-v2/{a}/seed{s}" for a in ("vdn", "mappo")
                          for s in range(10))
    for r in plan["runs"]:
        argv = r["argv"]
        assert argv[argv.index("--episodes") + 1] == "300"
        assert argv[argv.index("--preset") + 1] == "tuned"


def test_asking_for_the_protocols_own_seeds_is_not_a_reduced_run(tmp_path, capsys):
    """--seeds 10 on figureeight1 is the paper's size: no 'reduced' label; --seeds 3 is."""
    def reduced(seeds):
        args = _parse(["--scenario", "figureeight1", "--seeds", seeds, "--dry-run", "--json",
                       "--runs-dir", str(tmp_path), "--trainer-cmd", f"{sys.executable} {FAKE}"])
        assert reproduce_cmd.run(args) == 0
        return json.loads(capsys.readouterr().out)["reduced"]
    assert reduced("10") is None
    assert "3 seeds" in reduced("3")


def test_a_larger_budget_is_labelled_extended_not_reduced(tmp_path, capsys):
    def note(*flags):
        args = _parse(["--scenario", "figureeight1", *flags, "--dry-run", "--json",
                       "--runs-dir", str(tmp_path), "--trainer-cmd", f"{sys.executable} {FAKE}"])
        assert reproduce_cmd.run(args) == 0
        return json.loads(capsys.readouterr().out)["reduced"]
    assert note("--episodes", "1500") == ("extended run (svmix reproduce with overrides): "
                                          "1500 episodes (protocol: 300)")
    assert note("--seeds", "5", "--episodes", "1500").startswith("off the paper's protocol")
    assert note("--seeds", "3") == ("reduced run (svmix reproduce with overrides): "
                                    "3 seeds on figureeight1 (protocol: 10)")


def test_an_extended_report_is_not_called_reduced(tmp_path):
    from svmix.experiments.report.build import build_report
    from tests.test_report import make_run
    note = "extended run (svmix reproduce with overrides): 1500 episodes (protocol: 300)"
    runs = tmp_path / "runs"
    make_run(runs, "figureeight1/svmix/seed0", "figureeight1", "svmix", 0,
             {0: [(0.1, 5.0, 0)] * 2, 30: [(0.2, 5.0, 0)] * 2, 60: [(0.3, 5.0, 0)] * 2})
    md = Path(build_report(runs, tmp_path / "r", reduced=note, bootstrap_reps=20)["report"]).read_text()
    assert "OFF THE PAPER'S PROTOCOL — " + note in md and "REDUCED RUN" not in md


def test_a_versioned_id_reruns_that_version_with_its_experiments_size(tmp_path, capsys):
    """--scenario figureeight1-v1 plans the paper's figure-eight experiment (10 seeds) on v1,
    the bare name on the latest version; another benchmark is a one-line error."""
    import pytest
    from svmix import registry

    def keys(scenario):
        args = _parse(["--scenario", scenario, "--algos", "svmix", "--dry-run", "--json",
                       "--runs-dir", str(tmp_path)])
        assert reproduce_cmd.run(args) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["reduced"] is None
        return sorted(r["key"] for r in out["sweep"]["runs"])
    assert keys("figureeight1-v1") == [f"figureeight1-v1/svmix/seed{s}" for s in range(10)]
    latest = registry.LATEST["figureeight1"]
    assert keys("figureeight1") == [f"{latest}/svmix/seed{s}" for s in range(10)]
    assert keys("merge1-v1") == [f"merge1-v1/svmix/seed{s}" for s in range(5)]
    for bad, says in (("merge1-queue", "run on figureeight1 and merge1"),
                      ("nowhere0", "is unknown")):
        with pytest.raises(ValueError, match=says) as e:
            reproduce_cmd.run(_parse(["--scenario", bad, "--dry-run", "--runs-dir",
                                      str(tmp_path)]))
        assert "\n" not in str(e.value)
