"""A run made on a benchmark state svmix no longer has is refused by `eval` and `--resume`
in one line that names the state and the commit that made the run; a run made before
versions existed, on what is now a registered version, is recognised as that version."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from svmix.experiments.protocol import configs_from_dict

TRAIN = ["train", "--scenario", "figureeight1-v1", "--algo", "idm", "--episodes", "1",
         "--eval-every", "1", "--test-episodes", "1", "--horizon", "20", "--no-progress",
         "--no-tensorboard"]


def _svmix(*args):
    return subprocess.run([sys.executable, "-m", "svmix", *args], capture_output=True,
                          text=True)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    out = _svmix(*TRAIN, "--runs-dir", str(root))
    assert out.returncode == 0, out.stderr
    return root / "figureeight1-v1" / "idm" / "seed0"


def _as_made_before_versions(cfg: dict, **fields) -> dict:
    """config.yaml as runs made before versions existed wrote it: no id or version."""
    sc = {k: v for k, v in cfg["scenario"].items()
          if k not in ("id", "label", "variants", "version", "reward", "headway_time_s")}
    sc.update(fields)
    return {**cfg, "scenario": sc,
            "protocol": {**cfg["protocol"], "scenario": "figureeight1"},
            "provenance": {**cfg.get("provenance", {}), "git_commit": "0123456789abcdef00"}}


def test_run_made_before_versions_on_todays_model_is_that_version(run_dir):
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    old = _as_made_before_versions(cfg, crossing="link_leader", junction_speeds="idm",
                                   tie_break="none", occupied_zone_blocks=True)
    pc, _ = configs_from_dict(old)
    assert pc.scenario == "figureeight1-v1"


@pytest.mark.parametrize("command", ["eval", "resume"])
def test_removed_state_is_refused_in_one_line(run_dir, tmp_path, command):
    import shutil
    run = tmp_path / "figureeight1-v1" / "idm" / "seed0"
    shutil.copytree(run_dir, run)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    old = _as_made_before_versions(cfg, crossing="fcfs", rl_speed_cap="failsafe")
    (run / "config.yaml").write_text(yaml.safe_dump(old))
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    if command == "eval":
        out = _svmix("eval", "--run", str(run), "--episodes", "1")
    else:
        out = _svmix("train", "--resume", "--runs-dir", str(tmp_path), "--scenario",
                     "figureeight1-v1", "--algo", "idm", "--episodes", "2", "--no-progress")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "unversioned development state of figureeight1" in lines[0]
    assert "crossing='fcfs'" in lines[0] and "rl_speed_cap='failsafe'" in lines[0]
    assert "svmix commit 0123456789ab" in lines[0]
    assert "Traceback" not in out.stderr
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before


def test_recorded_version_that_is_gone_is_refused(run_dir):
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    cfg["scenario"]["version"] = 9
    with pytest.raises(ValueError, match=r"made on figureeight1-v9 .* no longer has"):
        configs_from_dict(cfg)


def test_merge_run_made_before_versions_is_the_distance_version():
    """A merge run from before versions (no reward field: the distance penalty then) is
    merge1-v1 with no variant, not merge1-v2 with reward='distance'."""
    import dataclasses

    from svmix import registry
    rec = {k: v for k, v in dataclasses.asdict(registry.VERSIONS["merge1-v2"][0]).items()
           if k not in ("version", "reward", "headway_time_s")}
    rec.update(insertion="idm", junction="flow", right_of_way="ramp", rl_speed_cap="auto")
    assert registry.version_of_recorded(rec) == "merge1-v1"
    assert registry.overrides_of_recorded(rec, "merge1-v1") == {}
    rec["insertion"] = "failsafe"
    with pytest.raises(ValueError, match=r"development state of merge1 \(insertion='failsafe'"):
        registry.version_of_recorded(rec)
