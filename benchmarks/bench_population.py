"""Population training throughput (issue 12): env-steps/s per core, updates included, for
S = 1, 4, 10, 32 members, next to the solo learner, on figureeight1 and merge1.

Each measurement trains every member for ``--episodes`` whole episodes (the paper's
protocol: B = 1, N_batch = 256, N_epoch = 4, the ``paper`` preset unless --preset), after
one warm-up episode, on one thread (one core), and counts the training env steps per
second of wall time (test episodes excluded; they are cheaper). Sizes run interleaved in
rounds so drifting machine load hits them alike; the median of the rounds is reported.

    python benchmarks/bench_population.py --algos svmix,qmix --sizes 1,4,10,32 --rounds 3

``--cpu-time`` counts the process's CPU seconds instead of wall seconds (one thread: on a
machine shared with other jobs, much steadier).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from svmix.algos.population import PopulationLearner, population_round
from svmix.algos.presets import resolve
from svmix.algos.rollout import train_round
from svmix.experiments.population import build_member
from svmix.experiments.protocol import ProtocolConfig


def _member(scenario, algo, preset, seed):
    env, _, policy, gen = build_member(ProtocolConfig(scenario=scenario, algo=algo, seed=seed),
                                       resolve(preset, algo))
    return env, policy, gen


#: the clock rates are timed with (main's --cpu-time swaps in time.process_time)
clock = time.perf_counter


def solo_rate(scenario, algo, preset, episodes) -> float:
    env, policy, _ = _member(scenario, algo, preset, 0)
    train_round(policy, env)  # warm-up
    t, steps = clock(), 0
    for _ in range(episodes):
        steps += train_round(policy, env)[2]
    return steps / (clock() - t)


def population_rate(scenario, algo, preset, size, episodes) -> float:
    built = [_member(scenario, algo, preset, s) for s in range(size)]
    L = PopulationLearner([b[1] for b in built], [b[2] for b in built])
    envs = {k: b[0] for k, b in enumerate(built)}
    members = list(range(size))
    population_round(L, envs, members)  # warm-up
    t, steps = clock(), 0
    for _ in range(episodes):
        steps += sum(r[2] for r in population_round(L, envs, members).values())
    return steps / (clock() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--algos", default="svmix,qmix,mgan,firl")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--sizes", default="1,4,10,32")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--cpu-time", action="store_true", help="CPU seconds, not wall seconds")
    a = ap.parse_args()
    global clock
    if a.cpu_time:
        clock = time.process_time
    torch.set_num_threads(1)
    sizes = [int(s) for s in a.sizes.split(",")]
    rows = []
    for scenario in a.scenarios.split(","):
        for algo in a.algos.split(","):
            rates: dict[str, list[float]] = {"solo": [], **{f"S={s}": [] for s in sizes}}
            for _ in range(a.rounds):
                rates["solo"].append(solo_rate(scenario, algo, a.preset, a.episodes))
                for s in sizes:
                    rates[f"S={s}"].append(population_rate(scenario, algo, a.preset, s,
                                                           a.episodes))
            med = {k: statistics.median(v) for k, v in rates.items()}
            rows.append({"scenario": scenario, "algo": algo, "preset": a.preset, **med})
            print(f"{scenario:13s} {algo:6s} " + "  ".join(
                f"{k} {v:7.0f} ({v / med['solo']:.3f}x)" for k, v in med.items()), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
