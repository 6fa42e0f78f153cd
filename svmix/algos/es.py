"""Evolution Strategies (Salimans, Ho, Chen, Sidor & Sutskever 2017) on a batched env.

An MLP policy (tanh hidden layers, linear output; Flow's [100, 50, 25]) as a flat vector
theta. Each iteration draws n noise vectors eps_k ~ N(0, I) and runs the antithetic pairs
theta +- sigma eps_k, every episode an env of ONE batched env (B = 2 n r, or chunks of at
most ``max_envs``); the policies run in NumPy as batched matmuls with per-env weights. The
returns become centred ranks in [-0.5, 0.5] (fitness shaping), and

    g = 1 / (2 n sigma) sum_k (F+_k - F-_k) eps_k

(the antithetic estimate of the gradient of the Gaussian-smoothed return) goes to Adam, with
an L2 penalty on theta. Every draw comes from one seeded numpy Generator kept in the
checkpoint (plain arrays + JSON).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .blackbox import Adam, BatchedMLP, rng_from_state, rng_state, run_population

__all__ = ["ESConfig", "ES", "centred_ranks", "es_gradient"]


def centred_ranks(x: np.ndarray) -> np.ndarray:
    """The ranks of x's entries (ties by position) scaled to [-0.5, 0.5], same shape."""
    flat = x.ravel()
    ranks = np.empty(flat.size)
    ranks[np.argsort(flat, kind="stable")] = np.arange(flat.size)
    return (ranks / max(flat.size - 1, 1) - 0.5).reshape(x.shape)


def es_gradient(f_pos: np.ndarray, f_neg: np.ndarray, eps: np.ndarray,
                sigma: float) -> np.ndarray:
    """The antithetic ES estimate 1/(2 n sigma) sum_k (f+_k - f-_k) eps_k of the gradient of
    E[f(theta + sigma eps)], from the fitness of theta +- sigma eps_k (eps (n, P))."""
    return (f_pos - f_neg) @ eps / (2 * len(f_pos) * sigma)


@dataclass(frozen=True)
class ESConfig:
    pairs: int = 25  #: n antithetic pairs (2n episodes per iteration: Flow's 50 rollouts)
    noise_std: float = 0.02  #: sigma (Flow's ES benchmark)
    step_size: float = 0.02  #: Adam's learning rate (Flow's ES benchmark)
    l2_coeff: float = 0.005  #: L2 penalty on theta (RLlib's ES default)
    hidden: tuple[int, ...] = field(default=(100, 50, 25))  #: Flow's fcnet_hiddens
    rollouts_per_pair: int = 1  #: episodes per perturbed policy (returns averaged)
    fitness_shaping: bool = True  #: centred ranks (False: the raw returns)

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if not (isinstance(self.pairs, int) and self.pairs >= 1):
            raise ValueError(f"pairs={self.pairs!r} is invalid: must be an integer >= 1")
        if not (isinstance(self.rollouts_per_pair, int) and self.rollouts_per_pair >= 1):
            raise ValueError(f"rollouts_per_pair={self.rollouts_per_pair!r} is invalid: must "
                             "be an integer >= 1")
        if any(h < 1 for h in self.hidden):
            raise ValueError(f"hidden={self.hidden!r} is invalid: sizes must be >= 1")
        for name in ("noise_std", "step_size"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be > 0")

    @property
    def episodes_per_iteration(self) -> int:
        return 2 * self.pairs * self.rollouts_per_pair


class ES:
    """OpenAI-ES. ``env_fn(num_envs)`` builds the batched env (svmix.envs.central protocol)."""

    name = "es"

    def __init__(self, env_fn: Callable[[int], Any], config: ESConfig = ESConfig(),
                 seed: int = 0, max_envs: int | None = None):
        self.config = config
        self.seed = seed
        total = config.episodes_per_iteration
        self.env = env_fn(min(total, max_envs) if max_envs else total)
        self.obs_dim, self.act_dim = self.env.obs_dim, self.env.act_dim
        self.net = BatchedMLP([self.obs_dim, *config.hidden, self.act_dim])
        self.rng = np.random.default_rng(seed)
        self.theta = self.net.init(self.rng)
        self.adam = Adam(self.net.num_params, config.step_size)
        self.iteration = 0
        self.env_steps = 0
        self.timing = {"sim": 0.0, "policy": 0.0, "update": 0.0}

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The current (unperturbed) policy's actions for obs (B, S)."""
        return self.net.forward_one(self.theta, obs)

    def train_iteration(self) -> dict[str, float]:
        c = self.config
        n, r = c.pairs, c.rollouts_per_pair
        t0 = time.perf_counter()
        eps = self.rng.standard_normal((n, self.net.num_params))
        seed = int(self.rng.integers(2 ** 31 - 1))
        # float32 weights for the hot path: half the memory traffic of the batched matmuls
        thetas = np.concatenate([self.theta + c.noise_std * eps,
                                 self.theta - c.noise_std * eps]).astype(np.float32)
        self.timing["update"] += time.perf_counter() - t0
        net = self.net

        def act_for(idx):
            th = thetas[idx // r]

            def act(obs):
                return net.forward(th, obs).astype(np.float64)
            return act

        res = run_population(self.env, 2 * n * r, act_for, seed, timing=self.timing)
        t0 = time.perf_counter()
        ret = res["ret"].reshape(2, n, r).mean(axis=2)
        fit = centred_ranks(ret) if c.fitness_shaping else ret
        g = es_gradient(fit[0], fit[1], eps, c.noise_std)
        self.theta = self.theta - self.adam.step(-g + c.l2_coeff * self.theta)
        self.iteration += 1
        self.env_steps += int(res["steps"].sum())
        self.timing["update"] += time.perf_counter() - t0
        return {"iteration": self.iteration, "env_steps": self.env_steps,
                "mean_speed": float(res["mean_speed"].mean()),
                "return_mean": float(res["ret"].mean()), "return_max": float(res["ret"].max()),
                "collision_rate": float(res["collided"].mean())}

    def state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {"theta": self.theta, **self.adam.arrays("adam_")}
        cfg = dataclasses.asdict(self.config)
        cfg["hidden"] = list(cfg["hidden"])
        meta = {"algo": self.name, "iteration": self.iteration, "env_steps": self.env_steps,
                "rng": rng_state(self.rng), "config": cfg}
        return arrays, meta

    def load(self, arrays, meta: dict[str, Any]) -> None:
        self.theta = np.array(arrays["theta"], np.float64)
        self.adam.load(arrays, "adam_")
        self.iteration = int(meta["iteration"])
        self.env_steps = int(meta["env_steps"])
        self.rng = rng_from_state(meta["rng"])

    def close(self) -> None:
        self.env.close()
