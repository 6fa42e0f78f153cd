"""The figure eight's parity figures (svmix parity): one episode, driven by a fixed policy, and
the measures Flow's benchmark reports compare on it."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: the figures compared across backends, in table order
KEYS = ("mean_speed_50_150s", "mean_speed", "utility", "alternation",
        "crossing_speed_major", "crossing_speed_minor", "collided")


def episode(env, sc, act) -> dict[str, Any]:
    """One reset episode of a one-env VecEnv, act() giving each step's actions; the figures
    of KEYS and more."""
    k = env.kernel
    L = k.road.length
    conflicts = (k.road.major_conflict, k.road.minor_conflict)
    speeds, crossings = [], []  # crossings: (step, approach, speed)
    utility, collided_at = float("nan"), None
    t0 = time.perf_counter()
    for t in range(sc.horizon_steps):
        x0 = k.x[0].copy()
        _, _, _, term, trunc, info = env.step(act())
        speeds.append(float(info["mean_speed"][0]))
        for ap, c in enumerate(conflicts):
            before = np.mod(c - x0, L)
            after = np.mod(c - k.x[0], L)
            for m in np.flatnonzero(after > before + 1e-9):  # the distance wrapped
                crossings.append((t, ap, float(k.v[0, m])))
        if term[0] or trunc[0]:
            utility = float(info["episode_utility"][0])
            collided_at = t + 1 if term[0] else None
            break
    wall = time.perf_counter() - t0
    sp = np.array(speeds)
    lo, hi = int(round(50.0 / sc.dt_s)), int(round(150.0 / sc.dt_s))
    window = sp[lo:hi]
    order = [c[1] for c in crossings]
    per = [[c[2] for c in crossings if c[1] == ap] for ap in (0, 1)]
    return {"mean_speed_50_150s": float(window.mean()) if len(window) else None,
        "mean_speed": float(sp.mean()), "utility": utility,
        "alternation": float(np.mean([a != b for a, b in zip(order, order[1:])]))
        if len(order) > 1 else None,
        "crossing_speed_major": float(np.mean(per[0])) if per[0] else None,
        "crossing_speed_minor": float(np.mean(per[1])) if per[1] else None,
        "crossings": len(crossings), "collided": collided_at is not None,
        "collision_step": collided_at, "steps": len(sp),
        "env_steps_per_s": len(sp) / wall if wall > 0 else None}

