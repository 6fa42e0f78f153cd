"""Probability of improvement, the Kruskal-Wallis test, the report's new tables and the
claims table, on synthetic run folders built so that each verdict comes out as worked here.

Fixture (figureeight1; every run's 2 tests per evaluation share one U; evaluations 0, 30, 60):

  method  seeds  U at 30   final U (at 60)             std of finals
  SVMIX   5      0.30      0.50, 0.51, ..., 0.54       0.0158
  QMIX    5      0.02      0.05, 0.15, ..., 0.45       0.158
  MGAN    5      0.70      0.70 (all)                  0
  FIRL    3      0.30      0.505, 0.515, 0.525         0.010

  vs QMIX: every SVMIX final > every QMIX final -> P = 1, CI [1, 1]: better confirmed.
    faster: T = 0.9 * IQM(QMIX) = 0.9 * 0.25 = 0.225; SVMIX reaches it at 30, QMIX at 60
    or never -> P(sooner) = 1: confirmed. spread: any QMIX resample that is not 5 copies
    of one run has std >= 0.1 * sqrt(0.2) = 0.045 > every SVMIX resample's (<= 0.022):
    the CI of the difference lies below 0: confirmed.
  vs MGAN: every SVMIX final < 0.70 -> P = 0: better refuted. faster: T = 0.9 * 0.52 =
    0.468: MGAN at 30, SVMIX at 60 -> P = 0: refuted. spread: std(MGAN) = 0 < std(SVMIX)
    in every resample but the ~0.2 % that copy one SVMIX run: CI above 0: refuted.
  vs FIRL: interleaved finals, P = 9/15 = 0.6 with a CI over 0.5: better inconclusive;
    both at 0.30 at episode 30 -> every pair ties, P = 0.5, CI [0.5, 0.5]: faster
    inconclusive.
  communication: SVMIX 7168, FIRL 8157.1 per update (summary.json) -> saving 12.13 %:
    in the band 11.13..13.13: confirmed.
  merge1: no runs -> those rows 'not run'.
  SGNN study (episodes 0..200 every 50; score = mean U after 100, 150, 200):
    p: 0.1/0.3/0.5/0.7/0.9 -> 0.10/0.15/0.20/0.30/0.40 (+0.001 per seed), perfectly
       separated: permutation p = 1/(1+reps): confirmed.
    K: K=2 runs equal the default cell (p=0.7, K=3, F=32: 0.300, 0.301, 0.302): H = 0,
       p = 1, largest IQM gap <= 0.002 in every resample < 0.02: refuted.
    F: F=16 -> 0.25, 0.30, 0.35 vs the default cell: no significant difference, but a
       resample gap of up to 0.05 > 0.02: inconclusive.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from svmix.experiments.report import claims as cl
from svmix.experiments.report import compare as cmp
from svmix.experiments.report import tables as tabs
from svmix.experiments.report.build import build_report
from svmix.experiments.report.multi import build_reports
from svmix.experiments.report.data import discover
from svmix.experiments.report.stats import (kruskal_wallis_h, kruskal_wallis_permutation,
                                     probability_of_improvement,
                                     probability_of_improvement_ci, std_difference_ci)
from test_report import make_run

F8 = "figureeight1"
REPS = 400


def _curve(at30: float, final: float) -> dict[int, list[tuple[float, float, float]]]:
    return {0: [(0.0, 5.0, 0.0)] * 2, 30: [(at30, 5.0, 0.0)] * 2,
            60: [(final, 6.0, 0.0)] * 2}


def _learners(root: Path, scen: str, algo: str, at30: float, finals: list[float],
              comm: float | None = None, **summary) -> None:
    for k, u in enumerate(finals):
        summ = {"final_collision_rate": 0.0, "final_mean_speed": 6.0, **summary}
        if comm is not None:
            summ["comm_overhead_per_update"] = comm
        make_run(root, f"{scen}/{algo}/seed{k}", scen, algo, k, _curve(at30, u), summary=summ)


def _study_cell(root: Path, p: float, k_order: int, f: int, values: list[float]) -> None:
    name = f"svmix-filters={f}+keep_prob={p}+order={k_order}"
    for s, u in enumerate(values):
        rel = f"variants/{name}/{F8}/svmix/seed{s}"
        if (root / rel).exists():
            continue  # the default cell is shared by the three sweeps
        make_run(root, rel, F8, "svmix", s, {e: [(u, 5.0, 0.0)] * 2 for e in range(0, 201, 50)},
                 episodes=200, eval_every=50,
                 learner={"keep_prob": p, "order": k_order, "num_filters": f})


def build_claims_runs(root: Path) -> Path:
    _learners(root, F8, "svmix", 0.30, [0.50 + 0.01 * k for k in range(5)], comm=7168)
    _learners(root, F8, "qmix", 0.02, [0.05 + 0.10 * k for k in range(5)], comm=7168)
    _learners(root, F8, "mgan", 0.70, [0.70] * 5, comm=7168)
    _learners(root, F8, "firl", 0.30, [0.505, 0.515, 0.525], comm=8157.1, n_para=11653,
              tau=10)
    seeds = lambda base: [base + 0.001 * s for s in range(3)]
    for p, base in ((0.1, 0.10), (0.3, 0.15), (0.5, 0.20), (0.7, 0.30), (0.9, 0.40)):
        _study_cell(root, p, 3, 32, seeds(base))
    _study_cell(root, 0.7, 2, 32, seeds(0.30))
    _study_cell(root, 0.7, 3, 16, [0.25, 0.30, 0.35])
    return root


@pytest.fixture(scope="module")
def verdicts(tmp_path_factory):
    root = build_claims_runs(tmp_path_factory.mktemp("claims") / "runs")
    return {(c.scenario, c.kind, c.other or c.param) + (("paper",) if c.accounting == "paper"
                                                        else ()): o
            for c, o in cl.evaluate_all(discover(root), reps=REPS, seed=0)}


# --- statistics ---------------------------------------------------------------------------

def test_probability_of_improvement_by_hand():
    assert probability_of_improvement([3, 4, 5], [0, 1, 2]) == 1.0
    assert probability_of_improvement([0, 1, 2], [3, 4, 5]) == 0.0
    assert probability_of_improvement([1, 2, 3], [1, 2, 3]) == 0.5  # (0.5 + 1.5 + 2.5) / 9
    # X = 1, 2, 3 vs Y = 2, 2, 0: pairs won 1 (1 > 0), 1 + 2 ties (2 > 0, 2 = 2 twice),
    # 3 (3 beats all): 6 of 9
    assert probability_of_improvement([1, 2, 3], [2, 2, 0]) == pytest.approx(2 / 3)
    x, y = np.random.default_rng(0).normal(size=(2, 7))
    assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == \
        pytest.approx(1.0)
    assert np.isnan(probability_of_improvement([], [1.0]))


def test_probability_of_improvement_ci_sanity():
    assert probability_of_improvement_ci([3, 4, 5], [0, 1, 2], reps=200) == (1.0, 1.0, 1.0)
    rng = np.random.default_rng(3)
    x, y = rng.normal(0, 1, 8), rng.normal(0, 1, 8)
    a = probability_of_improvement_ci(x, y, reps=500, seed=4)
    assert a == probability_of_improvement_ci(x, y, reps=500, seed=4)  # seeded
    assert a != probability_of_improvement_ci(x, y, reps=500, seed=5)
    assert a[1] <= a[0] <= a[2] and a[1] < 0.5 < a[2]  # same distribution: CI over 0.5
    # a clear shift: CI above 0.5; the CI narrows with more runs
    many = probability_of_improvement_ci(rng.normal(1, 1, 40), rng.normal(0, 1, 40),
                                         reps=500)
    assert many[1] > 0.5
    # the CI narrows with more runs (same distribution both sides: no clipping at 0 or 1)
    w = lambda n: np.subtract(*probability_of_improvement_ci(
        rng.normal(0, 1, n), rng.normal(0, 1, n), reps=500)[:0:-1])
    assert w(40) < w(5)
    d = std_difference_ci([0, 0.1, 0.2, 0.3], [0, 1, 2, 3], reps=300)
    assert d[0] == pytest.approx(np.std([0, .1, .2, .3], ddof=1) - np.std([0, 1, 2, 3], ddof=1))
    assert d[2] <= 0.0
    assert all(np.isnan(std_difference_ci([1.0], [1.0, 2.0])))


def test_kruskal_wallis_by_hand():
    # ranks 1, 2 | 3, 4: H = 12 / (4 * 5) * (3**2 / 2 + 7**2 / 2) - 3 * 5 = 2.4
    assert kruskal_wallis_h([[1, 2], [3, 4]]) == pytest.approx(2.4)
    assert kruskal_wallis_h([[5, 5], [5, 5, 5]]) == 0.0
    # tie correction: 1 | 1, 2: mid ranks 1.5 | 1.5, 3 -> raw H = 12 / 12 * (1.5**2 / 1 +
    # 4.5**2 / 2) - 12 = 0.375, divided by 1 - (2**3 - 2) / (3**3 - 3) = 0.75
    assert kruskal_wallis_h([[1], [1, 2]]) == pytest.approx(0.375 / 0.75)
    # 6 ways to split 1..4 into two pairs, 2 of them as extreme as {1,2}|{3,4}
    h, p = kruskal_wallis_permutation([[1, 2], [3, 4]], reps=3000, seed=1)
    assert h == pytest.approx(2.4) and abs(p - 1 / 3) < 0.04
    with pytest.raises(ValueError, match="at least 2 non-empty groups"):
        kruskal_wallis_permutation([[1, 2], []])


# --- the report's new tables ---------------------------------------------------------------

def test_pairwise_and_summary_tables(tmp_path):
    root = build_claims_runs(tmp_path / "runs")
    plain = {v: rs for v, rs in tabs.group_runs(discover(root))[F8].items() if "-" not in v}
    rows = {(r["a"], r["b"]): r for r in cmp.pairwise_rows(plain, reps=REPS)}
    assert set(rows) == {("svmix", "qmix"), ("svmix", "mgan"), ("svmix", "firl"),
                         ("qmix", "mgan"), ("qmix", "firl"), ("mgan", "firl")}
    assert (rows[("svmix", "qmix")]["poi"], rows[("svmix", "qmix")]["lo"]) == (1.0, 1.0)
    assert rows[("svmix", "firl")]["poi"] == pytest.approx(0.6)
    md = cmp.md_pairwise_table(list(rows.values()))
    assert "| SVMIX | QMIX | 5 / 5 | 1.00 | [1.00, 1.00] | A better |" in md
    assert "| SVMIX | MGAN | 5 / 5 | 0.00 | [0.00, 0.00] | B better |" in md
    assert "no clear difference" in md.split("| SVMIX | FIRL |")[1].split("\n")[0]
    summ = {r["variant"]: r for r in cmp.summary_rows(plain)}
    assert summ["firl"]["cells"]["comm_overhead_per_update"] == pytest.approx((8157.1, 0, 3), abs=1e-9)
    smd = cmp.md_summary_table(list(summ.values()))
    assert "| FIRL | 3 | 0.000±0.000 | 6.00±0.00 | 8157.1±0.0 | — |" in smd
    (root / F8 / "qmix" / "seed0" / "summary.json").unlink()
    summ = {r["variant"]: r for r in cmp.summary_rows(
        {v: rs for v, rs in tabs.group_runs(discover(root))[F8].items() if "-" not in v})}
    assert summ["qmix"]["no_summary"] == 1 and summ["qmix"]["cells"]["final_mean_speed"][2] == 4


# --- verdicts --------------------------------------------------------------------------------

def test_each_verdict_as_worked(verdicts):
    v = {k: o.verdict for k, o in verdicts.items()}
    assert v[(F8, "better", "qmix")] == cl.CONFIRMED
    assert v[(F8, "faster", "qmix")] == cl.CONFIRMED
    assert v[(F8, "spread", "qmix")] == cl.CONFIRMED
    assert v[(F8, "better", "mgan")] == cl.REFUTED
    assert v[(F8, "faster", "mgan")] == cl.REFUTED
    assert v[(F8, "spread", "mgan")] == cl.REFUTED
    assert v[(F8, "better", "firl")] == cl.INCONCLUSIVE
    assert v[(F8, "faster", "firl")] == cl.INCONCLUSIVE
    assert v[(F8, "overhead", "firl")] == cl.CONFIRMED
    assert v[(F8, "overhead", "firl", "paper")] == cl.CONFIRMED  # 7 * 11,653 / 10 = 8,157.1
    assert v[("merge1", "better", "qmix")] == cl.NOT_RUN
    assert v[("merge1", "overhead", "firl")] == cl.NOT_RUN
    assert v[(F8, "study", "p")] == cl.CONFIRMED
    assert v[(F8, "study", "K")] == cl.REFUTED
    assert v[(F8, "study", "F")] == cl.INCONCLUSIVE


def test_figures_carry_the_deciding_numbers(verdicts):
    fig = lambda *k: verdicts[k].figure
    assert "P(SVMIX > QMIX) = 1.00 [1.00, 1.00]" in fig(F8, "better", "qmix")
    assert "P(SVMIX > FIRL) = 0.60 [" in fig(F8, "better", "firl")
    assert "threshold U ≥ 0.225" in fig(F8, "faster", "qmix")
    assert "median episodes to it 30 vs 60 (never: 0/5 vs 2/5)" in fig(F8, "faster", "qmix")
    assert "threshold U ≥ 0.468" in fig(F8, "faster", "mgan")
    assert "std of final U across seeds 0.016 vs 0.158" in fig(F8, "spread", "qmix")
    assert "saving 12.13 %" in fig(F8, "overhead", "firl")
    assert "missing: no complete SVMIX runs on merge1; no complete QMIX runs on merge1" == \
        fig("merge1", "better", "qmix")
    assert f"permutation p = {1 / (1 + REPS):.3f}" in fig(F8, "study", "p")
    assert "settings not run: K = 4, 5, 6" in fig(F8, "study", "K")
    assert "permutation p = 1.000" in fig(F8, "study", "K")


def test_overhead_under_both_accountings(tmp_path):
    """Claim 12 in two rows: the paper's accounting (FIRL uploads N * N_para / tau to one
    central agent) and what FIRL's consensus over its graph sent as run. A FIRL over G_t that
    sent 39,200 numbers per update, with the paper's N_para = 11,653: the paper's count gives
    exactly its 12.13 %, the measured one 81.7 %; with svmix's own N_para (9,795) the paper's
    count makes SVMIX send 4.5 % more."""
    claims = {c.accounting: c for c in cl.paper_claims()
              if c.kind == "overhead" and c.scenario == F8}
    root = tmp_path / "a"
    _learners(root, F8, "svmix", 0.3, [0.5] * 3, comm=7168)
    _learners(root, F8, "firl", 0.3, [0.5] * 3, comm=39200, n_para=11653, tau=10)
    paper = cl.evaluate(claims["paper"], discover(root), reps=50)
    measured = cl.evaluate(claims["measured"], discover(root), reps=50)
    assert paper.verdict == cl.CONFIRMED and "saving 12.13 %" in paper.figure
    assert measured.verdict == cl.REFUTED and "saving 81.71 %" in measured.figure
    root = tmp_path / "b"
    _learners(root, F8, "svmix", 0.3, [0.5] * 3, comm=7168)
    _learners(root, F8, "firl", 0.3, [0.5] * 3, comm=39200, n_para=9795, tau=10)
    paper = cl.evaluate(claims["paper"], discover(root), reps=50)
    assert paper.verdict == cl.REFUTED and "saving -4.54 %" in paper.figure


def test_overhead_refuted_and_inconclusive(tmp_path):
    claim = next(c for c in cl.paper_claims() if c.kind == "overhead" and c.scenario == F8
                 and c.accounting == "measured")
    root = tmp_path / "a"
    _learners(root, F8, "svmix", 0.3, [0.5] * 3, comm=9000)   # more than FIRL: no saving
    _learners(root, F8, "firl", 0.3, [0.5] * 3, comm=8157.1)
    o = cl.evaluate(claim, discover(root), reps=50)
    assert o.verdict == cl.REFUTED and "saving -10.33 %" in o.figure
    root = tmp_path / "b"
    _learners(root, F8, "svmix", 0.3, [0.5] * 3, comm=7168)
    _learners(root, F8, "firl", 0.3, [0.5] * 2, comm=8157.1)
    make_run(root, f"{F8}/firl/seed5", F8, "firl", 5, _curve(0.3, 0.5),
             summary={"comm_overhead_per_update": 7000.0})  # a graph that sent less
    o = cl.evaluate(claim, discover(root), reps=50)
    assert o.verdict == cl.INCONCLUSIVE and "saving -2.40 to 12.13 %" in o.figure


def test_incomplete_runs_left_out_and_too_few_runs(tmp_path):
    root = tmp_path / "runs"
    _learners(root, F8, "svmix", 0.3, [0.5, 0.6], comm=7168)
    _learners(root, F8, "qmix", 0.0, [0.1, 0.2, 0.3])
    (root / F8 / "qmix" / "seed2" / "checkpoints" / "final.pt").unlink()
    out = {(c.kind, c.other): o for c, o in cl.evaluate_all(discover(root), reps=50)
           if c.scenario == F8}
    better = out[("better", "qmix")]
    assert better.verdict == cl.INCONCLUSIVE  # P = 1, but 2 runs a side: no CI
    assert "P(SVMIX > QMIX) = 1.00;" in better.figure and "no CI" in better.figure
    assert "incomplete runs left out: QMIX 1" in better.figure
    assert out[("better", "mgan")].verdict == cl.NOT_RUN
    studies = [o for c, o in cl.evaluate_all(discover(root), reps=50) if c.kind == "study"]
    assert [o.verdict for o in studies] == [cl.NOT_RUN] * 3


# --- in the report ----------------------------------------------------------------------------

def test_report_claims_on_top_and_in_claims_md(tmp_path):
    root = build_claims_runs(tmp_path / "runs")
    res = build_report(root, tmp_path / "r", bootstrap_reps=REPS, claims=True)
    md = Path(res["report"]).read_text()
    assert md.index("## The paper's claims") < md.index("## Incomplete or missing runs")
    assert md.index("## The paper's claims") < md.index("Built from")
    claims_md = (tmp_path / "r" / "claims.md").read_text()
    assert "| 1 | figureeight1 | SVMIX > QMIX |" in claims_md
    assert "| 12a | figureeight1 | SVMIX sends 12.13 % less than FIRL (the paper's" in claims_md
    assert "| 12b | figureeight1 | SVMIX sends 12.13 % less than FIRL (measured" in claims_md
    assert "| 13b | merge1 |" in claims_md and "| 16 | figureeight1 |" in claims_md
    assert "“SVMIX reduces 12.13% of the communication overheads compared to FIRL”" in claims_md
    assert "confirmed if the CI of P(SVMIX > X) lies above 0.5" in claims_md
    assert "### Probability of improvement" in md and "### Run summaries" in md
    assert [c["verdict"] for c in res["claims"]["runs"]].count(cl.NOT_RUN) == 4  # merge1
    assert "## The paper's claims" not in Path(
        build_report(root, tmp_path / "plain", bootstrap_reps=20)["report"]).read_text()


def test_a_column_per_runs_dir(tmp_path):
    paper = build_claims_runs(tmp_path / "runs-paper")
    tuned = tmp_path / "runs-tuned"
    _learners(tuned, F8, "svmix", 0.3, [0.1, 0.2, 0.3])
    _learners(tuned, F8, "qmix", 0.3, [0.5, 0.6, 0.7])
    res = build_reports([paper, tuned], tmp_path / "out", labels=["paper", "tuned"],
                        bootstrap_reps=100,
                        command=f"svmix report {paper.resolve()} {tuned.resolve()}")
    for lab in ("paper", "tuned"):  # the command names both dirs, each made relative
        sub = (tmp_path / "out" / lab / "report.md").read_text()
        assert str(tmp_path) not in sub and "../../runs-tuned" in sub
    text = (tmp_path / "out" / "claims.md").read_text()
    head = next(ln for ln in text.splitlines() if ln.startswith("| # |"))
    assert "verdict (paper) | figure (tuned) | verdict (tuned) |" in head
    row = next(ln for ln in text.splitlines() if ln.startswith("| 1 |"))
    assert row.count("**confirmed**") == 1 and row.endswith("**refuted** |")
    assert res["claims"]["tuned"][0]["verdict"] == cl.REFUTED
    for lab in ("paper", "tuned"):
        assert (tmp_path / "out" / lab / "report.md").is_file()
        # each report's own claims column carries its label, not its folder's name
        sub_claims = (tmp_path / "out" / lab / "claims.md").read_text()
        assert f"| verdict ({lab}) |" in sub_claims and "runs-" not in sub_claims.split("\n| 1 |")[0]
    index = (tmp_path / "out" / "report.md").read_text()
    assert "[paper/report.md](paper/report.md)" in index and str(tmp_path) not in index
    assert "`paper` (runs under `../runs-paper`)" in index
    # default labels: the folders' names
    res = build_reports([paper, tuned], tmp_path / "out2", bootstrap_reps=20)
    assert res["labels"] == ["runs-paper", "runs-tuned"]


def test_label_errors(tmp_path):
    a = build_claims_runs(tmp_path / "x" / "runs")
    b = tmp_path / "y" / "runs"
    _learners(b, F8, "svmix", 0.3, [0.1])
    with pytest.raises(ValueError, match="share the label 'runs'"):
        build_reports([a, b], tmp_path / "o")
    with pytest.raises(ValueError, match="1 time\\(s\\) for 2 runs dirs"):
        build_reports([a, b], tmp_path / "o", labels=["one"])
    with pytest.raises(ValueError, match="label 'a/b' is invalid"):
        build_reports([a, b], tmp_path / "o", labels=["a/b", "c"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no runs under"):
        build_reports([a, tmp_path / "empty"], tmp_path / "o", labels=["a", "e"])
    assert not (tmp_path / "o").exists()  # nothing written before the check


def test_report_cli_claims_and_labels(tmp_path, capsys):
    import argparse

    from svmix.commands import report as report_cmd
    a = build_claims_runs(tmp_path / "a")
    b = tmp_path / "b"
    _learners(b, F8, "svmix", 0.3, [0.1, 0.2, 0.3])
    parser = argparse.ArgumentParser()
    report_cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(["report", str(a), str(b), "--out", str(tmp_path / "o"),
                              "--label", "paper", "--label", "tuned", "--bootstrap-reps",
                              "20", "--json"])
    assert report_cmd.run(args) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["labels"] == ["paper", "tuned"] and len(res["claims"]["tuned"]) == 18
    args = parser.parse_args(["report", str(a), "--out", str(tmp_path / "s"), "--claims",
                              "--bootstrap-reps", "20"])
    assert report_cmd.run(args) == 0
    assert "verdict (a)" in (tmp_path / "s" / "claims.md").read_text()
    bad = parser.parse_args(["report", str(a), "--label", "x", "--label", "y",
                             "--out", str(tmp_path / "z")])
    with pytest.raises(ValueError, match="--label given 2 times for 1 runs dir"):
        report_cmd.run(bad)


def test_preset_named_runs_are_the_method_and_presets_never_mix(tmp_path):
    """A sweep with --preset tuned names its cells svmix-preset=tuned: they are SVMIX in
    the report's tables and claims; a dir with both presets gets a claims column each."""
    root = tmp_path / "runs"
    for algo, finals in (("svmix", [0.5, 0.51, 0.52]), ("qmix", [0.1, 0.11, 0.12])):
        for k, u in enumerate(finals):  # tuned: SVMIX better
            make_run(root, f"variants/{algo}-preset=tuned/{F8}/{algo}/seed{k}", F8, algo, k,
                     _curve(0.3, u))
    _learners(root, F8, "svmix", 0.3, [0.1, 0.11, 0.12])  # paper: SVMIX worse
    _learners(root, F8, "qmix", 0.3, [0.5, 0.51, 0.52])
    cols = dict(cl.columns_for(discover(root), "runs", reps=100))
    assert set(cols) == {"runs, preset paper", "runs, preset tuned"}
    better = lambda col: next(o for c, o in cols[col] if c.kind == "better"
                              and c.other == "qmix" and c.scenario == F8)
    assert better("runs, preset tuned").verdict == cl.CONFIRMED
    assert better("runs, preset paper").verdict == cl.REFUTED
    assert "3 vs 3 runs" in better("runs, preset tuned").figure  # not pooled with paper's
    md = Path(build_report(root, tmp_path / "r", bootstrap_reps=50)["report"]).read_text()
    poi = md.split("### Probability of improvement")[1].split("###")[0]
    assert "| SVMIX (preset=tuned) | QMIX (preset=tuned) | 3 / 3 | 1.00 |" in poi
    assert "### Hyperparameter variants" not in md
