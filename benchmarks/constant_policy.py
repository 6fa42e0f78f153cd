"""Constant-action policies on the protocol's test traffic: what a learner that has learned
nothing state-dependent scores.

Every RL vehicle commands the same acceleration at every step. Each (seed, evaluation index)
pair reruns the test episodes the protocol would draw for a run of that seed at that
evaluation (the same ``eval_seed`` and the same number of test episodes), so the numbers sit
beside a run's ``metrics.csv`` on identical traffic. ``idm`` in ``--accels`` stands for the
IDM baseline (every vehicle on IDM) on the same traffic.

    python benchmarks/constant_policy.py --scenario figureeight1 --accels 3,2,1 --seeds 0-9 --evals 21-30
    python benchmarks/constant_policy.py --scenario merge1-v2 --accels idm --seeds 1 --evals 120-150

Prints one row per acceleration: mean U and speed over all those episodes, the lowest U, how
many episodes collided and, on the merge, the vehicles out and waiting at the end (means).
``--json FILE`` also writes them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from svmix.algos.rollout import evaluate
from svmix.envs.vec import make_vec_env
from svmix.experiments.protocol import ProtocolConfig, eval_seed


def _int_range(text: str, flag: str) -> list[int]:
    """'0-9' or '3' or '1,4,7' -> list of ints; a clear error otherwise."""
    try:
        out: list[int] = []
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            out += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise SystemExit(f"{flag} {text!r} is invalid: expected e.g. 0-9, 3 or 1,4,7") from None
    if not out:
        raise SystemExit(f"{flag} {text!r} is empty")
    return out


IDM = "idm"  # in the accelerations: the IDM baseline (every vehicle on IDM)


def constant_policy_rows(scenario: str, accels: list[float | str], seeds: list[int],
                         evals: list[int], test_episodes: int) -> list[dict]:
    """One row per acceleration (or IDM) over every (seed, evaluation) pair's test episodes."""
    env = make_vec_env(scenario, num_envs=test_episodes, seed=None)
    low, high = env.scenario.rl_accel_min_mps2, env.scenario.rl_accel_max_mps2
    rows = []
    for a in accels:
        if a != IDM and not low <= a <= high:
            raise SystemExit(f"acceleration {a} is outside the scenario's action bounds "
                             f"[{low}, {high}]")
        recs = []
        for seed in seeds:
            for index in evals:
                env.kernel.seed(eval_seed(seed, index))
                recs += evaluate((lambda obs: None) if a == IDM else
                                 (lambda obs: np.full(obs.shape[:-1], a)), env)
        u = np.array([r["utility"] for r in recs])
        row = {"accel_mps2": a, "episodes": len(recs), "utility_mean": float(u.mean()),
               "utility_min": float(u.min()),
               "mean_speed": float(np.mean([r["mean_speed"] for r in recs])),
               "collided": int(sum(bool(r["collided"]) for r in recs))}
        for key in ("exited", "waiting_end"):  # the merge's outflow and its entry queue
            if all(key in r for r in recs):
                row[key] = float(np.mean([r[key] for r in recs]))
        rows.append(row)
    return rows


def _accel(text: str) -> float | str:
    return IDM if text.strip().lower() == IDM else float(text)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="figureeight1")
    p.add_argument("--accels", default="3", help="comma-separated accelerations in m/s^2")
    p.add_argument("--seeds", default="0-9", help="run seeds whose test traffic to use")
    p.add_argument("--evals", default="21-30", help="evaluation indices (30 = episode 300)")
    p.add_argument("--test-episodes", type=int, default=ProtocolConfig.test_episodes)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    try:
        accels = [_accel(x) for x in args.accels.split(",")]
    except ValueError:
        raise SystemExit(f"--accels {args.accels!r} is invalid: expected numbers or idm, "
                         "e.g. 3,1,idm") from None
    if args.test_episodes < 1:
        raise SystemExit(f"--test-episodes {args.test_episodes} is invalid: must be >= 1")
    rows = constant_policy_rows(args.scenario, accels, _int_range(args.seeds, "--seeds"),
                                _int_range(args.evals, "--evals"), args.test_episodes)
    merge = all("exited" in r for r in rows)
    print("| acceleration (m/s²) | episodes | U, mean | U, lowest | speed (m/s) | collided |"
          + (" vehicles out / waiting |" if merge else ""))
    print("|---:|---:|---:|---:|---:|---:|" + ("---:|" if merge else ""))
    for r in rows:
        a = "IDM" if r["accel_mps2"] == IDM else f"{r['accel_mps2']:+.2f}"
        print(f"| {a} | {r['episodes']} | {r['utility_mean']:.4f} | "
              f"{r['utility_min']:.4f} | {r['mean_speed']:.2f} | {r['collided']} |"
              + (f" {r['exited']:.1f} / {r['waiting_end']:.1f} |" if merge else ""))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
