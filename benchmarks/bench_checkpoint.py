"""What `--checkpoint-every 1` (the default) costs: the time of one checkpoint write.

Builds the SVMIX learner of figureeight1 and a checkpoint as protocol.train writes it at the
end of a full paper-protocol run (300 train.csv rows, 31 x 5 metric rows, the CSVs rewritten,
latest.pt saved through a temporary file and a rename), and times the write; the median of
``--repeats``. Compare with one training episode of 1,500 steps (README: ~1.2 s on one core).

    python benchmarks/bench_checkpoint.py [--repeats 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import svmix
from svmix.algos.vd_ppo import VDPPO, VDPPOConfig
from svmix.experiments import runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    env = svmix.make_vec_env("figureeight1", num_envs=1, seed=0)
    policy = VDPPO(VDPPOConfig(algo="svmix"), env.num_agents, env.obs_dim, env.state_dim)
    train_rows = [{c: float(i) for c in runs.TRAIN_COLUMNS} for i in range(300)]
    metric_rows = [{c: float(i) for c in runs.METRIC_COLUMNS} for i in range(31 * 5)]
    times = []
    with tempfile.TemporaryDirectory() as d:
        path = Path(d)
        for _ in range(a.repeats + 1):
            t = time.perf_counter()
            runs.write_csv(path / "metrics.csv", runs.METRIC_COLUMNS, metric_rows)
            runs.write_csv(path / "train.csv", runs.TRAIN_COLUMNS, train_rows)
            runs.save_checkpoint({"policy": policy.checkpoint_state(),
                                  "rng": {"torch": torch.get_rng_state(),
                                          "numpy": np.random.get_state()},
                                  "metric_rows": metric_rows, "train_rows": train_rows},
                                 path / "latest.pt")
            times.append(time.perf_counter() - t)
        size = (path / "latest.pt").stat().st_size
    med = statistics.median(times[1:])  # the first write warms the file system and pickler
    res = {"checkpoint_ms_median": 1e3 * med, "checkpoint_bytes": size, "repeats": a.repeats}
    if a.json:
        print(json.dumps(res))
    else:
        print(f"one checkpoint (CSV rewrite + latest.pt, {size / 1e6:.2f} MB): "
              f"{1e3 * med:.1f} ms median of {a.repeats}")


if __name__ == "__main__":
    main()
