"""Training throughput of SVMIX on figureeight1, updates included, on one core.

Measures env-steps/s of whole training rounds (collection + Algorithm 1 updates) at B = 1
and B = 16, and the time of one evaluation (5 test episodes), then extrapolates the wall time
of one full paper-protocol run (300 training episodes of 1500 steps + 31 evaluations of 5
test episodes, B = 1) from those measurements. The estimate is an extrapolation, not a
timed full run. ``--protocol-episodes E`` (default 10) also times a real
``svmix.experiments.protocol.train`` run of E episodes (evaluations, CSVs and checkpoints
included, TensorBoard off) and extrapolates the full run from that too.

    python benchmarks/bench_train.py [--rounds 2] [--protocol-episodes 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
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
    # one untimed round first: loading the compiled kernels and torch's first backward
    # passes are one-off costs, not throughput
    train_round(lrn, env)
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


def timed_protocol(episodes: int, eval_s: float) -> dict:
    """Wall time of a real protocol run of ``episodes`` training episodes on figureeight1."""
    from svmix.experiments.protocol import ProtocolConfig, train

    pc = ProtocolConfig(scenario="figureeight1", algo="svmix", seed=0, episodes=episodes)
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        train(pc, VDPPOConfig(algo="svmix"), runs_dir=d, progress=False, tensorboard=False)
        wall = time.perf_counter() - t
    n_evals = 1 + -(-episodes // pc.eval_every)
    per_episode = max(wall - n_evals * eval_s, 0.0) / episodes
    return {"episodes": episodes, "evaluations": n_evals, "wall_s": wall,
            "s_per_training_episode": per_episode,
            "estimated_full_protocol_run_s": 300 * per_episode + 31 * eval_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="training rounds measured per B")
    ap.add_argument("--horizon", type=int, default=1500)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--protocol-episodes", type=int, default=10,
                    help="also time a real protocol run of this many episodes (0: skip)")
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
    proto = timed_protocol(args.protocol_episodes, eval_s) if args.protocol_episodes > 0 else None
    out = {"threads": args.threads, "B1": b1, "B16": b16, "eval_5_episodes_s": eval_s,
           "protocol_run": proto,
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
        if proto is not None:
            print(f"timed protocol run of {proto['episodes']} episodes + {proto['evaluations']} "
                  f"evaluations: {proto['wall_s']:.1f} s ({proto['s_per_training_episode']:.2f} s "
                  f"per training episode) -> full run "
                  f"{proto['estimated_full_protocol_run_s'] / 60:.1f} min")


if __name__ == "__main__":
    main()
