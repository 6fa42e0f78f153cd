"""`svmix bench`: env-steps/s of the full MDP for several batch sizes (see svmix.bench)."""

from __future__ import annotations
from .argtypes import DefaultsFormatter


def _csv(kind):
    def parse(text: str):
        items = [t.strip() for t in text.split(",") if t.strip()]
        try:
            return [kind(t) for t in items]
        except ValueError:
            import argparse
            raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of "
                                             f"{kind.__name__}") from None
    return parse


def add_parser(subparsers) -> None:
    from ..bench import DEFAULT_BATCHES, DEFAULT_SCENARIOS
    p = subparsers.add_parser(
        "bench", formatter_class=DefaultsFormatter,
        help="env-steps/s of the full MDP (dynamics + observations + reward)",
        description="Time VecEnv.step with zero actions for each scenario and batch size; "
                    "prints the median env-steps/s of the repeats, warm-up excluded.")
    p.add_argument("--scenarios", type=_csv(str), default=list(DEFAULT_SCENARIOS),
                   help="comma-separated presets (default figureeight1,merge1)")
    p.add_argument("--batch", type=_csv(int), default=list(DEFAULT_BATCHES),
                   help="comma-separated batch sizes B (default 1,64,1024)")
    p.add_argument("--steps", type=int, default=100, help="timed steps per repeat (default 100)")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats; the median is "
                   "reported (default 3)")
    p.add_argument("--warmup", type=int, default=50, help="untimed steps first (default 50)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", default="native", choices=("native", "sumo", "both"),
                   help="simulator backend (default native)")
    p.add_argument("--markdown", action="store_true", help="print the table as markdown")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..bench import format_table, run_bench
    from .common import emit
    r = run_bench(args.scenarios, args.batch, steps=args.steps, repeats=args.repeats,
                  warmup=args.warmup, seed=args.seed, backend=args.backend, progress=True)
    emit(r, args.json, format_table(r, markdown=args.markdown))
    return 0
