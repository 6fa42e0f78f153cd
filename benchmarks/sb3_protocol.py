"""Stable-Baselines3 PPO with its default hyperparameters under the paper's protocol: a
third-party yardstick in the same result tables as svmix's learners.

One run per seed: SB3's ``PPO("MlpPolicy")`` through svmix's SB3 adapter (one shared policy
drives every RL vehicle; SB3's defaults, one torch thread), trained for ``--episodes``
training episodes of the benchmark. Before the first and after every ``--eval-every``
training episodes it is tested exactly as svmix's learners are: ``--test-episodes``
deterministic episodes on the protocol's test traffic of that evaluation (the same seeds as a
svmix run of the same seed). Each run is a run folder, ``RUNS/<benchmark id>/sb3_ppo/seed<k>/``
with ``config.yaml`` (protocol section, the SB3 version and hyperparameters), ``metrics.csv``
and ``summary.json``, read the way svmix's run folders are: ``svmix report`` and
``svmix headline`` table them beside svmix's learners (as "SB3 PPO"). The config names the
library (``learner.library``), so a run counts as finished once its summary.json, written
last, is there.

A finished run (its summary.json is there) is skipped. A run killed midway resumes from its
last test: after every test the model (parameters and Adam state) is saved in the run
folder's ``sb3_checkpoint/`` with the counters, and the same command loads it and trains on
for the episodes left. Its tests stay the protocol's own; what a resumed run cannot replay is
the half-collected rollout (SB3's buffer is not saved) and its training traffic, which goes on
from a stream seeded by (seed, episodes done). ``summary.json`` counts the starts and adds up
their wall times. The folder's writer lock is held while a run writes: a second process is
refused in one line.

    pip install -e ".[sb3]"
    OMP_NUM_THREADS=1 python benchmarks/sb3_protocol.py --scenario figureeight1 --seeds 0-2 \\
        --runs-dir RUNS/fe1-v1-tuned
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ALGO = "sb3_ppo"


def parse_seeds(text: str) -> list[int]:
    """'0-2' or '0,3,5' -> a list of seeds; a one-line ValueError otherwise."""
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-", 1))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"--seeds {text!r} is invalid: use a range '0-2' or a list '0,3'") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds {text!r} is invalid: seeds are integers >= 0")
    return seeds


class _DeterministicSB3:
    """An SB3 model behind the ``act(obs, deterministic)`` interface of svmix's learners."""

    def __init__(self, model) -> None:
        self.model = model

    def act(self, obs: np.ndarray, deterministic: bool = True):
        B, N, d = obs.shape
        a, _ = self.model.predict(obs.reshape(B * N, d), deterministic=deterministic)
        return np.asarray(a, np.float64).reshape(B, N), None


def run_one(scenario: str, seed: int, runs_dir: Path, episodes: int, eval_every: int,
            test_episodes: int, horizon: int | None, argv: list[str]) -> dict:
    """Train and test one seed; returns its summary (``skipped`` if it was finished)."""
    import stable_baselines3
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed

    from svmix.adapters.sb3 import SB3VecEnv
    from svmix.experiments import config, protocol, provenance, run_lock, runs

    # The protocol's own checks and its versioned benchmark ID (algo idm: no learner of svmix's)
    pc = protocol.ProtocolConfig(scenario=scenario, algo="idm", seed=seed, episodes=episodes,
                                 eval_every=eval_every, test_episodes=test_episodes,
                                 horizon=horizon)
    path = runs.run_dir(runs_dir, pc.scenario, ALGO, seed)
    if (path / "summary.json").is_file():
        return {"run_dir": str(path), "skipped": True}
    torch.set_num_threads(1)
    with run_lock.acquire(path, argv):
        ck = _Checkpoint(path / "sb3_checkpoint")
        resumed = ck.load_state()
        if resumed is None:
            for name in ("metrics.csv", "config.yaml", "curve.png"):  # a run that never tested
                (path / name).unlink(missing_ok=True)
        env = SB3VecEnv(pc.scenario, num_envs=1, seed=seed, **pc.overrides())
        eval_env = protocol.build_env(pc, test_episodes, seed=None)
        if resumed is None:
            model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
            state = {"episodes": 0, "evals": 0, "env_steps": 0, "test_s": 0.0,
                     "wall_s": 0.0, "starts": 0}
            rows: list[dict] = []
        else:
            state = resumed
            model = PPO.load(ck.model_path, env=env, device="cpu")
            # a fresh traffic stream and sampling seed for the episodes left (see the doc)
            later = seed * 1_000_003 + state["episodes"]
            set_random_seed(later)
            env.seed(later)
            # tests after the checkpoint's last one (killed before its save) are dropped
            rows = [{**r, "episode": int(r["episode"]), "test_index": int(r["test_index"])}
                    for r in runs.read_csv(path / "metrics.csv")
                    if int(r["episode"]) <= state["episodes"]]
        state["starts"] += 1
        tested = _DeterministicSB3(model)
        hyper = {k: getattr(model, k) for k in ("learning_rate", "n_steps", "batch_size",
                                                "n_epochs", "gamma", "gae_lambda", "ent_coef",
                                                "vf_coef", "max_grad_norm")}
        hyper["clip_range"] = float(model.clip_range(1.0))
        cfg = {"protocol": {**dataclasses.asdict(pc), "algo": ALGO},
               "learner": {"algo": ALGO, "preset": "sb3-defaults",
                           "library": f"stable-baselines3 {stable_baselines3.__version__}",
                           "policy": "MlpPolicy, one set of parameters for every RL vehicle",
                           **hyper},
               "scenario": {"id": pc.scenario},
               "env": {"num_agents": env.num_agents, "obs_dim": env.env.obs_dim,
                       "horizon": env.env.horizon},
               "provenance": provenance.collect(argv)}
        if resumed is None:
            runs.write_config(path / "config.yaml", cfg)
        t0 = time.perf_counter()

        def evaluate() -> None:
            t = time.perf_counter()
            recs = protocol.run_tests(tested, eval_env, seed, state["evals"])
            rows.extend({"episode": state["episodes"], "test_index": i, **r}
                        for i, r in enumerate(recs))
            state["evals"] += 1
            runs.write_csv(path / "metrics.csv", runs.METRIC_COLUMNS, rows)
            state["test_s"] += time.perf_counter() - t
            ck.save(model, {**state, "wall_s": state["wall_s"] + time.perf_counter() - t0})

        class ProtocolTests(BaseCallback):
            """Counts training episodes (the sub-envs of the one svmix env end together) and
            tests the policy after every eval_every; stops SB3 after the last one."""

            def _on_step(self) -> bool:
                state["env_steps"] += 1
                if not self.locals["dones"][0]:
                    return True
                state["episodes"] += 1
                if state["episodes"] % eval_every == 0 or state["episodes"] >= episodes:
                    evaluate()
                return state["episodes"] < episodes

        if resumed is None:
            evaluate()
        left = episodes - state["episodes"]
        if left > 0:
            # enough timesteps for any episode length; the callback ends training
            model.learn(total_timesteps=10 * left * env.env.horizon * env.num_agents,
                        callback=ProtocolTests(), reset_num_timesteps=resumed is None)
        state["wall_s"] += time.perf_counter() - t0
        last = [r["utility"] for r in rows if r["episode"] == rows[-1]["episode"]]
        summary = {"scenario": pc.scenario, "algo": ALGO, "seed": seed,
                   "episodes": state["episodes"], "env_steps": state["env_steps"],
                   "evaluations": state["evals"],
                   "final_utility_mean": float(np.mean([float(u) for u in last])),
                   "wall_s": state["wall_s"], "test_s": state["test_s"],
                   "starts": state["starts"],
                   "idm_reference": config.idm_reference(pc, eval_env, state["evals"]),
                   "provenance": {**cfg["provenance"], "finished_utc": provenance.now()}}
        runs.plot_curve(rows, path / "curve.png", f"{ALGO} on {pc.scenario}, seed {seed}",
                        summary["idm_reference"])
        runs.write_json(path / "summary.json", summary)
        env.close()
        eval_env.close()
        return {**summary, "run_dir": str(path)}


class _Checkpoint:
    """The SB3 model and the run's counters after its last test, each file written whole."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.model_path = folder / "model.zip"
        self.state_path = folder / "state.json"

    def save(self, model, state: dict) -> None:
        from svmix.experiments import runs
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / f".model.{os.getpid()}.zip"
        model.save(tmp)
        os.replace(tmp, self.model_path)
        runs.write_json(self.state_path, state)  # last: it names a model that is there

    def load_state(self) -> dict | None:
        """The counters of the last test, or None where there is no complete checkpoint."""
        from svmix.experiments import runs
        if not (self.state_path.is_file() and self.model_path.is_file()):
            return None
        return runs.read_json(self.state_path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="figureeight1")
    ap.add_argument("--seeds", default="0-2", help="'0-2' or '0,3' (default 0-2)")
    ap.add_argument("--runs-dir", required=True)
    ap.add_argument("--episodes", type=int, default=300, help="training episodes (the paper: 300)")
    ap.add_argument("--eval-every", type=int, default=10)
    ap.add_argument("--test-episodes", type=int, default=5)
    ap.add_argument("--horizon", type=int, default=None,
                    help="override the benchmark's horizon (quick runs; off the protocol)")
    a = ap.parse_args(argv)
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print("stable-baselines3 is not installed: pip install -e '.[sb3]'", file=sys.stderr)
        return 2
    from svmix.experiments.run_lock import RunLocked
    try:
        seeds = parse_seeds(a.seeds)
        for seed in seeds:
            out = run_one(a.scenario, seed, Path(a.runs_dir), a.episodes, a.eval_every,
                          a.test_episodes, a.horizon, ["sb3_protocol.py", *(argv or sys.argv[1:])])
            if out.get("skipped"):
                print(f"{out['run_dir']}: finished already, skipped")
            else:
                print(f"{out['run_dir']}: final U {out['final_utility_mean']:.4f} "
                      f"(IDM {out['idm_reference']['utility_mean']:.4f}), "
                      f"{out['episodes']} episodes, {out['wall_s']:.0f} s")
    except (ValueError, RunLocked) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
