"""The merge's parity figures (svmix parity): one episode, driven by a fixed policy, and
the measures Flow's benchmark reports compare on it."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: the figures compared across backends, in table order
KEYS = ("utility", "utility_speed_term", "utility_headway_penalty", "mean_speed",
        "pre_merge_speed", "post_merge_speed", "point_speed_std_100m", "inserted_main",
        "inserted_ramp", "exited", "waiting", "collided")


def episode(env, sc, act) -> dict[str, Any]:
    """One reset episode of a one-env VecEnv, act() giving each step's actions; the figures
    of KEYS and more."""
    k = env.kernel
    # The backend's own merge point, where the ramp has joined: on SUMO the main road
    # runs through the junction's internal lane (24.5 m on merge1) before it, and the
    # cars on it have not merged yet.
    mx = k.road.merge_x
    point = mx - 100.0
    pre, post, at_point = [], [], []
    on_ramp_prev = k.alive[0] & k.on_ramp[0]
    ins_main = int((k.alive[0] & ~on_ramp_prev).sum())
    ins_ramp = int(on_ramp_prev.sum())
    exited = 0
    utility, collided_at, waiting = float("nan"), None, 0
    speeds, speed_term, penalty = [], 0.0, 0.0
    t0 = time.perf_counter()
    for t in range(sc.horizon_steps):
        x0, alive0 = k.x[0].copy(), k.alive[0].copy()
        _, _, _, term, trunc, info = env.step(act())
        x, v, alive = k.x[0], k.v[0], k.alive[0]
        ramp = k.on_ramp[0]
        new = alive & (~alive0 | (x < x0 - 1e-9))  # a fresh slot, or one reused
        ins_main += int((new & ~ramp).sum())
        ins_ramp += int((new & ramp).sum())
        exited += int(info["exited"][0])
        waiting = int(info["waiting"][0])
        speeds.append(float(info["mean_speed"][0]))
        if not term[0]:
            speed_term += float(info["reward_terms"]["speed"][0])
            penalty += float(info["reward_terms"]["headway_penalty"][0])
        main = alive & ~ramp
        sec = main & (x >= sc.main_inflow_edge_m) & (x < mx)
        if sec.any():
            pre.append(float(v[sec].mean()))
        sec = main & (x >= mx)
        if sec.any():
            post.append(float(v[sec].mean()))
        passed = main & alive0 & ~new & (x0 < point) & (x >= point)
        at_point.extend(v[passed].tolist())
        if term[0] or trunc[0]:
            utility = float(info["episode_utility"][0])
            collided_at = t + 1 if term[0] else None
            break
    wall = time.perf_counter() - t0
    return {"utility": utility, "utility_speed_term": speed_term / sc.horizon_steps,
        "utility_headway_penalty": penalty / sc.horizon_steps,
        "mean_speed": float(np.mean(speeds)),
        "pre_merge_speed": float(np.mean(pre)) if pre else None,
        "post_merge_speed": float(np.mean(post)) if post else None,
        "point_speed_std_100m": float(np.std(at_point)) if len(at_point) > 1 else None,
        "point_passes": len(at_point),
        "inserted_main": ins_main, "inserted_ramp": ins_ramp, "exited": exited,
        "waiting": waiting, "collided": collided_at is not None,
        "collision_step": collided_at, "steps": len(speeds),
        "env_steps_per_s": len(speeds) / wall if wall > 0 else None}

