"""The simulator-facing commands: baseline, bench, and their handling of bad input."""

from __future__ import annotations

import json

import pytest

from svmix.cli import main


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("scenario,horizon", [("figureeight1", 60), ("merge1", 40)])
def test_baseline_json(capsys, scenario, horizon):
    rc, out, _ = _run(capsys, ["baseline", "--scenario", scenario, "--episodes", "3",
                               "--horizon", str(horizon), "--json"])
    assert rc == 0
    r = json.loads(out)  # stdout is exactly one JSON object
    for key in ("utility_mean", "utility_std", "utility", "mean_speed_mps", "collisions",
                "collision_rate", "episodes", "episode_length_mean"):
        assert key in r
    assert r["episodes"] == 3 and len(r["utility"]) == 3
    assert all(0.0 <= u <= 1.0 for u in r["utility"])
    assert 0.0 <= r["utility_mean"] <= 1.0 and r["utility_std"] >= 0.0
    if scenario.startswith("merge"):
        assert r["collisions"] == 0 and r["collision_rate"] == 0.0  # IDM never collides
        assert r["episode_length_mean"] == horizon
    else:  # Flow's crossing: humans entering together collide (SPEC 1.1), nothing else
        assert r["collision_rate"] == pytest.approx(r["collisions"] / 3)
        assert (r["episode_length_mean"] == horizon) == (r["collisions"] == 0)
    assert 0.0 < r["mean_speed_mps"] < 30.0
    if scenario.startswith("merge"):
        # 2100 veh/h over 40 s is ~23 vehicles due; the first leave after ~30 s at most.
        assert 15 <= r["inserted_mean"] <= 30
        assert 0 <= r["exited_mean"] < r["inserted_mean"]
    else:
        assert "inserted_mean" not in r


def test_baseline_text(capsys):
    rc, out, _ = _run(capsys, ["baseline", "--scenario", "figureeight1", "--episodes", "2",
                               "--horizon", "20"])
    assert rc == 0
    assert "utility U" in out and "±" in out and "collisions" in out and "0/2" in out


def test_baseline_figure_eight_seeds_differ(capsys):
    # Figure Eight humans have noise: episodes of one batch are not copies of each other.
    rc, out, _ = _run(capsys, ["baseline", "--scenario", "figureeight1", "--episodes", "2",
                               "--horizon", "50", "--json"])
    u = json.loads(out)["utility"]
    assert rc == 0 and u[0] != u[1]


def test_baseline_set_changes_the_scenario_and_names_a_bad_field(capsys):
    """--set FIELD=VALUE: a variant (RL vehicles not held at the crossing, Flow's start) gives
    a different episode from the version, is recorded in the result and labels it; a bad
    value, or a field that is not a variant, is one line naming the field."""
    args = ["baseline", "--scenario", "figureeight1", "--episodes", "2", "--horizon", "300",
            "--json"]
    rc, out, _ = _run(capsys, args)
    default = json.loads(out)
    rc2, out2, _ = _run(capsys, args + ["--set", "start=\"flow\""])
    flow = json.loads(out2)
    assert rc == rc2 == 0
    assert flow["scenario_overrides"] == {"start": "flow"}
    assert flow["scenario"] == "figureeight1-v2 (start='flow')"
    assert default["scenario_overrides"] == {} and default["scenario"] == "figureeight1-v2"
    assert flow["utility"] != default["utility"]
    rc, _, err = _run(capsys, ["baseline", "--set", "start=\"yield\""])
    assert rc == 2 and "start='yield' is invalid" in err and "Traceback" not in err
    rc, _, err = _run(capsys, ["baseline", "--set", "human_noise_std=0"])
    assert rc == 2 and "human_noise_std is not a variant of figureeight1-v2" in err
    assert len(err.strip().splitlines()) == 1


def test_baseline_reports_both_reward_terms_and_the_queue(capsys):
    """Merge: U's speed term and headway penalty apart (U = speed - penalty here, as the
    floor at 0 is not reached), Flow's metric, exits and the waiting vehicles."""
    rc, out, _ = _run(capsys, ["baseline", "--scenario", "merge1", "--episodes", "2",
                               "--horizon", "200", "--json"])
    r = json.loads(out)
    assert rc == 0 and r["scenario"] == "merge1-v2" and r["reward"] == "flow"
    assert r["utility_mean"] == pytest.approx(r["speed_term_mean"] - r["headway_penalty_mean"])
    assert r["speed_term_mean"] > 0.3 and r["mean_speed_mps"] > 0
    assert r["exited_mean"] > 0 and "waiting_end_mean" in r


def test_bench_json(capsys):
    rc, out, err = _run(capsys, ["bench", "--scenarios", "figureeight1,merge1", "--batch",
                                 "1,4", "--steps", "3", "--repeats", "2", "--warmup", "2",
                                 "--json"])
    assert rc == 0
    r = json.loads(out)
    rows = r["rows"]
    assert [(x["scenario"], x["batch"]) for x in rows] == [
        ("figureeight1", 1), ("figureeight1", 4), ("merge1", 1), ("merge1", 4)]
    assert all(x["env_steps_per_s"] > 0 and x["ms_per_step"] > 0 for x in rows)
    assert all(len(x["times_s"]) == 2 for x in rows)
    assert "bench:" in err  # progress goes to stderr, not into the JSON


def test_bench_table():
    from svmix.bench import format_table, run_bench
    r = run_bench(["figureeight1"], [2], steps=2, repeats=1, warmup=0)
    text = format_table(r)
    md = format_table(r, markdown=True)
    assert "env-steps/s" in text and "figureeight1" in text
    assert md.splitlines()[0].startswith("| scenario") and md.count("\n|") >= 2
    assert r["rows"][0]["env_steps_per_s"] > 0


def _error(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "Traceback" not in err
    return lines[0]


def test_bad_input_exit_2(capsys, tmp_path):
    msg = _error(capsys, ["baseline", "--scenario", "nosuch", "--episodes", "1"])
    assert "nosuch" in msg and "figureeight1" in msg
    msg = _error(capsys, ["baseline", "--episodes", "0"])
    assert "episodes" in msg and ">= 1" in msg
    assert "svmix train --episodes 0 evaluates an untrained policy" in msg  # why 0 differs
    msg = _error(capsys, ["baseline", "--episodes", "-3"])
    assert "episodes" in msg
    msg = _error(capsys, ["render", "--scenario", "merge1", "--out", str(tmp_path / "a.jpg")])
    assert ".jpg" in msg and ".gif" in msg and ".png" in msg
    msg = _error(capsys, ["render", "--scenario", "nosuch", "--out", str(tmp_path / "a.png")])
    assert "nosuch" in msg
    msg = _error(capsys, ["bench", "--scenarios", "nosuch", "--steps", "1"])
    assert "nosuch" in msg
    msg = _error(capsys, ["bench", "--batch", "0", "--steps", "1"])
    assert "batch" in msg


def test_bench_sumo_unavailable_is_a_clear_error(capsys, monkeypatch):
    import svmix.backends as kern

    def no_sumo(*a, **k):
        raise RuntimeError("backend='sumo' needs SUMO: pip install 'svmix[sumo]'")
    monkeypatch.setattr(kern, "make_kernel", no_sumo)
    for be in ("sumo", "both"):
        msg = _error(capsys, ["bench", "--backend", be, "--steps", "1", "--batch", "1"])
        assert "sumo" in msg and "not available" in msg
