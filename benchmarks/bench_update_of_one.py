"""A learner's PPO update, solo against the same learner as a population of one.

Both learners are built with seed 0 as ``svmix train`` builds them; one training round of a
third such learner records its segments, and then each of the two updates on the first
``--updates`` of them, the two interleaved over ``--rounds`` rounds, so that both do the
same updates from the same start (and end with the same parameters). The figure is CPU time
per update (one thread), median of the rounds, and the ratio solo / population (at or above
1: the population of one is as fast as solo, the condition for a solo run to be trained as
a population of one).

    python benchmarks/bench_update_of_one.py --scenarios figureeight1,merge1 \\
        --algos svmix,qmix,mgan,firl --preset paper --rounds 7
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from svmix.algos.population import PopulationLearner
from svmix.algos.presets import resolve
from svmix.algos.rollout import train_round
from svmix.experiments.population import build_member
from svmix.experiments.protocol import ProtocolConfig


def _segments(solo, env, count: int) -> list:
    segs: list = []
    update = solo.update

    def recording(seg):
        segs.append(seg)
        return update(seg)

    solo.update = recording
    try:
        train_round(solo, env)
    finally:
        solo.update = update
    return segs[:count]


def build_pair(scenario: str, algo: str, preset: str, updates: int):
    """(solo learner, the same learner as a population of one, recorded segments)."""
    pc = ProtocolConfig(scenario=scenario, algo=algo, seed=0)
    env, _, recorder, _ = build_member(pc, resolve(preset, algo))
    segs = _segments(recorder, env, updates)
    _, _, solo, _ = build_member(pc, resolve(preset, algo))
    _, _, twin, gen = build_member(pc, resolve(preset, algo))
    return solo, PopulationLearner([twin], [gen]), segs


def measure(scenario: str, algo: str, preset: str, updates: int, rounds: int,
            pair=None) -> dict:
    solo, one, segs = pair or build_pair(scenario, algo, preset, updates)
    ways = {"solo": lambda s: solo.update(s), "population": lambda s: one.update([0], [s])}
    times: dict[str, list[float]] = {k: [] for k in ways}
    for _ in range(rounds):
        for k, fn in ways.items():
            t = time.process_time()
            for s in segs:
                fn(s)
            times[k].append((time.process_time() - t) / len(segs))
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"scenario": scenario, "algo": algo, "preset": preset,
            "solo_ms": 1e3 * med["solo"], "population_ms": 1e3 * med["population"],
            "solo_over_population": med["solo"] / med["population"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--algos", default="svmix,qmix,mgan,firl")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--updates", type=int, default=4, help="segments per timing")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (median)")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    out = []
    for scenario in args.scenarios.split(","):
        for algo in args.algos.split(","):
            r = measure(scenario, algo, args.preset, args.updates, args.rounds)
            out.append(r)
            print(f"{scenario:13s} {algo:6s} {args.preset}: solo {r['solo_ms']:6.1f} ms, "
                  f"population of one {r['population_ms']:6.1f} ms per update, "
                  f"solo / population {r['solo_over_population']:.3f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
