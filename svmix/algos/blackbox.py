"""What the black-box learners (ARS, ES) share: one batched rollout of B policies, a NumPy
MLP whose parameters differ per env, Adam on a flat vector, and a seeded Generator whose
state round-trips through JSON.

An env here follows the centralised protocol of svmix.envs.central.CentralVecEnv:
``num_envs``, ``horizon``, ``obs_dim``, ``act_dim``, ``reset(seed) -> obs (B, S)``,
``step(actions (B, A)) -> obs, reward (B,), terminated (B,), truncated (B,), info``. Every env
runs one episode from reset; an env that terminates early keeps stepping with the batch and
its numbers are frozen (masked).
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

__all__ = ["rollout", "run_population", "RunningStats", "BatchedMLP", "Adam", "rng_state", "rng_from_state"]


def rollout(env, act: Callable[[np.ndarray], np.ndarray], seed: int | None,
            stats: "RunningStats | None" = None, extras: bool = False,
            timing: dict[str, float] | None = None,
            stats_mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """One episode in each of env's B envs, actions from ``act(obs (B, S)) -> (B, A)``.

    Returns per env: ``ret`` (sum of rewards until the episode ended), ``mean_speed``
    (Flow's metric: the mean speed of all vehicles, averaged over the episode's steps),
    ``steps`` (steps run), ``collided``. With ``extras`` (merge evaluations) also ``exited``
    (vehicles that left the network), ``waiting_end`` (vehicles still waiting to enter at
    the end) and ``speed_wait0`` (the mean speed with every waiting vehicle counted at 0).
    ``stats``, if given, accumulates every observation an env acted on (only the envs
    where ``stats_mask`` is True, if given); ``timing``, if
    given, gets the seconds spent in ``act`` added to its "policy" entry and the rest of
    the loop (the env's step and the bookkeeping) to "sim"."""
    t_start = time.perf_counter()
    t_policy = 0.0
    obs = env.reset(seed)
    B = env.num_envs
    ret = np.zeros(B)
    speed = np.zeros(B)
    steps = np.zeros(B, np.int64)
    running = np.ones(B, bool)
    collided = np.zeros(B, bool)
    exited = np.zeros(B, np.int64)
    waiting = np.zeros(B, np.int64)
    speed0 = np.zeros(B)
    for _ in range(env.horizon):
        if stats is not None:
            stats.add(obs, running if stats_mask is None else running & stats_mask)
        t0 = time.perf_counter()
        a = act(obs)
        t_policy += time.perf_counter() - t0
        obs, r, term, trunc, info = env.step(a)
        ret += np.where(running, r, 0.0)
        ms = info["mean_speed"]
        speed += np.where(running, ms, 0.0)
        steps += running
        if extras:
            ex = info.get("exited")
            if ex is not None:
                exited += np.where(running, ex, 0)
                w = np.asarray(info["waiting"])
                waiting = np.where(running, w, waiting)
                nv = np.asarray(info["num_vehicles"], np.float64)
                speed0 += np.where(running, ms * nv / np.maximum(nv + w, 1.0), 0.0)
            else:
                speed0 += np.where(running, ms, 0.0)
        collided |= running & np.asarray(term, bool)
        running &= ~(np.asarray(term, bool) | np.asarray(trunc, bool))
        if not running.any():
            break
    if timing is not None:
        timing["policy"] = timing.get("policy", 0.0) + t_policy
        timing["sim"] = timing.get("sim", 0.0) + time.perf_counter() - t_start - t_policy
    n = np.maximum(steps, 1)
    out = {"ret": ret, "mean_speed": speed / n, "steps": steps, "collided": collided}
    if extras:
        out.update(exited=exited, waiting_end=waiting, speed_wait0=speed0 / n)
    return out


class RunningStats:
    """Mean and standard deviation of every observation seen (ARS V2's state filter), from
    running sums: count, sum, sum of squares (float64, exact to reload)."""

    def __init__(self, dim: int):
        self.n = 0.0
        self.s = np.zeros(dim)
        self.ss = np.zeros(dim)

    def add(self, x: np.ndarray, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.n += x.shape[0]
            self.s += x.sum(axis=0)
            self.ss += np.einsum("bi,bi->i", x, x)
        else:
            w = mask.astype(np.float64)
            self.n += w.sum()
            self.s += w @ x
            self.ss += w @ (x * x)

    def merge(self, other: "RunningStats") -> None:
        self.n += other.n
        self.s += other.s
        self.ss += other.ss

    @property
    def mean(self) -> np.ndarray:
        return self.s / self.n if self.n > 0 else np.zeros_like(self.s)

    @property
    def std(self) -> np.ndarray:
        """Standard deviation; 1 where it is (nearly) zero (e.g. always-empty merge slots),
        so that such an input passes unscaled."""
        if self.n < 2:
            return np.ones_like(self.s)
        var = np.maximum(self.ss / self.n - self.mean ** 2, 0.0)
        return np.where(var > 1e-8, np.sqrt(var), 1.0)

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}n": np.array(self.n), f"{prefix}s": self.s, f"{prefix}ss": self.ss}

    def load(self, arrays, prefix: str) -> None:
        self.n = float(arrays[f"{prefix}n"])
        self.s = np.array(arrays[f"{prefix}s"], np.float64)
        self.ss = np.array(arrays[f"{prefix}ss"], np.float64)


class BatchedMLP:
    """An MLP obs -> action with tanh hidden layers and a linear output, as a flat parameter
    vector; ``forward(theta (B, P), x (B, S))`` runs B different parameter vectors on B
    inputs at once (batched matmuls, no Python loop over envs)."""

    def __init__(self, sizes: list[int]):
        self.sizes = list(sizes)
        self.shapes = []
        off = 0
        for i, o in zip(sizes[:-1], sizes[1:]):
            self.shapes.append((off, i, o))
            off += i * o + o
        self.num_params = off

    def init(self, rng: np.random.Generator) -> np.ndarray:
        """Normalised-columns initialisation (as in the ES paper's code): each unit's weights
        a Gaussian vector of norm 1 (0.01 for the output layer), biases 0."""
        theta = np.zeros(self.num_params)
        for k, (off, i, o) in enumerate(self.shapes):
            w = rng.standard_normal((i, o))
            scale = 0.01 if k == len(self.shapes) - 1 else 1.0
            w *= scale / np.sqrt(np.square(w).sum(axis=0, keepdims=True))
            theta[off:off + i * o] = w.ravel()
        return theta

    def forward(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        B = x.shape[0]
        h = x.astype(theta.dtype, copy=False)[:, None, :]
        last = len(self.shapes) - 1
        for k, (off, i, o) in enumerate(self.shapes):
            W = theta[:, off:off + i * o].reshape(B, i, o)
            b = theta[:, off + i * o:off + i * o + o]
            h = np.matmul(h, W) + b[:, None, :]
            if k < last:
                np.tanh(h, out=h)
        return h[:, 0, :]

    def forward_one(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        """One parameter vector (P,) on a batch of inputs (B, S)."""
        h = x.astype(theta.dtype, copy=False)
        last = len(self.shapes) - 1
        for k, (off, i, o) in enumerate(self.shapes):
            h = h @ theta[off:off + i * o].reshape(i, o) + theta[off + i * o:off + i * o + o]
            if k < last:
                h = np.tanh(h)
        return h


class Adam:
    """Adam ascending or descending a flat parameter vector (NumPy)."""

    def __init__(self, dim: int, lr: float, beta1: float = 0.9, beta2: float = 0.999,
                 eps: float = 1e-8):
        self.lr, self.beta1, self.beta2, self.eps = lr, beta1, beta2, eps
        self.m = np.zeros(dim)
        self.v = np.zeros(dim)
        self.t = 0

    def step(self, grad: np.ndarray) -> np.ndarray:
        """The update to *subtract* from the parameters for the gradient ``grad``."""
        self.t += 1
        self.m = self.beta1 * self.m + (1 - self.beta1) * grad
        self.v = self.beta2 * self.v + (1 - self.beta2) * grad * grad
        a = self.lr * np.sqrt(1 - self.beta2 ** self.t) / (1 - self.beta1 ** self.t)
        return a * self.m / (np.sqrt(self.v) + self.eps)

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}m": self.m, f"{prefix}v": self.v, f"{prefix}t": np.array(self.t)}

    def load(self, arrays, prefix: str) -> None:
        self.m = np.array(arrays[f"{prefix}m"], np.float64)
        self.v = np.array(arrays[f"{prefix}v"], np.float64)
        self.t = int(arrays[f"{prefix}t"])


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The Generator's state as plain JSON (its bit generator's dict; big ints as text)."""
    return _to_json(rng.bit_generator.state)


def rng_from_state(state: dict[str, Any]) -> np.random.Generator:
    st = _from_json(state)
    bg = getattr(np.random, st["bit_generator"])()
    bg.state = st
    return np.random.Generator(bg)


def _to_json(o):
    if isinstance(o, dict):
        return {k: _to_json(v) for k, v in o.items()}
    if isinstance(o, int) and not isinstance(o, bool) and abs(o) >= 2 ** 53:
        return {"__int__": str(o)}
    if isinstance(o, np.integer):
        return int(o)
    return o


def _from_json(o):
    if isinstance(o, dict):
        if set(o) == {"__int__"}:
            return int(o["__int__"])
        return {k: _from_json(v) for k, v in o.items()}
    return o



def run_population(env, total: int, act_for: Callable[[np.ndarray], Callable], seed: int,
                   stats: RunningStats | None = None,
                   timing: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """Episodes of ``total`` policies on the batched ``env``, B = env.num_envs at a time:
    chunk c runs policies [c*B, (c+1)*B). ``act_for(idx)`` returns the act function of the
    policies ``idx`` (B,) (in the last chunk the spare envs repeat its last policy; their
    results and states are dropped). Chunk c's traffic is seeded ``seed + c``. Returns
    rollout()'s arrays over the ``total`` policies."""
    B = env.num_envs
    parts: list[dict[str, np.ndarray]] = []
    for c, lo in enumerate(range(0, total, B)):
        hi = min(lo + B, total)
        idx = np.minimum(np.arange(lo, lo + B), hi - 1)
        live = np.arange(B) < hi - lo
        r = rollout(env, act_for(idx), seed + c, stats=stats, timing=timing,
                    stats_mask=None if live.all() else live)
        parts.append({k: v[:hi - lo] for k, v in r.items()})
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
