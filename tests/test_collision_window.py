"""benchmarks/collision_window.py counts the collided tests and training episodes inside the
window only, per method, names the seeds that collided and each seed's final U."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_SPEC = importlib.util.spec_from_file_location(
    "collision_window", Path(__file__).resolve().parents[1] / "benchmarks" / "collision_window.py")
collision_window = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(collision_window)


def _write(path: Path, header: str, rows: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join([header, *rows]) + "\n")


def _run(root: Path, seed: int, tests: list[tuple[int, int, float]],
         train: list[tuple[int, int]]) -> None:
    d = root / "figureeight1-v2" / "qmix" / f"seed{seed}"
    _write(d / "metrics.csv", "episode,test_index,utility,collided",
           [f"{e},{i},{u},{c}" for i, (e, c, u) in enumerate(tests)])
    _write(d / "train.csv", "episode,collided", [f"{e},{c}" for e, c in train])


def test_only_the_window_counts(tmp_path, capsys):
    _run(tmp_path, 0, [(200, 1, 0.1), (210, 1, 0.2), (300, 0, 0.25), (300, 1, 0.15)],
         [(209, 1), (210, 1), (300, 0)])
    _run(tmp_path, 1, [(210, 0, 0.25), (300, 0, 0.3)], [(250, 0)])
    (row,) = collision_window.method_rows(tmp_path, 210, 300, "x")
    assert (row["tests"], row["collided_tests"]) == (5, 2)
    assert (row["train_episodes"], row["collided_train"]) == (3, 1)
    assert row["colliding_seeds"] == {"seed0": 2}
    assert row["final_u"] == {"seed0": 0.2, "seed1": 0.3}
    assert collision_window.main([f"{tmp_path}=v", "--episodes", "210-300"]) == 0
    assert "| v | qmix | 2 | 2 / 5 (40.0 %) | 0 (2) | 1 / 3 |" in capsys.readouterr().out


def test_bad_inputs_are_named(tmp_path, capsys):
    assert collision_window.main([str(tmp_path / "nope")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert collision_window.main([str(tmp_path)]) == 2
    assert "no runs" in capsys.readouterr().err
