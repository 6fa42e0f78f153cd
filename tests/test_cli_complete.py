"""The CLI's finishing touches: eval options, render --run, --version, python -m svmix,
defaults in --help, reproduce --dry-run listing its runs."""

import json
import subprocess
import sys

import pytest
from PIL import Image

from svmix import __version__
from svmix.cli import main

QUICK = ["--horizon", "15", "--no-progress", "--no-tensorboard", "--episodes", "1",
         "--eval-every", "1", "--test-episodes", "2"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli-complete")
    assert main(["train", "--runs-dir", str(root), *QUICK]) == 0
    return root / "figureeight1-v2" / "svmix" / "seed0"


def _eval(capsys, run_dir, *extra):
    assert main(["eval", "--run", str(run_dir), "--episodes", "2", "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_eval_seed_stochastic_and_threads(run_dir, capsys):
    import torch
    torch.set_num_threads(4)
    a = _eval(capsys, run_dir)
    assert torch.get_num_threads() == 1  # one torch thread by default
    assert a == _eval(capsys, run_dir)  # reproducible test traffic
    b = _eval(capsys, run_dir, "--seed", "123")
    assert b["seed"] == 123 and b["utility_mean"] != a["utility_mean"]
    s1 = _eval(capsys, run_dir, "--stochastic", "--seed", "5")
    s2 = _eval(capsys, run_dir, "--stochastic", "--seed", "5")
    assert s1["stochastic"] and s1 == s2  # sampled, but seeded
    assert s1["utility_mean"] != _eval(capsys, run_dir, "--seed", "5")["utility_mean"]
    assert a["backend"] == "native"


def test_eval_on_another_version_of_the_benchmark(run_dir, capsys):
    own = _eval(capsys, run_dir)
    other = _eval(capsys, run_dir, "--scenario", "figureeight1-v1")
    assert own["scenario"] == "figureeight1-v2" and other["scenario"] == "figureeight1-v1"
    assert len(other["episodes"]) == len(own["episodes"])


def test_eval_on_sumo(run_dir, capsys):
    pytest.importorskip("libsumo", reason="SUMO is not installed: pip install 'svmix[sumo]'")
    r = _eval(capsys, run_dir, "--backend", "sumo")
    assert r["backend"] == "sumo" and len(r["episodes"]) == 2


def test_render_trained_policy(run_dir, tmp_path, capsys):
    out = tmp_path / "trained.gif"
    assert main(["render", "--run", str(run_dir), "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["policy"].startswith("trained (svmix") and r["scenario"] == "figureeight1-v2"
    assert r["steps"] == 15  # the run's own horizon
    from svmix import get_scenario
    dt = get_scenario("figureeight1").dt_s
    assert r["final_time_s"] == pytest.approx(15 * dt)  # the episode's end, not a reset
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == r["frames"] > 1


def test_version_and_python_m(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"svmix {__version__}"
    out = subprocess.run([sys.executable, "-m", "svmix", "--version"], capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == f"svmix {__version__}"


@pytest.mark.parametrize("cmd,flag,default", [
    ("train", "--eval-every", "10"), ("train", "--runs-dir", "runs"),
    ("train", "--checkpoint-every", "1"), ("eval", "--episodes", "5"),
    ("render", "--fps", "10"), ("baseline", "--episodes", "5"),
    ("bench", "--steps", "100"), ("report", "--out", "report")])
def test_help_shows_defaults(capsys, cmd, flag, default):
    assert main([cmd, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split("options:", 1)[1].split())
    after = text.split(flag, 1)[1].split(" --", 1)[0]
    assert f"default: {default})" in after or f"default {default})" in after, after


def test_reproduce_dry_run_lists_its_runs(tmp_path, capsys):
    assert main(["reproduce", "--dry-run", "--quick", "--runs-dir", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("reproduce plan: 15 runs")
    listed = [ln for ln in lines if ln.strip().startswith("new ")]
    assert len(listed) == 15 and any("figureeight1-v2/mgan/seed2" in ln for ln in listed)
    assert not any(tmp_path.iterdir())


def test_train_zero_episodes_evaluates_once(tmp_path, capsys):
    """--episodes 0 trains nothing: it builds the run, evaluates the untrained policy once
    and writes the folder (baseline refuses 0, having nothing to do: test_cli_sim)."""
    args = ["train", "--runs-dir", str(tmp_path), "--horizon", "15", "--no-progress",
            "--no-tensorboard", "--episodes", "0", "--test-episodes", "2", "--json"]
    assert main(args) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["episodes_trained"] == 0
    d = tmp_path / "figureeight1-v2" / "svmix" / "seed0"
    rows = (d / "metrics.csv").read_text().splitlines()[1:]
    assert [r.split(",")[:2] for r in rows] == [["0", "0"], ["0", "1"]]  # one evaluation
    assert (d / "checkpoints" / "final.pt").is_file() and (d / "config.yaml").is_file()
    main(["train", "--help"])  # main returns 0 after --help
    assert "0 trains nothing" in " ".join(capsys.readouterr().out.split())
