"""The SUMO backend (svmix.sumo): network geometry, human-only episodes, determinism. Skipped when SUMO is not installed (pip install 'svmix[sumo]')."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

libsumo = pytest.importorskip(
    "libsumo", reason="SUMO is not installed: pip install 'svmix[sumo]' to run these tests")

from svmix.registry import PRESETS  # noqa: E402
from svmix.scenarios import FigureEight  # noqa: E402
from svmix.backends import make_kernel  # noqa: E402
from svmix.scenarios.figure_eight.road import FigureEightRoad  # noqa: E402
from svmix.sumo import network  # noqa: E402
from svmix.scenarios.figure_eight import sumo as fe_sumo  # noqa: E402
from svmix.scenarios.merge import sumo as merge_sumo  # noqa: E402


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SVMIX_CACHE", str(tmp_path_factory.getbasetemp() / "svmix-cache"))


def test_figure_eight_geometry_matches_native():
    """Flow's network and the native loop have the same edges and crossing points, and the
    SUMO kernel starts where the native one does."""
    sc = PRESETS["figureeight1"]
    road = FigureEightRoad(sc)
    d = network.network_dir(sc)
    chain = network.lane_chain(d / "net.net.xml", fe_sumo.FIGURE_EIGHT_EDGES + ("bottom",))[:-1]
    total = sum(length for _, length in chain)
    assert total == pytest.approx(road.length, abs=0.5)
    # The crossing: middle of the junction-internal lanes of each approach.
    acc, mids = 0.0, {}
    for lane, length in chain:
        if lane.startswith(":center"):
            mids[lane] = acc + 0.5 * length
        acc += length
    major, minor = sorted(mids.values())
    assert major == pytest.approx(road.major_conflict, abs=0.5)
    assert minor == pytest.approx(road.minor_conflict, abs=0.5)
    # The major approach has the right of way at the crossing (which Flow's speed mode 1
    # disregards: SUMO's junction model decides).
    text = (d / "net.net.xml").read_text()
    import re
    state = dict(re.findall(r'<connection from="(\w+)" to="\w+" fromLane="0" toLane="0" '
                            r'via=":center_\d+_0" dir="s" state="(\w)"', text))
    assert state == {"bottom": "M", "right": "m"}
    k = make_kernel(sc, 1, 0, "sumo")
    try:
        native = make_kernel(sc, 1, 0, "native")
        np.testing.assert_allclose(k.x, native.x, atol=0.5)
        np.testing.assert_allclose(k.xy, native.xy, atol=0.5)
        assert k.is_rl.tolist() == native.is_rl.tolist()
        assert k.agent_vehicle.tolist() == native.agent_vehicle.tolist()
        assert (k.v == 0).all() and k.alive.all()
    finally:
        k.close()


def test_merge_point_is_past_the_junction_and_the_ramp_stays_below_it():
    """Flow's merge network puts a junction-internal lane (24.5 m on merge1) between the
    main road's edge and the point where the ramp joins. The SUMO kernel's road is on those
    lengths: its merge point is where the ramp's lanes end, every ramp vehicle (on the
    junction's lane too) is below the main road, and observations are normalised by the
    road's length with Flow's junction, as natively."""
    sc = PRESETS["merge1"]
    mx = merge_sumo.merge_point(network.network_dir(sc) / "net.net.xml")
    assert 20.0 < mx - sc.merge_x_m < 30.0
    k = make_kernel(sc, 1, 0, "sumo")
    try:
        assert k.road.merge_x == pytest.approx(mx)
        assert k.half_extent == pytest.approx(sc.main_length_m + sc.main_junction_m)
        seen_on_junction = 0
        for _ in range(400):
            k.step(None)
            ramp = k.alive[0] & k.on_ramp[0]
            assert (k.x[0][ramp] <= mx + 1e-6).all()
            assert (k.xy[0][ramp, 1] < 0).all()  # below the main road, up to the merge
            seen_on_junction += int((ramp & (k.x[0] > sc.merge_x_m)).sum())
        assert seen_on_junction > 0  # ramp vehicles did drive the junction's lane
    finally:
        k.close()


@pytest.mark.parametrize("name,steps", [("figureeight1", 600), ("merge1", 150)])
def test_human_only_episode_has_no_collision(name, steps):
    sc = PRESETS[name]
    k = make_kernel(sc, 1, 0, "sumo")
    try:
        inserted, exited = int(k.alive.sum()), 0  # those due at t = 0 are in after reset
        for _ in range(steps):
            ev = k.step(None)
            assert not ev.collided.any()
            inserted += int(ev.inserted.sum())
            exited += int(ev.exited.sum())
        assert k.time_s[0] == pytest.approx(steps * sc.dt_s)
        assert (k.gap[k.alive] > 0).all()
        assert (k.v[k.alive] >= 0).all() and (k.v <= sc.speed_limit_mps + 1e-6).all()
        if name == "merge1":
            assert inserted > 0.8 * steps * sc.dt_s * 2100 / 3600
            assert exited > 0
            assert k.alive.sum() == inserted - exited  # every vehicle has a slot
            assert ((k.agent_vehicle >= 0).sum() > 0)
            av = k.agent_vehicle[0][k.agent_vehicle[0] >= 0]
            assert k.is_rl[0, av].all() and k.alive[0, av].all()
        else:
            assert k.v.mean() > 1.0  # traffic moves
    finally:
        k.close()


def test_rl_through_crossing_beside_major_car_collides():
    """A human on the major approach and an RL vehicle on the minor one, both 15 m/s and
    equally far from the crossing; the RL vehicle keeps accelerating. Under Flow's speed
    mode 1 (safe speed only) its command ignores the right of way: they collide on the
    crossing."""
    sc = FigureEight(num_vehicles=2, num_rl=1, horizon_steps=100)
    k = make_kernel(sc, 1, 0, "sumo")
    try:
        sim = k._local
        human, rl = sim.id_of[0], sim.id_of[1]
        assert not k.is_rl[0, 0] and k.is_rl[0, 1]
        for vid, lane in ((human, "bottom_0"), (rl, "right_0")):
            libsumo.vehicle.moveTo(vid, lane, 9.0)
            libsumo.vehicle.setSpeedMode(vid, 0)
            libsumo.vehicle.setSpeed(vid, 15.0)
        libsumo.simulationStep()
        for vid in (human, rl):
            libsumo.vehicle.setSpeedMode(vid, 31)
            libsumo.vehicle.setSpeed(vid, -1)
        collided = False
        for _ in range(40):
            ev = k.step(np.array([[3.0]]))
            if ev.collided.any():
                assert ev.conflict.all() and not ev.rear_end.any()
                collided = True
                break
        assert collided
    finally:
        k.close()


@pytest.mark.parametrize("name", ["figureeight1", "merge1"])
def test_same_seed_same_trajectory(name):
    sc = PRESETS[name]
    runs = []
    for _ in range(2):
        k = make_kernel(sc, 1, 7, "sumo")
        rng = np.random.default_rng(3)
        traj = []
        try:
            for _ in range(60):
                k.step(rng.uniform(sc.rl_accel_min_mps2, sc.rl_accel_max_mps2,
                                   (1, sc.num_agents)))
                traj.append(np.where(k.alive, k.x, 0.0).copy())
            k.reset()  # a reload starts the same episode again
            traj.append(np.where(k.alive, k.x, 0.0).copy())
        finally:
            k.close()
        runs.append(np.array(traj))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_worker_pool_matches_in_process():
    sc = dataclasses.replace(PRESETS["figureeight1"], horizon_steps=50)
    one = make_kernel(sc, 1, 5, "sumo")
    try:
        for _ in range(30):
            one.step(np.ones((1, sc.num_agents)))
        x1 = one.x.copy()
    finally:
        one.close()
    two = make_kernel(sc, 2, 5, "sumo")
    try:
        for _ in range(30):
            two.step(np.ones((2, sc.num_agents)))
        np.testing.assert_allclose(two.x[0], x1[0], atol=1e-9)  # the same first seed
        assert not np.allclose(two.x[1], x1[0])  # another seed: other human noise
    finally:
        two.close()


def test_vec_env_runs_on_sumo():
    import svmix
    env = svmix.make_vec_env("merge1", backend="sumo", seed=0)
    try:
        obs, state, mask = env.reset(seed=0)
        for _ in range(5):
            out = env.step(np.zeros((1, env.num_agents)))
        assert np.isfinite(out[0]).all() and out[2].shape == (1,)
    finally:
        env.close()


@pytest.mark.parametrize("start", ["clear", "flow"])
def test_sumo_starts_where_the_native_kernel_does(start):
    """Both backends put the vehicles at the same loop coordinates at reset, for either start
    (start="flow": where Flow places them, on SUMO's lanes)."""
    sc = dataclasses.replace(PRESETS["figureeight1"], start=start)
    k = make_kernel(sc, 1, 0, "sumo")
    try:
        native = make_kernel(sc, 1, 0, "native")
        np.testing.assert_allclose(k.x, native.x, atol=0.05)
        assert (k.v == 0).all() and k.alive.all()
    finally:
        k.close()


def test_sumo_merge_starts_with_the_native_kernels_initial_humans():
    """Flow's 5 initial humans, at rest, at the same places on both backends (both run the
    merge junction's lane before `center`; SUMO's road has 0.1 m of junction before `left`
    too)."""
    sc = PRESETS["merge1"]
    k = make_kernel(sc, 1, 0, "sumo")
    try:
        native = make_kernel(sc, 1, 0, "native")
        rest = k.alive[0] & (k.v[0] == 0) & ~k.on_ramp[0]
        x = np.sort(k.x[0][rest])
        assert len(x) == sc.initial_humans == 5
        want = np.sort(native.x[0][:5])
        np.testing.assert_allclose(x, want + [0.0, 0.1, 0.1, 0.1, 0.1], atol=0.02)
        assert not k.is_rl[0][rest].any()
    finally:
        k.close()
