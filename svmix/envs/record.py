"""One episode of an env, drawn: a GIF of every few steps, or a PNG still.

The drawing itself (vehicle classes, colours, frames, encoding) is ``svmix.render``'s, below
the envs; this module steps an env with a policy and hands the kernel's state to it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..render import Renderer, check_out, write_frames
from .vec import make_vec_env


def named_policy(name: str, env: Any, rng: np.random.Generator):
    """act(obs) -> actions for a named fixed policy."""
    sc = env.scenario
    shape = (env.num_envs, env.num_agents)
    if name == "idm":
        return lambda obs: None  # every vehicle drives by IDM
    if name == "zero":
        return lambda obs: np.zeros(shape)
    if name == "random":
        lo, hi = sc.rl_accel_min_mps2, sc.rl_accel_max_mps2
        return lambda obs: rng.uniform(lo, hi, shape)
    raise ValueError(f"policy={name!r} is unknown: must be one of idm, zero, random")


def render_episode(scenario: Any, out: str | Path, steps: int | None = None,
                   seed: int | None = 0, policy: str = "idm", fps: int = 10,
                   every: int | None = None, dpi: int = 80, backend: str = "native",
                   env: Any = None, **overrides: Any) -> dict[str, Any]:
    """Simulate one episode and write it to `out`: `.gif` animates every `every`-th step,
    `.png` is a still of the state after `steps` steps. Returns a summary dict.

    ``policy`` is idm, zero, random, or a callable act(obs) -> (1, N) actions (a trained
    policy); ``env`` a ready one-env VecEnv to draw (then scenario, backend and overrides
    are its own). steps defaults to the horizon L; every defaults to what keeps a GIF near
    150 frames. The episode stops early at a collision (the collision frame is drawn).
    """
    out = check_out(out)
    suffix = out.suffix.lower()
    if fps is not None and fps <= 0:
        raise ValueError(f"fps={fps!r} is invalid: must be >= 1")
    if steps is not None and steps < 0:
        raise ValueError(f"steps={steps!r} is invalid: must be >= 0")
    if every is not None and every <= 0:
        raise ValueError(f"every={every!r} is invalid: must be >= 1")
    if env is None:
        env = make_vec_env(scenario, num_envs=1, seed=seed, auto_reset=False,
                           backend=backend, **overrides)
    act = policy if callable(policy) else named_policy(policy, env, np.random.default_rng(seed))
    policy_name = getattr(policy, "__name__", "trained") if callable(policy) else policy
    steps = env.horizon if steps is None else min(int(steps), env.horizon)
    if every is None:
        every = max(1, steps // 150)
    obs, _, _ = env.reset(seed)
    k = env.kernel
    r = Renderer(k, dpi=dpi)
    frames: list[np.ndarray] = []
    n0 = k.alive[0].sum()
    mean_speed = float(np.sum(np.where(k.alive[0], k.v[0], 0.0)) / max(n0, 1))
    if suffix == ".gif":
        frames.append(r.frame(k, float(k.time_s[0]), mean_speed, 0))
    collided = False
    t = 0
    for t in range(1, steps + 1):
        obs, _, _, term, trunc, info = env.step(act(obs))
        mean_speed = float(info["mean_speed"][0])
        end = bool(term[0] or trunc[0])
        collided = bool(term[0])
        if suffix == ".gif" and (t % every == 0 or end or t == steps):
            frames.append(r.frame(k, float(k.time_s[0]), mean_speed, t))
        if end:
            break
    if suffix == ".png":
        frames.append(r.frame(k, float(k.time_s[0]), mean_speed, t))
    write_frames(frames, out, fps)
    env.close()
    return {"out": str(out), "format": suffix[1:], "frames": len(frames), "steps": t,
            "every": every, "fps": fps, "policy": policy_name, "seed": seed,
            "collided": collided, "final_mean_speed_mps": mean_speed,
            "final_time_s": float(k.time_s[0]), "width": int(frames[-1].shape[1]),
            "height": int(frames[-1].shape[0])}
