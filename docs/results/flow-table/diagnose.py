"""What a flow-table policy does: RL vs human speeds, how often an RL command is held (the
realised acceleration below the command: the speed cap or the junction), the queue at the
merge's entries and where the slow RL cars are, the crossing pattern of the figure eight.

    PYTHONPATH=. python docs/results/flow-table/diagnose.py runs/flow-table/merge1/ars/seed1 \
        [--set field=value ...]   # a what-if scenario override (a diagnostic, not a version)

Prints one JSON object: the policy's numbers and the human baseline's on the same 10 test
episodes."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from svmix.envs.central import CentralVecEnv
from svmix.experiments import flow_table as ft


def measure(benchmark, act, episodes=ft.EVAL_EPISODES, seed=ft.EVAL_SEED, **overrides):
    env = CentralVecEnv(benchmark, episodes, **overrides)
    sc, k = env.scenario, env.env.kernel
    merge = env.is_merge
    obs = env.reset(seed)
    B = env.num_envs
    acc = {"v_rl": [], "v_h": [], "n": [], "waiting": [], "held": [], "cmd_n": 0,
           "stopped_rl": 0, "stopped_h": 0, "veh_steps_rl": 0, "veh_steps_h": 0}
    where_slow = {}
    crossings = np.zeros((B, 2), np.int64)
    switches = np.zeros(B, np.int64)
    last_branch = np.full(B, -1)
    exited = np.zeros(B)
    running = np.ones(B, bool)
    dt = sc.dt_s
    L = getattr(k.road, "length", None)
    for _ in range(env.horizon):
        a = act(obs) if act is not None else None
        x0, v0 = k.x.copy(), k.v.copy()
        av0 = k.agent_vehicle.copy()
        obs, r, term, trunc, info = env.step(a)
        alive, rl = k.alive & running[:, None], k.is_rl & k.alive & running[:, None]
        hum = alive & ~k.is_rl
        acc["v_rl"].append(np.where(rl, k.v, 0).sum() / max(rl.sum(), 1))
        acc["v_h"].append(np.where(hum, k.v, 0).sum() / max(hum.sum(), 1))
        acc["stopped_rl"] += int((rl & (k.v < 0.5)).sum())
        acc["stopped_h"] += int((hum & (k.v < 0.5)).sum())
        acc["veh_steps_rl"] += int(rl.sum())
        acc["veh_steps_h"] += int(hum.sum())
        acc["n"].append(alive.sum() / max(running.sum(), 1))
        if a is not None:  # command vs realised acceleration of the agents' vehicles
            cmd = np.clip(a, env.act_low, env.act_high)
            for b in np.flatnonzero(running):
                for j, m in enumerate(av0[b]):
                    if m < 0 or k.agent_vehicle[b, j] != m or not k.alive[b, m]:
                        continue
                    real = (k.v[b, m] - v0[b, m]) / dt
                    if k.v[b, m] > 0.05 or cmd[b, j] > 0:
                        acc["cmd_n"] += 1
                        held = cmd[b, j] - real > 0.05
                        acc["held"].append(held)
                        if not merge:  # within 30 m before a crossing's conflict point
                            d = min(np.mod(c - x0[b, m], L) for c in
                                    (k.road.major_conflict, k.road.minor_conflict))
                            acc.setdefault("held_near", []).append(held and d < 30.0)
                            acc.setdefault("near", []).append(d < 30.0)
                        else:
                            acc.setdefault("cmd_at_max", []).append(
                                cmd[b, j] >= env.act_high - 1e-9)
        if merge:
            acc["waiting"].append(np.asarray(info["waiting"])[running].mean())
            exited += np.where(running, info["exited"], 0)
            slow = rl & (k.v < 2.0)
            on_ramp = getattr(k, "on_ramp", np.zeros_like(slow))
            for name, mask in (("main inflow edge (x < 100 m)", k.x < 100),
                               ("main, 100 m before the merge to the merge",
                                (k.x >= sc.merge_x_m - 100) & (k.x < sc.merge_x_m)),
                               ("main, elsewhere before the merge",
                                (k.x >= 100) & (k.x < sc.merge_x_m - 100)),
                               ("past the merge", k.x >= sc.merge_x_m)):
                where_slow[name] = where_slow.get(name, 0) + int((slow & mask & ~on_ramp).sum())
        else:
            road = k.road
            for br, c in enumerate((road.major_conflict, road.minor_conflict)):
                passed = running[:, None] & (np.mod(c - x0, L) < np.mod(k.x - x0, L)) & \
                    (np.mod(k.x - x0, L) < L / 2)
                n = passed.sum(axis=1)
                crossings[:, br] += n
                sw = (n > 0) & (last_branch >= 0) & (last_branch != br)
                switches += sw
                last_branch = np.where(n > 0, br, last_branch)
        running &= ~(np.asarray(term, bool) | np.asarray(trunc, bool))
        if not running.any():
            break
    env.close()
    steps = len(acc["n"])
    out = {"mean_speed_rl": float(np.mean(acc["v_rl"])),
           "mean_speed_human": float(np.mean(acc["v_h"])),
           "stopped_share_rl": acc["stopped_rl"] / max(acc["veh_steps_rl"], 1),
           "stopped_share_human": acc["stopped_h"] / max(acc["veh_steps_h"], 1),
           "vehicles_in_network": float(np.mean(acc["n"])),
           "command_held_share": float(np.mean(acc["held"])) if acc["held"] else None}
    if "held_near" in acc:
        out["command_held_within_30m_of_a_crossing_share"] = float(np.mean(acc["held_near"]))
        out["commands_within_30m_of_a_crossing_share"] = float(np.mean(acc["near"]))
    if "cmd_at_max" in acc:
        out["command_at_max_accel_share"] = float(np.mean(acc["cmd_at_max"]))
    if merge:
        out.update(waiting_mean=float(np.mean(acc["waiting"])),
                   waiting_end=float(acc["waiting"][-1]), exited=float(exited.mean()),
                   slow_rl_vehicle_steps_by_place={k_: v / B for k_, v in where_slow.items()})
    else:
        minutes = steps * dt / 60
        out.update(crossings_per_min=float(crossings.sum(1).mean() / minutes),
                   branch_switches_per_min=float(switches.mean() / minutes),
                   vehicles_per_branch_turn=float(crossings.sum(1).mean()
                                                  / max(switches.mean(), 1)))
    return out


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("run")
    p.add_argument("--set", action="append", default=[])
    args = p.parse_args(argv)
    over = {}
    for s in args.set:
        key, val = s.split("=", 1)
        over[key] = json.loads(val) if val[:1] in "0123456789-tf[{\"" else val
    folder = Path(args.run)
    learner = ft._load_learner(folder)
    import yaml
    bench = yaml.safe_load((folder / "config.yaml").read_text())["benchmark"]
    res = {"run": str(folder), "benchmark": bench, "overrides": over,
           "policy": measure(bench, learner.act, **over), "human": measure(bench, None, **over)}
    learner.close()
    json.dump(res, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
