"""`svmix baseline`: the paper's "optimal baseline" — every vehicle, RL ones included, driven
by IDM — run for a number of episodes and summarised as the utility U the learners are
compared against."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from .argtypes import DefaultsFormatter, field_overrides, nonnegative_int, positive_int


def _episodes(text: str) -> int:
    """--episodes: an integer >= 1, with the reason 0 is refused (train accepts 0)."""
    try:
        return positive_int(text)
    except argparse.ArgumentTypeError as exc:
        if text.strip() != "0":
            raise
        raise argparse.ArgumentTypeError(
            f"{exc}: the baseline trains nothing, so 0 episodes would measure nothing "
            "(svmix train --episodes 0 evaluates an untrained policy)") from None


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "baseline", formatter_class=DefaultsFormatter,
        help="IDM baseline (every vehicle human): utility U, speed, collisions",
        description="Run the IDM baseline (every vehicle driven by IDM, the paper's "
                    "'optimal baseline') and print U (mean ± std), mean speed and collisions.")
    p.add_argument("--scenario", default="figureeight1",
                   help="preset name (figureeight0/1/2, merge0/1/2); default figureeight1")
    p.add_argument("--episodes", type=_episodes, default=5,
                   help="episodes to run, at least 1 (default 5); unlike train, which "
                        "takes 0 (evaluate the untrained policy), the baseline has nothing "
                        "to do without an episode")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (default 0)")
    p.add_argument("--backend", choices=("native", "sumo"), default="native",
                   help="simulator (sumo needs svmix[sumo]; default native)")
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="MDP steps per episode (default: the scenario's L)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="a variant of the benchmark, e.g. --set rl_protected=false "
                        "(repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run_baseline(scenario: str, episodes: int = 5, seed: int | None = 0,
                 horizon: int | None = None, backend: str = "native",
                 scenario_overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run `episodes` IDM-baseline episodes side by side as one batched env and summarise.

    The episodes are the B envs of one VecEnv: they share the kernel's random stream, so
    each gets different driver noise, and together they cost about as much as one.
    """
    from ..envs.vec import make_vec_env

    if not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes={episodes!r} is invalid: must be an integer >= 1")
    overrides = dict(scenario_overrides or {})
    if horizon is not None:
        if horizon <= 0:
            raise ValueError(f"horizon={horizon!r} is invalid: must be an integer >= 1")
        overrides["horizon_steps"] = int(horizon)
    # auto_reset off: an env that ends (collision) must not start a second episode that
    # would then be counted into the first one's inserted/exited totals.
    env = make_vec_env(scenario, num_envs=episodes, seed=seed, auto_reset=False,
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
        speed_sum = np.zeros(B)
        penalty_sum = np.zeros(B)
        waiting_end = np.zeros(B, np.int64)
        running = np.ones(B, bool)
        while running.any():
            _, _, _, term, trunc, info = env.step(None)
            # Envs already finished keep stepping with the batch; their numbers are frozen.
            inserted += np.where(running, info["inserted"], 0)
            exited += np.where(running, info["exited"], 0)
            speed_sum += np.where(running & ~term, info["reward_terms"]["speed"], 0.0)
            penalty_sum += np.where(running & ~term, info["reward_terms"]["headway_penalty"],
                                    0.0)
            waiting_end = np.where(running, info["waiting"], waiting_end)
            done = running & (term | trunc)
            utility[done] = info["episode_utility"][done]
            mean_speed[done] = info["episode_mean_speed"][done]
            final_speed[done] = info["mean_speed"][done]
            length[done] = info["episode_length"][done]
            collided |= done & term
            running &= ~done
    finally:
        env.close()

    from ..registry import label
    sc = env.scenario
    result: dict[str, Any] = {
        "scenario": label(sc),
        "policy": "idm",
        "episodes": B,
        "seed": seed,
        "scenario_overrides": dict(scenario_overrides or {}),
        "horizon_steps": sc.horizon_steps,
        "dt_s": sc.dt_s,
        "utility_mean": float(np.mean(utility)),
        "utility_std": float(np.std(utility)),
        "utility": utility.tolist(),
        # U's two terms, each summed over the episode and divided by L as U is
        "speed_term_mean": float(np.mean(speed_sum / sc.horizon_steps)),
        "headway_penalty_mean": float(np.mean(penalty_sum / sc.horizon_steps)),
        "reward": sc.reward,
        # Flow's evaluation metric: the mean speed of the vehicles present, over the rollout
        "mean_speed_mps": float(np.mean(mean_speed)),
        "final_mean_speed_mps": float(np.mean(final_speed)),
        "episode_length_mean": float(np.mean(length)),
        "collisions": int(collided.sum()),
        "collision_rate": float(collided.mean()),
    }
    if hasattr(k, "on_ramp"):  # merge: inflow bookkeeping
        result["inserted_mean"] = float(np.mean(inserted))
        result["exited_mean"] = float(np.mean(exited))
        result["waiting_end_mean"] = float(np.mean(waiting_end))
    return result


def format_result(r: dict[str, Any]) -> str:
    lines = [
        f"IDM baseline on {r['scenario']}: {r['episodes']} episodes x {r['horizon_steps']} steps "
        f"(dt {r['dt_s']} s), seed {r['seed']}",
        f"  utility U        {r['utility_mean']:.4f} ± {r['utility_std']:.4f} (speed term "
        f"{r['speed_term_mean']:.4f}, headway penalty {r['headway_penalty_mean']:.4f}; "
        f"{r['reward']} reward)",
        f"  mean speed       {r['mean_speed_mps']:.2f} m/s (Flow's metric: the episode "
        "average); "
        f"{r['final_mean_speed_mps']:.2f} m/s at the end",
        f"  collisions       {r['collisions']}/{r['episodes']} episodes "
        f"(rate {r['collision_rate']:.2f})",
    ]
    if "inserted_mean" in r:
        lines.append(f"  inserted/exited  {r['inserted_mean']:.1f} / {r['exited_mean']:.1f} "
                     f"vehicles per episode; {r['waiting_end_mean']:.1f} waiting at the end")
    return "\n".join(lines)


def run(args) -> int:
    from .common import emit
    from ..backends import check_backend
    from ..registry import check_variants, get_scenario, resolve
    overrides = field_overrides(args.set)
    check_variants(args.scenario, overrides)
    get_scenario(args.scenario, **overrides)  # every check before the progress line
    check_backend(args.backend)
    print(f"svmix baseline: running {args.episodes} episode(s) of {resolve(args.scenario)} ...",
          file=sys.stderr)
    r = run_baseline(args.scenario, args.episodes, args.seed, args.horizon, args.backend,
                     overrides)
    emit(r, args.json, format_result(r))
    return 0
