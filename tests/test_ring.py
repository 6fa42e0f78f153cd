"""ring0-v1, Flow's ring added as its own scenario package: uniform flow of noiseless IDM
drivers settles at IDM's equilibrium speed; the registered benchmark's noisy drivers form a
backward-travelling stop-and-go wave without collisions; the RL car's commands are bounded
to +-1 m/s2; it runs through the generic MDP; and a backend it lacks says so in one line."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import svmix
from svmix.scenarios import spec_of

_SPEC = importlib.util.spec_from_file_location(
    "ring_wave", Path(__file__).resolve().parents[1] / "benchmarks" / "ring_wave.py")
ring_wave = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(ring_wave)


def test_noiseless_uniform_flow_settles_at_the_idm_equilibrium():
    env = svmix.make_vec_env("ring0", num_envs=1, seed=0, human_noise_std=0.0,
                             warmup_steps=3000)
    env.reset(0)
    v = env.kernel.v[0]
    v_eq = ring_wave.idm_equilibrium_speed(env.scenario)
    assert 3.4 < v_eq < 3.5  # (s0 + v T) / sqrt(1 - (v/v0)^4) = 230/22 - 5 m
    np.testing.assert_allclose(v, v_eq, atol=1e-3)
    gaps = env.kernel.gap[0]
    np.testing.assert_allclose(gaps, 230.0 / 22 - 5.0, atol=1e-6)


def test_the_noisy_ring_forms_a_backward_wave_and_does_not_collide():
    row = ring_wave.episode(0)
    assert not row["collided"]
    assert row["min_speed_mps"] < 0.5 and row["max_speed_mps"] > 6.0  # stop and go
    assert row["speed_spread_mps"] > 1.0
    assert row["wave_speed_mps"] < -2.0  # against the traffic
    assert row["mean_speed_mps"] < ring_wave.idm_equilibrium_speed(
        svmix.get_scenario("ring0"))


def test_the_rl_car_is_bounded_and_observed_as_on_the_other_benchmarks():
    env = svmix.make_vec_env("ring0", num_envs=2, seed=1)
    obs, state, mask = env.reset(1)
    assert obs.shape == (2, 1, 9) and state.shape == (2, 66) and mask.all()
    k = env.kernel
    rl = k.agent_vehicle[0, 0]
    assert k.is_rl[0].sum() == 1 and k.is_rl[0, rl]
    v0 = k.v[:, rl].copy()
    env.step(np.full((2, 1), 5.0))  # beyond the bound
    assert np.all(k.v[:, rl] - v0 <= 1.0 * 0.1 + 1e-12)
    assert np.all(k.v[:, rl] - v0 >= 1.0 * 0.1 - 1e-9) or np.any(k.gap[:, rl] < 10)


def test_a_backend_the_ring_lacks_is_one_line(capsys):
    from svmix.cli import main
    with pytest.raises(ValueError, match="ring0 runs on the native backend only"):
        svmix.make_vec_env("ring0", backend="sumo")
    assert main(["baseline", "--scenario", "ring0", "--backend", "sumo"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("svmix baseline: error:") and "native backend only" in err[-1]
    spec = spec_of(svmix.get_scenario("ring0"))
    with pytest.raises(NotImplementedError, match="the ring benchmarks have no SUMO road"):
        spec.sumo_road(svmix.get_scenario("ring0"))
    with pytest.raises(NotImplementedError, match="no parity measures"):
        spec.parity_keys


def test_bad_ring_fields_name_the_field():
    with pytest.raises(ValueError, match="num_rl=30 is invalid"):
        svmix.get_scenario("ring0", num_rl=30)
    with pytest.raises(ValueError, match="obs_mode='crossing' is invalid"):
        svmix.get_scenario("ring0", obs_mode="crossing")
