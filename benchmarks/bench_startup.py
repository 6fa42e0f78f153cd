"""Start-up cost of svmix, a git revision against the working tree, side by side.

    python benchmarks/bench_startup.py [--before 0212464] [--rounds 7]

Each round runs, for the old tree and then the new one, each in a fresh process (wall time
from spawn to exit, measured here): `svmix --help`, `svmix train --help`,
`python -c "import svmix"`, and a tiny `svmix train` (svmix, figureeight1, 1 episode of
50 steps, into a temporary runs folder), timed to the end of its first learner update and
to its exit. The table gives the median over rounds and the ratio. The old revision is
unpacked with `git archive` into a temporary folder; both trees are put first on PYTHONPATH
and run by this interpreter (the same venv), from an empty working directory.

Then, in this process, the per-step cost of the optimiser on the parameters of the default
svmix learner: svmix's FusedAdam, torch's Adam(fused=True) (the earlier choice) and
Adam(foreach=True); and what importing torch._dynamo costs on top of torch.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SVMIX = Path(sys.executable).with_name("svmix")  # the console script of this venv

# Times the first learner update of a tiny run (the same hook works on both trees: VDPPO is
# svmix's learner in both), then runs the ordinary command.
_FIRST_UPDATE = r"""
import sys, time
from svmix.algos import vd_ppo
_update = vd_ppo.VDPPO.update
def update(self, seg):
    out = _update(self, seg)
    if not getattr(vd_ppo, "_first_done", False):
        vd_ppo._first_done = True
        print("FIRST_UPDATE_END", time.time(), file=sys.stderr, flush=True)
    return out
vd_ppo.VDPPO.update = update
from svmix.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _tiny_train(runs: Path) -> list[str]:
    return ["train", "--episodes", "1", "--horizon", "50", "--test-episodes", "1",
            "--runs-dir", str(runs), "--no-progress", "--no-tensorboard", "--overwrite"]


def _timed(cmd: list[str], tree: Path, cwd: Path) -> tuple[float, float | None]:
    """(wall s to exit, wall s to the first update's end or None)."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    t0 = time.time()
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.time() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:3])} failed in {tree}:\n{r.stderr[-2000:]}")
    first = [float(line.split()[1]) for line in r.stderr.splitlines()
             if line.startswith("FIRST_UPDATE_END")]
    return wall, (first[0] - t0 if first else None)


def startup_table(before: str, rounds: int) -> list[dict]:
    cases = {
        "svmix --help": lambda runs: [str(SVMIX), "--help"],
        "svmix train --help": lambda runs: [str(SVMIX), "train", "--help"],
        'python -c "import svmix"': lambda runs: [sys.executable, "-c", "import svmix"],
        "tiny svmix train, to its first update": None,  # filled from the run below
        "tiny svmix train, to exit": lambda runs: [sys.executable, "-c", _FIRST_UPDATE,
                                                   *_tiny_train(runs)],
    }
    times = {name: ([], []) for name in cases}
    with tempfile.TemporaryDirectory() as tmp:
        old, cwd = Path(tmp) / "old", Path(tmp) / "cwd"
        old.mkdir()
        cwd.mkdir()
        archive = subprocess.run(["git", "archive", before], cwd=ROOT, check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        trees = (old, ROOT)
        # one untimed pass each: numba's cache and the OS file cache warm for both trees
        for tree in trees:
            _timed(cases["tiny svmix train, to exit"](Path(tmp) / "runs"), tree, cwd)
        for r in range(rounds):
            for name, make in cases.items():
                if make is None:
                    continue
                for i, tree in enumerate(trees):
                    wall, first = _timed(make(Path(tmp) / f"runs{i}"), tree, cwd)
                    times[name][i].append(wall)
                    if first is not None:
                        times["tiny svmix train, to its first update"][i].append(first)
            print(f"round {r + 1}/{rounds} done", file=sys.stderr)
    rows = []
    for name, (o, n) in times.items():
        mo, mn = statistics.median(o), statistics.median(n)
        rows.append({"case": name, "before_s": mo, "after_s": mn, "ratio": mo / mn,
                     "n": (len(o), len(n))})
    return rows


def optimiser_step_us(repeats: int = 5, steps: int = 2000) -> dict:
    import torch
    from svmix.algos.adam import FusedAdam
    from svmix.algos.registry import LearnerConfig
    from svmix.experiments import protocol
    torch.set_num_threads(1)
    pc = protocol.ProtocolConfig()  # svmix on figureeight1, the paper preset
    lrn = protocol.build_policy(pc, LearnerConfig(), protocol.build_env(pc, 1, seed=0))
    groups = {"actor": list(lrn.actor.parameters()), "value": list(lrn.value_params)}
    makers = {"FusedAdam (svmix)": lambda ps: FusedAdam(ps, lr=1e-3),
              "torch Adam(fused=True)": lambda ps: torch.optim.Adam(ps, lr=1e-3, fused=True),
              "torch Adam(foreach=True)": lambda ps: torch.optim.Adam(ps, lr=1e-3,
                                                                      foreach=True)}
    out = {}
    for gname, params in groups.items():
        for p in params:
            p.grad = torch.randn_like(p)
        res = {k: [] for k in makers}
        for _ in range(repeats):
            for k, make in makers.items():
                opt = make(params)
                for _ in range(50):
                    opt.step()
                t = time.perf_counter()
                for _ in range(steps):
                    opt.step()
                res[k].append((time.perf_counter() - t) / steps * 1e6)
        out[gname] = {"tensors": len(params),
                      "numbers": sum(p.numel() for p in params),
                      **{k: statistics.median(v) for k, v in res.items()}}
    return out


def dynamo_import_s(rounds: int) -> dict:
    def wall(code: str) -> float:
        t = time.time()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        return time.time() - t
    a, b = [], []
    for _ in range(rounds):
        a.append(wall("import torch"))
        b.append(wall("import torch, torch._dynamo"))
    return {"import torch": statistics.median(a),
            "import torch, torch._dynamo": statistics.median(b)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="0212464", help="the older revision (default 0212464)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = startup_table(a.before, a.rounds)
    opt = optimiser_step_us()
    dyn = dynamo_import_s(a.rounds)
    if a.json:
        print(json.dumps({"startup": rows, "optimiser_step_us": opt, "dynamo": dyn}))
        return
    print(f"| wall time, median of {a.rounds} | {a.before} | working tree | ratio |")
    print("|---|---:|---:|---:|")
    for r in rows:
        print(f"| {r['case']} | {r['before_s']:.2f} s | {r['after_s']:.2f} s | "
              f"{r['ratio']:.1f}x |")
    print()
    print("| optimiser step, µs (median) | " + " | ".join(next(iter(opt.values()))) + " |")
    print("|---|" + "---:|" * len(next(iter(opt.values()))))
    for g, d in opt.items():
        print(f"| {g} | " + " | ".join(f"{v:,.1f}" if isinstance(v, float) else f"{v:,}"
                                      for v in d.values()) + " |")
    print()
    for k, v in dyn.items():
        print(f"{k}: {v:.2f} s (median of {a.rounds})")


if __name__ == "__main__":
    main()
