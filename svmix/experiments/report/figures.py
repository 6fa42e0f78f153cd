"""The report's figures, each written as PNG and SVG (PNG to look at, SVG to print).

- curves_<scenario>: test U vs training episodes per method, mean across seeds of the
  per-seed test mean, band = +-1 std across seeds, IDM as a dashed line (paper Fig. 5/6):
  the IDM runs, else the IDM tests the learners' summaries record; said when there is none.
- box_<p|K|F>: SVMIX test U from the tests after 100, 110, ..., 200 episodes, one box per
  value of the hyperparameter with the other two at the study's defaults (paper Fig. 7).
- aggregate_<scenario>: IQM of the per-run final test U with a 95 % stratified-bootstrap CI
  (no CI for fewer than MIN_RUNS_FOR_CI runs: a bootstrap of 1 or 2 values means nothing).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .data import Run
from .tables import idm_reference, label, seed_value
from .stats import iqm, stratified_bootstrap_ci
from ... import paper

# The SGNN study: each parameter varied with the other two held at these values.
STUDY_DEFAULTS = {"p": paper.KEEP_PROB, "K": paper.ORDER, "F": paper.NUM_FILTERS}
STUDY_NAMES = {"p": "RES keep probability p", "K": "filter order K", "F": "filters F"}
BOX_EPISODES = tuple(range(100, 201, 10))
MIN_RUNS_FOR_CI = 3


def _plt():
    import matplotlib
    matplotlib.use("Agg")  # files only: no display on a server or in CI
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out: Path, stem: str) -> list[str]:
    paths = []
    for ext in ("png", "svg"):
        p = out / f"{stem}.{ext}"
        fig.savefig(p, dpi=120 if ext == "png" else None)
        paths.append(p.name)
    _plt().close(fig)
    return paths


def _suffix(reduced: str | None) -> str:
    # Wrapped: the note is long and a cut-off title would hide that the run is reduced.
    import textwrap
    return "\n" + textwrap.fill(f"[{reduced}]", 70) if reduced else ""


def curves(scenario: str, groups: dict[str, list[Run]], out: Path,
           reduced: str | None = None) -> list[str]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for variant, runs in groups.items():
        if variant.split("-", 1)[0] == "idm":
            continue
        eps = sorted({e for r in runs for e in r.evaluations})
        per_seed = np.array([[seed_value(r, e) if seed_value(r, e) is not None else np.nan
                              for e in eps] for r in runs], dtype=float)
        with np.errstate(all="ignore"):
            mean = np.nanmean(per_seed, axis=0)
            std = np.nanstd(per_seed, axis=0, ddof=1) if len(runs) > 1 else np.zeros_like(mean)
        std = np.nan_to_num(std)
        line, = ax.plot(eps, mean, label=f"{label(variant)} (n={len(runs)})", lw=1.6)
        ax.fill_between(eps, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    ref = idm_reference(groups)
    if ref is not None:
        ax.axhline(ref[0], color="k", ls="--", lw=1.2,
                   label=f"IDM baseline {ref[0]:.3f} ({ref[1]})")
    else:
        ax.plot([], [], " ", label="no IDM reference (no IDM runs, none in the summaries)")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("test utility U")
    ax.set_title(f"{scenario}: test U, line = mean across seeds, band = ±1 std across seeds "
                 f"(none for n = 1){_suffix(reduced)}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, f"curves_{scenario}")


def run_score(run: Run) -> float | None:
    """A run's score for the aggregate: mean test U at its last evaluation."""
    if not run.evaluations:
        return None
    return seed_value(run, run.evaluations[-1])


def aggregate_scores(groups: dict[str, list[Run]], reps: int = 2000, seed: int = 0
                     ) -> list[dict[str, Any]]:
    out = []
    for variant, runs in groups.items():
        scores = [s for s in (run_score(r) for r in runs) if s is not None]
        if not scores:
            continue
        point, lo, hi = stratified_bootstrap_ci([scores], iqm, reps=reps, seed=seed)
        if len(scores) < MIN_RUNS_FOR_CI:
            lo = hi = float("nan")
        out.append({"variant": variant, "label": label(variant), "n": len(scores),
                    "iqm": point, "lo": lo, "hi": hi})
    return out


def aggregate_plot(name: str, rows: list[dict[str, Any]], out: Path, xlabel: str,
                   reduced: str | None = None) -> list[str]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 0.5 * len(rows) + 1.6))
    y = np.arange(len(rows))[::-1]
    for yi, r in zip(y, rows):
        if math.isfinite(r["lo"]):
            ax.plot([r["lo"], r["hi"]], [yi, yi], lw=6, alpha=0.4, solid_capstyle="butt")
        ax.plot([r["iqm"]], [yi], "k|", ms=14)
    ax.set_yticks(y, [f"{r['label']} (n={r['n']})" + ("" if math.isfinite(r["lo"]) else
                                                      ", no CI")
                      for r in rows])
    ax.set_xlabel(xlabel)
    ax.set_title(f"{name}: IQM (tick), 95 % stratified-bootstrap CI (bar, n ≥ "
                 f"{MIN_RUNS_FOR_CI} only){_suffix(reduced)}", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, out, f"aggregate_{name}")


def study_groups(runs: list[Run], short: str) -> dict[Any, list[Run]]:
    """SVMIX runs that vary `short` (p, K or F) with the other study parameters at their
    defaults, keyed by the value of `short`; empty when fewer than two values exist."""
    by_val: dict[Any, list[Run]] = {}
    for r in runs:
        if r.algo != "svmix" or not r.metrics or not r.params:
            continue
        v = r.param(short)
        if v is None:
            continue
        others_ok = all(r.param(o) is None or _close(r.param(o), d)
                        for o, d in STUDY_DEFAULTS.items() if o != short)
        if others_ok:
            by_val.setdefault(v, []).append(r)
    return dict(sorted(by_val.items())) if len(by_val) >= 2 else {}


def _close(a: Any, b: Any) -> bool:
    try:
        return abs(float(a) - float(b)) < 1e-9
    except (TypeError, ValueError):
        return a == b


def box_values(runs: list[Run]) -> list[float]:
    """Every test U of these runs after 100, 110, ..., 200 training episodes."""
    return [m["utility"] for r in runs for m in r.metrics
            if m["episode"] in BOX_EPISODES and math.isfinite(m["utility"])]


def box_plot(short: str, groups: dict[Any, list[Run]], out: Path,
             reduced: str | None = None) -> list[str]:
    plt = _plt()
    vals = {v: box_values(rs) for v, rs in groups.items()}
    # A reduced study may stop before episode 100: fall back to all tests after training
    # started, and say so in the title.
    note = ""
    if not any(vals.values()):
        vals = {v: [m["utility"] for r in rs for m in r.metrics if m["episode"] > 0]
                for v, rs in groups.items()}
        note = " (all tests: runs end before episode 100)"
    fig, ax = plt.subplots(figsize=(6, 4))
    keys = list(vals)
    ax.boxplot([vals[k] or [np.nan] for k in keys])
    ax.set_xticks(range(1, len(keys) + 1), [f"{k}\n(n={len(groups[k])})" for k in keys])
    ax.set_xlabel(STUDY_NAMES.get(short, short))
    ax.set_ylabel("test utility U")
    fixed = ", ".join(f"{o}={d}" for o, d in STUDY_DEFAULTS.items() if o != short)
    ax.set_title(f"SVMIX, tests after 100–200 episodes{note}; {fixed}{_suffix(reduced)}",
                 fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, out, f"box_{short}")
