"""The protocol's learning curves in m/s beside Flow's benchmark table for the same benchmark.

The paper's protocol reports U; Flow's table reports the mean speed of the vehicles in the
network. Every protocol test records that speed too (``metrics.csv``: ``mean_speed``), so
both can be drawn on one axis: for each method of a ``svmix reproduce`` runs folder, the
median over seeds of its test speed (and the band between the lowest and highest seed)
against training env steps, on a log axis; each algorithm of the Flow table as a point at
its budget; the human (IDM) speed as a line.

    python benchmarks/speed_vs_flow_table.py RUNS/fe1-v1-tuned-1500ep --benchmark figureeight1 \\
        --table docs/results/flow-table/table.csv --out speed_vs_flow_table.png

Prints the numbers it plots at the last evaluation (median and range per method) and the
table's rows, so the figure can be checked against them.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np


def method_curves(runs_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    """{method: {"env_steps": (E,), "speed": (S, E)}} over the seeds that reached the method's
    last evaluation; a run's env steps at an evaluation come from its train.csv."""
    scen = [d for d in sorted(runs_dir.iterdir()) if d.is_dir() and not d.name.startswith("_")]
    if len(scen) != 1:
        raise SystemExit(f"{runs_dir}: expected one scenario folder (the reproduce layout "
                         f"SCENARIO/METHOD/seedN), found {[d.name for d in scen] or 'none'}")
    out: dict[str, dict[str, np.ndarray]] = {}
    for method in sorted(d for d in scen[0].iterdir() if d.is_dir()):
        per_seed = []
        for run in sorted(method.glob("seed*")):
            if not (run / "metrics.csv").is_file():
                continue
            steps_at = {0: 0}
            if (run / "train.csv").is_file():
                for r in csv.DictReader(open(run / "train.csv")):
                    steps_at[int(r["episode"])] = int(r["env_steps"])
            speeds: dict[int, list[float]] = {}
            for r in csv.DictReader(open(run / "metrics.csv")):
                speeds.setdefault(int(r["episode"]), []).append(float(r["mean_speed"]))
            per_seed.append({ep: (steps_at.get(ep), float(np.mean(v))) for ep, v in speeds.items()})
        if not per_seed:
            continue
        # the longest run's evaluations, over the seeds that reached all of them (a run still
        # training is left out rather than cutting every curve short)
        common = sorted(max((set(s) for s in per_seed), key=len))
        per_seed = [s for s in per_seed if set(common) <= set(s)]
        if method.name == "idm":  # no training: its tests are its speed at every budget
            out["idm"] = {"env_steps": np.array([]),
                          "speed": np.array([[s[e][1] for e in common] for s in per_seed])}
            continue
        learners = [s for s in per_seed if all(s[e][0] is not None for e in common)]
        if not learners:
            continue
        steps = np.median([[s[e][0] for e in common] for s in learners], axis=0)
        out[method.name] = {"env_steps": steps,
                            "speed": np.array([[s[e][1] for e in common] for s in learners])}
    if not out:
        raise SystemExit(f"{runs_dir}: no run with a metrics.csv")
    return out


def table_rows(table: Path, benchmark: str) -> list[dict[str, str]]:
    if not table.is_file():
        raise SystemExit(f"--table {table}: no such file (docs/results/flow-table/table.csv)")
    rows = [r for r in csv.DictReader(open(table)) if r["benchmark"] == benchmark]
    if not rows:
        raise SystemExit(f"--table {table} has no row for benchmark {benchmark!r}")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs_dir", type=Path)
    p.add_argument("--benchmark", required=True, help="Flow-table benchmark, e.g. figureeight1")
    p.add_argument("--table", type=Path, default=Path("docs/results/flow-table/table.csv"))
    p.add_argument("--out", type=Path, default=Path("speed_vs_flow_table.png"))
    args = p.parse_args(argv)
    if not args.runs_dir.is_dir():
        raise SystemExit(f"{args.runs_dir}: no such runs folder")
    curves = method_curves(args.runs_dir)
    rows = table_rows(args.table, args.benchmark)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    if "idm" not in curves:  # no IDM runs here: the table's own human episodes give the line
        human = float(np.median([float(r["human_mean_speed"]) for r in rows]))
        ax.axhline(human, color="k", ls=":", lw=1, label="human (IDM), Flow table's episodes")
    print("| method | seeds | env steps at the last test | test speed, median (range) m/s |")
    print("|---|---:|---:|---|")
    for name, c in curves.items():
        sp = c["speed"]
        if name == "idm":
            ax.axhline(float(np.median(sp)), color="k", ls="--", lw=1, label="human (IDM), protocol tests")
            print(f"| idm | {len(sp)} | – | {np.median(sp):.2f} |")
            continue
        x, keep = c["env_steps"], c["env_steps"] > 0  # the untrained test (0 steps) has no log x
        ax.plot(x[keep], np.median(sp[:, keep], axis=0), label=name)
        ax.fill_between(x[keep], sp[:, keep].min(axis=0), sp[:, keep].max(axis=0), alpha=0.15)
        last = sp[:, -1]
        print(f"| {name} | {len(sp)} | {int(c['env_steps'][-1]):,} | "
              f"{np.median(last):.2f} ({last.min():.2f}–{last.max():.2f}) |")
    print("\n| Flow table | seeds | env steps | speed (m/s) | human |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        ax.scatter([float(r["env_steps"])], [float(r["mean_speed"])], marker="*", s=120, zorder=5,
                   label=f"{r['algo'].upper()} (Flow table, {r['seeds']} seeds)")
        print(f"| {r['algo']} | {r['seeds']} | {int(float(r['env_steps'])):,} | "
              f"{float(r['mean_speed']):.2f} | {float(r['human_mean_speed']):.2f} |")
    ax.set_xscale("log")
    ax.set_xlabel("training env steps")
    ax.set_ylabel("mean speed of the vehicles in the network (m/s)")
    ax.set_title(f"{args.benchmark}: the paper's protocol against Flow's table")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
