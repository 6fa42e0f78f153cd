"""benchmarks/budget_table.py tables a committed study's results.csv and a later method's run
folders in one table: per-checkpoint mean ± std, the final IQM, the collided tests (all and
late), and on the merge the vehicles out and waiting; a run short of the last column is
refused by name."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "budget_table", Path(__file__).resolve().parents[1] / "benchmarks" / "budget_table.py")
budget_table = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(budget_table)

HEADER = "episode,test_index,utility,mean_speed,collided,length,exited,waiting_end"


def _folder(root: Path, algo: str, seed: int, rows: list[tuple[int, float, int]]) -> None:
    d = root / "merge1-v2" / algo / f"seed{seed}"
    d.mkdir(parents=True)
    body = [f"{e},{i},{u},1.0,{c},750,{300 + seed},{80 - seed}"
            for i, (e, u, c) in enumerate(rows)]
    (d / "metrics.csv").write_text("\n".join([HEADER, *body]) + "\n")


def _results_csv(path: Path) -> None:
    cols = "scenario,algo,seed,episode,test_index,utility,mean_speed,collided,length," \
           "speed_term,headway_penalty,exited,waiting_end,variant,run"
    rows = []
    for seed, (u10, u20) in enumerate([(0.1, 0.3), (0.2, 0.5)]):
        for e, u, c in ((10, u10, 1), (20, u20, 0)):
            rows.append(f"merge1-v2,qmix,{seed},{e},0,{u},1.0,{c},750,{u},0,310,70,qmix,"
                        f"merge1-v2/qmix/seed{seed}")
    path.write_text("\n".join([cols, *rows]) + "\n")


def test_a_results_csv_and_run_folders_make_one_table(tmp_path, capsys):
    _results_csv(tmp_path / "results.csv")
    runs = tmp_path / "runs"
    _folder(runs, "sb3_ppo", 0, [(10, 0.2, 0), (10, 0.4, 0), (20, 0.6, 1)])
    _folder(runs, "sb3_ppo", 1, [(10, 0.3, 0), (20, 0.2, 0)])
    assert budget_table.main([str(tmp_path / "results.csv"), str(runs), "--at", "10,20",
                              "--late", "0"]) == 0
    out = capsys.readouterr().out
    # QMIX: at 10 the seeds' U are 0.1 and 0.2 (std with ddof=1: 0.071); at 20, 0.3 and 0.5
    assert "| QMIX | 2 | 0.150 ± 0.071 | 0.400 ± 0.141 | 0.400 [0.300, 0.500] | " \
           "2 of 4 (seeds 0, 1) / 0 of 2 | 310.0 / 70.0 |" in out
    # SB3: seed 0's two tests at 10 average to 0.3; the late window holds the tests at 20
    assert "| SB3 PPO | 2 | 0.300 ± 0.000 | 0.400 ± 0.283 | 0.400 [0.200, 0.600] | " \
           "1 of 5 (seed 0) / 1 of 2 | 300.5 / 79.5 |" in out


def test_a_run_short_of_the_last_column_is_refused_by_name(tmp_path):
    _folder(tmp_path, "sb3_ppo", 0, [(10, 0.2, 0)])
    with pytest.raises(SystemExit, match="without a test at episode 20: merge1-v2/sb3_ppo/seed0"):
        budget_table.main([str(tmp_path), "--at", "10,20"])


def test_a_csv_that_is_not_a_report_export_is_refused(tmp_path):
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit, match="not a report's results.csv"):
        budget_table.main([str(tmp_path / "x.csv")])
