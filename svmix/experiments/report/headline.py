"""The headline table of one scenario across presets: one row per method and runs dir, the
final test U (IQM over runs, 95 % stratified-bootstrap CI), the collided share of the late
tests, the mean speed of the last test, and the paper's value beside it.

    python -m svmix.experiments.report.headline RUNS/paper RUNS/tuned --label paper --label tuned

This makes the headline tables of the README and of docs/results. Only
finished runs (checkpoints/final.pt) count; a method a runs dir has no finished run of is
left out of that dir's rows.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ...registry import same_benchmark
from .paper_numbers import PAPER_TABLES, paper_family
from .data import Run, discover
from .tables import idm_reference, seed_value
from .stats import iqm, stratified_bootstrap_ci

__all__ = ["headline_rows", "markdown", "main"]

#: row order and display names (methods not listed follow, in name order)
METHODS = {"svmix": "SVMIX", "qmix": "QMIX", "mgan": "MGAN", "firl": "FIRL (v2v consensus)",
           "vdn": "VDN", "mappo": "MAPPO", "ippo": "IPPO", "sb3_ppo": "SB3 PPO (defaults)"}


def _final(run: Run, key: str) -> float:
    """The run's mean of `key` over the tests of its last evaluation."""
    return seed_value(run, max(m["episode"] for m in run.metrics), key)


def headline_rows(runs_dirs: Sequence[str | Path], labels: Sequence[str], scenario: str,
                  late: tuple[int, int] = (210, 300), reps: int = 2000) -> dict[str, Any]:
    """{"rows": [...], "idm": (U, source) or None} for `scenario`. A row: method, label, runs,
    iqm, lo, hi, collided (share of the tests at episodes late[0]..late[1]), speed (mean
    speed of the last test, mean over runs), paper (the paper's value at its last episode,
    for the `paper` label only)."""
    if len(labels) != len(runs_dirs):
        raise ValueError(f"{len(labels)} label(s) for {len(runs_dirs)} runs dir(s): give one "
                         "--label per runs dir")
    fam = paper_family(scenario)
    rows, groups_all = [], {}
    for root, label in zip(runs_dirs, labels):
        runs = [r for r in discover(root) if same_benchmark(r.scenario, scenario) and r.finished
                and r.metrics and r.variant == r.algo and r.algo != "idm"]
        by_algo: dict[str, list[Run]] = {}
        for r in runs:
            by_algo.setdefault(r.algo, []).append(r)
        groups_all.update({f"{label}/{a}": rs for a, rs in by_algo.items()})
        order = [a for a in METHODS if a in by_algo] + sorted(set(by_algo) - set(METHODS))
        for algo in order:
            rs = sorted(by_algo[algo], key=lambda r: (r.seed is None, r.seed))
            finals = [_final(r, "utility") for r in rs]
            point, lo, hi = stratified_bootstrap_ci([finals], iqm, reps=reps, seed=0)
            lat = [m["collided"] for r in rs for m in r.metrics
                   if late[0] <= m["episode"] <= late[1]]
            pap = (PAPER_TABLES.get(fam, {}).get(METHODS.get(algo, "").split(" ")[0])
                   if fam and label == "paper" else None)
            rows.append({"method": METHODS.get(algo, algo), "algo": algo, "label": label,
                         "runs": len(rs), "iqm": point, "lo": lo, "hi": hi,
                         "collided": float(np.mean(lat)) if lat else math.nan,
                         "speed": float(np.mean([_final(r, "mean_speed") for r in rs])),
                         "paper": pap[-1][0] if pap else None})
    return {"rows": rows, "idm": idm_reference(groups_all)}


def _u(x: float) -> str:
    return f"{x:.3f}".replace("-", "−")


def markdown(table: dict[str, Any], late: tuple[int, int] = (210, 300)) -> str:
    lines = [f"| method | preset | runs | final test U, IQM [95 % CI] | collided tests, episodes "
             f"{late[0]}–{late[1]} | mean speed, last test (m/s) | paper (last column) |",
             "|---|---|---:|---|---:|---:|---:|"]
    for r in table["rows"]:
        col = "–" if math.isnan(r["collided"]) else f"{100 * r['collided']:.1f} %"
        paper = "" if r["paper"] is None else f"{r['paper']:.3f}"
        lines.append(f"| {r['method']} | `{r['label']}` | {r['runs']} | {_u(r['iqm'])} "
                     f"[{_u(r['lo'])}, {_u(r['hi'])}] | {col} | {r['speed']:.2f} | {paper} |")
    if table["idm"] is not None:
        u, source = table["idm"]
        lines.append(f"| IDM baseline | — | | {_u(u)} ({source}) | | | |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs_dirs", nargs="+", help="runs dirs, one per preset")
    ap.add_argument("--label", action="append", default=None,
                    help="one per runs dir, in order (default: the folder names)")
    ap.add_argument("--scenario", action="append", default=None,
                    help="scenarios (default: figureeight1 and merge1)")
    a = ap.parse_args(argv)
    missing = [d for d in a.runs_dirs if not Path(d).is_dir()]
    if missing:
        ap.error(f"no such runs dir: {', '.join(missing)}")
    labels = a.label or [Path(d).name for d in a.runs_dirs]
    if len(labels) != len(a.runs_dirs):
        ap.error(f"{len(labels)} --label for {len(a.runs_dirs)} runs dirs: give one per dir")
    for sc in a.scenario or ["figureeight1", "merge1"]:
        table = headline_rows(a.runs_dirs, labels, sc)
        if table["rows"]:
            print(f"**{sc}**\n\n{markdown(table)}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
