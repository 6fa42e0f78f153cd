"""`svmix baseline`: the paper's "optimal baseline" — every vehicle, RL ones included, driven
by IDM — run for a number of episodes and summarised as the utility U the learners are
compared against."""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from .argtypes import DefaultsFormatter, field_overrides, nonnegative_int, positive_int


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "baseline", formatter_class=DefaultsFormatter,
        help="IDM baseline (every vehicle human): utility U, speed, collisions",
        description="Run the IDM baseline (every vehicle driven by IDM, the paper's "
                    "'optimal baseline') and print U (mean ± std), mean speed and collisions.")
    p.add_argument("--scenario", default="figureeight1",
                   help="preset name (figureeight0/1/2, merge0/1/2); default figureeight1")
    p.add_argument("--episodes", type=positive_int, default=5,
                   help="episodes to run (default 5)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (default 0)")
    p.add_argument("--backend", choices=("native", "sumo"), default="native",
                   help="simulator (sumo needs svmix[sumo]; default native)")
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="MDP steps per episode (default: the scenario's L)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a scenario field, e.g. --set rl_protected=false (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run_baseline(scenario: str, episodes: int = 5, seed: int | None = 0,
                 horizon: int | None = None, backend: str = "native",
                 scenario_overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run `episodes` IDM-baseline episodes side by side as one batched env and summarise.

    The episodes are the B envs of one VecEnv: they share the kernel's random stream, so
    each gets different driver noise, and together they cost about as much as one.
    """
    import svmix

    if not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes={episodes!r} is invalid: must be an integer >= 1")
    overrides = dict(scenario_overrides or {})
    if horizon is not None:
        if horizon <= 0:
            raise ValueError(f"horizon={horizon!r} is invalid: must be an integer >= 1")
        overrides["horizon_steps"] = int(horizon)
    # auto_reset off: an env that ends (collision) must not start a second episode that
    # would then be counted into the first one's inserted/exited totals.
    env = svmix.make_vec_env(scenario, num_envs=episodes, seed=seed, auto_reset=False,
                             backend=backend,
                             **overrides)
    try:
        env.reset(seed)
        k = env.kernel
        B = episodes
        utility = np.full(B, np.nan)
        mean_speed = np.full(B, np.nan)
        final_speed = np.full(B, np.nan)
        length = np.zeros(B, np.int64)
        collided = np.zeros(B, bool)
        # Vehicles placed at reset (figure eight: all of them; merge: those due at t = 0).
        inserted = k.alive.sum(axis=1).astype(np.int64)
        exited = np.zeros(B, np.int64)
        running = np.ones(B, bool)
        while running.any():
            _, _, _, term, trunc, info = env.step(None)
            # Envs already finished keep stepping with the batch; their numbers are frozen.
            inserted += np.where(running, info["inserted"], 0)
            exited += np.where(running, info["exited"], 0)
            done = running & (term | trunc)
            utility[done] = info["episode_utility"][done]
            mean_speed[done] = info["episode_mean_speed"][done]
            final_speed[done] = info["mean_speed"][done]
            length[done] = info["episode_length"][done]
            collided |= done & term
            running &= ~done
    finally:
        env.close()

    sc = env.scenario
    result: dict[str, Any] = {
        "scenario": scenario if isinstance(scenario, str) else type(scenario).__name__,
        "policy": "idm",
        "episodes": B,
        "seed": seed,
        "scenario_overrides": dict(scenario_overrides or {}),
        "horizon_steps": sc.horizon_steps,
        "dt_s": sc.dt_s,
        "utility_mean": float(np.mean(utility)),
        "utility_std": float(np.std(utility)),
        "utility": utility.tolist(),
        "mean_speed_mps": float(np.mean(mean_speed)),
        "final_mean_speed_mps": float(np.mean(final_speed)),
        "episode_length_mean": float(np.mean(length)),
        "collisions": int(collided.sum()),
        "collision_rate": float(collided.mean()),
    }
    if hasattr(k, "on_ramp"):  # merge: inflow bookkeeping
        result["inserted_mean"] = float(np.mean(inserted))
        result["exited_mean"] = float(np.mean(exited))
    return result


def format_result(r: dict[str, Any]) -> str:
    lines = [
        f"IDM baseline on {r['scenario']}: {r['episodes']} episodes x {r['horizon_steps']} steps "
        f"(dt {r['dt_s']} s), seed {r['seed']}",
        f"  utility U        {r['utility_mean']:.4f} ± {r['utility_std']:.4f}",
        f"  mean speed       {r['mean_speed_mps']:.2f} m/s (episode average); "
        f"{r['final_mean_speed_mps']:.2f} m/s at the end",
        f"  collisions       {r['collisions']}/{r['episodes']} episodes "
        f"(rate {r['collision_rate']:.2f})",
    ]
    if "inserted_mean" in r:
        lines.append(f"  inserted/exited  {r['inserted_mean']:.1f} / {r['exited_mean']:.1f} "
                     "vehicles per episode")
    return "\n".join(lines)


def run(args) -> int:
    from .common import emit
    from ..backends import check_backend
    from ..scenarios import get_scenario
    overrides = field_overrides(args.set)
    get_scenario(args.scenario, **overrides)  # every check before the progress line
    check_backend(args.backend)
    print(f"svmix baseline: running {args.episodes} episode(s) of {args.scenario} ...",
          file=sys.stderr)
    r = run_baseline(args.scenario, args.episodes, args.seed, args.horizon, args.backend,
                     overrides)
    emit(r, args.json, format_result(r))
    return 0
