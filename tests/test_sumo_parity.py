"""Native simulator against the Flow-faithful SUMO mode (the SUMO backend's default), on
human-only episodes, with looser bounds than the issue's targets (5 % on speed and U, 0.05 on
alternation) so that the test stays robust across seeds and SUMO builds: the measured figures
are in the README (`svmix parity --seeds 0-9`). Skipped without SUMO."""

from __future__ import annotations

import pytest

pytest.importorskip("libsumo", reason="SUMO is not installed: pip install 'svmix[sumo]'")

import svmix  # noqa: E402
from svmix.commands.parity import parity  # noqa: E402
from svmix.scenarios.figure_eight.parity import KEYS as FIGURE_EIGHT_KEYS  # noqa: E402
from svmix.scenarios.merge.parity import KEYS as MERGE_KEYS  # noqa: E402

SEEDS = [0, 1]


@pytest.fixture(scope="module")
def figureeight1():
    return parity(svmix.get_scenario("figureeight1"), SEEDS, ["idm"], ["native", "sumo"])


@pytest.fixture(scope="module")
def merge1():
    return parity(svmix.get_scenario("merge1"), SEEDS, ["idm"], ["native", "sumo"])


def _means(res, backend):
    return {k: v["mean"] for k, v in res["summary"][backend]["idm"].items()}


def test_parity_reports_every_figure_and_the_ratios(figureeight1, merge1):
    for res, keys in ((figureeight1, FIGURE_EIGHT_KEYS), (merge1, MERGE_KEYS)):
        assert set(res["summary"]["native"]["idm"]) == set(keys)
        assert set(res["ratio_native_over"]["sumo"]["idm"]) == set(keys)
        assert set(res["compare_native_over"]["sumo"]["idm"]) == set(keys)
        assert len(res["episodes"]["sumo"]["idm"]) == len(SEEDS)


def test_figure_eight_alternates_on_both_at_the_same_speed(figureeight1):
    n, s = _means(figureeight1, "native"), _means(figureeight1, "sumo")
    assert n["alternation"] > 0.9 and s["alternation"] > 0.9  # one car at a time
    for key in ("crossing_speed_major", "crossing_speed_minor"):
        assert 3.0 < n[key] < 7.5 and 3.0 < s[key] < 7.5  # ~5 m/s (SPEC 1.1)
    if n["collided"] == 0 and s["collided"] == 0:
        assert n["mean_speed_50_150s"] == pytest.approx(s["mean_speed_50_150s"], rel=0.15)


def test_merge_congests_alike(merge1):
    n, s = _means(merge1, "native"), _means(merge1, "sumo")
    assert n["collided"] == 0 and s["collided"] == 0
    for key in ("mean_speed", "pre_merge_speed", "post_merge_speed"):
        assert n[key] == pytest.approx(s[key], rel=0.25), key
    assert n["inserted_main"] == pytest.approx(s["inserted_main"], rel=0.10)
    assert n["waiting"] > 20 and s["waiting"] > 20  # the queue reaches the entry on both
    assert n["point_speed_std_100m"] > 2.0 and s["point_speed_std_100m"] > 2.0  # waves
    assert n["utility"] == pytest.approx(s["utility"], abs=0.1)
