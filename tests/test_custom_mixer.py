"""examples/custom_mixer.py: a mixer defined outside svmix trains as a population of seeds
with no other wiring; its members equal their solo runs, and the batched (vmapped) forward
equals each member's own module."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from svmix.algos.population import nets
from svmix.algos.presets import resolve
from svmix.experiments import population as pop
from svmix.experiments.protocol import ProtocolConfig, train
from svmix.nn.mixers import MIXERS

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_mixer.py"


@pytest.fixture
def example():
    spec = importlib.util.spec_from_file_location("custom_mixer_example", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # registers "softmax"
    yield mod
    MIXERS.pop("softmax", None)  # the other tests see the built-in registry only


def test_the_vmapped_forward_equals_each_members_module(example):
    torch.manual_seed(0)
    members = [example.SoftmaxMixer(4, 6) for _ in range(3)]
    p = {k: torch.stack([dict(m.named_parameters())[k].detach() for m in members])
         for k, _ in members[0].named_parameters()}
    values, state = torch.randn(3, 5, 4), torch.randn(3, 5, 6)
    mask = torch.rand(3, 5, 4) > 0.3
    got = nets.mixer_forward(p, members[0], values, state, mask, None)
    for k, m in enumerate(members):
        torch.testing.assert_close(got[k], m(values[k], state[k], mask[k]))


def _specs(tmp, seeds=(0, 1)):
    return [pop.MemberSpec(ProtocolConfig(scenario="figureeight1", algo="softmax", seed=s,
                                          episodes=2, eval_every=1, horizon=50),
                           resolve("paper", "softmax", {}), tmp) for s in seeds]


def test_a_member_of_the_custom_mixer_is_its_solo_run(example, tmp_path):
    pop.train_population(_specs(tmp_path / "pop"), progress=False)
    spec = _specs(tmp_path / "solo")[1]
    train(spec.pc, spec.lc, runs_dir=tmp_path / "solo", progress=False, tensorboard=False)

    def utilities(root):
        path = root / "figureeight1-v2" / "softmax" / "seed1" / "metrics.csv"
        return np.loadtxt(path, delimiter=",", skiprows=1, usecols=2)

    np.testing.assert_allclose(utilities(tmp_path / "pop"), utilities(tmp_path / "solo"),
                               rtol=0, atol=1e-6)


def test_the_example_script_writes_both_member_folders(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, str(EXAMPLE), "--runs-dir", str(tmp_path)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    for seed in (0, 1):
        run = tmp_path / "figureeight1-v2" / "softmax" / f"seed{seed}"
        assert (run / "metrics.csv").is_file() and (run / "checkpoints" / "final.pt").is_file()
