"""`svmix flow-table` end to end at a tiny budget, its one-line errors, and resumes."""

import csv
import json
import subprocess
import sys

import pytest

from svmix.cli import main
from svmix.commands import flow_table as cmd
from svmix.experiments import flow_table as ft


def test_parser_names_match_the_experiment():
    assert cmd.BENCHMARKS == ft.BENCHMARKS and cmd.ALGOS == ft.ALGOS
    assert cmd.QUEUE_BENCHMARKS == ft.QUEUE_BENCHMARKS
    assert set(ft.FLOW_TABLE) == set(ft.BENCHMARKS)


def test_plan_scales_flows_budget():
    assert ft.plan_for(1.0) == ft.Plan(500, 50)
    assert ft.plan_for(0.05) == ft.Plan(25, 50)
    assert ft.plan_for(0.001) == ft.Plan(1, 26)  # below one iteration: fewer rollouts, even


def test_flow_table_end_to_end(tmp_path, capsys):
    runs, out = tmp_path / "runs", tmp_path / "out"
    argv = ["flow-table", "--benchmarks", "merge1", "--algos", "ars,es", "--budget", "0.001",
            "--seeds", "0", "--runs-dir", str(runs), "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr()
    assert "env-steps/s" in text.err and "ETA" in text.err  # the progress line
    for name in ("table.md", "table.csv", "curves.png"):
        assert (out / name).is_file()
    with (out / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == ft.CSV_COLUMNS
    assert [r["algo"] for r in rows] == ["ars", "es"]
    r = rows[0]
    assert r["benchmark"] == "merge1" and r["seeds"] == "1" and r["env_steps"] == "19500"
    assert float(r["flow_ratio"]) == 2.34 and r["sumo_mean_speed"] == ""
    assert float(r["ratio"]) == pytest.approx(float(r["mean_speed"])
                                              / float(r["human_mean_speed"]), abs=2e-3)
    assert float(r["human_exited"]) > 0 and r["waiting_end"] != ""
    md = (out / "table.md").read_text()
    assert "17.29" in md and "outflow" in md  # Flow's numbers and the exploit-proof measures
    folder = runs / "merge1" / "ars" / "seed0"
    for name in ("config.yaml", "curve.csv", "summary.json", "checkpoint/arrays.npz",
                 "checkpoint/state.json"):
        assert (folder / name).is_file(), name
    s = json.loads((folder / "summary.json").read_text())
    assert s["eval"]["episodes"] == 10 and "outflow_vph" in s["eval"]
    assert "speed_waiting_at_0" in s["human"]
    # `svmix eval` reads a flow-table run folder too: the same test episodes, the same speed
    assert main(["eval", "--run", str(folder), "--episodes", "10", "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["mean_speed"] == s["mean_speed"] and ev["human_mean_speed"] == s["human_mean_speed"]
    # finished runs are not trained again; --dry-run says so
    assert main(argv + ["--dry-run"]) == 0
    assert capsys.readouterr().out.count(": done") == 2


def test_interrupted_run_resumes_to_the_uninterrupted_one(tmp_path):
    args = ("figureeight0", "ars", 0, 0.004)  # 2 iterations x 50 rollouts
    full = ft.train_run(tmp_path / "a", *args)
    assert ft.train_run(tmp_path / "b", *args, stop_after=1) is None
    status, it = ft.run_status(tmp_path / "b" / "figureeight0" / "ars" / "seed0",
                               ft.run_config(*args))
    assert (status, it) == ("resume", 1)
    resumed = ft.train_run(tmp_path / "b", *args)
    assert resumed["mean_speed"] == full["mean_speed"]
    assert resumed["env_steps"] == full["env_steps"]
    ca = (tmp_path / "a" / "figureeight0" / "ars" / "seed0" / "curve.csv").read_text()
    cb = (tmp_path / "b" / "figureeight0" / "ars" / "seed0" / "curve.csv").read_text()
    strip = lambda t: [line.rsplit(",", 1)[0] for line in t.splitlines()]  # noqa: E731
    assert strip(ca) == strip(cb)  # every column but the wall time


@pytest.mark.parametrize("flag,value,needle", [
    ("--benchmarks", "merge9", "merge9"), ("--benchmarks", "", "empty"),
    ("--algos", "trpo", "trpo"), ("--budget", "0", "(0, 1]"), ("--budget", "2", "(0, 1]"),
    ("--budget", "lots", "not a number")])
def test_bad_values_are_one_line_errors(flag, value, needle):
    r = subprocess.run([sys.executable, "-m", "svmix", "flow-table", flag, value,
                        "--dry-run"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in r.stderr, r.stderr


def test_queue_benchmarks_compare_with_their_merge_and_fewer_exits_are_marked():
    assert ft.flow_row("merge1-queue-v1") is ft.FLOW_TABLE["merge1"]
    assert ft.flow_row("merge1") is ft.FLOW_TABLE["merge1"]
    row = {"exited": 35.0, "human_exited": 328.0, "mean_speed": 9.0, "human_mean_speed": 8.4}
    note = ft.exits_note(row)
    assert "fewer exits than human" in note and "Flow's metric fooled" in note
    assert ft.exits_note({**row, "exited": 330.0}) == "exits +1% vs human"
    assert ft.exits_note({"exited": "", "human_exited": ""}) == ""
