"""Where the figure eight's test collisions come from: trained policies re-run on their test
traffic, natively and on the Flow-faithful SUMO backend, every collision classified.

    python benchmarks/collision_study.py RUNS_DIR [--evals 21-30] [--backends native,sumo]
        [--actions mean|sampled] [--out docs/results/DIR/collisions.json]

For every finished run under RUNS_DIR (figure eight), the final policy (mean actions) drives the
test traffic of the protocol's evaluations `--evals` (5 episodes each, seeded as the protocol
seeds them: evaluation 21 is the test after 210 training episodes). A collision is classified
natively from the kernel's state at the step it happens:
  - crossing, same-step entry: one vehicle in each conflict zone, and the two fronts entered
    their internal lanes in the same simulation step (SUMO's tie);
  - crossing, otherwise: one vehicle in each zone, one entered first;
  - rear-end: a vehicle's front overlaps its leader's rear;
with the vehicles involved (RL or human) and the RL commands of that step. On SUMO (same seeds;
the traffic then differs as the two backends differ) each collision is counted as crossing or
rear-end. `--scenario` drives the policies on another version of their benchmark (the same traffic
seeds). `--actions sampled` drives with the policy's training-time distribution instead of
its mean (torch seeded per evaluation), which tells a collision the deterministic test policy
walks into on every such traffic from one the policy risks as it trains. Prints a table and
writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EPISODES_PER_EVAL = 5


def _zone_occupants(k, b: int) -> tuple[list[int], list[int]]:
    """Vehicles of env b whose body overlaps the major / the minor conflict zone."""
    L = k.road.length
    out = []
    for start in (k._maj_start, k._min_start):
        rel = np.mod(k.x[b] - start, L)
        out.append([int(m) for m in np.flatnonzero(rel < k._zone_len)])
    return out[0], out[1]


def classify(k, b: int, actions: np.ndarray | None, info: dict) -> dict:
    """The collision of env b at this step, from the native kernel's state."""
    rec: dict = {"rear_end": bool(info["rear_end"][b]), "crossing": bool(info["conflict"][b])}
    rl = k.is_rl[b]
    if rec["crossing"]:
        maj, mnr = _zone_occupants(k, b)
        pair = (maj[0], mnr[0]) if maj and mnr else ()
        tin = k.time_in_junction[b]
        rec["vehicles"] = [int(m) for m in pair]
        rec["same_step_entry"] = bool(pair) and bool(np.isclose(tin[pair[0]], tin[pair[1]]))
        rec["kinds"] = ["rl" if rl[m] else "human" for m in pair]
        rec["speeds"] = [float(k.v[b, m]) for m in pair]
    if rec["rear_end"]:
        behind = [int(m) for m in np.flatnonzero(k.gap[b] < -1e-6)]
        rec["rear_vehicles"] = behind
        rec["rear_kinds"] = ["rl" if rl[m] else "human" for m in behind]
    if actions is not None:
        agent_of = {int(v): j for j, v in enumerate(k.agent_vehicle[b])}
        involved = rec.get("vehicles", []) + rec.get("rear_vehicles", [])
        rec["rl_commands"] = {str(m): float(actions[b, agent_of[m]])
                              for m in involved if m in agent_of}
    return rec


def study_run(run: Path, evals: list[int], backend: str, sampled: bool = False,
              scenario: str | None = None) -> dict:
    import torch
    from svmix.experiments.protocol import eval_seed, load_run
    pc, env, policy, _ = load_run(run, "final", EPISODES_PER_EVAL, backend=backend,
                                  scenario=scenario, auto_reset=False)
    out = {"run": str(run.relative_to(run.parents[2])), "backend": backend, "episodes": 0,
           "scenario": pc.scenario, "actions": "sampled" if sampled else "mean",
           "collisions": []}
    try:
        for e in evals:
            env.kernel.seed(eval_seed(pc.seed, e))
            torch.manual_seed(eval_seed(pc.seed, e))
            obs, _, _ = env.reset()
            pending = np.ones(env.num_envs, bool)
            while pending.any():
                a = policy.act(obs, deterministic=not sampled)[0]
                obs, _, _, term, trunc, info = env.step(a)
                for b in np.flatnonzero(term & pending):
                    t = int(info["t"][b])
                    if backend == "native":
                        rec = classify(env.kernel, b, np.asarray(a), info)
                    else:
                        rec = {"rear_end": bool(info["rear_end"][b]),
                               "crossing": bool(info["conflict"][b])}
                    out["collisions"].append({"evaluation": e, "env": int(b), "step": t, **rec})
                pending &= ~(term | trunc)
            out["episodes"] += env.num_envs
    finally:
        env.close()
    return out


def summarise(results: list[dict]) -> list[dict]:
    rows = []
    for r in results:
        c = r["collisions"]
        # results written before --actions existed drove with the mean action
        rows.append({"run": r["run"], "backend": r["backend"], "scenario": r.get("scenario"),
                     "actions": r.get("actions", "mean"), "episodes": r["episodes"],
                     "collided": len(c),
                     "crossing_same_step": sum(bool(x.get("same_step_entry")) for x in c),
                     "crossing_other": sum(x["crossing"] and not x.get("same_step_entry")
                                           for x in c),
                     "rear_end": sum(x["rear_end"] and not x["crossing"] for x in c),
                     "rl_involved": sum("rl" in x.get("kinds", []) + x.get("rear_kinds", [])
                                        for x in c)})
    return rows


def print_table(columns: list[tuple[str, str]], rows: list[dict], text_columns: int) -> None:
    """A markdown table of ``rows``: (key, header) per column, the first ``text_columns``
    left-aligned and the rest (counts) right-aligned."""
    print("| " + " | ".join(h for _, h in columns) + " |")
    print("|" + "|".join("---" if i < text_columns else "---:" for i in range(len(columns))) + "|")
    for r in rows:
        print("| " + " | ".join(str(r[k]) for k, _ in columns) + " |")


def per_method(rows: list[dict]) -> list[dict]:
    """The per-run rows summed per (method, backend); the method is the folder above
    ``seed<k>`` (``.../<benchmark>/<method>/seed<k>``)."""
    out: dict[tuple[str, str], dict] = {}
    keys = ("episodes", "collided", "crossing_same_step", "crossing_other", "rear_end")
    for r in rows:
        method = Path(r["run"]).parent.name
        agg = out.setdefault((method, r["backend"]), {"method": method, "backend": r["backend"],
                                                      "runs": 0, "runs_collided": 0,
                                                      **{k: 0 for k in keys}})
        agg["runs"] += 1
        agg["runs_collided"] += r["collided"] > 0
        for k in keys:
            agg[k] += r[k]
    return [out[k] for k in sorted(out)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs_dir")
    ap.add_argument("--evals", default="21-30", help="protocol evaluation indices, a-b")
    ap.add_argument("--backends", default="native,sumo")
    ap.add_argument("--actions", choices=("mean", "sampled"), default="mean",
                    help="the policy's mean actions (the protocol's tests) or samples")
    ap.add_argument("--scenario", default=None,
                    help="drive the policies on another version of their benchmark (e.g. "
                         "figureeight1-v2 for runs trained on figureeight1-v1)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    lo, _, hi = a.evals.partition("-")
    evals = list(range(int(lo), int(hi or lo) + 1))
    runs = sorted(p.parent.parent for p in Path(a.runs_dir).rglob("checkpoints/final.pt"))
    results = []
    for run in runs:
        for backend in a.backends.split(","):
            results.append(study_run(run, evals, backend, a.actions == "sampled", a.scenario))
            print(json.dumps(summarise(results[-1:])[0]), flush=True)
    rows = summarise(results)
    kinds = [("collided", "collided"), ("crossing_same_step", "crossing, same-step entry"),
             ("crossing_other", "crossing, other"), ("rear_end", "rear-end")]
    print_table([("run", "run"), ("backend", "backend"), ("actions", "actions"),
                 ("episodes", "episodes"), *kinds, ("rl_involved", "RL involved")], rows, 3)
    by_method = per_method(rows)
    print()
    print_table([("method", "method"), ("backend", "backend"), ("runs", "runs"),
                 ("episodes", "episodes"), *kinds, ("runs_collided", "runs with a collision")],
                by_method, 2)
    if a.out:
        Path(a.out).write_text(json.dumps({"evals": evals, "rows": rows,
                                           "per_method": by_method, "runs": results}, indent=1))


if __name__ == "__main__":
    main()
