"""A table of training runs grouped by variant: IQM test U over a window of evaluations with a
bootstrap CI, the collided share of those test episodes, wall time and learner diagnostics.

    python -m svmix.experiments.report.ablation RUNS_DIR [RUNS_DIR ...] --from 50 --to 100

Each run folder (``.../<variant>/seed<k>/`` with metrics.csv, train.csv, summary.json) is
one seed of its variant (the folder name above ``seed<k>``; a sweep's variant folder such as
``qmix-preset=paper+minibatches=4``). The score sample of a variant is every test episode
whose evaluation falls in [from, to] training episodes, all seeds pooled; the 95 % CI is a
percentile bootstrap that resamples test episodes within each seed (stratified), so it
shows the test-to-test spread given these seeds, not the spread a new seed would add. Per
seed means are printed alongside so the seed spread is visible too.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from collections import defaultdict
from pathlib import Path

import numpy as np

from .stats import iqm, stratified_bootstrap_ci

__all__ = ["collect", "table_rows", "markdown"]


def _read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _run_folders(root: Path) -> list[Path]:
    """Every folder under root that holds a metrics.csv. Symlinked folders are followed
    (pathlib's rglob does not follow them on Python 3.11), so a results folder can link the
    base runs in instead of copying them."""
    found = [root] if (root / "metrics.csv").is_file() else []
    for here, _dirs, files in os.walk(root, followlinks=True):
        if "metrics.csv" in files and Path(here) != root:
            found.append(Path(here))
    return sorted(found)


def collect(roots: list[Path]) -> dict[str, list[Path]]:
    """variant -> run folders (sorted by seed), from every metrics.csv under the roots."""
    out: dict[str, list[Path]] = defaultdict(list)
    for root in roots:
        for run in _run_folders(Path(root)):
            # <root>/<scenario>/<variant>/seed<k>, or a sweep's hyperparameter cell
            # <root>/variants/<variant>/<scenario>/<algo>/seed<k>
            parents = run.parents
            in_cell = len(parents) > 3 and parents[3].name == "variants"
            out[parents[2].name if in_cell else parents[0].name].append(run)
    return dict(out)


def _seed(run: Path) -> str:
    return run.name


def table_rows(groups: dict[str, list[Path]], lo: int, hi: int, reps: int = 2000) -> list[dict]:
    rows = []
    for variant, runs in sorted(groups.items()):
        per_seed, collided, seeds, walls, diag = [], [], [], [], defaultdict(list)
        for run in runs:
            m = [r for r in _read(run / "metrics.csv") if lo <= int(r["episode"]) <= hi]
            if not m or max(int(r["episode"]) for r in m) < hi:
                continue  # unfinished: not in the table
            per_seed.append(np.array([float(r["utility"]) for r in m]))
            collided += [int(r["collided"]) for r in m]
            seeds.append(_seed(run))
            s = json.loads((run / "summary.json").read_text()) if (run / "summary.json").is_file() else {}
            walls.append(s.get("wall_s") if s.get("episodes_trained") == hi else None)
            t = [r for r in _read(run / "train.csv") if int(r["episode"]) <= hi]
            for k in ("approx_kl", "clip_fraction", "action_spread", "explained_variance"):
                vals = [float(r[k]) for r in t if r.get(k) not in (None, "", "nan")]
                if vals:
                    diag[k].append(float(np.mean(vals)))
        if not per_seed:
            continue
        point, ci_lo, ci_hi = stratified_bootstrap_ci(per_seed, iqm, reps=reps, seed=0)
        rows.append({"variant": variant, "seeds": seeds, "iqm": point, "lo": ci_lo, "hi": ci_hi,
                     "seed_means": [float(x.mean()) for x in per_seed],
                     "n_tests": int(sum(x.size for x in per_seed)),
                     "collided_rate": float(np.mean(collided)),
                     "wall_s": walls,
                     **{k: float(np.mean(v)) for k, v in diag.items()}})
    return rows


def markdown(rows: list[dict], lo: int, hi: int) -> str:
    head = (f"| variant | seeds | IQM test U (ep {lo}-{hi}) | 95 % CI | per-seed mean U | "
            "collided tests | wall s per run | approx KL | clip frac | action spread | "
            "expl. var |\n|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    fmt = lambda v, f: "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, f)  # noqa: E731
    for r in rows:
        walls = ", ".join("n/a" if w is None else f"{w:.0f}" for w in r["wall_s"])
        lines.append(
            f"| {r['variant']} | {len(r['seeds'])} | {r['iqm']:.3f} | [{r['lo']:.3f}, "
            f"{r['hi']:.3f}] | {' / '.join(f'{x:.3f}' for x in r['seed_means'])} | "
            f"{100 * r['collided_rate']:.0f} % of {r['n_tests']} | {walls} | "
            f"{fmt(r.get('approx_kl'), '.1e')} | {fmt(r.get('clip_fraction'), '.3f')} | "
            f"{fmt(r.get('action_spread'), '.3f')} | {fmt(r.get('explained_variance'), '.2f')} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("roots", nargs="+", type=Path)
    p.add_argument("--from", dest="lo", type=int, default=50)
    p.add_argument("--to", dest="hi", type=int, default=100)
    p.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    a = p.parse_args(argv)
    rows = table_rows(collect(a.roots), a.lo, a.hi)
    print(markdown(rows, a.lo, a.hi))
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
