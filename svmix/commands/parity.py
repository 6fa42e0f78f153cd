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

from ..scenarios.base import spec_of

from ..experiments.report.parity_targets import compare_backends
from .argtypes import DefaultsFormatter, field_overrides, nonnegative_int, positive_int

POLICIES = ("idm", "const", "random")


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


def episode(sc, seed: int, policy: str, backend: str) -> dict[str, Any]:
    """One episode of sc under a fixed policy; the family's parity figures
    (ScenarioSpec.parity_episode: its parity_keys, and more)."""
    env = _env(sc, backend, seed)
    rng = np.random.default_rng(10_000 + seed)
    try:
        return spec_of(sc).parity_episode(env, sc, seed, lambda: _actions(policy, env, rng))
    finally:
        env.close()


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
    keys = spec_of(sc).parity_keys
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
