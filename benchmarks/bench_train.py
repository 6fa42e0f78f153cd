"""Training throughput of SVMIX on figureeight1, updates included, on one core.

Measures env-steps/s of whole training rounds (collection + Algorithm 1 updates) at B = 1
and B = 16, and the time of one evaluation (5 test episodes), then extrapolates the wall time
of one full paper-protocol run (300 training episodes of 1500 steps + 31 evaluations of 5
test episodes, B = 1) from those measurements. The estimate is an extrapolation, not a
timed full run.

    python benchmarks/bench_train.py [--rounds 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

import svmix
from svmix.algos.rollout import evaluate, train_round
from svmix.algos.vd_ppo import VDPPO, VDPPOConfig


def measure(num_envs: int, rounds: int, horizon: int) -> dict:
    torch.manual_seed(0)
    env = svmix.make_vec_env("figureeight1", num_envs=num_envs, seed=0, horizon_steps=horizon)
    lrn = VDPPO(VDPPOConfig(algo="svmix"), env.num_agents, env.obs_dim, env.state_dim)
    steps, updates = 0, 0
    t = time.perf_counter()
    for _ in range(rounds):
        _, ups, st = train_round(lrn, env)
        steps += st
        updates += len(ups)
    dt = time.perf_counter() - t
    return {"num_envs": num_envs, "rounds": rounds, "env_steps": steps, "updates": updates,
            "seconds": dt, "env_steps_per_s": steps / dt,
            "seconds_per_round": dt / rounds}, lrn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="training rounds measured per B")
    ap.add_argument("--horizon", type=int, default=1500)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    b1, lrn = measure(1, args.rounds, args.horizon)
    b16, _ = measure(16, 1, args.horizon)
    eval_env = svmix.make_vec_env("figureeight1", num_envs=5, seed=1, horizon_steps=args.horizon)
    t = time.perf_counter()
    evaluate(lambda o: lrn.act(o, deterministic=True)[0], eval_env)
    eval_s = time.perf_counter() - t
    per_episode = b1["seconds_per_round"] * 1500 / args.horizon
    estimate = 300 * per_episode + 31 * eval_s * 1500 / args.horizon
    out = {"threads": args.threads, "B1": b1, "B16": b16, "eval_5_episodes_s": eval_s,
           "estimated_full_protocol_run_s": estimate,
           "estimate_note": "extrapolated: 300 x (measured s per B=1 training episode) + "
                            "31 x (measured s per 5-episode evaluation)"}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"B=1 : {b1['env_steps_per_s']:.0f} env-steps/s with updates "
              f"({b1['seconds_per_round']:.2f} s per {args.horizon}-step episode)")
        print(f"B=16: {b16['env_steps_per_s']:.0f} env-steps/s with updates")
        print(f"one evaluation (5 test episodes in parallel): {eval_s:.2f} s")
        print(f"estimated full paper-protocol run (B=1, {args.threads} thread): "
              f"{estimate / 60:.1f} min (extrapolated, not timed)")


if __name__ == "__main__":
    main()
