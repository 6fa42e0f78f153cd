"""Two per-scenario tables of the report: probability of improvement between each pair of
learning methods, and what each method's runs say about themselves in summary.json.

Probability of improvement (Agarwal et al. 2021, rliable / marl-eval): P(A > B) is the chance
that a run of A ends with a higher score than a run of B, ties counting 1/2; 0.5 means no
difference. Score = a run's final test U (mean of its test episodes at its last evaluation,
as in the aggregate table). The 95 % CI is a percentile bootstrap resampling runs within
each method; no CI when either method has fewer than MIN_RUNS_FOR_CI runs.
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Any

from .data import Run
from .figures import MIN_RUNS_FOR_CI, run_score
from .tables import fmt_ms, label, preset_of
from .stats import mean_std, probability_of_improvement_ci

# Methods that do not learn are a baseline line, not a contender.
NOT_LEARNING = ("idm",)

# The summary.json fields of the run-summary table: (key, header, digits).
SUMMARY_FIELDS = (("final_collision_rate", "collision rate (last test)", 3),
                  ("final_mean_speed", "mean speed m/s (last test)", 2),
                  ("comm_overhead_per_update", "communication per update", 1))


def final_scores(runs: list[Run]) -> list[float]:
    return [s for s in (run_score(r) for r in runs) if s is not None and math.isfinite(s)]


def pairwise_rows(groups: dict[str, list[Run]], reps: int = 2000, seed: int = 0
                  ) -> list[dict[str, Any]]:
    """One row per pair (A, B) of learning methods of the same preset, A before B in the
    report's method order: P(A > B) with its CI (nan bounds when a side has fewer than
    MIN_RUNS_FOR_CI runs)."""
    learners = [v for v in groups if v.split("-", 1)[0] not in NOT_LEARNING]
    rows = []
    for a, b in combinations(learners, 2):
        if preset_of(a) != preset_of(b):
            continue
        xa, xb = final_scores(groups[a]), final_scores(groups[b])
        if not xa or not xb:
            continue
        point, lo, hi = probability_of_improvement_ci(xa, xb, reps=reps, seed=seed)
        if min(len(xa), len(xb)) < MIN_RUNS_FOR_CI:
            lo = hi = float("nan")
        rows.append({"a": a, "b": b, "n_a": len(xa), "n_b": len(xb), "poi": point,
                     "lo": lo, "hi": hi})
    return rows


def md_pairwise_table(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return "(fewer than two learning methods with test results)"
    lines = ["| A | B | runs A / B | P(A > B) | 95 % CI | CI says |", "|---|---|---|---|---|---|"]
    for r in rows:
        if math.isfinite(r["lo"]):
            ci = f"[{r['lo']:.2f}, {r['hi']:.2f}]"
            says = ("A better" if r["lo"] > 0.5 else "B better" if r["hi"] < 0.5
                    else "no clear difference")
        else:
            ci, says = f"— (n < {MIN_RUNS_FOR_CI}: no CI)", "—"
        lines.append(f"| {label(r['a'])} | {label(r['b'])} | {r['n_a']} / {r['n_b']} | "
                     f"{r['poi']:.2f} | {ci} | {says} |")
    return "\n".join(lines)


def summary_rows(groups: dict[str, list[Run]]) -> list[dict[str, Any]]:
    """Per method: mean ± std across runs of each SUMMARY_FIELDS value its runs'
    summary.json records, and how many runs have no summary.json at all."""
    rows = []
    for variant, runs in groups.items():
        cells = {}
        for key, _, _ in SUMMARY_FIELDS:
            vals = [r.summary.get(key) for r in runs]
            cells[key] = mean_std([float(v) for v in vals if isinstance(v, (int, float))])
        rows.append({"variant": variant, "label": label(variant), "n": len(runs),
                     "no_summary": sum(1 for r in runs if not r.summary), "cells": cells})
    return rows


def md_summary_table(rows: list[dict[str, Any]]) -> str:
    head = " | ".join(h for _, h, _ in SUMMARY_FIELDS)
    lines = [f"| method | runs | {head} | runs without summary.json |",
             "|---|---|" + "---|" * len(SUMMARY_FIELDS) + "---|"]
    for r in rows:
        cells = []
        for key, _, digits in SUMMARY_FIELDS:
            m, s, n = r["cells"][key]
            cells.append("n/a" if n == 0 else fmt_ms(m, s, n, digits))
        lines.append(f"| {r['label']} | {r['n']} | " + " | ".join(cells)
                     + f" | {r['no_summary'] or '—'} |")
    return "\n".join(lines)
