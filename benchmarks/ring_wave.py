"""The human-only ring (svmix's ring0, every car driven by IDM): its mean speed and its
stop-and-go wave, beside the published figures.

Per seed, one episode after the warm-up with every vehicle (the RL car too) on IDM: the
mean speed of all vehicles, the spread of their speeds, and the wave's speed along the road,
from the position of the slowest vehicle (the jam's core) step by step, unwrapped round the
ring, over the episode's second half (when the wave has formed). A negative wave speed runs
backwards, against the traffic.

    python benchmarks/ring_wave.py --seeds 0-4
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# Published figures, with their sources
SUGIYAMA_WAVE_KMH = -20.0  # the jam travelled backwards at roughly 20 km/h (Sugiyama et al.
# 2008, New J. Phys. 10 033001, as reported by New Scientist, 4 March 2008: 22 vehicles on a
# 230 m circuit, drivers asked to cruise at 30 km/h, escaping the jam's front at up to 40 km/h)
FLOW_V_EQ_MAX_MPS = 3.7136  # Flow's v_eq_max_function for 22 vehicles on 230 m (its
# tests/fast_tests/test_environments.py): the uniform speed when one car takes the slack


def idm_equilibrium_speed(sc) -> float:
    """The speed of uniform flow of identical IDM drivers on the ring (no noise)."""
    h = sc.human
    s = sc.length_m / sc.num_vehicles - sc.vehicle_length_m
    lo, hi = 0.0, h.v0_mps
    for _ in range(200):  # s_eq(v) = (s0 + v T) / sqrt(1 - (v / v0)^delta) grows with v
        v = 0.5 * (lo + hi)
        if (h.min_gap_m + v * h.time_headway_s) / np.sqrt(1 - (v / h.v0_mps) ** h.delta) < s:
            lo = v
        else:
            hi = v
    return lo


def episode(seed: int, scenario: str = "ring0") -> dict:
    import svmix
    env = svmix.make_vec_env(scenario, num_envs=1, seed=seed, auto_reset=False)
    env.reset(seed)
    k, sc = env.kernel, env.scenario
    speeds, core = [], []
    for _ in range(env.horizon):
        _, _, _, term, trunc, _ = env.step(None)
        speeds.append(k.v[0].copy())
        core.append(float(k.x[0, int(np.argmin(k.v[0]))]))
        if term[0] or trunc[0]:
            break
    env.close()
    v = np.array(speeds)
    half = len(core) // 2
    d = np.diff(np.array(core[half:]))
    d = (d + 0.5 * sc.length_m) % sc.length_m - 0.5 * sc.length_m  # unwrap round the ring
    wave = float(d.sum() / (len(d) * sc.dt_s)) if len(d) else float("nan")
    return {"seed": seed, "mean_speed_mps": float(v.mean()),
            "mean_speed_second_half_mps": float(v[half:].mean()),
            "speed_spread_mps": float(v[half:].std(axis=1).mean()),
            "min_speed_mps": float(v[half:].min()), "max_speed_mps": float(v[half:].max()),
            "wave_speed_mps": wave, "collided": bool(term[0])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-4", help="a range '0-4' or a list '0,3'")
    ap.add_argument("--scenario", default="ring0")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    try:
        lo, _, hi = args.seeds.partition("-")
        seeds = list(range(int(lo), int(hi) + 1)) if hi else [int(s) for s in lo.split(",")]
    except ValueError:
        ap.error(f"--seeds {args.seeds!r} is invalid: use a range '0-4' or a list '0,3'")
    import svmix
    sc = svmix.get_scenario(args.scenario)
    rows = [episode(s, args.scenario) for s in seeds]
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    med = lambda key: float(np.median([r[key] for r in rows]))  # noqa: E731
    print(f"{args.scenario}: {sc.num_vehicles} vehicles on {sc.length_m:g} m, every car on "
          f"IDM, {len(rows)} seeds (medians)")
    print(f"  mean speed            {med('mean_speed_mps'):.2f} m/s (second half "
          f"{med('mean_speed_second_half_mps'):.2f}); uniform IDM equilibrium "
          f"{idm_equilibrium_speed(sc):.2f} m/s; Flow's v_eq_max {FLOW_V_EQ_MAX_MPS:.2f} m/s")
    print(f"  speeds in the wave    {med('min_speed_mps'):.2f} to {med('max_speed_mps'):.2f} "
          f"m/s, spread across vehicles {med('speed_spread_mps'):.2f} m/s")
    print(f"  wave speed            {med('wave_speed_mps'):+.2f} m/s "
          f"({3.6 * med('wave_speed_mps'):+.1f} km/h); Sugiyama et al. {SUGIYAMA_WAVE_KMH:+.0f} "
          "km/h")
    print(f"  collided              {sum(r['collided'] for r in rows)} of {len(rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
