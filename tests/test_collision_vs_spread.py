"""benchmarks/collision_vs_spread.py: collided tests against the spread of the mean actions."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "collision_vs_spread",
    Path(__file__).resolve().parents[1] / "benchmarks" / "collision_vs_spread.py")
cvs = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(cvs)


def _run(root: Path, rel: str, spread: float, collided: int) -> None:
    d = root / rel
    d.mkdir(parents=True)
    (d / "train.csv").write_text("episode,action_spread\n" + "".join(
        f"{e},{spread if e >= 210 else 9.0}\n" for e in range(200, 301, 10)))
    (d / "metrics.csv").write_text("episode,test_index,collided\n" + "".join(
        f"{e},0,{1 if (e == 300 and collided) else 0}\n" for e in range(200, 301, 10)))


def test_rows_window_and_superiority(tmp_path, capsys):
    for k, (s, c) in enumerate([(0.5, 1), (0.4, 1), (0.1, 0), (0.05, 0), (0.2, 0)]):
        _run(tmp_path, f"fe/m/seed{k}", s, c)
    rows = cvs.run_rows(tmp_path, 210, 300)
    assert [r["spread"] for r in rows] == [0.5, 0.4, 0.1, 0.05, 0.2]  # 9.0 at 200 left out
    assert [r["collided_tests"] for r in rows] == [1, 1, 0, 0, 0]
    assert cvs.superiority(np.array([0.5, 0.4]), np.array([0.1, 0.05, 0.2])) == 1.0
    assert cvs.superiority(np.array([1.0]), np.array([1.0])) == 0.5
    assert cvs.main([str(tmp_path), "--reps", "200"]) == 0
    out = capsys.readouterr().out
    assert "P(spread of a colliding run > a clean run's) = 1.00" in out


def test_bad_input_is_named(tmp_path):
    with pytest.raises(SystemExit, match="--episodes 'late' is invalid"):
        cvs.main([str(tmp_path), "--episodes", "late"])
    with pytest.raises(SystemExit, match="no run with train.csv"):
        cvs.main([str(tmp_path)])
