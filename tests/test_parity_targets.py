"""Issue 10's parity targets: the verdict of a native-against-SUMO comparison and its CI."""

import numpy as np
import pytest

from svmix.experiments.report.parity_targets import (MET, MISSED, MISSED_NOISE, NO_TARGET,
                                              compare_backends, compare_figure)


def _rows(key, values):
    return [{key: v} for v in values]


def test_a_ratio_within_five_percent_is_met_and_its_ci_brackets_it():
    rng = np.random.default_rng(0)
    a = 10.0 + rng.normal(0, 0.5, 10)
    b = a / 1.03  # native 3 % faster, exactly
    c = compare_figure("mean_speed", _rows("mean_speed", a), _rows("mean_speed", b))
    assert c["kind"] == "ratio" and c["point"] == pytest.approx(1.03)
    assert c["ci"][0] <= c["point"] <= c["ci"][1]
    assert c["verdict"] == MET


def test_a_missed_target_is_told_apart_from_one_within_noise():
    tight = compare_figure("mean_speed", _rows("mean_speed", [9.0, 9.1, 8.9, 9.0]),
                           _rows("mean_speed", [10.0, 10.1, 9.9, 10.0]))
    assert tight["point"] == pytest.approx(0.9) and tight["verdict"] == MISSED
    assert tight["ci"][1] < 1.0
    wide = compare_figure("mean_speed", _rows("mean_speed", [4.0, 14.0, 9.0, 9.0]),
                          _rows("mean_speed", [15.0, 5.0, 10.0, 10.0]))
    assert wide["point"] == pytest.approx(0.9) and wide["verdict"] == MISSED_NOISE
    assert wide["ci"][0] < 1.0 < wide["ci"][1]


def test_the_alternation_is_compared_by_its_difference():
    c = compare_figure("alternation", _rows("alternation", [0.52] * 5),
                       _rows("alternation", [0.50] * 5))
    assert c["kind"] == "difference" and c["point"] == pytest.approx(0.02)
    assert c["tolerance"] == 0.05 and c["verdict"] == MET
    c = compare_figure("alternation", _rows("alternation", [0.60] * 5),
                       _rows("alternation", [0.50] * 5))
    assert c["verdict"] == MISSED


def test_a_utility_that_crosses_zero_is_compared_by_its_difference_without_a_verdict():
    c = compare_figure("utility", _rows("utility", [-0.06, -0.05]), _rows("utility", [0.01, -0.03]))
    assert c["kind"] == "difference" and c["point"] == pytest.approx(-0.045)
    assert c["verdict"] == NO_TARGET
    # a small U of one sign (the figure eight's under random commands) keeps its ratio
    c = compare_figure("utility", _rows("utility", [0.070, 0.072]), _rows("utility", [0.071, 0.073]))
    assert c["kind"] == "ratio" and c["verdict"] == MET


def test_collisions_and_missing_figures_get_no_verdict():
    c = compare_figure("collided", _rows("collided", [0, 1]), _rows("collided", [1, 1]))
    assert c["verdict"] == NO_TARGET and c["kind"] == "difference"
    assert c["point"] == pytest.approx(-0.5)
    empty = compare_figure("crossing_speed_major", _rows("crossing_speed_major", [None]),
                           _rows("crossing_speed_major", [4.0]))
    assert empty["point"] is None and empty["verdict"] == NO_TARGET


def test_compare_backends_covers_every_shared_policy_and_key():
    native = {"idm": _rows("mean_speed", [1.0, 1.04]), "const": _rows("mean_speed", [2.0])}
    other = {"idm": _rows("mean_speed", [1.0, 1.0])}
    out = compare_backends(native, other, ["mean_speed"])
    assert list(out) == ["idm"] and out["idm"]["mean_speed"]["verdict"] == MET
