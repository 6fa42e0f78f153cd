"""Final policies of finished figure-eight runs on the test traffic of their training-time
evaluations under several `tie_break` rules; no retraining.

    python docs/results/tie-rule-reeval/reeval_tie.py RUNS/paper/figureeight1/svmix/seed0,... \
        26 30 none,sumo

prints one JSON line per run: mean test U and collided share over evaluations FIRST..LAST
(5 test episodes each; index k is the evaluation after 10k training episodes) per rule.
"""
import json
import sys

import numpy as np
import torch

from svmix.algos.rollout import evaluate
from svmix.experiments.protocol import eval_seed, load_run


def main(runs: list[str], first: int, last: int, rules: list[str]) -> None:
    for run in runs:
        row = {}
        for rule in rules:
            pc, env, policy, _ = load_run(run, "final", 5, tie_break=rule)
            recs = []
            for i in range(first, last + 1):
                env.kernel.seed(eval_seed(pc.seed, i))
                torch.manual_seed(0)
                recs += evaluate(lambda o: policy.act(o, deterministic=True)[0], env)
            env.close()
            row[f"tie_break={rule}"] = {
                "U": float(np.mean([r["utility"] for r in recs])),
                "collided": float(np.mean([r["collided"] for r in recs])), "n": len(recs)}
        name = "/".join(run.rstrip("/").split("/")[-4:])  # preset/scenario/algo/seed
        print(name, json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1].split(","), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4].split(","))
