"""Centralised PPO with the settings of Flow's RLlib benchmarks: one Gaussian MLP policy
from the concatenated observation of all RL slots to all their accelerations, a separate
MLP value function (fcnet_hiddens [100, 50, 25], tanh), GAE (lambda = 0.97), Adam at 5e-4,
a train batch of horizon x rollouts per iteration, num_sgd_iter = 10 epochs of minibatches,
the clipped surrogate (clip 0.3) with RLlib's adaptive KL penalty (initial coefficient 0.2,
target 0.01), standardised advantages, unclipped value loss (Flow: vf_clip_param 1e6).

The rollouts of one iteration are the B envs of one batched env (B = rollouts), one episode
each from a reset whose traffic seed, like the action noise and the minibatch order, comes
from a seeded numpy Generator; the checkpoint holds plain arrays (.npz) and JSON.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from .blackbox import rng_from_state, rng_state

__all__ = ["CentralPPOConfig", "CentralPPO"]


@dataclass(frozen=True)
class CentralPPOConfig:
    rollouts: int = 50  #: episodes per iteration (train batch = horizon x rollouts)
    hidden: tuple[int, ...] = field(default=(100, 50, 25))
    lr: float = 5e-4
    gamma: float = 0.999
    gae_lambda: float = 0.97
    epochs: int = 10  #: RLlib's num_sgd_iter
    minibatch: int = 128  #: RLlib's sgd_minibatch_size
    clip: float = 0.3
    kl_coeff: float = 0.2
    kl_target: float = 0.01
    vf_coeff: float = 1.0
    entropy_coeff: float = 0.0
    log_std_init: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        for name in ("rollouts", "epochs", "minibatch"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name}={v!r} is invalid: must be an integer >= 1")
        if not self.lr > 0:
            raise ValueError(f"lr={self.lr!r} is invalid: must be > 0")


def _mlp(sizes: list[int], out_scale: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
        lin = nn.Linear(i, o)
        last = k == len(sizes) - 2
        nn.init.orthogonal_(lin.weight, out_scale if last else 2 ** 0.5)
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class CentralPPO:
    """``env_fn(num_envs)`` builds the batched env (svmix.envs.central protocol)."""

    name = "ppo"

    def __init__(self, env_fn: Callable[[int], Any], config: CentralPPOConfig = CentralPPOConfig(),
                 seed: int = 0, max_envs: int | None = None):
        from .adam import FusedAdam, fused_kernel_available
        self.config = c = config
        self.seed = seed
        self.env = env_fn(c.rollouts)  # one batch of rollouts: they are the train batch
        self.obs_dim, self.act_dim = self.env.obs_dim, self.env.act_dim
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(int(self.rng.integers(2 ** 31 - 1)))
        self.pi = _mlp([self.obs_dim, *c.hidden, self.act_dim], 0.01).double()
        self.vf = _mlp([self.obs_dim, *c.hidden, 1], 1.0).double()
        self.log_std = nn.Parameter(torch.full((self.act_dim,), c.log_std_init,
                                               dtype=torch.float64))
        params = [*self.pi.parameters(), *self.vf.parameters(), self.log_std]
        self._params = params
        self.opt = FusedAdam(params, c.lr) if fused_kernel_available() else \
            torch.optim.Adam(params, c.lr)
        self.kl_coeff = c.kl_coeff
        self.iteration = 0
        self.env_steps = 0
        self.timing = {"sim": 0.0, "policy": 0.0, "update": 0.0}

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """The policy's mean actions for obs (B, S)."""
        return self.pi(torch.from_numpy(np.asarray(obs, np.float64))).numpy()

    def _collect(self):
        env, T = self.env, self.env.horizon
        B = env.num_envs
        seed = int(self.rng.integers(2 ** 31 - 1))
        t0 = time.perf_counter()
        t_pol = 0.0
        obs = env.reset(seed)
        O = np.zeros((T, B, self.obs_dim))
        A = np.zeros((T, B, self.act_dim))
        R = np.zeros((T, B))
        live = np.zeros((T, B), bool)
        speed = np.zeros(B)
        steps = np.zeros(B, np.int64)
        ret = np.zeros(B)
        collided = np.zeros(B, bool)
        running = np.ones(B, bool)
        log_std = self.log_std.detach().numpy()
        for t in range(T):
            t1 = time.perf_counter()
            mean = self.act(obs)
            a = mean + np.exp(log_std) * self.rng.standard_normal(mean.shape)
            t_pol += time.perf_counter() - t1
            O[t], A[t], live[t] = obs, a, running
            obs, r, term, trunc, info = env.step(a)
            R[t] = np.where(running, r, 0.0)
            ret += R[t]
            speed += np.where(running, info["mean_speed"], 0.0)
            steps += running
            collided |= running & np.asarray(term, bool)
            running = running & ~(np.asarray(term, bool) | np.asarray(trunc, bool))
            if not running.any():
                O, A, R, live = O[:t + 1], A[:t + 1], R[:t + 1], live[:t + 1]
                break
        self.timing["policy"] += t_pol
        self.timing["sim"] += time.perf_counter() - t0 - t_pol
        return O, A, R, live, {"ret": ret, "mean_speed": speed / np.maximum(steps, 1),
                               "steps": steps, "collided": collided}

    def _gae(self, V: np.ndarray, R: np.ndarray, live: np.ndarray):
        c = self.config
        T = R.shape[0]
        adv = np.zeros_like(R)
        last = np.zeros(R.shape[1])
        for t in range(T - 1, -1, -1):
            nxt_live = live[t + 1] if t + 1 < T else np.zeros_like(live[t])
            v_next = np.where(nxt_live, V[t + 1] if t + 1 < T else 0.0, 0.0)
            delta = R[t] + c.gamma * v_next - V[t]
            last = np.where(live[t], delta + c.gamma * c.gae_lambda * np.where(nxt_live, last, 0.0), 0.0)
            adv[t] = last
        return adv, adv + V

    def train_iteration(self) -> dict[str, float]:
        c = self.config
        O, A, R, live, res = self._collect()
        t0 = time.perf_counter()
        T, B = R.shape
        with torch.no_grad():
            V = self.vf(torch.from_numpy(O.reshape(T * B, -1))).numpy().reshape(T, B)
        adv, vtarg = self._gae(V, R, live)
        m = live.ravel()
        obs = torch.from_numpy(O.reshape(T * B, -1)[m])
        act = torch.from_numpy(A.reshape(T * B, -1)[m])
        adv_t = adv.ravel()[m]
        adv_t = torch.from_numpy((adv_t - adv_t.mean()) / (adv_t.std() + 1e-8))
        vt = torch.from_numpy(vtarg.ravel()[m])
        with torch.no_grad():
            mu_old = self.pi(obs)
            ls_old = self.log_std.detach().clone()
            logp_old = self._logp(mu_old, ls_old, act)
        n = obs.shape[0]
        kls = []
        for _ in range(c.epochs):
            perm = self.rng.permutation(n)
            for lo in range(0, n, c.minibatch):
                i = torch.from_numpy(perm[lo:lo + c.minibatch])
                mu = self.pi(obs[i])
                logp = self._logp(mu, self.log_std, act[i])
                ratio = torch.exp(logp - logp_old[i])
                surr = torch.min(ratio * adv_t[i],
                                 torch.clamp(ratio, 1 - c.clip, 1 + c.clip) * adv_t[i])
                kl = self._kl(mu_old[i], ls_old, mu, self.log_std).mean()
                v = self.vf(obs[i])[:, 0]
                ent = self.log_std.sum()
                loss = (-surr.mean() + self.kl_coeff * kl + c.vf_coeff * ((v - vt[i]) ** 2).mean()
                        - c.entropy_coeff * ent)
                self.opt.zero_grad()
                loss.backward()
                self.opt.step()
                kls.append(float(kl.detach()))
        mean_kl = float(np.mean(kls)) if kls else 0.0
        if mean_kl > 2.0 * c.kl_target:  # RLlib's adaptive KL coefficient
            self.kl_coeff *= 1.5
        elif mean_kl < 0.5 * c.kl_target:
            self.kl_coeff *= 0.5
        self.iteration += 1
        self.env_steps += int(res["steps"].sum())
        self.timing["update"] += time.perf_counter() - t0
        return {"iteration": self.iteration, "env_steps": self.env_steps,
                "mean_speed": float(res["mean_speed"].mean()),
                "return_mean": float(res["ret"].mean()), "return_max": float(res["ret"].max()),
                "collision_rate": float(res["collided"].mean()), "kl": mean_kl}

    @staticmethod
    def _logp(mu, log_std, a):
        return (-0.5 * ((a - mu) / torch.exp(log_std)) ** 2 - log_std
                - 0.5 * np.log(2 * np.pi)).sum(-1)

    @staticmethod
    def _kl(mu0, ls0, mu1, ls1):
        return (ls1 - ls0 + (torch.exp(2 * ls0) + (mu0 - mu1) ** 2)
                / (2 * torch.exp(2 * ls1)) - 0.5).sum(-1)

    # -- checkpoints ----------------------------------------------------------------------
    def state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"p{i}": p.detach().numpy().copy() for i, p in enumerate(self._params)}
        sd = self.opt.state_dict()["state"]
        for i, s in sd.items():
            arrays[f"adam{i}_m"] = s["exp_avg"].numpy().copy()
            arrays[f"adam{i}_v"] = s["exp_avg_sq"].numpy().copy()
            arrays[f"adam{i}_t"] = np.array(float(s["step"]))
        cfg = dataclasses.asdict(self.config)
        cfg["hidden"] = list(cfg["hidden"])
        meta = {"algo": self.name, "iteration": self.iteration, "env_steps": self.env_steps,
                "rng": rng_state(self.rng), "kl_coeff": self.kl_coeff, "config": cfg}
        return arrays, meta

    def load(self, arrays, meta: dict[str, Any]) -> None:
        with torch.no_grad():
            for i, p in enumerate(self._params):
                p.copy_(torch.from_numpy(np.array(arrays[f"p{i}"])))
        state = {}
        for i in range(len(self._params)):
            if f"adam{i}_m" in arrays:
                state[i] = {"step": torch.tensor(float(arrays[f"adam{i}_t"])),
                            "exp_avg": torch.from_numpy(np.array(arrays[f"adam{i}_m"])),
                            "exp_avg_sq": torch.from_numpy(np.array(arrays[f"adam{i}_v"]))}
        sd = self.opt.state_dict()
        sd["state"] = state
        self.opt.load_state_dict(sd)
        self.kl_coeff = float(meta["kl_coeff"])
        self.iteration = int(meta["iteration"])
        self.env_steps = int(meta["env_steps"])
        self.rng = rng_from_state(meta["rng"])

    def close(self) -> None:
        self.env.close()
