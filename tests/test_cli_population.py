"""The population entry points of the CLI: `svmix train --seeds` and `svmix population`."""

from __future__ import annotations

import argparse
import json

import pytest

from svmix.cli import main
from svmix.commands.argtypes import seed_list


def test_seed_lists_parse_and_bad_ones_say_why():
    assert seed_list("0-3") == [0, 1, 2, 3]
    assert seed_list("0,3,7") == [0, 3, 7]
    assert seed_list("5,0-2") == [0, 1, 2, 5]
    for bad, why in (("3-1", "low-high"), ("a", "not a seed list"), ("0,0", "twice"),
                     ("-1", "not a seed list")):
        with pytest.raises(argparse.ArgumentTypeError, match=why):
            seed_list(bad)


def test_train_seeds_writes_one_folder_per_seed(tmp_path, capsys):
    rc = main(["train", "--algo", "qmix", "--seeds", "0,2", "--episodes", "1", "--horizon",
               "30", "--runs-dir", str(tmp_path), "--no-progress", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["seed"] for s in out] == [0, 2]
    for k in (0, 2):
        run = tmp_path / "figureeight1-v2" / "qmix" / f"seed{k}"
        assert (run / "checkpoints" / "final.pt").is_file()
        assert "population:" in (run / "config.yaml").read_text()


@pytest.mark.parametrize("argv, msg", [
    (["--seeds", "0-1", "--seed", "3"], "--seed and --seeds exclude each other"),
    (["--seeds", "0-1", "--dry-run"], "--dry-run shows one run"),
    (["--seeds", "0-1", "--backend", "sumo"], "native backend"),
    (["--seeds", "0-1", "--algo", "idm"], "idm has no learner"),
    (["--population", "2"], "--population S needs --seeds"),
])
def test_train_seeds_refuses_bad_combinations_in_one_line(tmp_path, capsys, argv, msg):
    rc = main(["train", *argv, "--runs-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())


def test_population_members_file_errors_name_the_problem(tmp_path, capsys):
    assert main(["population", "--members", str(tmp_path / "nope.json")]) == 2
    assert "no such file" in capsys.readouterr().err
    f = tmp_path / "m.json"
    f.write_text(json.dumps({"members": [["--seed", "0", "--seeds", "0-1"]]}))
    assert main(["population", "--members", str(f)]) == 2
    assert "member 0: --seeds is a process option" in capsys.readouterr().err
    f.write_text(json.dumps({"members": "x"}))
    assert main(["population", "--members", str(f)]) == 2
    assert "expected" in capsys.readouterr().err


def test_train_set_changes_the_scenario_and_is_recorded(tmp_path):
    """--set FIELD=VALUE reaches the env, the config and a re-evaluation; members that
    differ only in it are not batched into one population."""
    import yaml

    from svmix.experiments.population import group_members
    from svmix.experiments.protocol import ProtocolConfig, load_run
    argv = ["train", "--algo", "qmix", "--episodes", "1", "--horizon", "20", "--no-progress",
            "--test-episodes", "2", "--no-tensorboard", "--set", "rl_protected=false",
            "--set", "start=flow", "--runs-dir", str(tmp_path)]
    assert main(argv) == 0
    run = tmp_path / "figureeight1-v2" / "qmix" / "seed0"
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["protocol"]["scenario_overrides"] == {"rl_protected": False, "start": "flow"}
    assert cfg["scenario"]["rl_protected"] is False and cfg["scenario"]["start"] == "flow"
    assert cfg["scenario"]["variants"] == {"rl_protected": False, "start": "flow",
                                           "horizon_steps": 20}
    pc, env, _, _ = load_run(run)
    assert env.scenario.rl_protected is False and env.scenario.start == "flow"
    env.close()
    _, env, _, _ = load_run(run, rl_protected=True)  # a field given here wins
    assert env.scenario.rl_protected is True and env.scenario.start == "flow"
    env.close()
    specs = [(ProtocolConfig(algo="idm"), None),
             (ProtocolConfig(algo="idm", scenario_overrides={"rl_protected": False}),
              None), (ProtocolConfig(algo="idm"), None)]
    assert group_members(specs) == [[0, 2], [1]]
