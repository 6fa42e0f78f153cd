"""Env-steps/s of every way into svmix, side by side in one process.

An env step is one MDP step of one svmix environment (all N agents act). Constant
accelerations, no policy: this measures the API's cost, not a learner's. The paths:

    pettingzoo   svmix.parallel_env, dict actions, B = 1
    supersuit    PettingZoo -> supersuit.pettingzoo_env_to_vec_env_v1 -> concat_vec_envs_v1
                 (B copies, base_class="stable_baselines3"): the standard SB3 recipe
    sb3-adapter  svmix.adapters.sb3.SB3VecEnv (B envs x N agent slots as SB3 sub-envs)
    torchrl      svmix.adapters.torchrl.SvmixTorchRLEnv (B envs, tensors out)
    vecenv       svmix.make_vec_env, the batched env every adapter wraps

Each (path, B) is timed --rounds times, the paths alternating within a round so that they see
the same machine load; the median round is printed.

    OMP_NUM_THREADS=1 python benchmarks/bench_adapters.py --scenarios figureeight1,merge1
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import svmix


def _pettingzoo(name: str, B: int):
    env = svmix.parallel_env(name)
    env.reset(seed=0)
    acts = {a: np.zeros(1, np.float32) for a in env.possible_agents}

    def step():
        env.step(acts)
        if not env.agents:
            env.reset()
    return step, 1


def _supersuit(name: str, B: int):
    import supersuit as ss
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(svmix.parallel_env(name)), B,
                                 num_cpus=0, base_class="stable_baselines3")
    venv.reset()
    a = np.zeros((venv.num_envs, 1), np.float32)
    return (lambda: venv.step(a)), B


def _sb3(name: str, B: int):
    from svmix.adapters.sb3 import SB3VecEnv
    env = SB3VecEnv(name, num_envs=B, seed=0)
    env.reset()
    a = np.zeros((env.num_envs, 1), np.float32)
    return (lambda: env.step(a)), B


def _torchrl(name: str, B: int):
    import torch
    from svmix.adapters.torchrl import SvmixTorchRLEnv
    env = SvmixTorchRLEnv(name, num_envs=B, seed=0)
    td = env.reset()
    td["agents", "action"] = torch.zeros(B, env.num_agents, 1)

    def step():
        nonlocal td
        out, td = env.step_and_maybe_reset(td)
        td["agents", "action"] = torch.zeros(B, env.num_agents, 1)
    return step, B


def _vecenv(name: str, B: int):
    env = svmix.make_vec_env(name, num_envs=B, seed=0)
    env.reset(seed=0)
    a = np.zeros((B, env.num_agents))
    return (lambda: env.step(a)), B


PATHS = {"pettingzoo": _pettingzoo, "supersuit": _supersuit, "sb3-adapter": _sb3,
         "torchrl": _torchrl, "vecenv": _vecenv}


def _rate(step, envs_per_step: int, seconds: float) -> float:
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(20):
            step()
        n += 20
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n * envs_per_step / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="figureeight1,merge1")
    ap.add_argument("--batch", default="1,16", help="comma list of B (PettingZoo: B = 1 only)")
    ap.add_argument("--paths", default=",".join(PATHS))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0, help="per measurement")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    paths = [p for p in a.paths.split(",")]
    for p in paths:
        if p not in PATHS:
            raise SystemExit(f"--paths: unknown path {p!r}, must be among {', '.join(PATHS)}")
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass
    rows = []
    for name in a.scenarios.split(","):
        for B in (int(b) for b in a.batch.split(",")):
            cases = {}
            for p in paths:
                if p == "pettingzoo" and B != 1:
                    continue
                try:
                    cases[p] = PATHS[p](name, B)
                except ImportError as exc:
                    print(f"{p}: skipped ({exc})")
            for step, _ in cases.values():  # warm-up: compile, caches
                for _ in range(50):
                    step()
            rates: dict[str, list[float]] = {p: [] for p in cases}
            for _ in range(a.rounds):
                for p, (step, k) in cases.items():
                    rates[p].append(_rate(step, k, a.seconds))
            med = {p: statistics.median(r) for p, r in rates.items()}
            for p, r in med.items():
                rows.append({"scenario": name, "B": B, "path": p, "env_steps_per_s": r,
                             "vs_supersuit": r / med["supersuit"] if "supersuit" in med
                             else None})
    if a.json:
        print(json.dumps(rows, indent=1))
        return
    print("| scenario | B | path | env-steps/s | × SuperSuit |")
    print("|---|---:|---|---:|---:|")
    for r in rows:
        x = f"{r['vs_supersuit']:.1f}×" if r["vs_supersuit"] else ""
        print(f"| {r['scenario']} | {r['B']} | {r['path']} | {r['env_steps_per_s']:,.0f} | {x} |")


if __name__ == "__main__":
    main()
