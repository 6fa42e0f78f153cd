"""Final policies of finished runs on the test traffic of their training-time evaluations,
under scenario variants given as FIELD=VALUE lists; no retraining.

    python docs/results/tie-rule-reeval/reeval_variants.py RUNS/paper/figureeight1/svmix/seed0,... \
        26 30 run tie_break=sumo tie_break=sumo+rl_speed_cap=idm

Each variant is `run` (the scenario the run trained on) or FIELD=VALUE items joined by "+".
Prints one JSON line per run: mean test U, collided share and mean speed over evaluations
FIRST..LAST (5 test episodes each; index k is the evaluation after 10k training episodes).
"""
import json
import sys

import numpy as np
import torch

from svmix.algos.rollout import evaluate
from svmix.commands.argtypes import field_overrides
from svmix.experiments.protocol import eval_seed, load_run


def main(runs: list[str], first: int, last: int, variants: list[str]) -> None:
    for run in runs:
        row = {}
        for variant in variants:
            kw = {} if variant == "run" else field_overrides(variant.split("+"))
            pc, env, policy, _ = load_run(run, "final", 5, **kw)
            recs = []
            for i in range(first, last + 1):
                env.kernel.seed(eval_seed(pc.seed, i))
                torch.manual_seed(0)
                recs += evaluate(lambda o: policy.act(o, deterministic=True)[0], env)
            env.close()
            row[variant] = {"U": float(np.mean([r["utility"] for r in recs])),
                            "collided": float(np.mean([r["collided"] for r in recs])),
                            "mean_speed": float(np.mean([r.get("mean_speed", np.nan)
                                                         for r in recs])),
                            "n": len(recs)}
        name = "/".join(run.rstrip("/").split("/")[-4:])  # preset/scenario/algo/seed
        print(name, json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1].split(","), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:])
