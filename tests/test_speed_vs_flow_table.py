"""benchmarks/speed_vs_flow_table.py: the protocol's test speeds beside Flow's table."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "speed_vs_flow_table",
    Path(__file__).resolve().parents[1] / "benchmarks" / "speed_vs_flow_table.py")
speed_vs_flow_table = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(speed_vs_flow_table)


def _run(folder: Path, speeds: dict[int, float], steps_per_episode: int | None) -> None:
    folder.mkdir(parents=True)
    with open(folder / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "test_index", "utility", "mean_speed"])
        for ep, v in speeds.items():
            for i in range(2):
                w.writerow([ep, i, 0.1, v + (0.1 if i else -0.1)])
    if steps_per_episode is not None:
        with open(folder / "train.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["episode", "env_steps"])
            for ep in range(1, max(speeds) + 1):
                w.writerow([ep, ep * steps_per_episode])


def test_curves_and_table_rows(tmp_path, capsys):
    root = tmp_path / "runs" / "figureeight1-v1"
    _run(root / "svmix" / "seed0", {0: 1.0, 10: 5.0, 20: 6.0}, 1500)
    _run(root / "svmix" / "seed1", {0: 1.0, 10: 5.0, 20: 8.0}, 1500)
    _run(root / "svmix" / "seed2", {0: 1.0, 10: 5.0}, 1500)  # unfinished: left out at 20
    _run(root / "idm" / "seed0", {0: 5.5, 10: 5.5, 20: 5.5}, None)
    curves = speed_vs_flow_table.method_curves(tmp_path / "runs")
    assert list(curves["svmix"]["env_steps"]) == [0, 15000, 30000]
    assert curves["svmix"]["speed"].shape == (2, 3)
    assert curves["svmix"]["speed"][:, -1].tolist() == [6.0, 8.0]

    table = tmp_path / "table.csv"
    table.write_text("benchmark,algo,seeds,env_steps,mean_speed,human_mean_speed\n"
                     "figureeight1,es,3,36573977,7.663,5.555\nmerge1,es,3,1,12.0,8.3\n")
    out = tmp_path / "fig.png"
    assert speed_vs_flow_table.main([str(tmp_path / "runs"), "--benchmark", "figureeight1",
                                     "--table", str(table), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| svmix | 2 | 30,000 | 7.00 (6.00–8.00) |" in printed
    assert "| es | 3 | 36,573,977 | 7.66 | 5.55 |" in printed and "merge1" not in printed
    assert out.stat().st_size > 0


def test_missing_inputs_are_named(tmp_path):
    with pytest.raises(SystemExit, match="no such runs folder"):
        speed_vs_flow_table.main([str(tmp_path / "nope"), "--benchmark", "figureeight1"])
    root = tmp_path / "runs" / "figureeight1-v1"
    _run(root / "svmix" / "seed0", {0: 1.0, 10: 5.0}, 1500)
    with pytest.raises(SystemExit, match="no row for benchmark 'ring0'"):
        table = tmp_path / "t.csv"
        table.write_text("benchmark,algo,seeds,env_steps,mean_speed,human_mean_speed\n")
        speed_vs_flow_table.main([str(tmp_path / "runs"), "--benchmark", "ring0",
                                  "--table", str(table), "--out", str(tmp_path / "f.png")])
