"""Where the wall time of one population job goes: env, acting, update, tests, checkpoints.

    OMP_NUM_THREADS=1 python benchmarks/profile_population.py --scenario figureeight1 \\
        --algo svmix --seeds 10 --episodes 300

trains one population exactly as ``svmix sweep`` / ``svmix population`` would (the paper's
protocol, ``paper`` preset unless --preset, one run folder per member under a temporary
runs dir unless --runs-dir) with timers wrapped around the pieces of the loop, and prints
each piece's share of the job's wall time:

- env (training): the members' env steps and resets inside training rounds;
- acting (training): the batched policy forward and the noise draws;
- update: the PPO updates (every epoch, every member);
- round bookkeeping: the rest of the training rounds (buffers, segments, Python);
- tests: the deterministic test episodes (their env steps and acting together);
- checkpoints: run folders' CSVs and checkpoint files;
- setup and the rest: building envs and learners, folders, summaries, curves.

The timers are perf_counter pairs around whole calls (no tracing profiler, whose overhead
would inflate the Python-heavy parts); nested pieces are subtracted from their parents.
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import torch

from svmix.algos.population import PopulationLearner
from svmix.algos.presets import resolve
from svmix.envs.vec import VecEnv
from svmix.experiments import population as pop
from svmix.experiments.protocol import ProtocolConfig

PIECES = ("env (training)", "acting (training)", "update", "round bookkeeping", "tests",
          "checkpoints", "setup and the rest")


class Timers:
    """Wall seconds per piece; ``phase`` tells env and acting calls inside tests apart."""

    def __init__(self) -> None:
        self.s: dict[str, float] = defaultdict(float)
        self.phase = "training"

    def wrap(self, owner, name: str, piece, phase: str | None = None) -> None:
        fn = getattr(owner, name)

        def timed(*a, **k):
            if phase is not None:
                before, self.phase = self.phase, phase
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.s[piece() if callable(piece) else piece] += time.perf_counter() - t
                if phase is not None:
                    self.phase = before

        setattr(owner, name, timed)


@contextlib.contextmanager
def instrumented(timers: Timers):
    """The timers wrapped around the loop's pieces, unwrapped afterwards."""
    patched = [(VecEnv, "step"), (VecEnv, "reset"), (PopulationLearner, "act"),
               (PopulationLearner, "update"), (pop, "population_round"),
               (pop, "population_evaluate"), (pop._Member, "checkpoint")]
    saved = [(owner, name, getattr(owner, name)) for owner, name in patched]
    t = timers
    for name in ("step", "reset"):
        t.wrap(VecEnv, name, lambda: f"env ({t.phase})")
    t.wrap(PopulationLearner, "act", lambda: f"acting ({t.phase})")
    t.wrap(PopulationLearner, "update", "update")
    t.wrap(pop, "population_round", "round total")
    t.wrap(pop, "population_evaluate", "tests total", phase="tests")
    t.wrap(pop._Member, "checkpoint", "checkpoints")
    try:
        yield
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)


def shares(s: dict[str, float], wall: float) -> dict[str, float]:
    """Each piece's seconds, nested pieces subtracted from their parents."""
    out = {
        "env (training)": s["env (training)"],
        "acting (training)": s["acting (training)"],
        "update": s["update"],
        "round bookkeeping": s["round total"] - s["env (training)"] - s["acting (training)"]
        - s["update"],
        "tests": s["tests total"],
        "checkpoints": s["checkpoints"],
    }
    out["setup and the rest"] = wall - sum(out.values())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="figureeight1")
    ap.add_argument("--algo", default="svmix")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--seeds", type=int, default=10, help="members: seeds 0..S-1")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--runs-dir", default=None, help="default: a temporary folder")
    a = ap.parse_args()
    if a.seeds < 1 or a.episodes < 1:
        ap.error("--seeds and --episodes must be >= 1")
    torch.set_num_threads(1)
    timers = Timers()
    with tempfile.TemporaryDirectory() as tmp:
        runs_dir = Path(a.runs_dir or tmp)
        specs = [pop.MemberSpec(ProtocolConfig(scenario=a.scenario, algo=a.algo, seed=s,
                                               episodes=a.episodes),
                                resolve(a.preset, a.algo), runs_dir) for s in range(a.seeds)]
        with instrumented(timers):
            t0 = time.perf_counter()
            pop.train_population(specs, progress=False)
            wall = time.perf_counter() - t0
    parts = shares(timers.s, wall)
    print(f"{a.algo} on {a.scenario}, {a.seeds} members x {a.episodes} episodes, "
          f"`{a.preset}` preset, one thread: {wall:.1f} s wall")
    print("| piece | s | share |")
    print("|---|---:|---:|")
    for k in PIECES:
        print(f"| {k} | {parts[k]:.1f} | {parts[k] / wall:.1%} |")


if __name__ == "__main__":
    main()
