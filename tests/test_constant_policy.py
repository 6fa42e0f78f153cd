"""benchmarks/constant_policy.py: a constant-action policy on the protocol's test traffic."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "constant_policy", Path(__file__).resolve().parents[1] / "benchmarks" / "constant_policy.py")
constant_policy = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(constant_policy)


def test_full_throttle_beats_standing_still_on_the_same_traffic():
    rows = constant_policy.constant_policy_rows("figureeight1", [3.0, 0.0], seeds=[0],
                                                evals=[30], test_episodes=2)
    fast, still = rows
    assert fast["episodes"] == still["episodes"] == 2
    # RL cars that never accelerate stay near the start's speed; flooring it is far faster
    assert fast["mean_speed"] > 2 * still["mean_speed"]
    assert fast["utility_mean"] > still["utility_mean"]
    assert fast["utility_min"] <= fast["utility_mean"]


def test_an_acceleration_outside_the_bounds_is_refused():
    with pytest.raises(SystemExit, match="outside the scenario's action bounds"):
        constant_policy.constant_policy_rows("figureeight1", [99.0], seeds=[0], evals=[1],
                                             test_episodes=1)


def test_bad_ranges_are_named():
    with pytest.raises(SystemExit, match="--seeds 'a-b' is invalid"):
        constant_policy.main(["--seeds", "a-b"])
    with pytest.raises(SystemExit, match="--accels"):
        constant_policy.main(["--accels", "fast"])


def test_idm_on_the_merge_reports_its_outflow_and_queue():
    rows = constant_policy.constant_policy_rows("merge1-v2", ["idm", 0.0], seeds=[0],
                                                evals=[1], test_episodes=1)
    idm, still = rows
    assert idm["accel_mps2"] == "idm" and idm["episodes"] == 1
    assert idm["exited"] > 0 and idm["waiting_end"] >= 0
    # RL cars standing still block the main road: fewer out than under IDM
    assert still["exited"] < idm["exited"]
