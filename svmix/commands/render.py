"""`svmix render`: an episode as an animated GIF or a still PNG (see svmix.render)."""

from __future__ import annotations

import argparse
import sys
import time

from .argtypes import DefaultsFormatter, nonnegative_int, positive_int


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "render", formatter_class=DefaultsFormatter,
        help="draw an episode: road and vehicles (RL red, observed humans blue)",
        description="Simulate one episode and draw it. The output's extension picks the "
                    "format: .gif animates the episode, .png is a still of the last step. "
                    "With --run, the run's trained policy drives its RL vehicles (mean "
                    "actions) on a test episode of the run's scenario.")
    p.add_argument("--scenario", default="figureeight1",
                   help="preset name (ignored with --run: the run's own)")
    p.add_argument("--run", default=None, metavar="DIR",
                   help="run folder: draw its trained policy (instead of --policy)")
    p.add_argument("--checkpoint", choices=("final", "latest"), default="final",
                   help="with --run: which checkpoint")
    p.add_argument("--out", required=True, help="output file, .gif or .png")
    p.add_argument("--steps", type=nonnegative_int, default=None,
                   help="MDP steps to simulate (default: the horizon L)")
    p.add_argument("--seed", type=nonnegative_int, default=None,
                   help="random seed (default 0; with --run: the test traffic `svmix eval` "
                        "uses)")
    p.add_argument("--policy", default="idm", choices=("idm", "zero", "random"),
                   help="RL vehicles: idm (all vehicles human, the baseline), zero "
                        "(acceleration 0), random (uniform in the action bounds)")
    p.add_argument("--fps", type=positive_int, default=10, help="GIF frames per second")
    p.add_argument("--every", type=positive_int, default=None,
                   help="draw every K-th step into the GIF (default: about 150 frames)")
    p.add_argument("--dpi", type=positive_int, default=80, help="pixels per inch")
    p.add_argument("--backend", choices=("native", "sumo"), default=None,
                   help="simulator (sumo needs svmix[sumo]; default native, or the run's)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..backends import check_backend
    from .common import emit
    from ..envs.record import render_episode
    from ..render import check_out
    from ..registry import get_scenario
    check_out(args.out)  # every check before the progress line and the simulation
    env, policy, scenario, seed = None, args.policy, args.scenario, args.seed
    if args.run:
        import torch

        from ..experiments import protocol
        torch.set_num_threads(1)
        pc, env, learner, _ = protocol.load_run(args.run, args.checkpoint, 1, args.backend,
                                                auto_reset=False)  # draw the end, not a reset
        scenario = pc.scenario
        seed = protocol.eval_seed(pc.seed, 10_000) if seed is None else seed

        def trained(obs):
            return learner.act(obs, deterministic=True)[0]
        trained.__name__ = f"trained ({pc.algo}, {args.checkpoint}.pt)"
        policy = trained
    else:
        get_scenario(scenario)
        check_backend(args.backend or "native")
        seed = 0 if seed is None else seed
    t0 = time.perf_counter()
    print(f"svmix render: {scenario} -> {args.out} ...", file=sys.stderr)
    r = render_episode(scenario, args.out, steps=args.steps, seed=seed, policy=policy,
                       fps=args.fps, every=args.every, dpi=args.dpi,
                       backend=args.backend or "native", env=env)
    r["scenario"] = scenario
    r["seconds"] = round(time.perf_counter() - t0, 2)
    text = (f"wrote {r['out']}: {r['frames']} frame(s) {r['width']}x{r['height']}, "
            f"{r['steps']} steps ({r['final_time_s']:.1f} s simulated), policy {r['policy']}, "
            f"final mean speed {r['final_mean_speed_mps']:.2f} m/s"
            + (", COLLISION" if r["collided"] else "") + f" [{r['seconds']} s]")
    emit(r, args.json, text)
    return 0
