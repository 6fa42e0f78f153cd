"""SB3 PPO with parameter sharing on svmix: the adapter against the PettingZoo + SuperSuit path.

One run = one (scenario, path, seed): `PPO("MlpPolicy", env, seed=seed)` with SB3's default
hyperparameters, B = 1 svmix env (N agent slots = N SB3 sub-envs), trained for --steps env
steps (one env step moves all N agents; SB3 counts N timesteps for it). Every --eval-every env
steps the policy is tested (deterministic actions) on --test-episodes fresh episodes of the
native VecEnv, seeded per evaluation point, the same seeds for every path and seed; the IDM
baseline is tested on the same seeds. Evaluation time is excluded from the training time.

Each finished run is one JSON file in --out (`<scenario>/<path>-seed<k>.json`); a rerun skips
the runs that are there (resumable at run granularity). `--summarise` writes summary.md and
curves.png from the JSON files.

    nice -n 10 env OMP_NUM_THREADS=1 python benchmarks/sb3_ppo_study.py \\
        --scenario figureeight1 --paths adapter --seeds 0,1,2 --out docs/results/sb3-ppo
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here,
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def eval_seeds(index: int) -> int:
    return int(np.random.SeedSequence([index, 0x5B3]).generate_state(1)[0])


def make_env(path: str, scenario: str, seed: int):
    import svmix
    if path == "adapter":
        from svmix.adapters.sb3 import SB3VecEnv
        return SB3VecEnv(scenario, num_envs=1, seed=seed)
    import supersuit as ss
    env = ss.pettingzoo_env_to_vec_env_v1(svmix.parallel_env(scenario))
    return ss.concat_vec_envs_v1(env, 1, num_cpus=0, base_class="stable_baselines3")


def run_one(scenario: str, path: str, seed: int, steps: int, eval_every: int,
            test_episodes: int, partial: Path | None = None) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed

    from svmix.adapters.sb3 import evaluate_utility

    torch.set_num_threads(1)
    prov = provenance()  # at the start: the code that runs is the code of this commit
    env = make_env(path, scenario, seed)
    n_agents = svmix_agents(scenario)
    if path == "adapter":
        model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    else:
        # SuperSuit's ConcatVecEnv has no seed(), which PPO(seed=...) calls: seed torch,
        # NumPy and the action space by hand, and the env through its first reset.
        set_random_seed(seed)
        model = PPO("MlpPolicy", env, device="cpu", verbose=0)
        model.action_space.seed(seed)
        env.venv.reset(seed=seed)  # seeds the PettingZoo env; learn()'s reset keeps it
    curve: list[dict] = []
    eval_time = [0.0]  # test time inside learn()
    started = time.perf_counter()

    def test(env_steps: int) -> None:
        t0 = time.perf_counter()
        recs = evaluate_utility(model, scenario, episodes=test_episodes,
                                seed=eval_seeds(len(curve)))
        u = np.array([r["utility"] for r in recs])
        curve.append({"env_steps": env_steps, "utility_mean": float(u.mean()),
                      "utility_std": float(u.std()), "utility": u.tolist(),
                      "collided": int(sum(r["collided"] for r in recs)),
                      "mean_speed": float(np.mean([r["mean_speed"] for r in recs]))})
        if curve[:-1]:
            eval_time[0] += time.perf_counter() - t0
        print(f"{scenario} {path} seed{seed}: {env_steps} env steps, test U "
              f"{u.mean():.4f} ± {u.std():.4f}", flush=True)
        if partial is not None:  # the curve so far, in case the run is cut short
            partial.write_text(json.dumps({
                "scenario": scenario, "path": path, "seed": seed, "unfinished": True,
                "wall_s_so_far": time.perf_counter() - started, "curve": curve,
                "provenance": prov}, indent=1))

    class Tester(BaseCallback):
        def _on_step(self) -> bool:
            env_steps = self.num_timesteps // n_agents
            if env_steps // eval_every > (env_steps - self.training_env.num_envs
                                          // n_agents) // eval_every:
                test(env_steps)
            return True

    test(0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps * n_agents, callback=Tester())
    wall = time.perf_counter() - t0
    train_s = wall - eval_time[0]
    env_steps = model.num_timesteps // n_agents
    if curve[-1]["env_steps"] != env_steps:
        test(env_steps)
    env.close()
    return {"scenario": scenario, "path": path, "seed": seed, "env_steps": env_steps,
            "agent_steps": int(model.num_timesteps), "num_agents": n_agents,
            "wall_s_with_tests": wall, "train_s": train_s,
            "env_steps_per_s": env_steps / train_s,
            "curve": curve, "final_utility_mean": curve[-1]["utility_mean"],
            "provenance": prov}


def svmix_agents(scenario: str) -> int:
    import svmix
    return svmix.get_scenario(scenario).num_agents


def idm_baseline(scenario: str, points: int, test_episodes: int) -> list[float]:
    from svmix.adapters.sb3 import evaluate_utility
    out = []
    for i in range(points):
        recs = evaluate_utility(None, scenario, episodes=test_episodes, seed=eval_seeds(i))
        out.append(float(np.mean([r["utility"] for r in recs])))
    return out


def provenance() -> dict:
    import stable_baselines3
    import torch
    d = {"commit": _commit(), "python": platform.python_version(), "torch": torch.__version__,
         "stable_baselines3": stable_baselines3.__version__, "numpy": np.__version__,
         "command": " ".join(["python"] + sys.argv)}
    try:
        import supersuit
        d["supersuit"] = supersuit.__version__
    except ImportError:
        pass
    return d


def _u_at(curve: list[dict], step: int) -> float | None:
    """Test U of the evaluation at `step` env steps (the first one at or after it)."""
    for p in curve:
        if p["env_steps"] >= step:
            return p["utility_mean"]
    return None


def summarise(out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = []
    for p in sorted(out.glob("*/*-seed*.json")):
        r = json.loads(p.read_text())
        r.setdefault("unfinished", False)
        if r["unfinished"]:
            r["env_steps"] = r["curve"][-1]["env_steps"]
        runs.append(r)
    if not runs:
        raise SystemExit(f"no runs in {out}")
    lines = ["# SB3 PPO (parameter sharing, default hyperparameters) on svmix", "",
             "Made by `python benchmarks/sb3_ppo_study.py --summarise --out " +
             out.as_posix() + "`; each run's command, commit and versions are in its JSON. "
             "Test U: 5 test episodes (deterministic actions) every 10,000 env steps, the "
             "same seeds for every run and for the IDM baseline. Train time excludes the "
             "tests. Runs marked unfinished were cut by the deadline; their curve stops where "
             "they were.", "",
             "| scenario | path | seed | env steps | test U at the end | best test U | IDM U "
             "| collided tests | train time (s) | env-steps/s | commit |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    scenarios = sorted({r["scenario"] for r in runs})
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6.5 * len(scenarios), 4.2),
                             squeeze=False)
    agg = ["", "Mean ± std over the seeds that got there (n):", "",
           "| scenario | path | U at 50k | U at 100k | U at 150k | IDM U |",
           "|---|---|---:|---:|---:|---:|"]
    for ax, sc in zip(axes[0], scenarios):
        idm = float(np.mean(json.loads((out / sc / "idm.json").read_text())["utility_mean"]))
        lows = [idm]
        for r in (r for r in runs if r["scenario"] == sc):
            c = r["curve"]
            done = not r["unfinished"]
            lines.append(
                f"| {sc} | {r['path']} | {r['seed']} | {r['env_steps']:,}"
                f"{'' if done else ' (unfinished)'} | "
                f"{c[-1]['utility_mean']:.4f} ± {c[-1]['utility_std']:.4f} | "
                f"{max(p['utility_mean'] for p in c):.4f} | {idm:.4f} | "
                f"{sum(p['collided'] for p in c)} / {sum(len(p['utility']) for p in c)} | "
                + (f"{r['train_s']:.0f} | {r['env_steps_per_s']:,.0f}" if done else
                   f"({r['wall_s_so_far']:.0f} so far, tests incl.) | ")
                + f" | {r['provenance']['commit']} |")
            xs = [p["env_steps"] for p in c]
            ys = [p["utility_mean"] for p in c]
            lows += ys[1:]
            ax.plot(xs, ys, ls="-" if r["path"] == "adapter" else "--", marker=".",
                    label=f"{r['path']} seed {r['seed']}" + ("" if done else " (unfinished)"))
        for path in sorted({r["path"] for r in runs if r["scenario"] == sc}):
            cells = []
            for step in (50_000, 100_000, 150_000):
                us = [u for r in runs if r["scenario"] == sc and r["path"] == path
                      for u in [_u_at(r["curve"], step)] if u is not None]
                cells.append(f"{np.mean(us):.4f} ± {np.std(us):.4f} ({len(us)})" if us
                             else "–")
            agg.append(f"| {sc} | {path} | " + " | ".join(cells) + f" | {idm:.4f} |")
        ax.axhline(idm, color="k", lw=1, ls=":", label="IDM baseline")
        ax.set_ylim(min(lows) - 0.03, max(lows) + 0.03)  # step 0 (merge1: U = -13.8) left out
        ax.set_title(f"{sc}: SB3 PPO, test U (5 episodes)", fontsize=10)
        ax.set_xlabel("env steps")
        ax.set_ylabel("U")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=90)
    cmds = sorted({r["provenance"]["command"] for r in runs})
    # Only say what these runs did: the merge note only when merge1 ran, and the commands
    # exactly as each run recorded them (how they were scheduled is not recorded).
    merge_note = (["", "The y axis leaves out the untrained policy's U on merge1 (-13.8, from "
                   "the headway penalty of its bunched traffic)."]
                  if any(r["scenario"] == "merge1" for r in runs) else [])
    note = (*merge_note, "", "Commands, as each run recorded them:", "", "```", *cmds, "```")
    (out / "summary.md").write_text("\n".join(lines + agg + list(note)) +
                                    "\n\n![curves](curves.png)\n")
    print("\n".join(lines + agg))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="figureeight1")
    ap.add_argument("--paths", default="adapter", help="comma list of adapter, supersuit")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--steps", type=int, default=150_000, help="env steps per run")
    ap.add_argument("--eval-every", type=int, default=10_000, help="env steps")
    ap.add_argument("--test-episodes", type=int, default=5)
    ap.add_argument("--out", default="docs/results/sb3-ppo")
    ap.add_argument("--summarise", action="store_true")
    a = ap.parse_args()
    out = Path(a.out)
    if a.summarise:
        summarise(out)
        return
    folder = out / a.scenario
    folder.mkdir(parents=True, exist_ok=True)
    idm_file = folder / "idm.json"
    points = a.steps // a.eval_every + 1
    if not idm_file.exists():
        u = idm_baseline(a.scenario, points, a.test_episodes)
        idm_file.write_text(json.dumps({"utility_mean": u, "provenance": provenance()},
                                       indent=1))
    for path in a.paths.split(","):
        for seed in (int(s) for s in a.seeds.split(",")):
            f = folder / f"{path}-seed{seed}.json"
            if f.exists():
                print(f"{f}: done, skipped", flush=True)
                continue
            partial = f.with_suffix(".partial.json")
            rec = run_one(a.scenario, path, seed, a.steps, a.eval_every, a.test_episodes,
                          partial)
            tmp = f.with_suffix(".tmp")
            tmp.write_text(json.dumps(rec, indent=1))
            tmp.replace(f)
            partial.unlink(missing_ok=True)
            print(f"{f}: {rec['env_steps_per_s']:.0f} env-steps/s, final U "
                  f"{rec['final_utility_mean']:.4f}", flush=True)


if __name__ == "__main__":
    main()
