"""Train Stable-Baselines3 PPO on figureeight1 through svmix's SB3 adapter, then test it.

One PPO policy drives all 7 RL vehicles (parameter sharing): the adapter makes each (env,
agent slot) pair one SB3 sub-env, so SB3 sees 7 sub-envs per svmix env. SB3 counts a
timestep per sub-env, hence `total_timesteps = env steps x agents`. SB3's default
hyperparameters; one torch thread.

    pip install -e ".[sb3]"
    python examples/sb3_ppo_figureeight.py --env-steps 150000      # ~10 min on a free core

It prints the test utility U (5 test episodes, deterministic actions) before and after
training, beside the IDM baseline on the same test seeds, and saves the model.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from stable_baselines3 import PPO

from svmix.adapters.sb3 import SB3VecEnv, evaluate_utility


def mean_u(records: list[dict]) -> float:
    return float(np.mean([r["utility"] for r in records]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="figureeight1")
    ap.add_argument("--env-steps", type=int, default=150_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=None, help="override L (steps/episode)")
    ap.add_argument("--n-steps", type=int, default=2048,
                    help="PPO rollout length per sub-env (SB3's default 2048)")
    ap.add_argument("--save", default="sb3_ppo_figureeight1.zip")
    a = ap.parse_args()
    torch.set_num_threads(1)
    overrides = {} if a.horizon is None else {"horizon_steps": a.horizon}
    env = SB3VecEnv(a.scenario, num_envs=1, **overrides)
    model = PPO("MlpPolicy", env, seed=a.seed, n_steps=a.n_steps, device="cpu", verbose=0)
    test = dict(episodes=5, seed=10_000 + a.seed, **overrides)
    print(f"IDM baseline U = {mean_u(evaluate_utility(None, a.scenario, **test)):.4f}")
    print(f"untrained PPO U = {mean_u(evaluate_utility(model, a.scenario, **test)):.4f}")
    model.learn(total_timesteps=a.env_steps * env.num_agents)
    print(f"PPO after {model.num_timesteps // env.num_agents} env steps: "
          f"U = {mean_u(evaluate_utility(model, a.scenario, **test)):.4f}")
    model.save(a.save)
    env.close()


if __name__ == "__main__":
    main()
