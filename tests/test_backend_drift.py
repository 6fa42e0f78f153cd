"""benchmarks/backend_drift.py: where two backends' traffic parts, told from the spread within
each backend; and the native rollout it compares."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "backend_drift", Path(__file__).resolve().parents[1] / "benchmarks" / "backend_drift.py")
backend_drift = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(backend_drift)


def _noisy(rng, episodes=40, steps=30, vehicles=3, shift=None):
    base = np.cumsum(np.full((episodes, steps + 1, vehicles), 1.0), axis=1) - 1.0
    x = base + rng.normal(0.0, 0.1, base.shape)
    if shift is not None:
        step, m, metres = shift
        x[:, step:, m] += metres
    return x


def test_the_same_traffic_is_never_apart_and_a_shift_is_found_where_it_starts():
    rng = np.random.default_rng(0)
    start = np.array([10.0, 100.0, 200.0])
    same = backend_drift.compare(_noisy(rng), _noisy(rng), start, 400.0, (34.7, 245.7))
    assert same["first_apart"] is None
    moved = backend_drift.compare(_noisy(rng), _noisy(rng, shift=(12, 1, 2.0)), start, 400.0,
                                  (34.7, 245.7))
    f = moved["first_apart"]
    assert (f["step"], f["vehicle"]) == (12, 1) and f["diff_m"] == pytest.approx(-2.0, abs=0.2)
    assert f["position_m"] == pytest.approx(100.0 + 12.0, abs=0.5)
    assert f["distance_to_crossing_m"] == pytest.approx(112.0 - 34.7, abs=0.5)  # the nearer one


def test_episodes_ended_by_a_collision_drop_out():
    rng = np.random.default_rng(1)
    a, b = _noisy(rng), _noisy(rng)
    b[:20, 15:] = np.nan  # half the episodes collided at step 15
    res = backend_drift.compare(a, b, np.zeros(3), 400.0, (34.7, 245.7))
    assert res["first_apart"] is None and len(res["steps"]) == 30


def test_bad_ranges_are_one_line_errors(capsys):
    assert backend_drift.parse_range("21-23") == [21, 22, 23]
    assert backend_drift.parse_range("21,25") == [21, 25]
    with pytest.raises(ValueError, match="use a range"):
        backend_drift.parse_range("a-b")
    assert backend_drift.main(["nowhere", "--evals", "x"]) == 2
    assert "--evals" in capsys.readouterr().err
    assert backend_drift.main(["nowhere"]) == 2  # not a run folder: one line, no traceback
    assert "not a run folder" in capsys.readouterr().err
