"""`svmix report`: report.md, figures and results.csv, built only from run folders.

The pieces: report_data (read folders and manifests), report_tables (numbers and Markdown),
report_figures (plots), stats (IQM, bootstrap). This module puts them on the page.
"""

from __future__ import annotations

import csv
import datetime as _dt
import math
import os
import re
from pathlib import Path
from typing import Any

from . import claims as claims_mod
from . import compare as cmp
from . import figures as figs
from . import tables as tabs
from .paper_numbers import PAPER_OVERHEAD, PAPER_SEEDS, paper_family
from .data import Run, discover
from .stats import iqm, stratified_bootstrap_ci

RESULT_COLUMNS = ["scenario", "algo", "seed", "episode", "test_index", "utility",
                  "mean_speed", "collided", "length", "speed_term", "headway_penalty",
                  "exited", "waiting_end", "variant", "run"]


def write_results_csv(runs: list[Run], path: Path) -> int:
    """The tidy long table behind every number in the report: one row per test episode."""
    n = 0
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(RESULT_COLUMNS)
        for r in runs:
            for m in sorted(r.metrics, key=lambda m: (m["episode"], m["test_index"])):
                w.writerow([r.scenario, r.algo, r.seed, m["episode"], m["test_index"],
                            m["utility"], m["mean_speed"], m["collided"], m["length"],
                            m["speed_term"], m["headway_penalty"], m["exited"],
                            m["waiting_end"], r.variant, r.rel])
                n += 1
    return n


def reduced_note(runs: list[Run], override: str | None) -> str | None:
    """The 'reduced' label every caption carries: given explicitly, or taken from the
    manifest notes of the runs (a `reproduce --quick` sweep writes one)."""
    if override:
        return override
    notes = sorted({r.note for r in runs if r.note})
    if not notes:
        return None
    if all(r.note for r in runs):
        return "; ".join(notes)
    # Only some methods were run reduced (references added with fewer seeds, say): name
    # them, so the label does not cover the methods that ran the full protocol.
    parts = []
    for note in notes:
        variants = sorted({r.variant for r in runs if r.note == note})
        parts.append(f"{', '.join(variants)} only: {note}")
    return "; ".join(parts)


def build_report(runs_dir: str | Path, out: str | Path, reduced: str | None = None,
                 bootstrap_reps: int = 2000, seed: int = 0, title: str | None = None,
                 command: str | None = None, claims: bool = False,
                 claims_label: str | None = None) -> dict[str, Any]:
    """Write out/report.md, out/results.csv and out/*.png|svg (and, with claims, the claims
    table at the top of report.md and in out/claims.md); returns what was written, the
    incomplete runs and, with claims, the verdicts."""
    root, out = Path(runs_dir), Path(out)
    runs = discover(root)
    if not runs:
        raise ValueError(f"no runs under {root}: nothing to report (a run folder holds "
                         "config.yaml or metrics.csv)")
    out.mkdir(parents=True, exist_ok=True)
    departing = [(r, r.departures()) for r in runs if r.departures()]
    explicit = reduced_note(runs, reduced)
    red = explicit or departure_note(departing, runs)
    # An explicit note (a reduced run) goes on every caption; the departure note is long
    # and stated once at the top, so the captions point back to it.
    cap = (f" *{red}.*" if explicit else
           " *Off the paper's protocol: see the note at the top.*" if red else "")
    groups = tabs.group_runs(runs)
    incomplete = [(r, r.problems()) for r in runs if r.problems()]
    short = seeds_short_of_protocol(runs)
    figures: list[str] = []
    md: list[str] = [f"# {title or 'svmix reproduction report'}", ""]
    # a note that names no reduction (a larger budget, say) is not called reduced
    head = "REDUCED RUN" if "reduced" in (explicit or "") else "OFF THE PAPER'S PROTOCOL"
    if explicit and not reduced and not all(r.note for r in runs):
        md += [f"> **{head} — {red}.** Those methods did not run the paper's protocol as "
               "written; the others ran it in full.", ""]
    elif explicit:
        md += [f"> **{head} — {red}.** Not the paper's protocol as written; the numbers "
               "below are not a reproduction of the paper's tables.", ""]
    elif red:
        md += [f"> **{red}.** The numbers below are not comparable with the paper's "
               "tables.", ""]
    verdicts = (claims_mod.columns_for(runs, claims_label or root.resolve().name,
                                       reps=bootstrap_reps, seed=seed) if claims else None)
    if verdicts is not None:
        claims_md = claims_mod.claims_markdown(
            verdicts, note=explicit or ("Off the paper's protocol: see the note at the top"
                                        if red else None))
        md += claims_md
        (out / "claims.md").write_text(_no_absolute_paths(
            "\n".join(["# The paper's claims against our runs", ""] + claims_md[2:]) + "\n",
            root, out))
    md += [f"Built from {sum(1 for r in runs if r.exists)} run folders under "
           f"`{_rel(root, out)}` (relative to this report) on "
           f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC"
           + (f" by `{_COMMAND}` (run in `{_rel(Path.cwd(), out)}`)" if command else "")
           + ". Every number is recomputed from "
           "the runs' `metrics.csv` (also in `results.csv`).", ""]
    if departing:
        md += ["## Runs that depart from the paper's protocol", "",
               "The paper's protocol: 300 training episodes, 5 test episodes every "
               "10, one env, the scenario's horizon L. These runs differ, so their numbers "
               "are not comparable with the paper's:", "", "| run | departs by |", "|---|---|"]
        md += [f"| `{r.rel}` | {'; '.join(d)} |" for r, d in departing]
        md.append("")

    md += ["## Incomplete or missing runs" + (f" ({explicit})" if explicit else ""), ""]
    if incomplete:
        md += ["Listed here, never dropped silently; their available tests are included in "
               "the tables below.", "", "| run | problem |", "|---|---|"]
        md += [f"| `{r.rel}` | {'; '.join(p)} |" for r, p in incomplete]
    else:
        md.append("None: every run has its final checkpoint and all its evaluations.")
    md.append("")
    if short:
        md += ["Seeds the paper's protocol has and these runs lack ("
               + ", ".join(f"{n} on {fam}" for fam, n in PAPER_SEEDS.items())
               + "; seeds are counted from 0):", "",
               "| scenario | method | seeds run | not run |", "|---|---|---:|---|"]
        md += [f"| {m['scenario']} | {tabs.label(m['variant'])} | {m['have']} of "
               f"{m['want']} | {_seed_ranges(m['missing'])} |" for m in short]
        md.append("")

    agg_all: dict[str, dict[str, list[float]]] = {}
    for scen, g in groups.items():
        plain = {v: rs for v, rs in g.items() if tabs.is_plain(v)}
        variants = {v: rs for v, rs in g.items() if not tabs.is_plain(v)}
        md += [f"## {scen}", ""]
        if plain:
            md += _utility_section(scen, plain, cap)
            md += _idm_section(plain, cap)
            md += ["### Collision rate and mean speed", "",
                   f"Per seed over its test episodes, then mean ± std across seeds.{cap}", "",
                   tabs.md_safety_table(tabs.safety_rows(plain)), ""]
            merge = scen.startswith("merge")
            md += ["### U's terms" + (" and the queue" if merge else ""), "",
                   "At each run's last evaluation, mean ± std across seeds: U, its speed term "
                   "and its headway penalty (each summed over the episode and divided by L, "
                   "as U is; U = speed term − penalty, floored at 0 under Flow's reward)"
                   + ("; the vehicles that left the network per episode and those still "
                      "waiting to enter at its end (a policy can raise the speed term by "
                      "holding vehicles out: then it exits fewer)" if merge else "")
                   + f".{cap}", "", tabs.md_term_table(tabs.term_rows(plain), merge), ""]
            figures += figs.curves(scen, plain, out, red)
            ref = tabs.idm_reference(plain)
            idm_txt = (f"dashed black line: IDM baseline U = {ref[0]:.3f} ({ref[1]})" if ref
                       else "no IDM line: no IDM runs and no IDM tests in the runs' summaries")
            md += [f"![test utility curves, {scen}](curves_{scen}.png)", "",
                   "*Figure: test U per method after e training episodes; line = mean across "
                   "seeds of each seed's mean over its test episodes, band = ±1 std across "
                   f"seeds (no band for a method with one seed); {idm_txt}.*"
                   + cap,
                   ""]
            agg = figs.aggregate_scores(plain, reps=bootstrap_reps, seed=seed)
            if agg:
                figures += figs.aggregate_plot(scen, agg, out, "final test utility U", red)
                md += _aggregate_section(scen, agg, bootstrap_reps, cap)
            md += _compare_sections(plain, bootstrap_reps, seed, cap)
            idm = tabs.idm_baseline(plain)
            if idm is not None and math.isfinite(idm[0]) and idm[0] != 0:
                for v, rs in plain.items():
                    scores = [figs.run_score(r) for r in rs]
                    agg_all.setdefault(v, {})[scen] = [s / idm[0] for s in scores
                                                       if s is not None]
        if variants:
            eps = tabs.table_episodes([r for rs in variants.values() for r in rs])
            md += ["### Hyperparameter variants", "",
                   f"Test U mean ± std across seeds after e training episodes.{cap}", "",
                   tabs.md_utility_table(tabs.utility_rows(variants, eps), eps, scen,
                                         with_paper=False), ""]

    md += _overhead_section(groups, cap)
    figures += _study_section(runs, out, red, md, cap)
    figures += _all_scenarios(agg_all, out, red, md, bootstrap_reps, seed, cap)

    n_rows = write_results_csv(runs, out / "results.csv")
    md += ["## Files", "", f"- `results.csv`: {n_rows} test episodes (tidy long table)."]
    md += [f"- `{f}`" for f in figures]
    text = _no_absolute_paths("\n".join(md) + "\n", root, out)
    if command:
        text = text.replace(_COMMAND, _command_as_given(command, root, out))
    (out / "report.md").write_text(text)
    return {"out": str(out), "report": str(out / "report.md"),
            "results_csv": str(out / "results.csv"), "figures": figures,
            "runs": sum(1 for r in runs if r.exists), "scenarios": list(groups),
            "reduced": red,
            "incomplete": [{"run": r.rel, "problems": p} for r, p in incomplete],
            "missing_seeds": short,
            **({"claims": claims_mod.claims_json(verdicts),
                "claims_md": str(out / "claims.md")} if verdicts is not None else {})}


def seeds_short_of_protocol(runs: list[Run]) -> list[dict[str, Any]]:
    """Per scenario and method (hyperparameter cells left out: a study sets its own seed
    count), the seeds 0..n-1 of the paper's protocol with no run folder here."""
    have: dict[tuple[str, str], set[int]] = {}
    for r in runs:
        if r.exists and r.seed is not None and tabs.is_plain(r.variant):
            have.setdefault((r.scenario, r.variant), set()).add(r.seed)
    out = []
    for (scen, variant), seeds in sorted(have.items(),
                                         key=lambda kv: (kv[0][0],
                                                         tabs.method_sort_key(kv[0][1]))):
        fam = paper_family(scen)
        want = PAPER_SEEDS.get(fam) if fam else None
        if want is None:
            continue
        missing = [s for s in range(want) if s not in seeds]
        if missing:
            out.append({"scenario": scen, "variant": variant, "have": len(seeds & set(
                range(want))), "want": want, "missing": missing})
    return out


def _seed_ranges(seeds: list[int]) -> str:
    """[5, 6, 7, 9] -> 'seeds 5-7, 9'."""
    parts, start = [], None
    for i, s in enumerate(seeds):
        if start is None:
            start = s
        if i + 1 == len(seeds) or seeds[i + 1] != s + 1:
            parts.append(f"{start}" if start == s else f"{start}–{s}")
            start = None
    return ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(parts)


def departure_note(departing: list[tuple[Run, list[str]]], runs: list[Run]) -> str | None:
    """The caption label of a report with runs off the paper's protocol, e.g. 'NOT the
    paper's protocol: 6 of 6 runs depart from it (horizon 100 steps ...)'."""
    if not departing:
        return None
    kinds = sorted({d.split(" (")[0].split(" ")[0] for _, ds in departing for d in ds})
    n = sum(1 for r in runs if r.exists)
    return (f"NOT the paper's protocol: {len(departing)} of {n} runs depart from it "
            f"({', '.join(kinds)}; see 'Runs that depart from the paper's protocol')")


#: where the command goes in report.md, filled in after the paths are made relative
_COMMAND = "\x00command\x00"


def _command_as_given(command: str, root: Path, out: Path) -> str:
    """The command as typed: relative paths stay as given; an absolute runs dir or report
    folder is shown relative to the working folder (the report names no absolute path, and
    the command reruns from there), never relative to the report (which read ``--out .``)."""
    cwd = Path.cwd().resolve()
    for p in sorted({root.resolve(), out.resolve()}, key=lambda q: -len(str(q))):
        if str(p) != "/":
            command = re.sub(r"(?<![\w./-])" + re.escape(str(p)) + r"(?![\w.-])",
                             lambda _m: Path(os.path.relpath(p, cwd)).as_posix(), command)
    return command


def _rel(path: Path, out: Path) -> str:
    """``path`` as seen from the report folder ``out`` (reports name no absolute path)."""
    return Path(os.path.relpath(path.resolve(), out.resolve())).as_posix()


def _no_absolute_paths(text: str, root: Path, out: Path) -> str:
    """Rewrite the absolute forms of the runs dir, the report folder and the working
    folder (in commands, sweep error lines) relative to the report folder."""
    for p in sorted({root.resolve(), out.resolve(), Path.cwd().resolve()},
                    key=lambda q: -len(str(q))):
        if str(p) != "/":
            # only absolute occurrences: not the tail of a path already made relative
            text = re.sub(r"(?<![\w./-])" + re.escape(str(p)), lambda _m: _rel(p, out), text)
    return text


def _utility_section(scen: str, plain: dict[str, list[Run]], cap: str) -> list[str]:
    eps = tabs.table_episodes([r for rs in plain.values() for r in rs])
    fam = paper_family(scen)
    paper_txt = (" The paper's numbers (its Flow/SUMO Figure Eight / Merge) in italics under "
                 "ours." if fam else "")
    return ["### Test utility", "",
            "Test U: per seed the mean of the test episodes after e training episodes, then "
            f"mean ± std (ddof=1) across seeds; best per column in **bold**.{paper_txt}{cap}",
            "", tabs.md_utility_table(tabs.utility_rows(plain, eps), eps, scen), ""]


def _idm_section(plain: dict[str, list[Run]], cap: str) -> list[str]:
    idm = tabs.idm_baseline(plain)
    if idm is None:
        ref = tabs.idm_reference(plain)
        if ref is None:
            return ["**IDM baseline:** none: no IDM runs, and no IDM tests in the runs' "
                    "summaries.", ""]
        return [f"**IDM baseline:** no IDM runs here; the curves' IDM line, U = "
                f"{ref[0]:.3f}, is {ref[1]}.{cap}", ""]
    return [f"**IDM baseline** (every vehicle driven by IDM; per seed the mean over all its "
            f"tests): U = {tabs.fmt_ms(*idm)} over {idm[2]} seed(s).{cap}", ""]


def _aggregate_section(scen: str, agg: list[dict[str, Any]], reps: int, cap: str) -> list[str]:
    lines = ["### Aggregate score", "",
             "Interquartile mean (IQM) across seeds of each run's final test U, with a 95 % "
             f"stratified-bootstrap confidence interval ({reps} resamples).{cap}", "",
             "| method | runs | IQM | 95 % CI |", "|---|---|---|---|"]
    lines += [f"| {a['label']} | {a['n']} | {a['iqm']:.3f} | {_ci(a)} |" for a in agg]
    lines += ["", f"![aggregate, {scen}](aggregate_{scen}.png)", ""]
    return lines


def _compare_sections(plain: dict[str, list[Run]], reps: int, seed: int,
                      cap: str) -> list[str]:
    return ["### Probability of improvement", "",
            "P(A > B): the chance that a run of A ends with a higher final test U than a run "
            "of B (ties count 1/2; 0.5 = no difference), as in rliable / marl-eval; 95 % CI "
            f"from a bootstrap resampling runs within each method ({reps} resamples). *CI "
            f"says* names a method only when the CI excludes 0.5.{cap}", "",
            cmp.md_pairwise_table(cmp.pairwise_rows(plain, reps=reps, seed=seed)), "",
            "### Run summaries", "",
            "From each run's summary.json (its last evaluation and the trainer's count of "
            "the numbers exchanged per update): mean ± std across runs; n/a where no run "
            f"records it.{cap}", "", cmp.md_summary_table(cmp.summary_rows(plain)), ""]


def _ci(row: dict[str, Any]) -> str:
    if not math.isfinite(row["lo"]):
        return f"— (n < {figs.MIN_RUNS_FOR_CI}: no CI)"
    return f"[{row['lo']:.3f}, {row['hi']:.3f}]"


def _overhead_section(groups: dict[str, dict[str, list[Run]]], cap: str) -> list[str]:
    lines = ["## Communication overhead per update", "",
             "Value decomposition: N·N_epoch·N_batch values; FIRL: N·N_para/τ parameters "
             "(counted as the paper counts them), read from each run's config.yaml / "
             "summary.json (n/a when not "
             f"recorded). Paper: FIRL {PAPER_OVERHEAD['FIRL']:,.1f}, value decomposition "
             f"{PAPER_OVERHEAD['value decomposition']:,.0f} "
             f"({PAPER_OVERHEAD['saving_vs_firl_pct']:+.2f} % vs FIRL).{cap}", ""]
    for scen, g in groups.items():
        lines += [f"**{scen}**", "", tabs.md_overhead_table(g), ""]
    return lines


def _study_section(runs: list[Run], out: Path, red: str | None, md: list[str],
                   cap: str) -> list[str]:
    written: list[str] = []
    for short in ("p", "K", "F"):
        g = figs.study_groups(runs, short)
        if not g:
            continue
        if not written:
            md += ["## SGNN hyperparameter study", "",
                   f"SVMIX test U from the tests after 100, 110, …, 200 training episodes, "
                   f"all seeds pooled (paper Fig. 7).{cap}", ""]
        written += figs.box_plot(short, g, out, red)
        md += [f"### {figs.STUDY_NAMES[short]}", "", "| value | runs | median U | IQM U |",
               "|---|---|---|---|"]
        for v, rs in g.items():
            vals = figs.box_values(rs)
            med = f"{sorted(vals)[len(vals) // 2]:.3f}" if vals else "—"
            iq = f"{iqm(vals):.3f}" if vals else "—"
            md.append(f"| {v} | {len(rs)} | {med} | {iq} |")
        md += ["", f"![box plot {short}](box_{short}.png)", ""]
    return written


def _all_scenarios(agg_all: dict[str, dict[str, list[float]]], out: Path, red: str | None,
                   md: list[str], reps: int, seed: int, cap: str) -> list[str]:
    """Across scenarios, U is made comparable by dividing by that scenario's IDM baseline;
    the bootstrap resamples runs within each scenario (the strata)."""
    multi = {v: d for v, d in agg_all.items() if len(d) > 1 and v != "idm"}
    if not multi:
        return []
    rows = []
    for v, by_scen in multi.items():
        point, lo, hi = stratified_bootstrap_ci(list(by_scen.values()), iqm, reps=reps,
                                                seed=seed)
        if min(len(x) for x in by_scen.values()) < figs.MIN_RUNS_FOR_CI:
            lo = hi = float("nan")
        rows.append({"variant": v, "label": tabs.label(v),
                     "n": sum(len(x) for x in by_scen.values()), "iqm": point, "lo": lo,
                     "hi": hi})
    written = figs.aggregate_plot("all", rows, out, "final test U / IDM baseline U", red)
    md += ["## Aggregate over scenarios", "",
           "IQM of final test U divided by the scenario's IDM baseline, 95 % CI from a "
           f"bootstrap stratified by scenario.{cap}", "", "| method | runs | IQM | 95 % CI |",
           "|---|---|---|---|"]
    md += [f"| {r['label']} | {r['n']} | {r['iqm']:.3f} | {_ci(r)} |" for r in rows]
    md += ["", "![aggregate over scenarios](aggregate_all.png)", ""]
    return written


def format_result(res: dict[str, Any]) -> str:
    lines = [f"report: {res['report']} ({res['runs']} runs, scenarios: "
             f"{', '.join(res['scenarios']) or 'none'})",
             f"  results: {res['results_csv']}", f"  figures: {len(res['figures'])} files"]
    if res["reduced"]:
        lines.append(f"  marked reduced: {res['reduced']}")
    for inc in res["incomplete"]:
        lines.append(f"  incomplete: {inc['run']}: {'; '.join(inc['problems'])}")
    for m in res.get("missing_seeds", []):
        lines.append(f"  short of the protocol: {m['scenario']}/{m['variant']}: "
                     f"{m['have']} of {m['want']} seeds, {_seed_ranges(m['missing'])} not run")
    return "\n".join(lines)
