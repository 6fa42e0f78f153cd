"""Flow's "uniform" start for figureeight1 (the scenario's start="flow") and for the merge's
initial humans, as Flow's last commit computes it, on both backends. Needs no SUMO: the
positions come from Flow's own edge bookkeeping, worked by hand below."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from svmix.registry import PRESETS
import svmix
from svmix.scenarios.figure_eight.start import flow_even_start
from svmix.scenarios.merge.start import flow_merge_start
from svmix.scenarios.merge.kernel import MergeKernel
from svmix.scenarios.figure_eight.road import FigureEightRoad


def test_flow_even_start_figureeight1_by_hand():
    sc = PRESETS["figureeight1"]
    # Flow: spacing = (4 x 30 + 2 x 141.37 - 14 x 5) / 14 + 5 = 28.767 m over its edge
    # starts (bottom 0.28, top 36.48, upper_ring 66.76, right 208.41, left 244.61,
    # lower_ring 274.89); 7.04-30.28 counts as internal ("right_to_left", for aimsun), so
    # the second vehicle moves to the start of `top`, and the walk goes on from 36.48.
    step = (4 * 30 + 2 * 1.5 * math.pi * 30 - 14 * 5) / 14 + 5
    assert step == pytest.approx(28.767, abs=1e-3)
    x = [0.28, 36.48] + [36.48 + k * step for k in range(1, 13)]
    starts = {"top": 36.48, "upper_ring": 66.76, "right": 208.41, "left": 244.61,
              "lower_ring": 274.89}
    expected = [("bottom", 0.0), ("top", 0.0)]
    for xi in x[2:]:
        edge = max((e for e in starts if starts[e] <= xi), key=starts.get)
        expected.append((edge, xi - starts[edge]))
    got = flow_even_start(sc)
    assert [e for e, _ in got] == [e for e, _ in expected]
    assert [p for _, p in got] == pytest.approx([p for _, p in expected], abs=0.01)
    # the two vehicles at the junction's doors: `right` 0.67 m and 29.44 m in (0.56 m before
    # the junction); in Flow's order the 8th and 9th vehicle
    assert got[7] == ("right", pytest.approx(0.67, abs=0.01))
    assert got[8] == ("right", pytest.approx(29.44, abs=0.01))


def test_flow_even_start_never_places_a_vehicle_on_a_junction_or_off_its_edge():
    sc = PRESETS["figureeight1"]
    lengths = {"bottom": 30.0, "top": 30.0, "right": 30.0, "left": 30.0,
               "upper_ring": sc.ring_length_m, "lower_ring": sc.ring_length_m}
    got = flow_even_start(sc)
    assert len(got) == sc.num_vehicles
    for edge, pos in got:
        assert edge in lengths and 0.0 <= pos <= lengths[edge]


def test_native_flow_start_is_flows_positions_on_the_loop():
    """start="flow" puts each vehicle at its Flow edge start plus position: bottom 0, top
    r + 9.4, upper_ring after the 0.1 m joint, right after the ring and its joints."""
    sc = dataclasses.replace(PRESETS["figureeight1"], start="flow")
    x = FigureEightRoad(sc).start_positions(sc)
    assert x[:3] == pytest.approx([0.0, 39.4, 39.4 + 28.767], abs=1e-3)
    assert x[7] == pytest.approx(39.4 + 30 + 0.1 + 141.372 + 0.1 + 0.67, abs=0.01)
    assert (np.diff(x) > sc.vehicle_length_m).all()  # loop order, no overlap


def test_start_option_is_checked():
    with pytest.raises(ValueError, match="start='random' is invalid: must be one of 'clear', 'flow'"):
        dataclasses.replace(PRESETS["figureeight1"], start="random")


def test_flow_merge_start_merge1_by_hand():
    """Flow's merge benchmarks start with 5 humans: (900 m of edges - 5 x 5 m) / 5 = 175 m
    apart plus a vehicle length, from 0, over Flow's edge starts (left 100.1, center 622.6,
    inflow_merge 722.6): every edge counts, the ramp's too, and the last lands near the end."""
    got = flow_merge_start(PRESETS["merge1"])
    assert [e for e, _ in got] == ["inflow_highway", "left", "left", "left", "center"]
    assert [p for _, p in got] == pytest.approx([0.0, 79.9, 259.9, 439.9, 97.4], abs=1e-9)
    # six vehicles (150 m apart): the fifth at 600 is still on `left` (its junction starts
    # at 600.1), and the sixth on the ramp's first edge
    six = flow_merge_start(dataclasses.replace(PRESETS["merge1"], initial_humans=6))
    assert six[4] == ("left", pytest.approx(499.9))
    assert six[5] == ("inflow_merge", pytest.approx(27.4))
    assert flow_merge_start(dataclasses.replace(PRESETS["merge1"], initial_humans=0)) == []


def test_native_merge_starts_with_flows_humans_at_rest_and_the_entry_waits():
    sc = PRESETS["merge1"]
    k = MergeKernel(sc, 2, seed=0)
    init = slice(0, sc.initial_humans)
    mx = k.road.merge_x  # past Flow's junction lane: `center` starts there
    np.testing.assert_allclose(k.x[:, init], [[0.0, 179.9, 359.9, 539.9, mx + 97.4]] * 2)
    assert (k.v[:, init] == 0).all() and k.alive[:, init].all()
    assert not k.is_rl[:, init].any() and not k.on_ramp[:, init].any()
    assert (k.entry[:, init] == np.arange(5)).all()  # they entered first
    main_due = k.alive & ~k.on_ramp
    assert main_due.sum(axis=1).tolist() == [5, 5]  # the main entry is blocked by the first
    ev = k.step(None)
    assert ev.waiting.tolist() == [2, 2]  # the main road's human and RL due at t = 0
    # the ramp is clear, and its first vehicle is in
    assert (k.alive & k.on_ramp).sum(axis=1).tolist() == [1, 1]
    assert (np.diff(np.sort(k.x[0][k.alive[0] & ~k.on_ramp[0]])) > sc.vehicle_length_m).all()
    empty = MergeKernel(dataclasses.replace(sc, initial_humans=0), 1, seed=0)
    assert not (empty.alive & (empty.v == 0)).any()  # an empty road: only the inflow


def test_initial_humans_is_checked():
    with pytest.raises(ValueError, match="initial_humans=-1 is invalid"):
        svmix.get_scenario("merge1", initial_humans=-1)
    with pytest.raises(ValueError, match="initial_humans=500 is invalid"):
        svmix.get_scenario("merge1", initial_humans=500)
