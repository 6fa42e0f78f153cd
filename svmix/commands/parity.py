"""`svmix parity`: the same episode on the native simulator and on SUMO, side by side.

Human-only by default (every vehicle on IDM, `step(None)`); `--policy zero` instead holds every
agent's acceleration at 0 (a fixed policy). Reports mean speed (whole episode and the last
50 s), mean speed by road section, stops, collisions, and for Merge the vehicles inserted,
exited and waiting, plus env-steps/s of each backend.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .argtypes import DefaultsFormatter, nonnegative_int, positive_int

_STOP_MPS = 0.1  # a vehicle below this speed is stopped


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "parity", formatter_class=DefaultsFormatter,
        help="one episode on the native simulator and on SUMO, compared",
        description="Run the same episode (human-only, or a fixed zero-acceleration policy) "
                    "on both backends and compare speeds, stops, collisions and flows.")
    p.add_argument("--scenario", default="figureeight1",
                   help="preset name (figureeight1, merge1, ...); default figureeight1")
    p.add_argument("--policy", choices=("idm", "zero"), default="idm",
                   help="idm: every vehicle on IDM (default); zero: agents command 0 m/s^2")
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="MDP steps (default: the scenario's L)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (default 0)")
    p.add_argument("--backends", default="native,sumo",
                   help="comma-separated backends to run (default native,sumo)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _sections(k) -> list[tuple[str, np.ndarray]]:
    """(name, (B, M) membership) of each road section."""
    road = k.road
    x, alive = k.x, k.alive
    if hasattr(road, "edge_names"):  # figure eight
        e = road.edge_of(x)
        return [(n, alive & (e == i)) for i, n in enumerate(road.edge_names)]
    ramp = k.xy[..., 1] < -1e-6
    out = []
    for name, lo, hi in road.sections:
        on = ramp if name.startswith("ramp") else ~ramp
        out.append((name, alive & on & (x >= lo) & (x < hi)))
    return out


def run_episode(scenario: str, backend: str, policy: str = "idm", horizon: int | None = None,
                seed: int | None = 0) -> dict[str, Any]:
    import svmix

    overrides = {} if horizon is None else {"horizon_steps": int(horizon)}
    env = svmix.make_vec_env(scenario, backend=backend, seed=seed, auto_reset=False,
                             **overrides)
    try:
        env.reset(seed)
        k, sc = env.kernel, env.scenario
        L = sc.horizon_steps
        last_n = max(1, int(round(50.0 / sc.dt_s)))
        speeds = np.zeros(L)
        sec_sum: dict[str, float] = {}
        sec_n: dict[str, int] = {}
        inserted = int(k.alive.sum())
        exited = stops = 0
        collided_at = None
        stopped_prev = k.alive[0] & (k.v[0] < _STOP_MPS)
        action = None if policy == "idm" else np.zeros((1, env.num_agents))
        t0 = time.perf_counter()
        steps = 0
        for t in range(L):
            _, _, _, term, trunc, info = env.step(action)
            steps += 1
            speeds[t] = info["mean_speed"][0]
            inserted += int(info["inserted"][0])
            exited += int(info["exited"][0])
            stopped = k.alive[0] & (k.v[0] < _STOP_MPS)
            stops += int((stopped & ~stopped_prev).sum())
            stopped_prev = stopped
            for name, m in _sections(k):
                sec_sum[name] = sec_sum.get(name, 0.0) + float(k.v[0][m[0]].sum())
                sec_n[name] = sec_n.get(name, 0) + int(m[0].sum())
            if term[0]:
                collided_at = t + 1
                break
        wall = time.perf_counter() - t0
        speeds = speeds[:steps]
        res = {"backend": backend, "scenario": sc.name, "policy": policy, "steps": steps,
               "time_s": float(k.time_s[0]),
               "mean_speed": float(speeds.mean()),
               "mean_speed_last50s": float(speeds[-last_n:].mean()),
               "final_speed": float(speeds[-1]),
               "speed_by_section": {n: (sec_sum[n] / sec_n[n] if sec_n[n] else None)
                                    for n in sec_sum},
               "stops": stops, "collided": collided_at is not None,
               "collision_step": collided_at,
               "env_steps_per_s": steps / wall if wall > 0 else float("inf")}
        if sc.to_dict()["kind"] == "Merge":
            res.update(inserted=inserted, exited=exited, waiting=int(info["waiting"][0]),
                       in_network=int(k.alive.sum()))
        return res
    finally:
        env.close()


def run(args) -> int:
    from .common import emit

    from ..backends import BACKENDS, SUMO_HINT, BackendUnavailable, check_backend
    from ..scenarios import get_scenario
    get_scenario(args.scenario)
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    bad = [b for b in backends if b not in BACKENDS]
    if bad or not backends:
        raise ValueError(f"--backends {args.backends!r}: must be a comma-separated list of "
                         f"{', '.join(BACKENDS)}")
    for b in backends:
        try:
            check_backend(b)
        except BackendUnavailable:
            raise BackendUnavailable(
                f"--backends {args.backends}: the {b} backend is not installed: "
                + (f"{SUMO_HINT} (or compare nothing: --backends native)" if b == "sumo"
                   else "install its optional dependencies")) from None
    results = {b: run_episode(args.scenario, b, args.policy, args.horizon, args.seed)
               for b in backends}
    out: dict[str, Any] = {"scenario": args.scenario, "policy": args.policy, "seed": args.seed,
                           "backends": results}
    if "native" in results and "sumo" in results:
        n, s = results["native"], results["sumo"]
        rel = {"mean_speed_last50s": n["mean_speed_last50s"] / s["mean_speed_last50s"] - 1
               if s["mean_speed_last50s"] else None}
        if "exited" in s:
            rel["exited"] = n["exited"] / s["exited"] - 1 if s["exited"] else None
        out["native_vs_sumo_relative"] = rel
        out["speed_ratio_native_over_sumo"] = n["env_steps_per_s"] / s["env_steps_per_s"]
    lines = [f"parity {args.scenario} ({args.policy}), seed {args.seed}"]
    keys = ["time_s", "mean_speed", "mean_speed_last50s", "final_speed", "stops", "collided",
            "inserted", "exited", "waiting", "in_network", "env_steps_per_s"]
    lines.append(f"{'':22s}" + "".join(f"{b:>12s}" for b in results))
    for key in keys:
        if not any(key in r for r in results.values()):
            continue
        vals = [r.get(key) for r in results.values()]
        lines.append(f"{key:22s}" + "".join(
            f"{v:12.2f}" if isinstance(v, float) else f"{str(v):>12s}" for v in vals))
    names = list(next(iter(results.values()))["speed_by_section"])
    for name in names:
        vals = [r["speed_by_section"].get(name) for r in results.values()]
        lines.append(f"  v[{name}]".ljust(22) + "".join(
            f"{v:12.2f}" if v is not None else f"{'-':>12s}" for v in vals))
    if "native_vs_sumo_relative" in out:
        for key, v in out["native_vs_sumo_relative"].items():
            if v is not None:
                lines.append(f"native vs sumo {key}: {100 * v:+.1f} %")
    emit(out, args.json, "\n".join(lines))
    return 0
