"""`svmix render`: an episode as an animated GIF or a still PNG (see svmix.render)."""

from __future__ import annotations

import sys
import time


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "render", help="draw an episode: road and vehicles (RL red, observed humans blue)",
        description="Simulate one episode and draw it. The output's extension picks the "
                    "format: .gif animates the episode, .png is a still of the last step.")
    p.add_argument("--scenario", default="figureeight1", help="preset name (default "
                   "figureeight1)")
    p.add_argument("--out", required=True, help="output file, .gif or .png")
    p.add_argument("--steps", type=int, default=None,
                   help="MDP steps to simulate (default: the horizon L)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--policy", default="idm", choices=("idm", "zero", "random"),
                   help="RL vehicles: idm (all vehicles human, the baseline), zero "
                        "(acceleration 0), random (uniform in the action bounds)")
    p.add_argument("--fps", type=int, default=10, help="GIF frames per second (default 10)")
    p.add_argument("--every", type=int, default=None,
                   help="draw every K-th step into the GIF (default: about 150 frames)")
    p.add_argument("--dpi", type=int, default=80, help="pixels per inch (default 80)")
    p.add_argument("--backend", choices=("native", "sumo"), default="native",
                   help="simulator (sumo needs svmix[sumo]; default native)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..cli import emit
    from ..render import render_episode
    t0 = time.perf_counter()
    print(f"svmix render: {args.scenario} -> {args.out} ...", file=sys.stderr)
    r = render_episode(args.scenario, args.out, steps=args.steps, seed=args.seed,
                       policy=args.policy, fps=args.fps, every=args.every, dpi=args.dpi,
                       backend=args.backend)
    r["scenario"] = args.scenario
    r["seconds"] = round(time.perf_counter() - t0, 2)
    text = (f"wrote {r['out']}: {r['frames']} frame(s) {r['width']}x{r['height']}, "
            f"{r['steps']} steps ({r['final_time_s']:.1f} s simulated), policy {r['policy']}, "
            f"final mean speed {r['final_mean_speed_mps']:.2f} m/s"
            + (", COLLISION" if r["collided"] else "") + f" [{r['seconds']} s]")
    emit(r, args.json, text)
    return 0
