"""Augmented Random Search (Mania, Guy & Recht 2018), version V2-t, on a batched env.

A linear policy a = M (s - mu) / sigma, mu and sigma the running mean and standard deviation
of every state visited so far (updated after each iteration, fixed within one). Each
iteration draws n directions delta_k ~ N(0, I); the policies M +- nu delta_k each run
``rollouts_per_direction`` episodes, all of them envs of ONE batched env (B = 2 n r, or
chunks of at most ``max_envs``); the b directions with the largest max(r+, r-) give the step

    M += alpha / (b sigma_R) sum_k (r+_k - r-_k) delta_k,

sigma_R the standard deviation of those 2b returns. Every random draw (directions, the
traffic seed of each iteration) comes from one seeded numpy Generator, whose state the
checkpoint keeps: a resumed run repeats the uninterrupted one exactly.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .blackbox import RunningStats, rng_from_state, rng_state, run_population

__all__ = ["ARSConfig", "ARS"]


@dataclass(frozen=True)
class ARSConfig:
    directions: int = 25  #: n (2n episodes per iteration: Flow's 50 rollouts)
    top_directions: int = 12  #: b, the directions used in each step (V2-t: b < n)
    step_size: float = 0.02  #: alpha
    noise_std: float = 0.03  #: nu
    rollouts_per_direction: int = 1  #: r, episodes per perturbed policy (returns averaged)
    normalise_states: bool = True  #: V2: the running state filter (False: V1)

    def __post_init__(self) -> None:
        if not (isinstance(self.directions, int) and self.directions >= 1):
            raise ValueError(f"directions={self.directions!r} is invalid: must be an integer >= 1")
        if not (isinstance(self.top_directions, int) and 1 <= self.top_directions <= self.directions):
            raise ValueError(f"top_directions={self.top_directions!r} is invalid: must be an "
                             f"integer in [1, directions={self.directions}]")
        if not (isinstance(self.rollouts_per_direction, int) and self.rollouts_per_direction >= 1):
            raise ValueError(f"rollouts_per_direction={self.rollouts_per_direction!r} is "
                             "invalid: must be an integer >= 1")
        for name in ("step_size", "noise_std"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be > 0")

    @property
    def episodes_per_iteration(self) -> int:
        return 2 * self.directions * self.rollouts_per_direction


class ARS:
    """ARS V2-t. ``env_fn(num_envs)`` builds the batched env (svmix.envs.central protocol)."""

    name = "ars"

    def __init__(self, env_fn: Callable[[int], Any], config: ARSConfig = ARSConfig(),
                 seed: int = 0, max_envs: int | None = None):
        self.config = config
        self.seed = seed
        total = config.episodes_per_iteration
        self.env = env_fn(min(total, max_envs) if max_envs else total)
        self.obs_dim, self.act_dim = self.env.obs_dim, self.env.act_dim
        self.rng = np.random.default_rng(seed)
        self.M = np.zeros((self.act_dim, self.obs_dim))
        self.stats = RunningStats(self.obs_dim)
        self.iteration = 0
        self.env_steps = 0
        self.timing = {"sim": 0.0, "policy": 0.0, "update": 0.0}

    # -- policy ---------------------------------------------------------------------------
    def _filter(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.config.normalise_states:
            return np.zeros(self.obs_dim), np.ones(self.obs_dim)
        return self.stats.mean, self.stats.std

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The current (unperturbed) policy's actions for obs (B, S)."""
        mu, sd = self._filter()
        return ((obs - mu) / sd) @ self.M.T

    # -- training -------------------------------------------------------------------------
    def train_iteration(self) -> dict[str, float]:
        c = self.config
        n, r = c.directions, c.rollouts_per_direction
        delta = self.rng.standard_normal((n, self.act_dim, self.obs_dim))
        seed = int(self.rng.integers(2 ** 31 - 1))
        # policy p in [0, 2n r): sign block (+ then -), direction, rollout
        W = np.concatenate([self.M + c.noise_std * delta, self.M - c.noise_std * delta])
        mu, sd = self._filter()
        inv = 1.0 / sd

        def act_for(idx):
            Wc = W[idx // r]  # (B, A, S)

            def act(obs):
                z = (obs - mu) * inv
                return np.matmul(Wc, z[:, :, None])[:, :, 0]
            return act

        new = RunningStats(self.obs_dim)
        res = run_population(self.env, 2 * n * r, act_for, seed, stats=new, timing=self.timing)
        t0 = time.perf_counter()
        ret = res["ret"].reshape(2, n, r).mean(axis=2)
        r_pos, r_neg = ret
        top = np.argsort(-np.maximum(r_pos, r_neg), kind="stable")[:c.top_directions]
        sigma_r = np.concatenate([r_pos[top], r_neg[top]]).std()
        if not sigma_r > 1e-12:
            sigma_r = 1.0
        step = np.tensordot(r_pos[top] - r_neg[top], delta[top], axes=1)
        self.M = self.M + c.step_size / (c.top_directions * sigma_r) * step
        self.stats.merge(new)
        self.iteration += 1
        steps = int(res["steps"].sum())
        self.env_steps += steps
        self.timing["update"] += time.perf_counter() - t0
        return {"iteration": self.iteration, "env_steps": self.env_steps,
                "mean_speed": float(res["mean_speed"].mean()),
                "return_mean": float(res["ret"].mean()), "return_max": float(res["ret"].max()),
                "collision_rate": float(res["collided"].mean())}

    # -- checkpoints (plain arrays + JSON) ------------------------------------------------
    def state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {"M": self.M, **self.stats.arrays("stats_")}
        meta = {"algo": self.name, "iteration": self.iteration, "env_steps": self.env_steps,
                "rng": rng_state(self.rng), "config": dataclasses.asdict(self.config)}
        return arrays, meta

    def load(self, arrays, meta: dict[str, Any]) -> None:
        self.M = np.array(arrays["M"], np.float64)
        self.stats.load(arrays, "stats_")
        self.iteration = int(meta["iteration"])
        self.env_steps = int(meta["env_steps"])
        self.rng = rng_from_state(meta["rng"])

    def close(self) -> None:
        self.env.close()
