"""`svmix parity`: the native simulator against SUMO, as numbers over seeds and policies.

For each backend, seed and scripted policy (`idm`: every vehicle on IDM, the human-only
episode; `const`: every agent commands +1 m/s^2; `random`: uniform commands over the action
range, seeded) one episode runs, and these figures are measured:

- Figure Eight: mean speed over 50-150 s and over the episode, U, crossing alternation (share
  of consecutive crossings of the centre that switch approach), mean crossing speed per
  approach, collisions;
- Merge: U, also without its headway penalty (`utility_speed_term`: the speed term alone,
  what a human-only Flow episode is scored by, as Flow's own merge reward penalises only RL
  headways), main-road mean speed before and after the merge (time averages over the episode),
  the speed std at a point 100 m before the merge (the wave measure: speeds of the vehicles
  passing it), vehicles inserted (main road, ramp) and exited, waiting at the end, U,
  collisions.

Means and stds over seeds per backend and policy, the ratios native / SUMO with their 95 %
bootstrap CIs and the verdict against the parity targets (experiments.report.parity_targets) are
printed (`--json`: one object with every per-episode figure too).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..experiments.report.parity_targets import compare_backends
from .argtypes import DefaultsFormatter, field_overrides, nonnegative_int, positive_int

POLICIES = ("idm", "const", "random")
#: figures of each scenario kind, in table order
FIGURE_EIGHT_KEYS = ("mean_speed_50_150s", "mean_speed", "utility", "alternation",
                     "crossing_speed_major", "crossing_speed_minor", "collided")
MERGE_KEYS = ("utility", "utility_speed_term", "utility_headway_penalty", "mean_speed",
              "pre_merge_speed",
              "post_merge_speed",
              "point_speed_std_100m", "inserted_main", "inserted_ramp", "exited", "waiting",
              "collided")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "parity", formatter_class=DefaultsFormatter, help="native simulator vs SUMO over seeds and scripted policies",
        description="Run the same episodes (human-only, constant +1 m/s^2, uniform random "
                    "commands) on each backend over several seeds and compare the figures "
                    "the parity targets name (docs/benchmarks.md): speeds, U, crossing "
                    "alternation and speeds (Figure Eight), "
                    "speeds before/after the merge, the wave measure, flows (Merge).")
    p.add_argument("--scenario", default="figureeight1",
                   help="preset name (figureeight1, merge1, ...); default figureeight1")
    p.add_argument("--policies", default="idm",
                   help="comma-separated from idm, const, random (default idm)")
    p.add_argument("--policy", choices=POLICIES, default=None,
                   help="a single policy (same as --policies POLICY)")
    p.add_argument("--seeds", default="0",
                   help="seeds: a number, a range 0-9 or a list 0,3,5 (default 0)")
    p.add_argument("--seed", type=nonnegative_int, default=None, help="a single seed (same as --seeds)")
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="MDP steps (default: the scenario's L)")
    p.add_argument("--backends", default="native,sumo",
                   help="comma-separated backends to run (default native,sumo)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="a variant of the benchmark, e.g. --set start=\"flow\" (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def parse_seeds(text: str) -> list[int]:
    """'3' -> [3]; '0-9' -> [0..9]; '0,2,5' -> [0, 2, 5]."""
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = part.split("-")
                out.extend(range(int(lo), int(hi) + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise ValueError(f"--seeds {text!r} is invalid: give a number, a range like 0-9 or "
                         "a list like 0,3,5") from None
    if not out:
        raise ValueError(f"--seeds {text!r} is invalid: no seed given")
    return out


def _actions(policy: str, env, rng) -> np.ndarray | None:
    sc = env.scenario
    n = env.num_agents
    if policy == "idm":
        return None
    if policy == "const":
        return np.ones((1, n))
    if policy == "random":
        return rng.uniform(sc.rl_accel_min_mps2, sc.rl_accel_max_mps2, (1, n))
    raise ValueError(f"policy={policy!r} is unknown: must be one of {', '.join(POLICIES)}")


def _env(sc, backend: str, seed: int):
    from ..envs.vec import make_vec_env
    env = make_vec_env(sc, backend=backend, seed=seed, auto_reset=False)
    env.reset(seed)
    return env


def figure_eight_episode(sc, seed: int = 0, policy: str = "idm",
                         backend: str = "native") -> dict[str, Any]:
    """One Figure Eight episode; the figures of FIGURE_EIGHT_KEYS and more."""
    env = _env(sc, backend, seed)
    try:
        k = env.kernel
        L = k.road.length
        conflicts = (k.road.major_conflict, k.road.minor_conflict)
        rng = np.random.default_rng(10_000 + seed)
        speeds, crossings = [], []  # crossings: (step, approach, speed)
        utility, collided_at = float("nan"), None
        t0 = time.perf_counter()
        for t in range(sc.horizon_steps):
            x0 = k.x[0].copy()
            _, _, _, term, trunc, info = env.step(_actions(policy, env, rng))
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
    finally:
        env.close()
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


def merge_episode(sc, seed: int = 0, policy: str = "idm",
                  backend: str = "native") -> dict[str, Any]:
    """One Merge episode; the figures of MERGE_KEYS and more."""
    env = _env(sc, backend, seed)
    try:
        k = env.kernel
        # The backend's own merge point, where the ramp has joined: on SUMO the main road
        # runs through the junction's internal lane (24.5 m on merge1) before it, and the
        # cars on it have not merged yet.
        mx = k.road.merge_x
        point = mx - 100.0
        rng = np.random.default_rng(10_000 + seed)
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
            _, _, _, term, trunc, info = env.step(_actions(policy, env, rng))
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
    finally:
        env.close()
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


def episode(sc, seed: int, policy: str, backend: str) -> dict[str, Any]:
    from ..scenarios import FigureEight
    fn = figure_eight_episode if isinstance(sc, FigureEight) else merge_episode
    return fn(sc, seed, policy, backend)


def summarise(rows: list[dict[str, Any]], keys) -> dict[str, Any]:
    """Mean and std over episodes of each figure (None values left out)."""
    out = {}
    for key in keys:
        vals = [float(r[key]) for r in rows if r.get(key) is not None
                and not (isinstance(r[key], float) and np.isnan(r[key]))]
        out[key] = {"mean": float(np.mean(vals)) if vals else None,
                    "std": float(np.std(vals)) if vals else None, "n": len(vals)}
    return out


def parity(sc, seeds: list[int], policies: list[str], backends: list[str]) -> dict[str, Any]:
    """Every episode, the summaries per backend and policy, and the ratios native / other."""
    from ..scenarios import FigureEight
    keys = FIGURE_EIGHT_KEYS if isinstance(sc, FigureEight) else MERGE_KEYS
    from ..registry import label
    out: dict[str, Any] = {"scenario": label(sc), "seeds": seeds, "policies": policies,
                           "backends": backends, "scenario_config": sc.to_dict(),
                           "episodes": {}, "summary": {}, "ratio_native_over": {},
                           "compare_native_over": {}}
    try:
        from importlib.metadata import version
        out["sumo_version"] = version("eclipse-sumo")
    except Exception:
        out["sumo_version"] = None
    for b in backends:
        out["episodes"][b], out["summary"][b] = {}, {}
        for pol in policies:
            rows = [episode(sc, s, pol, b) for s in seeds]
            out["episodes"][b][pol] = rows
            out["summary"][b][pol] = summarise(rows, keys)
    if "native" in backends:
        for b in backends:
            if b == "native":
                continue
            out["ratio_native_over"][b] = {
                pol: {key: (n["mean"] / o["mean"] if n["mean"] is not None and o["mean"]
                            else None)
                      for key, n, o in ((key, out["summary"]["native"][pol][key],
                                         out["summary"][b][pol][key]) for key in keys)}
                for pol in policies}
            out["compare_native_over"][b] = compare_backends(
                out["episodes"]["native"], out["episodes"][b], keys)
    return out


def _comparison_cell(c: dict[str, Any]) -> str:
    """'0.94 [0.88, 1.01] missed, within noise'; a difference is signed ('+0.084 [...]')."""
    if c["point"] is None:
        return "-"
    fmt = "{:+.3f}" if c["kind"] == "difference" else "{:.3f}"
    lo, hi = c["ci"]
    cell = f"{fmt.format(c['point'])} [{fmt.format(lo)}, {fmt.format(hi)}]"
    return cell if c["verdict"] == "-" else f"{cell} {c['verdict']}"


def _table(res: dict[str, Any]) -> str:
    lines = [f"parity {res['scenario']}: seeds {res['seeds'][0]}-{res['seeds'][-1]} "
             f"({len(res['seeds'])}), SUMO {res['sumo_version']}",
             "native/SUMO: the ratio of means (a signed difference for the alternation, the "
             "collision rate and a U that crosses 0), its 95 % bootstrap CI over the episodes, "
             "and the target's verdict "
             "(5 %; 0.05 on the alternation); 'within noise': the CI contains equality"]
    backends = res["backends"]
    for pol in res["policies"]:
        lines.append(f"\npolicy {pol}")
        head = f"{'':24s}" + "".join(f"{b:>18s}" for b in backends)
        others = [b for b in backends if b != "native"] if "native" in backends else []
        head += "".join(f"   {'native/' + b}" for b in others)
        lines.append(head)
        keys = list(res["summary"][backends[0]][pol])
        for key in keys:
            row = f"{key:24s}"
            for b in backends:
                s = res["summary"][b][pol][key]
                row += f"{'-':>18s}" if s["mean"] is None else \
                    f"{s['mean']:11.3f} ± {s['std']:<5.3f}"[:18].rjust(18)
            for b in others:
                row += "   " + _comparison_cell(res["compare_native_over"][b][pol][key])
            lines.append(row)
    return "\n".join(lines)


def run(args) -> int:
    from ..registry import get_scenario
    from .common import emit

    from ..backends import BACKENDS, SUMO_HINT, BackendUnavailable, check_backend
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
    seeds = [args.seed] if args.seed is not None else parse_seeds(args.seeds)
    policies = [args.policy] if args.policy else \
        [p.strip() for p in args.policies.split(",") if p.strip()]
    bad = [p for p in policies if p not in POLICIES]
    if bad:
        raise ValueError(f"--policies {','.join(bad)} is invalid: must be from "
                         f"{', '.join(POLICIES)}")
    overrides = field_overrides(args.set)
    if args.horizon is not None:
        overrides["horizon_steps"] = int(args.horizon)
    from ..registry import check_variants
    check_variants(args.scenario, overrides)
    sc = get_scenario(args.scenario, **overrides)
    res = parity(sc, seeds, policies, backends)
    emit(res, args.json, _table(res))
    return 0


def run_episode(scenario: str, backend: str, policy: str = "idm", horizon: int | None = None,
                seed: int = 0, **overrides: Any) -> dict[str, Any]:
    """One episode of a preset (scenario fields overridden) on one backend."""
    from ..registry import get_scenario
    if horizon is not None:
        overrides["horizon_steps"] = int(horizon)
    return episode(get_scenario(scenario, **overrides), seed, policy, backend)
