"""The paper's claims, one row each, with the figure from our runs that decides it and a
verdict by fixed rules. The rules (also printed under the table):

Runs used: complete runs only (final checkpoint, every evaluation; see report_data); the
row says how many incomplete ones it left out. A run's *final score* is its mean test U at
its last evaluation (as in the aggregate table). Bootstrap CIs are 95 % percentile
intervals resampling runs within each method / setting (seeded: the same runs give the
same table). A comparison needs at least MIN_RUNS_FOR_CI (3) complete runs per side,
otherwise it is *inconclusive*; with no complete runs of a side at all it is *not run*,
naming what is missing.

- **better** ("SVMIX outperforms X"): P(SVMIX > X) of final scores (ties 1/2).
  Confirmed if its CI lies above 0.5, refuted if below 0.5, inconclusive otherwise.
- **faster** ("converges faster"): episodes to threshold. T = U0 + 0.9·(U1 − U0), with U0
  the untrained test U (evaluation 0, both methods' runs pooled) and U1 the lower of the two
  methods' IQMs of final scores: 90 % of the way to a level both reach. A run's figure is
  the first evaluation after training started at which its mean test U ≥ T; a run that
  never gets there ranks behind every run that does. P(SVMIX sooner) = P(E_SVMIX < E_X),
  ties 1/2, with the same CI rule as *better* (T is held fixed in the resamples).
  Inconclusive if U1 ≤ U0 (no learning to time).
- **spread** ("smaller training variance"): std across seeds (ddof=1) of final scores,
  std(SVMIX) − std(X) with its CI. Confirmed if the CI lies below 0, refuted if above 0.
- **overhead** (a saving of communication vs FIRL): saving = 1 − SVMIX/FIRL per update,
  from each run's summary.json (comm_overhead_per_update; else from its config). These
  are counts, not samples: over every SVMIX-run / FIRL-run pair the saving spans
  [min, max]. Confirmed if the whole span lies in the claim's band (12.13 % ± 1 point for
  the paper's Table; > 0 for "still superior"), refuted if it lies wholly outside the
  band, inconclusive if it straddles an edge.
- **study** ("p / K / F changes the result"): one score per run, its mean test U after
  100, 110, …, 200 episodes (paper Fig. 7); settings with fewer than 3 runs left out.
  Kruskal–Wallis H across settings with a permutation p-value. Confirmed if p < 0.05;
  refuted if p ≥ 0.05 *and* the CI's upper end of the largest IQM gap between settings is
  below EQUIVALENCE_MARGIN (0.02 U: the settings are practically equal); inconclusive
  otherwise (no significant difference is not evidence of none).

Several runs dirs (e.g. one per preset) give one figure/verdict column pair each; a dir
that holds runs of several presets (folders named <algo>-preset=tuned) gives one per preset,
so that no comparison mixes presets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ...registry import same_benchmark
from .compare import final_scores
from .data import Run
from .figures import BOX_EPISODES, MIN_RUNS_FOR_CI, study_groups
from .tables import is_plain, label, overhead_row, preset_of, seed_value
from .stats import (iqm, kruskal_wallis_permutation, probability_of_improvement_ci,
                    std_difference_ci)

CONFIRMED, REFUTED, INCONCLUSIVE, NOT_RUN = "confirmed", "refuted", "inconclusive", "not run"
ALPHA = 0.05
EQUIVALENCE_MARGIN = 0.02
CONVERGE_FRACTION = 0.9
STUDY_VALUES = {"p": (0.1, 0.3, 0.5, 0.7, 0.9), "K": (2, 3, 4, 5, 6),
                "F": (16, 32, 48, 64, 80)}

F8, MERGE = "figureeight1", "merge1"
_OUTPERFORMS = ("SVMIX outperforms the other algorithms as it converges faster with a "
                "smaller training variance")


@dataclass(frozen=True)
class Claim:
    kind: str                      # better | faster | spread | overhead | study
    scenario: str
    text: str                      # what is tested, in a few words
    quote: str                     # the paper's sentence (short)
    other: str | None = None       # the method SVMIX is compared with
    param: str | None = None       # study: p, K or F
    band: tuple[float, float] | None = None   # overhead: saving in % the claim allows
    #: overhead: "measured", what each learner sent as it ran (FIRL: its consensus messages
    #: over the graph it ran on); "paper", the paper's accounting: FIRL's N*N_para/tau
    #: parameters uploaded to one central agent, whatever graph the run used
    accounting: str = "measured"


def paper_claims() -> list[Claim]:
    out: list[Claim] = []
    for o in ("qmix", "mgan", "firl"):
        out.append(Claim("better", F8, f"SVMIX > {o.upper()}", _OUTPERFORMS, other=o))
    for o in ("qmix", "mgan", "firl"):
        out.append(Claim("faster", F8, f"SVMIX converges faster than {o.upper()}",
                         _OUTPERFORMS, other=o))
    for o in ("qmix", "mgan", "firl"):
        out.append(Claim("spread", F8, f"SVMIX has a smaller spread than {o.upper()}",
                         _OUTPERFORMS, other=o))
    merge_q = "SVMIX outperforms QMIX with higher utility and lower variance"
    out.append(Claim("better", MERGE, "SVMIX > QMIX", merge_q, other="qmix"))
    out.append(Claim("spread", MERGE, "SVMIX has a smaller spread than QMIX", merge_q,
                     other="qmix"))
    quote12 = "SVMIX reduces 12.13% of the communication overheads compared to FIRL"
    out.append(Claim("overhead", F8, "SVMIX sends 12.13 % less than FIRL (the paper's "
                     "accounting: FIRL's N·N_para/τ uploads to a central agent)", quote12,
                     other="firl", band=(11.13, 13.13), accounting="paper"))
    out.append(Claim("overhead", F8, "SVMIX sends 12.13 % less than FIRL (measured: FIRL's "
                     "consensus messages as run)", quote12, other="firl", band=(11.13, 13.13)))
    quote13 = "SVMIX still superiors in terms of communication overheads"
    out.append(Claim("overhead", MERGE, "SVMIX sends less than FIRL (the paper's accounting)",
                     quote13, other="firl", band=(0.0, 100.0), accounting="paper"))
    out.append(Claim("overhead", MERGE, "SVMIX sends less than FIRL (measured)", quote13,
                     other="firl", band=(0.0, 100.0)))
    quotes = {"p": "Obviously, the result of p=0.5 is the most unstable as there are many "
                   "outliers.",
              "K": "the variance of the system utility also becomes greater as K grows",
              "F": "As F increases, SVMIX generally gives better performance"}
    for short, q in quotes.items():
        out.append(Claim("study", F8, f"{short} changes SVMIX's test U (Fig. 7)", q,
                         param=short))
    return out


@dataclass
class Outcome:
    verdict: str
    figure: str


def columns_for(runs: list[Run], name: str, reps: int = 2000, seed: int = 0
                ) -> list[tuple[str, list[tuple[Claim, Outcome]]]]:
    """The claims columns of one runs dir: one, labelled `name`, or one per learner preset
    when the dir holds several (a comparison never mixes presets)."""
    presets = sorted({preset_of(r.variant) for r in runs if r.algo != "idm"}) or ["paper"]
    if len(presets) == 1:
        return [(name, evaluate_all(runs, reps, seed))]
    return [(f"{name}, preset {p}", evaluate_all(
        [r for r in runs if preset_of(r.variant) == p or r.algo == "idm"], reps, seed))
        for p in presets]


def evaluate_all(runs: list[Run], reps: int = 2000, seed: int = 0,
                 claims: Sequence[Claim] | None = None) -> list[tuple[Claim, Outcome]]:
    return [(c, evaluate(c, runs, reps, seed)) for c in (claims or paper_claims())]


def evaluate(claim: Claim, runs: list[Run], reps: int = 2000, seed: int = 0) -> Outcome:
    scen = [r for r in runs if same_benchmark(r.scenario, claim.scenario)]
    versions = sorted({r.scenario for r in scen})
    if len(versions) > 1:
        raise ValueError(f"runs of several versions of {claim.scenario} ({', '.join(versions)})"
                         ": give each version its own runs dir")
    if claim.kind == "study":
        return _study(claim, scen, reps, seed)
    a, a_out = _complete(scen, "svmix")
    b, b_out = _complete(scen, claim.other or "")
    missing = [f"no complete {label(v)} runs on {claim.scenario}" + (f" ({k} incomplete)"
                                                                     if k else "")
               for v, rs, k in (("svmix", a, a_out), (claim.other or "", b, b_out)) if not rs]
    if missing:
        return Outcome(NOT_RUN, "missing: " + "; ".join(missing))
    left = _left_out({"svmix": a_out, claim.other or "": b_out})
    judge: Callable[..., Outcome] = {"better": _better, "faster": _faster,
                                     "spread": _spread, "overhead": _overhead}[claim.kind]
    o = judge(claim, a, b, reps, seed)
    return Outcome(o.verdict, o.figure + left)


def _complete(runs: list[Run], algo: str) -> tuple[list[Run], int]:
    """The method's runs (its preset in the name allowed, no other hyperparameter): the
    complete ones, and how many others there are."""
    rs = [r for r in runs if r.algo == algo and is_plain(r.variant)]
    ok = [r for r in rs if r.exists and r.metrics and not r.problems()]
    return ok, len(rs) - len(ok)


def _left_out(counts: dict[str, int]) -> str:
    named = [f"{label(v)} {k}" for v, k in counts.items() if k]
    return f"; incomplete runs left out: {', '.join(named)}" if named else ""


def _ci_rule(lo: float, hi: float, line: float, above_confirms: bool = True) -> str:
    if lo > line:
        return CONFIRMED if above_confirms else REFUTED
    if hi < line:
        return REFUTED if above_confirms else CONFIRMED
    return INCONCLUSIVE


def _too_few(na: int, nb: int) -> str | None:
    if min(na, nb) < MIN_RUNS_FOR_CI:
        return f"; fewer than {MIN_RUNS_FOR_CI} runs a side: no CI"
    return None


def _better(claim: Claim, a: list[Run], b: list[Run], reps: int, seed: int) -> Outcome:
    xa, xb = final_scores(a), final_scores(b)
    p, lo, hi = probability_of_improvement_ci(xa, xb, reps=reps, seed=seed)
    fig = (f"P(SVMIX > {label(claim.other)}) = {p:.2f}"
           + ("" if _too_few(len(xa), len(xb)) else f" [{lo:.2f}, {hi:.2f}]")
           + f"; final-U IQM {iqm(xa):.3f} vs {iqm(xb):.3f}; {len(xa)} vs {len(xb)} runs")
    if _too_few(len(xa), len(xb)):
        return Outcome(INCONCLUSIVE, fig + _too_few(len(xa), len(xb)))
    return Outcome(_ci_rule(lo, hi, 0.5), fig)


def _spread(claim: Claim, a: list[Run], b: list[Run], reps: int, seed: int) -> Outcome:
    xa, xb = final_scores(a), final_scores(b)
    d, lo, hi = std_difference_ci(xa, xb, reps=reps, seed=seed)
    sd = lambda x: f"{np.std(x, ddof=1):.3f}" if len(x) > 1 else "— (1 run)"
    fig = f"std of final U across seeds {sd(xa)} vs {sd(xb)} ({len(xa)} vs {len(xb)} runs)"
    if _too_few(len(xa), len(xb)):
        return Outcome(INCONCLUSIVE, fig + _too_few(len(xa), len(xb)))
    return Outcome(_ci_rule(lo, hi, 0.0, above_confirms=False),
                   fig + f"; difference {d:+.3f} [{lo:+.3f}, {hi:+.3f}]")


def episodes_to_threshold(run: Run, threshold: float) -> int | None:
    """The first evaluation after training started whose mean test U reaches threshold;
    None if the run never gets there."""
    for e in run.evaluations:
        v = seed_value(run, e)
        if e > 0 and v is not None and v >= threshold:
            return e
    return None


def _faster(claim: Claim, a: list[Run], b: list[Run], reps: int, seed: int) -> Outcome:
    starts = [seed_value(r, r.evaluations[0]) for r in a + b]
    u0 = float(np.mean([s for s in starts if s is not None and math.isfinite(s)]))
    u1 = min(iqm(final_scores(a)), iqm(final_scores(b)))
    if not u1 > u0:
        return Outcome(INCONCLUSIVE, f"no learning to time: final IQM {u1:.3f} ≤ untrained "
                                     f"U {u0:.3f}")
    t = u0 + CONVERGE_FRACTION * (u1 - u0)
    never = 1 + max(e for r in a + b for e in r.evaluations)
    ea = [episodes_to_threshold(r, t) for r in a]
    eb = [episodes_to_threshold(r, t) for r in b]
    # Negated: P(-E_a > -E_b) is P(SVMIX gets there sooner); never = later than any run.
    na = [-(e if e is not None else never) for e in ea]
    nb = [-(e if e is not None else never) for e in eb]
    p, lo, hi = probability_of_improvement_ci(na, nb, reps=reps, seed=seed)
    fig = (f"threshold U ≥ {t:.3f}; median episodes to it {_median_eps(ea)} vs "
           f"{_median_eps(eb)} (never: {ea.count(None)}/{len(ea)} vs "
           f"{eb.count(None)}/{len(eb)}); P(SVMIX sooner) = {p:.2f}")
    if _too_few(len(a), len(b)):
        return Outcome(INCONCLUSIVE, fig + _too_few(len(a), len(b)))
    return Outcome(_ci_rule(lo, hi, 0.5), fig + f" [{lo:.2f}, {hi:.2f}]")


def _median_eps(eps: list[int | None]) -> str:
    """Median with 'never' counted as later than every run that got there."""
    key = sorted(eps, key=lambda e: math.inf if e is None else e)
    m = key[(len(key) - 1) // 2]
    return "never" if m is None else str(m)


def run_overhead(run: Run) -> float | None:
    v = run.summary.get("comm_overhead_per_update")
    if isinstance(v, (int, float)):
        return float(v)
    return overhead_row(run.variant, [run])["overhead"]


def paper_overhead(run: Run) -> float | None:
    """FIRL's count as the paper makes it: N * N_para / tau (every agent uploads its
    parameters to a central agent every tau updates), from the run's recorded N_para and tau."""
    row = overhead_row(run.variant, [run])
    n, n_para, tau = row["N"], row["N_para"], row["tau"]
    if None in (n, n_para, tau) or not float(tau) > 0:
        return None
    return float(n) * float(n_para) / float(tau)


def _overhead(claim: Claim, a: list[Run], b: list[Run], reps: int, seed: int) -> Outcome:
    oa = [v for v in map(run_overhead, a) if v is not None]
    of_b = paper_overhead if claim.accounting == "paper" else run_overhead
    ob = [v for v in map(of_b, b) if v is not None and v > 0]
    if not oa or not ob:
        return Outcome(NOT_RUN, "missing: no recorded communication count for "
                       + ("SVMIX" if not oa else "FIRL") + " (summary.json / config)")
    low = 100.0 * (1.0 - max(oa) / min(ob))
    high = 100.0 * (1.0 - min(oa) / max(ob))
    blo, bhi = claim.band
    span = f"{low:.2f} %" if abs(high - low) < 5e-3 else f"{low:.2f} to {high:.2f} %"
    fig = (f"SVMIX / FIRL per update {np.mean(oa):,.1f} / {np.mean(ob):,.1f}: saving {span} "
           f"({len(oa)} / {len(ob)} runs; claim band {blo:g} to {bhi:g} %)")
    if blo <= low and high <= bhi:
        return Outcome(CONFIRMED, fig)
    if high < blo or low > bhi:
        return Outcome(REFUTED, fig)
    return Outcome(INCONCLUSIVE, fig)


def study_score(run: Run) -> tuple[float | None, bool]:
    """(mean test U after 100..200 episodes, True) or, for a run that ends before episode
    100, (mean of its tests after training started, False)."""
    vals = [m["utility"] for m in run.metrics
            if m["episode"] in BOX_EPISODES and math.isfinite(m["utility"])]
    if vals:
        return float(np.mean(vals)), True
    vals = [m["utility"] for m in run.metrics if m["episode"] > 0
            and math.isfinite(m["utility"])]
    return (float(np.mean(vals)) if vals else None), False


def _study(claim: Claim, runs: list[Run], reps: int, seed: int) -> Outcome:
    short = claim.param
    complete = [r for r in runs if r.exists and r.metrics and not r.problems()]
    groups = study_groups(complete, short)
    have = {float(v) for v in groups}
    absent = [v for v in STUDY_VALUES[short] if float(v) not in have]
    absent_txt = (f"settings not run: {short} = {', '.join(map(str, absent))}"
                  if absent else "")
    scored: dict[Any, list[float]] = {}
    fallback = False
    for v, rs in groups.items():
        s = [study_score(r) for r in rs]
        scored[v] = [x for x, _ in s if x is not None]
        fallback |= any(x is not None and not in_window for x, in_window in s)
    few = [v for v, xs in scored.items() if len(xs) < MIN_RUNS_FOR_CI]
    used = {v: xs for v, xs in scored.items() if len(xs) >= MIN_RUNS_FOR_CI}
    if not groups:
        return Outcome(NOT_RUN, "missing: fewer than two settings of the study with complete "
                                f"runs; {absent_txt or 'none'}")
    notes = [n for n in (absent_txt, f"left out ({short} with < {MIN_RUNS_FOR_CI} runs): "
                         + ", ".join(map(str, few)) if few else "",
                         "runs end before episode 100: all their tests used" if fallback
                         else "") if n]
    tail = ("; " + "; ".join(notes)) if notes else ""
    if len(used) < 2:
        return Outcome(INCONCLUSIVE, f"fewer than two settings with ≥ {MIN_RUNS_FOR_CI} runs"
                       + tail)
    h, p = kruskal_wallis_permutation(list(used.values()), reps=reps, seed=seed)
    gap, gap_hi = _largest_gap_ci(list(used.values()), reps, seed)
    per = ", ".join(f"{v}: {iqm(xs):.3f}" for v, xs in used.items())
    fig = (f"Kruskal–Wallis H = {h:.2f}, permutation p = {p:.3f} ({len(used)} settings, "
           f"{sum(map(len, used.values()))} runs); IQM by {short}: {per}; largest gap "
           f"{gap:.3f} (CI upper end {gap_hi:.3f})" + tail)
    if p < ALPHA:
        return Outcome(CONFIRMED, fig)
    if gap_hi < EQUIVALENCE_MARGIN:
        return Outcome(REFUTED, fig)
    return Outcome(INCONCLUSIVE, fig)


def _largest_gap_ci(groups: list[list[float]], reps: int, seed: int) -> tuple[float, float]:
    """max − min of the settings' IQMs, and the upper end of its 95 % bootstrap CI (runs
    resampled within each setting)."""
    gs = [np.asarray(g, dtype=float) for g in groups]
    gap = lambda parts: max(map(iqm, parts)) - min(map(iqm, parts))
    rng = np.random.default_rng(seed)
    draws = [gap([g[rng.integers(0, g.size, g.size)] for g in gs]) for _ in range(reps)]
    return float(gap(gs)), float(np.quantile(draws, 0.975))


RULES = (
    "Verdict rules (svmix/experiments/claims.py): complete runs only; a run's final score "
    "is its mean test U at its last evaluation; CIs are 95 % bootstrap intervals resampling "
    "runs within each method. Better: confirmed if the CI of P(SVMIX > X) lies above 0.5, "
    "refuted if below, else inconclusive. Faster: the same rule on P(SVMIX reaches the "
    f"threshold sooner), threshold {100 * CONVERGE_FRACTION:g} % of the way from the "
    "untrained U to the lower final IQM of the two. Spread: confirmed if the CI of "
    "std(SVMIX) − std(X) across seeds lies below 0, refuted if above. Overhead: confirmed "
    "if the saving vs FIRL over all run pairs lies inside the claim's band (12.13 % ± 1 "
    "point; > 0 for Merge), refuted if wholly outside, else inconclusive. Study (settings "
    f"with < {MIN_RUNS_FOR_CI} runs left out): confirmed if the Kruskal–Wallis permutation "
    f"p < {ALPHA:g}, refuted if not and the CI upper end of the largest IQM gap between "
    f"settings is < {EQUIVALENCE_MARGIN:g} U, else inconclusive. Fewer than "
    f"{MIN_RUNS_FOR_CI} runs a side: inconclusive; no complete runs: not run, naming what "
    "is missing.")


def claim_numbers(claims: Sequence[Claim]) -> list[str]:
    """The paper's claim numbers, 1-16: a claim tested under two accountings keeps its
    number, as 12a (the paper's accounting) and 12b (measured)."""
    out, n = [], 0
    for i, c in enumerate(claims):
        twin = i > 0 and c.kind == "overhead" and claims[i - 1].kind == "overhead" \
            and claims[i - 1].scenario == c.scenario
        if not twin:
            n += 1
        paired = c.kind == "overhead" and any(
            o is not c and o.kind == "overhead" and o.scenario == c.scenario for o in claims)
        out.append(f"{n}{'a' if c.accounting == 'paper' else 'b'}" if paired else str(n))
    return out


def md_claims_table(columns: list[tuple[str, list[tuple[Claim, Outcome]]]]) -> str:
    """One row per claim, a (figure, verdict) column pair per runs dir / preset label."""
    head = "| # | scenario | claim | the paper | " + " | ".join(
        f"figure ({lab}) | verdict ({lab})" for lab, _ in columns) + " |"
    lines = [head, "|---|---|---|---|" + "---|---|" * len(columns)]
    claims = [c for c, _ in columns[0][1]]
    numbers = claim_numbers(claims)
    first_with: dict[str, str] = {}
    for i, c in enumerate(claims):
        # a sentence backing several rows is quoted once, then pointed to
        quote = (f"(as #{first_with[c.quote]})" if c.quote in first_with
                 else f"“{c.quote}”")
        first_with.setdefault(c.quote, numbers[i])
        cells = []
        for _, outs in columns:
            o = outs[i][1]
            cells += [o.figure.replace("|", "\\|"), f"**{o.verdict}**"]
        lines.append(f"| {numbers[i]} | {c.scenario} | {c.text} | {quote} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def claims_json(columns: list[tuple[str, list[tuple[Claim, Outcome]]]]
                ) -> dict[str, list[dict[str, str]]]:
    """{column label: [{scenario, claim, verdict, figure}, ...]} for --json."""
    return {lab: [{"scenario": c.scenario, "claim": c.text, "verdict": o.verdict,
                   "figure": o.figure} for c, o in outs] for lab, outs in columns}


def claims_markdown(columns: list[tuple[str, list[tuple[Claim, Outcome]]]],
                    heading: str = "## The paper's claims",
                    note: str | None = None) -> list[str]:
    """The heading, the table and its caption (the rules, and `note`, e.g. that the runs
    are reduced, which every caption of the report carries)."""
    return [heading, "", md_claims_table(columns), "",
            f"*{RULES}*" + (f" *{note}.*" if note else ""), ""]
