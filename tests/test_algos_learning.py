"""Learning check (slow, outside the default suite): SVMIX on figureeight1 learns.

After 60 training episodes the test U must beat the U of the untrained policy (episode 0),
for 3 seeds, and the collision rate must not be higher. The issue asks for a *lower*
collision rate; with our initialisation (policy means ~0, vehicles start at rest) the
untrained policy never moves its vehicles and never collides, so "lower than 0" cannot hold —
the test checks "not higher" and reports both numbers.

Run with ``pytest -m slow tests/test_algos_learning.py -s`` (about 80 s per seed on one
free core; 2026-12-13: seed 0 U 0.006 -> 0.048, seed 1 0.008 -> 0.114, seed 2 0.008 -> 0.087,
collision rate 0 -> 0 on all three).
"""

import numpy as np
import pytest

from svmix.algos.vd_ppo import VDPPOConfig
from svmix.experiments.protocol import ProtocolConfig, train


def _by_episode(run_dir, column):
    import csv

    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    out = {}
    for r in rows:
        out.setdefault(int(r["episode"]), []).append(float(r[column]))
    return {k: float(np.mean(v)) for k, v in out.items()}


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_svmix_learns_on_figure_eight(tmp_path, seed):
    import torch

    torch.set_num_threads(1)
    pc = ProtocolConfig(scenario="figureeight1", algo="svmix", seed=seed, episodes=60)
    s = train(pc, VDPPOConfig(algo="svmix"), runs_dir=tmp_path, progress=False, tensorboard=False)
    run = tmp_path / "figureeight1-v2" / "svmix" / f"seed{seed}"
    u, c = _by_episode(run, "utility"), _by_episode(run, "collided")
    print(f"seed {seed}: U0={u[0]:.4f} U60={u[60]:.4f} coll0={c[0]:.2f} coll60={c[60]:.2f} "
          f"wall={s['wall_s']:.0f}s")
    assert u[60] > u[0]
    assert c[60] <= c[0]
