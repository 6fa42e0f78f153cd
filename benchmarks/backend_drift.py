"""Where a trained policy's traffic parts between the native simulator and SUMO: chaos or a
model difference?

    python benchmarks/backend_drift.py RUN_DIR [--evals 21-30] [--steps 180] [--out FILE.json]

The run's final policy (mean actions) drives the test traffic of the protocol's evaluations
`--evals` (5 episodes each, seeded as the protocol seeds them) for `--steps` steps, on each
backend. The two backends draw the humans' noise from different generators, so one episode's
two trajectories part whatever the models do; what tells a model difference from ordinary
sensitivity is the spread *within* a backend. Per step and vehicle: the mean over the
episodes of each vehicle's distance travelled, on each backend, and its standard deviation
across the episodes. Where the two means differ by more than `--sigmas` times the larger
spread (and more than `--floor` metres), the backends differ systematically; the first such
step, the vehicle and where it is on the loop (at or near the crossing, or elsewhere) locate
the difference. An episode that collides is dropped from the step of its collision on.
Prints a table and writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def parse_range(text: str) -> list[int]:
    """'21-30' or '21,25' -> a list of integers; a one-line ValueError otherwise."""
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-", 1))
            return list(range(lo, hi + 1))
        return [int(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{text!r}: use a range '21-30' or a list '21,25'") from None


def rollout(run: Path, backend: str, evals: list[int], steps: int,
            tests: int = 5) -> tuple[np.ndarray, float]:
    """(distance travelled, shape (episodes, steps + 1, vehicles), NaN after a collision;
    the loop length)."""
    import torch

    from svmix.experiments.protocol import eval_seed, load_run
    out = []
    loop = None
    for e in evals:
        pc, env, policy, _ = load_run(run, "final", tests, backend=backend, auto_reset=False)
        try:
            k = env.kernel
            loop = float(k.road.length) if hasattr(k, "road") else float(env.sc.loop_length_m)
            k.seed(eval_seed(pc.seed, e))
            torch.manual_seed(eval_seed(pc.seed, e))
            obs, _, _ = env.reset()
            xs = [np.array(k.x, float).copy()]
            dead = np.zeros(tests, bool)
            for _ in range(steps):
                if env.needs_reset:  # every episode has ended
                    xs.append(np.full_like(xs[0], np.nan))
                    continue
                a = policy.act(obs, deterministic=True)[0]
                obs, _, _, term, trunc, _ = env.step(a)
                dead |= np.asarray(term, bool) | np.asarray(trunc, bool)
                x = np.array(k.x, float).copy()
                x[dead] = np.nan
                xs.append(x)
        finally:
            env.close()
        traj = np.stack(xs, axis=1)  # (tests, steps + 1, vehicles), positions on the loop
        ok = np.isfinite(traj)
        filled = np.where(ok, traj, 0.0)
        moved = np.unwrap(filled, period=loop, axis=1) - filled[:, :1]
        out.append(np.where(ok, moved, np.nan))
    return np.concatenate(out, axis=0), loop


def compare(native: np.ndarray, sumo: np.ndarray, start_native: np.ndarray, loop: float,
            crossings: tuple[float, float], sigmas: float = 3.0,
            floor: float = 0.05) -> dict:
    """The per-step comparison of two backends' distance arrays (episodes, steps + 1,
    vehicles). ``start_native`` (vehicles,) is each vehicle's position on the loop at the
    start, to say where it is when the backends part."""
    with np.errstate(all="ignore"):
        mn, ms = np.nanmean(native, axis=0), np.nanmean(sumo, axis=0)
        sn, ss = np.nanstd(native, axis=0), np.nanstd(sumo, axis=0)
    diff = mn - ms
    spread = np.maximum(sn, ss)
    apart = np.abs(diff) > np.maximum(sigmas * spread, floor)
    apart &= np.isfinite(diff)
    steps = []
    for t in range(1, native.shape[1]):
        m = int(np.nanargmax(np.abs(diff[t]))) if np.isfinite(diff[t]).any() else -1
        steps.append({"step": t, "max_abs_diff_m": float(np.nanmax(np.abs(diff[t]))),
                      "vehicle": m, "spread_m": float(spread[t, m]) if m >= 0 else None,
                      "median_spread_m": float(np.nanmedian(spread[t])),
                      "apart": bool(apart[t].any())})
    first = next((s for s in steps if s["apart"]), None)
    where = None
    if first is not None:
        t = first["step"]
        m = int(np.flatnonzero(apart[t])[np.argmax(np.abs(diff[t][apart[t]]))])
        pos = float(np.mod(start_native[m] + mn[t, m], loop))
        to_crossing = min(float(min(abs(pos - c), loop - abs(pos - c))) for c in crossings)
        where = {"step": t, "vehicle": m, "diff_m": float(diff[t, m]),
                 "spread_m": float(spread[t, m]), "position_m": pos,
                 "distance_to_crossing_m": to_crossing}
    return {"steps": steps, "first_apart": where}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--evals", default="21-30")
    ap.add_argument("--steps", type=int, default=180)
    ap.add_argument("--sigmas", type=float, default=3.0)
    ap.add_argument("--floor", type=float, default=0.05, help="metres")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    try:
        evals = parse_range(a.evals)
    except ValueError as exc:
        print(f"--evals {exc}", file=sys.stderr)
        return 2
    if a.steps < 1:
        print("--steps must be >= 1", file=sys.stderr)
        return 2
    try:
        nat, loop = rollout(a.run, "native", evals, a.steps)
        sumo, _ = rollout(a.run, "sumo", evals, a.steps)
    except (FileNotFoundError, ValueError, ImportError) as exc:
        print(exc, file=sys.stderr)
        return 2
    from svmix.experiments.protocol import load_run
    pc, env, _, _ = load_run(a.run, "final", 1, auto_reset=False)
    try:
        env.reset()
        start = np.array(env.kernel.x[0], float)
        road = env.kernel.road
        crossings = (float(road.major_conflict), float(road.minor_conflict))
    finally:
        env.close()
    res = compare(nat, sumo, start, loop, crossings, a.sigmas, a.floor)
    res.update(run=a.run.name, evals=evals, episodes=int(nat.shape[0]), loop_m=loop,
               crossings_m=crossings, sigmas=a.sigmas, floor_m=a.floor)
    print(f"{nat.shape[0]} episodes per backend, {a.steps} steps; mean over episodes of each "
          "vehicle's distance travelled, native minus SUMO")
    print("step  max|diff| m  vehicle  its spread m  median spread m")
    for s in res["steps"]:
        if s["step"] % 10 == 0 or s["step"] == (res["first_apart"] or {}).get("step"):
            print(f"{s['step']:4d}  {s['max_abs_diff_m']:10.3f}  {s['vehicle']:7d}  "
                  f"{s['spread_m']:11.3f}  {s['median_spread_m']:14.3f}"
                  + ("  apart" if s["apart"] else ""))
    f = res["first_apart"]
    print("first step apart: none" if f is None else
          f"first step apart: {f['step']}, vehicle {f['vehicle']}, {f['diff_m']:+.3f} m "
          f"(spread {f['spread_m']:.3f} m), at {f['position_m']:.1f} m on the loop, "
          f"{f['distance_to_crossing_m']:.1f} m from the crossing")
    if a.out:
        a.out.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
