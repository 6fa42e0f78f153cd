"""The report's numbers and their Markdown tables.

Table protocol: for each run (seed) take the mean test utility U of the test
episodes after e training episodes; a cell is the mean +- sample std (ddof=1) of those per-seed
means across seeds. Best mean per column in bold, among the learners (IDM is the baseline
line, not a contender).
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

import numpy as np

from .paper_numbers import PAPER_EPISODES, PAPER_OVERHEAD, PAPER_TABLES, paper_family
from .data import Run
from .stats import mean_std

VALUE_DECOMPOSITION = ("svmix", "qmix", "mgan", "vdn")
METHOD_ORDER = ("svmix", "qmix", "mgan", "vdn", "firl", "ippo", "mappo", "sb3_ppo", "idm")
#: methods trained by another library under svmix's protocol, and how tables name them
EXTERNAL_LABELS = {"sb3_ppo": "SB3 PPO"}


def label(variant: str) -> str:
    """'svmix' -> 'SVMIX'; 'svmix-keep_prob=0.5' -> 'SVMIX (keep_prob=0.5)'."""
    if "-" in variant:
        algo, rest = variant.split("-", 1)
        return f"{label(algo)} ({rest.replace('+', ', ')})"
    return EXTERNAL_LABELS.get(variant, variant.upper())


def variant_params(variant: str) -> dict[str, str]:
    """'svmix-keep_prob=0.5+preset=tuned' -> {'keep_prob': '0.5', 'preset': 'tuned'}."""
    _, _, rest = variant.partition("-")
    return dict(kv.split("=", 1) for kv in rest.split("+") if "=" in kv)


def preset_of(variant: str) -> str:
    """The learner preset a run folder name carries ('qmix-preset=tuned'); 'paper', the
    default, is never written into a name."""
    return variant_params(variant).get("preset", "paper")


def is_plain(variant: str) -> bool:
    """A method as such: no hyperparameter but, at most, its preset (a sweep with
    --preset tuned names its cells qmix-preset=tuned; they are still the method)."""
    return not (set(variant_params(variant)) - {"preset"}) and (
        "-" not in variant or bool(variant_params(variant)))


def method_sort_key(variant: str) -> tuple:
    algo = variant.split("-", 1)[0]
    rank = METHOD_ORDER.index(algo) if algo in METHOD_ORDER else len(METHOD_ORDER)
    return (rank, variant)


def group_runs(runs: Iterable[Run]) -> dict[str, dict[str, list[Run]]]:
    """{scenario: {variant: [runs with test results, by seed]}}."""
    out: dict[str, dict[str, list[Run]]] = {}
    for r in runs:
        if r.metrics:
            out.setdefault(r.scenario, {}).setdefault(r.variant, []).append(r)
    return {s: dict(sorted(v.items(), key=lambda kv: method_sort_key(kv[0])))
            for s, v in sorted(out.items())}


def rows_at(run: Run, episode: int) -> list[dict[str, float]]:
    """The test rows of the evaluation after exactly `episode` training episodes. Exact on
    purpose: a column must not quietly borrow a later evaluation (with B > 1 envs the
    evaluation points shift, and table_episodes then picks the points that exist)."""
    return [m for m in run.metrics if m["episode"] == episode]


def seed_value(run: Run, episode: int, key: str = "utility") -> float | None:
    vals = [m[key] for m in rows_at(run, episode) if math.isfinite(m[key])]
    return float(np.mean(vals)) if vals else None


def table_episodes(runs: Iterable[Run]) -> list[int]:
    """The paper's columns (30..210) that the runs evaluated at; if none (runs shorter than
    30 episodes, or another test interval) the evaluation points they have (at most 7)."""
    evals = sorted({e for r in runs for e in r.evaluations})
    if not evals:
        return []
    cols = [e for e in PAPER_EPISODES if e in evals]
    if cols:
        return cols
    pos = [e for e in evals if e > 0] or evals
    if len(pos) > 7:
        pos = [pos[int(round(i))] for i in np.linspace(0, len(pos) - 1, 7)]
    return pos


def utility_rows(groups: dict[str, list[Run]], episodes: Sequence[int]) -> list[dict[str, Any]]:
    rows = []
    for variant, runs in groups.items():
        cells = {}
        for e in episodes:
            cells[e] = mean_std([seed_value(r, e) for r in runs])
        rows.append({"variant": variant, "label": label(variant), "n": len(runs),
                     "cells": cells})
    return rows


def fmt_ms(mean: float, std: float, n: int, digits: int = 3) -> str:
    if n == 0 or not math.isfinite(mean):
        return "—"
    if not math.isfinite(std):
        return f"{mean:.{digits}f} (n=1)"
    return f"{mean:.{digits}f}±{std:.{digits}f}"


def md_utility_table(rows: list[dict[str, Any]], episodes: Sequence[int],
                     scenario: str | None = None, with_paper: bool = True) -> str:
    """Our rows (best per column in bold), each paper method's row in italics under ours."""
    best = {}
    for e in episodes:
        means = [r["cells"][e][0] for r in rows
                 if not r["variant"].startswith("idm") and math.isfinite(r["cells"][e][0])]
        best[e] = max(means) if means else None
    fam = paper_family(scenario) if (scenario and with_paper) else None
    paper = PAPER_TABLES.get(fam, {}) if fam else {}
    head = "| method | seeds | " + " | ".join(str(e) for e in episodes) + " |"
    lines = [head, "|---|---|" + "---|" * len(episodes)]
    shown = set()
    for r in rows:
        cells = []
        for e in episodes:
            m, s, n = r["cells"][e]
            txt = fmt_ms(m, s, n)
            if best[e] is not None and n and m == best[e] and not r["variant"].startswith("idm"):
                txt = f"**{txt}**"
            cells.append(txt)
        lines.append(f"| {r['label']} | {r['n']} | " + " | ".join(cells) + " |")
        if r["label"] in paper:
            lines.append(_paper_row(r["label"], paper[r["label"]], episodes))
            shown.add(r["label"])
    for meth, vals in paper.items():  # paper methods we have no runs of, still shown
        if meth not in shown:
            lines.append(_paper_row(meth, vals, episodes))
    return "\n".join(lines)


def _paper_row(meth: str, vals: list[tuple[float, float]], episodes: Sequence[int]) -> str:
    by_e = dict(zip(PAPER_EPISODES, vals))
    cells = [f"*{by_e[e][0]:.3f}±{by_e[e][1]:.3f}*" if e in by_e else "—" for e in episodes]
    return f"| *{meth} (paper)* | — | " + " | ".join(cells) + " |"


def safety_rows(groups: dict[str, list[Run]]) -> list[dict[str, Any]]:
    """Collision rate and mean speed per method: at each run's last evaluation (mean +- std
    across seeds) and over all its test episodes after training started."""
    rows = []
    for variant, runs in groups.items():
        fin_c, fin_v, all_c, all_v = [], [], [], []
        for r in runs:
            last = r.evaluations[-1]
            fin = [m for m in r.metrics if m["episode"] == last]
            after = [m for m in r.metrics if m["episode"] > 0] or r.metrics
            fin_c.append(_mean(m["collided"] for m in fin))
            fin_v.append(_mean(m["mean_speed"] for m in fin))
            all_c.append(_mean(m["collided"] for m in after))
            all_v.append(_mean(m["mean_speed"] for m in after))
        rows.append({"variant": variant, "label": label(variant), "n": len(runs),
                     "final_collision": mean_std(fin_c), "final_speed": mean_std(fin_v),
                     "all_collision": mean_std(all_c), "all_speed": mean_std(all_v)})
    return rows


#: the last test's columns beside U: its two reward terms (each summed and divided by L, as U
#: is), and on the merge the vehicles that left the network and those still waiting to enter
TERM_KEYS = ("speed_term", "headway_penalty", "exited", "waiting_end")


def term_rows(groups: dict[str, list[Run]]) -> list[dict[str, Any]]:
    """Per method, at each run's last evaluation: U, its speed term and headway penalty,
    exits and waiting vehicles (mean +- std across seeds); runs that predate these columns
    give nan."""
    rows = []
    for variant, runs in groups.items():
        vals: dict[str, list[float]] = {k: [] for k in ("utility", *TERM_KEYS)}
        for r in runs:
            last = r.evaluations[-1]
            fin = [m for m in r.metrics if m["episode"] == last]
            for k in vals:
                vals[k].append(_mean(m.get(k, float("nan")) for m in fin))
        rows.append({"variant": variant, "label": label(variant), "n": len(runs),
                     **{k: mean_std([x for x in v if math.isfinite(x)]) for k, v in vals.items()}})
    return rows


def md_term_table(rows: list[dict[str, Any]], merge: bool) -> str:
    head = "| method | seeds | U | speed term | headway penalty |"
    sep = "|---|---|---|---|---|"
    if merge:
        head += " vehicles out | waiting at the end |"
        sep += "---|---|"
    lines = [head, sep]
    for r in rows:
        line = (f"| {r['label']} | {r['n']} | {fmt_ms(*r['utility'])} | "
                f"{fmt_ms(*r['speed_term'])} | {fmt_ms(*r['headway_penalty'])} |")
        if merge:
            line += f" {fmt_ms(*r['exited'], digits=1)} | {fmt_ms(*r['waiting_end'], digits=1)} |"
        lines.append(line)
    return "\n".join(lines)


def _mean(vals: Iterable[float]) -> float:
    v = [x for x in vals if math.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def md_safety_table(rows: list[dict[str, Any]]) -> str:
    lines = ["| method | seeds | collision rate (last test) | mean speed m/s (last test) | "
             "collision rate (all tests) | mean speed m/s (all tests) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['n']} | {fmt_ms(*r['final_collision'])} | "
                     f"{fmt_ms(*r['final_speed'], digits=2)} | {fmt_ms(*r['all_collision'])} | "
                     f"{fmt_ms(*r['all_speed'], digits=2)} |")
    return "\n".join(lines)


def idm_baseline(groups: dict[str, list[Run]]) -> tuple[float, float, int] | None:
    """IDM's test U: per seed the mean over all its tests (it does not learn), then
    mean +- std across seeds."""
    runs = [r for v, rs in groups.items() if v.split("-", 1)[0] == "idm" and is_plain(v)
            for r in rs]
    if not runs:
        return None
    return mean_std([_mean(m["utility"] for m in r.metrics) for r in runs])


def idm_reference(groups: dict[str, list[Run]]) -> tuple[float, str] | None:
    """(U, where it comes from) of the IDM line the curves draw: the IDM runs if there are
    any, else the IDM tests every learning run records in its summary.json (the same test
    traffic as its first and last evaluations); None if neither exists."""
    idm = idm_baseline(groups)
    if idm is not None and math.isfinite(idm[0]):
        return idm[0], f"IDM runs, {idm[2]} seed(s)"
    vals = [(r.summary.get("idm_reference") or {}).get("utility_mean")
            for rs in groups.values() for r in rs]
    vals = [float(v) for v in vals if v is not None and math.isfinite(float(v))]
    if vals:
        return float(np.mean(vals)), (f"IDM on the learners' own test traffic, mean of "
                                      f"{len(vals)} run(s)")
    return None


def _first(d: dict[str, Any], *keys: str) -> Any:
    for k in keys:
        if isinstance(d, dict) and d.get(k) is not None:
            return d[k]
    return None


def overhead_row(variant: str, runs: list[Run]) -> dict[str, Any]:
    """Communication per update from a run's config.yaml / summary.json; 'n/a' where the
    numbers it needs are not recorded."""
    algo = variant.split("-", 1)[0]
    r = runs[0]
    cfg, summ = r.config, r.summary
    learner = cfg.get("learner") or {}
    firl_cfg = cfg.get("firl") or learner
    n = _first(cfg.get("env") or {}, "num_agents", "n_agents") or _first(cfg, "num_agents")
    row: dict[str, Any] = {"variant": variant, "label": label(variant), "N": n,
                           "N_epoch": None, "N_batch": None, "N_para": None, "tau": None,
                           "formula": "—", "overhead": None}
    if algo == "ippo":  # independent learners exchange nothing
        row.update(formula="none", N_epoch="—", N_batch="—", N_para="—", tau="—", overhead=0.0)
    elif algo in (*VALUE_DECOMPOSITION, "mappo"):
        # MAPPO's central critic sends every agent its advantage per sample and epoch: the
        # same count as value decomposition.
        row.update(formula="N·N_epoch·N_batch", N_para="—", tau="—",
                   N_epoch=_first(learner, "epochs", "n_epochs", "ppo_epochs"),
                   N_batch=_first(learner, "batch_size", "n_batch"))
        if None not in (n, row["N_epoch"], row["N_batch"]):
            row["overhead"] = float(n) * float(row["N_epoch"]) * float(row["N_batch"])
    elif algo == "firl":
        counts = summ.get("parameter_counts") or {}
        row.update(formula="N·N_para/τ", N_epoch="—", N_batch="—",
                   N_para=_first(summ, "n_para", "N_para") or _first(
                       firl_cfg, "n_para") or _first(counts, "agent_total"),
                   tau=_first(firl_cfg, "tau", "consensus_every", "sync_every")
                   or _first(summ, "tau"))
        if summ.get("comm_counted"):  # FIRL over a graph: what its agents actually sent
            row.update(formula=summ.get("comm_overhead_formula", row["formula"]),
                       overhead=float(summ["comm_overhead_per_update"]))
        elif None not in (n, row["N_para"], row["tau"]) and float(row["tau"]) > 0:
            row["overhead"] = float(n) * float(row["N_para"]) / float(row["tau"])
    if row["overhead"] is None and summ.get("comm_overhead_per_update") is not None:
        row["overhead"] = float(summ["comm_overhead_per_update"])  # the trainer's own count
    return row


def md_overhead_table(groups: dict[str, list[Run]]) -> str:
    rows = [overhead_row(v, rs) for v, rs in groups.items()
            if v.split("-", 1)[0] in (*VALUE_DECOMPOSITION, "firl", "mappo", "ippo")
            and is_plain(v)]
    firl = next((r["overhead"] for r in rows if r["variant"].split("-", 1)[0] == "firl"),
                None)
    algo = lambda row: row["variant"].split("-", 1)[0]
    na = lambda v: "n/a" if v is None else (f"{v:g}" if isinstance(v, (int, float)) else str(v))
    lines = ["| method | formula | N | N_epoch | N_batch | N_para | τ | per update | vs FIRL | "
             "paper |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        vs = (f"{100 * (r['overhead'] - firl) / firl:+.2f} %"
              if firl and r["overhead"] is not None and algo(r) != "firl" else "—")
        paper = (PAPER_OVERHEAD["FIRL"] if algo(r) == "firl"
                 else PAPER_OVERHEAD["value decomposition"]
                 if algo(r) in VALUE_DECOMPOSITION else None)
        ov = "n/a" if r["overhead"] is None else f"{r['overhead']:,.1f}"
        lines.append(f"| {r['label']} | {_cell(r['formula'])} | {na(r['N'])} | {na(r['N_epoch'])} | "
                     f"{na(r['N_batch'])} | {na(r['N_para'])} | {na(r['tau'])} | {ov} | {vs} | "
                     f"{'—' if paper is None else format(paper, ',.1f')} |")
    if not rows:
        return "(no value-decomposition or FIRL runs)"
    return "\n".join(lines)


def _cell(text) -> str:
    """A markdown table cell: '|' inside it (as in 2|E_t|) would end the cell."""
    return str(text).replace("|", "\\|")
