"""svmix report from fixture run folders built here, with the table values worked out by hand.

Fixture (figureeight1, 2 test episodes per evaluation, evaluations at 0, 30, 60):

  run           U after 30      U after 60     per-seed means (30 / 60)
  svmix seed0   0.10, 0.20      0.30, 0.30     0.15 / 0.30
  svmix seed1   0.20, 0.30      0.20, 0.20     0.25 / 0.20
  qmix  seed0   0.40, 0.40      0.10, 0.10     0.40 / 0.10
  qmix  seed1   0.20, 0.20      0.10, 0.30     0.20 / 0.20
  qmix  seed2   0.90, 0.90      (unfinished)   0.90 / —
  idm   seed0   0.05 everywhere

  SVMIX 30: mean(0.15, 0.25) = 0.200, std (ddof=1) = 0.0707 -> 0.200±0.071
  SVMIX 60: mean(0.30, 0.20) = 0.250, std 0.0707          -> **0.250±0.071** (best)
  QMIX  30: mean(0.4, 0.2, 0.9) = 0.500, std sqrt(0.26/2) = 0.3606 -> **0.500±0.361** (best)
  QMIX  60: mean(0.10, 0.20) = 0.150, std 0.0707          -> 0.150±0.071
  IDM baseline: 0.050 (one seed)
Plus svmix seed2, expected by the manifest, with no folder: named missing.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from svmix.experiments.report import tables as tabs
from svmix.experiments.report.build import build_report
from svmix.experiments.report.data import discover, expected_evaluations
from svmix.experiments.report.stats import iqm, mean_std, stratified_bootstrap_ci


def make_run(root: Path, rel: str, scenario: str, algo: str, seed: int,
             evals: dict[int, list[tuple[float, float, float]]], finished: bool = True,
             episodes: int = 60, eval_every: int = 30, tests: int = 2,
             learner: dict | None = None, extra_cfg: str = "", summary: dict | None = None
             ) -> Path:
    """A run folder as the trainer writes it: rows (U, mean_speed, collided) per evaluation."""
    d = root / rel
    (d / "checkpoints").mkdir(parents=True)
    cfg = (f"protocol:\n  scenario: {scenario}\n  algo: {algo}\n  seed: {seed}\n"
           f"  episodes: {episodes}\n  eval_every: {eval_every}\n  test_episodes: {tests}\n"
           f"env:\n  num_agents: 7\n")
    if learner:
        cfg += "learner:\n" + "".join(f"  {k}: {v}\n" for k, v in learner.items())
    (d / "config.yaml").write_text(cfg + extra_cfg)
    with open(d / "metrics.csv", "w") as f:
        f.write("episode,test_index,utility,mean_speed,collided,length\n")
        for e, rows in evals.items():
            for i, (u, v, c) in enumerate(rows):
                f.write(f"{e},{i},{u},{v},{c},100\n")
    (d / "checkpoints" / "latest.pt").write_text("x")
    if finished:
        (d / "checkpoints" / "final.pt").write_text("x")
    if summary:
        (d / "summary.json").write_text(json.dumps(summary))
    return d


def _u(*us, v=5.0, c=0.0):
    return [(u, v, c) for u in us]


VD = {"epochs": 4, "batch_size": 256}


@pytest.fixture
def runs_dir(tmp_path) -> Path:
    return build_fixture_runs(tmp_path / "runs")


def build_fixture_runs(root: Path) -> Path:
    """The run folders of the module docstring (also usable to look at a sample report)."""
    s = "figureeight1"
    make_run(root, f"{s}/svmix/seed0", s, "svmix", 0,
             {0: _u(0, 0), 30: _u(0.1, 0.2), 60: [(0.3, 5.0, 0.0), (0.3, 5.0, 1.0)]},
             learner=VD)
    make_run(root, f"{s}/svmix/seed1", s, "svmix", 1,
             {0: _u(0, 0), 30: _u(0.2, 0.3), 60: _u(0.2, 0.2)}, learner=VD)
    make_run(root, f"{s}/qmix/seed0", s, "qmix", 0,
             {0: _u(0, 0), 30: _u(0.4, 0.4), 60: _u(0.1, 0.1)}, learner=VD)
    make_run(root, f"{s}/qmix/seed1", s, "qmix", 1,
             {0: _u(0, 0), 30: _u(0.2, 0.2), 60: _u(0.1, 0.3)}, learner=VD)
    make_run(root, f"{s}/qmix/seed2", s, "qmix", 2,
             {0: _u(0, 0), 30: _u(0.9, 0.9)}, finished=False, learner=VD)
    make_run(root, f"{s}/idm/seed0", s, "idm", 0,
             {0: _u(0.05, 0.05), 30: _u(0.05, 0.05), 60: _u(0.05, 0.05)})
    # FIRL: N * N_para / tau = 7 * 11653 / 10 = 8157.1, the paper's number
    make_run(root, f"{s}/firl/seed0", s, "firl", 0,
             {0: _u(0, 0), 30: _u(0.1, 0.1), 60: _u(0.1, 0.1)},
             extra_cfg="firl:\n  tau: 10\n", summary={"n_para": 11653})
    # SGNN study cells in the variants/ layout (no manifest: labels come from the path)
    for p, base in ((0.1, 0.1), (0.5, 0.2)):
        name = f"svmix-filters=32+keep_prob={p}+order=3"
        make_run(root, f"variants/{name}/{s}/svmix/seed0", s, "svmix", 0,
                 {e: _u(base, base + 0.01) for e in range(0, 201, 50)}, episodes=200,
                 eval_every=50, learner={"keep_prob": p, "order": 3, "num_filters": 32})
    manifest = {"version": 1, "runs": {f"{s}/svmix/seed2": {
        "key": f"{s}/svmix/seed2", "scenario": s, "algo": "svmix", "seed": 2,
        "episodes": 60, "run_name": "svmix", "params": {}, "fixed": {"eval_every": 30}}}}
    (root / "sweep-manifest.json").write_text(json.dumps(manifest))
    return root


def test_discover_labels_and_problems(runs_dir):
    runs = {r.rel: r for r in discover(runs_dir)}
    assert runs["figureeight1/qmix/seed2"].problems() == [
        "unfinished: no checkpoints/final.pt", "unfinished: 2 of 3 evaluations"]
    assert runs["figureeight1/svmix/seed2"].problems()[0].startswith("missing")
    assert runs["figureeight1/svmix/seed0"].problems() == []
    study = runs["variants/svmix-filters=32+keep_prob=0.1+order=3/figureeight1/svmix/seed0"]
    assert study.variant == "svmix-filters=32+keep_prob=0.1+order=3"
    assert (study.param("p"), study.param("K"), study.param("F")) == (0.1, 3, 32)
    assert expected_evaluations(300, 10) == 31 and expected_evaluations(25, 10) == 4


def test_table_values_by_hand(runs_dir):
    groups = tabs.group_runs(discover(runs_dir))["figureeight1"]
    plain = {v: rs for v, rs in groups.items() if "-" not in v}
    assert list(plain) == ["svmix", "qmix", "firl", "idm"]  # paper order
    eps = tabs.table_episodes([r for rs in plain.values() for r in rs])
    assert eps == [30, 60]
    rows = {r["variant"]: r for r in tabs.utility_rows(plain, eps)}
    m, s, n = rows["svmix"]["cells"][30]
    assert (round(m, 6), round(s, 6), n) == (0.2, round(math.sqrt(0.005), 6), 2)
    m, s, n = rows["qmix"]["cells"][30]
    assert (round(m, 6), round(s, 6), n) == (0.5, round(math.sqrt(0.13), 6), 3)
    m, s, n = rows["qmix"]["cells"][60]
    assert (round(m, 6), n) == (0.15, 2)
    md = tabs.md_utility_table(list(rows.values()), eps, "figureeight1")
    lines = {ln.split("|")[1].strip(): ln for ln in md.splitlines()[2:]}
    assert "| 0.200±0.071 | **0.250±0.071** |" in lines["SVMIX"]
    assert "| **0.500±0.361** | 0.150±0.071 |" in lines["QMIX"]
    assert "0.050 (n=1)" in lines["IDM"] and "**" not in lines["IDM"]
    assert "*0.171±0.016* | *0.186±0.009*" in lines["*SVMIX (paper)*"]  # SPEC 5 numbers
    assert "*MGAN (paper)*" in lines  # paper methods without our runs still shown
    assert tabs.idm_baseline(plain)[0] == pytest.approx(0.05)
    safety = {r["variant"]: r for r in tabs.safety_rows(plain)}
    c_mean, c_std, _ = safety["svmix"]["final_collision"]  # seeds: 0.5 and 0.0
    assert (c_mean, round(c_std, 4)) == (0.25, round(math.sqrt(0.125), 4))


def test_overhead_from_config(runs_dir):
    groups = tabs.group_runs(discover(runs_dir))["figureeight1"]
    rows = {v: tabs.overhead_row(v, rs) for v, rs in groups.items()}
    assert rows["svmix"]["overhead"] == 7 * 4 * 256 == 7168
    assert rows["firl"]["overhead"] == pytest.approx(8157.1)
    md = tabs.md_overhead_table(groups)
    assert "-12.13 %" in md  # (7168 - 8157.1) / 8157.1, the paper's saving
    assert "n/a" not in md.split("SVMIX")[1].split("\n")[0]


def test_report_writes_everything_and_names_incomplete(runs_dir, tmp_path):
    out = tmp_path / "report"
    res = build_report(runs_dir, out, bootstrap_reps=200)
    expected = {f"{stem}.{ext}" for stem in ("curves_figureeight1", "aggregate_figureeight1",
                                             "box_p") for ext in ("png", "svg")}
    assert expected <= set(res["figures"])
    for f in res["figures"]:
        assert (out / f).stat().st_size > 1000, f
    md = (out / "report.md").read_text()
    assert "`figureeight1/qmix/seed2` | unfinished: no checkpoints/final.pt" in md
    assert "`figureeight1/svmix/seed2` | missing" in md
    assert "**0.250±0.071**" in md and "IDM baseline" in md
    assert "REDUCED" not in md
    assert {i["run"] for i in res["incomplete"]} == {"figureeight1/qmix/seed2",
                                                    "figureeight1/svmix/seed2"}
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[:8] == ["scenario", "algo", "seed", "episode", "test_index",
                                 "utility", "mean_speed", "collided"]
    # 4 complete runs x 3 evals x 2 + qmix seed2 2 x 2 + idm 6 + firl 6 + study 2 x 5 x 2
    assert len(rows) == 24 + 4 + 6 + 6 + 20


def test_reduced_note_on_every_caption(runs_dir, tmp_path):
    note = "reduced run (svmix reproduce --quick): 3 seeds"
    m = json.loads((runs_dir / "sweep-manifest.json").read_text())
    m["runs"]["figureeight1/svmix/seed2"]["note"] = note
    (runs_dir / "sweep-manifest.json").write_text(json.dumps(m))
    md = (Path(build_report(runs_dir, tmp_path / "r", bootstrap_reps=50)["report"])
          .read_text())
    assert md.count("REDUCED RUN") == 1
    assert "svmix only: " + note in md and "the others ran it in full" in md
    captions = [ln for ln in md.splitlines() if ln.startswith(("Test U:", "Per seed",
                                                               "Interquartile", "*Figure",
                                                               "SVMIX test U", "Value dec"))]
    assert len(captions) >= 6 and all(note in c for c in captions), captions


def test_report_cli_errors_and_json(runs_dir, tmp_path, capsys):
    import argparse

    from svmix.commands import report as report_cmd
    parser = argparse.ArgumentParser()
    report_cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(["report", str(runs_dir), "--out", str(tmp_path / "o"),
                              "--bootstrap-reps", "20", "--json"])
    assert report_cmd.run(args) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 9
    bad = parser.parse_args(["report", str(tmp_path / "nope")])
    with pytest.raises(FileNotFoundError, match="runs dir not found"):
        report_cmd.run(bad)


# --- statistics ---------------------------------------------------------------------------

def test_iqm_by_hand():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    # n = 10: 2.5 trimmed each end -> (0.5*2 + 3+4+5+6 + 0.5*7) / 5
    assert iqm(np.arange(10)) == pytest.approx(4.5)
    # sorted 0 0 0 1 1 1 1 1000: the middle four are 0 1 1 1; the outlier seed is ignored
    assert iqm([0, 0, 1, 1, 1000, 1, 1, 0]) == pytest.approx(0.75)
    assert iqm([0.3, 0.2]) == pytest.approx(0.25)
    assert math.isnan(iqm([]))


def test_stratified_bootstrap_seedable_and_stratified():
    rng = np.random.default_rng(1)
    groups = [rng.normal(0, 1, 10), rng.normal(5, 1, 6)]
    a = stratified_bootstrap_ci(groups, reps=300, seed=7)
    assert a == stratified_bootstrap_ci(groups, reps=300, seed=7)
    assert a != stratified_bootstrap_ci(groups, reps=300, seed=8)
    assert a[1] <= a[0] <= a[2]
    # constant strata: every stratified resample has 3 ones and 3 fives, so the CI of the
    # mean is a point; resampling the pooled runs instead would spread it
    pt = stratified_bootstrap_ci([[1, 1, 1], [5, 5, 5]], np.mean, reps=200, seed=0)
    assert pt == pytest.approx((3.0, 3.0, 3.0))
    assert mean_std([0.15, 0.25])[1] == pytest.approx(math.sqrt(0.005))
    assert math.isnan(mean_std([0.3])[1])


# --- reports that cannot mislead -----------------------------------------------------------

def test_report_fails_on_zero_runs(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no runs under"):
        build_report(tmp_path / "empty", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_non_protocol_runs_are_flagged(tmp_path):
    s = "figureeight1"
    root = tmp_path / "runs"
    make_run(root, f"{s}/svmix/seed0", s, "svmix", 0, {0: _u(0, 0), 300: _u(0.2, 0.2)},
             episodes=300, eval_every=10, tests=5)
    d = make_run(root, f"{s}/svmix/seed1", s, "svmix", 1, {0: _u(0, 0), 300: _u(0.2, 0.2)},
                 episodes=300, eval_every=10, tests=1)
    cfg = (d / "config.yaml").read_text().replace("env:", "  horizon: 100\nenv:")
    (d / "config.yaml").write_text(cfg)
    md = Path(build_report(root, tmp_path / "r", bootstrap_reps=20)["report"]).read_text()
    section = md.split("## Runs that depart from the paper's protocol")[1].split("##")[0]
    assert "`figureeight1/svmix/seed1`" in section and "horizon 100" in section
    assert "test_episodes 1 (protocol: 5)" in section
    assert "`figureeight1/svmix/seed0`" not in section  # the protocol run is not flagged
    assert "NOT the paper's protocol: 1 of 2 runs" in md.splitlines()[2]
    assert md.count("NOT the paper's protocol") == 1  # said once, at the top
    assert "## Incomplete or missing runs\n" in md  # not in a heading
    captions = [ln for ln in md.splitlines() if ln.startswith(("Test U:", "*Figure"))]
    assert captions and all("Off the paper's protocol: see the note at the top" in c
                            for c in captions)


def test_a_benchmark_variant_is_flagged_as_another_mdp(tmp_path):
    s = "figureeight1-v2"
    root = tmp_path / "runs"
    make_run(root, f"{s}/qmix/seed0", s, "qmix", 0, {0: _u(0, 0), 300: _u(0.2, 0.2)},
             episodes=300, eval_every=10, tests=5)
    make_run(root, f"{s}/qmix/seed1", s, "qmix", 1, {0: _u(0, 0), 300: _u(0.2, 0.2)},
             episodes=300, eval_every=10, tests=5,
             extra_cfg="scenario:\n  id: figureeight1-v2\n  variants:\n    obs_mode: crossing\n")
    md = Path(build_report(root, tmp_path / "r", bootstrap_reps=20)["report"]).read_text()
    section = md.split("## Runs that depart from the paper's protocol")[1].split("##")[0]
    assert "`figureeight1-v2/qmix/seed1`" in section
    assert "variant obs_mode=crossing (protocol: figureeight1-v2 as registered)" in section
    assert "`figureeight1-v2/qmix/seed0`" not in section
    assert "NOT the paper's protocol: 1 of 2 runs" in md.splitlines()[2]


def test_no_ci_below_three_runs_and_aliases_merged(runs_dir, tmp_path):
    s = "figureeight1"
    # a vmix run is a qmix run under its other registered name
    make_run(runs_dir, f"{s}/vmix/seed3", s, "vmix", 3,
             {0: _u(0, 0), 30: _u(0.2, 0.2), 60: _u(0.2, 0.2)}, learner=VD)
    from svmix.nn.mixers import MIXERS
    assert MIXERS["vmix"] is MIXERS["qmix"]
    md = Path(build_report(runs_dir, tmp_path / "r", bootstrap_reps=50)["report"]).read_text()
    assert "| VMIX" not in md  # no method row of its own
    agg = md.split("### Aggregate score")[1].split("##")[0]
    rows = {ln.split("|")[1].strip(): ln for ln in agg.splitlines() if ln.startswith("| ")}
    assert "| 4 |" in rows["QMIX"] and "[" in rows["QMIX"]  # qmix seeds 0-2 + vmix seed 3
    for m in ("SVMIX", "IDM", "FIRL"):  # 2, 1, 1 runs
        assert "no CI" in rows[m] and "[" not in rows[m], rows[m]


def test_idm_line_always_said(tmp_path):
    s = "figureeight1"
    root = tmp_path / "runs"
    make_run(root, f"{s}/svmix/seed0", s, "svmix", 0, {0: _u(0, 0), 30: _u(0.2, 0.2)},
             summary={"idm_reference": {"utility_mean": 0.123, "episodes": 10}})
    md = Path(build_report(root, tmp_path / "r", bootstrap_reps=20)["report"]).read_text()
    assert "dashed black line: IDM baseline U = 0.123" in md
    # no IDM runs, but the curves draw the IDM tests the runs record: the text says so
    assert "no IDM runs here; the curves' IDM line, U = 0.123, is IDM on the learners' " \
           "own test traffic" in md
    assert "**IDM baseline:** no IDM runs.\n" not in md
    (root / f"{s}/svmix/seed0/summary.json").unlink()
    md = Path(build_report(root, tmp_path / "r", bootstrap_reps=20)["report"]).read_text()
    assert "no IDM line" in md and "dashed black line" not in md
    assert "**IDM baseline:** none: no IDM runs, and no IDM tests" in md
    for ln in md.splitlines():
        if ln.startswith("*Figure"):
            assert "band = ±1 std across seeds" in ln


def test_report_names_no_absolute_path(runs_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "r"
    md = Path(build_report(runs_dir.resolve(), out, bootstrap_reps=20,
                           command=f"svmix report {runs_dir.resolve()} --out {out}")
              ["report"]).read_text()
    assert str(tmp_path) not in md and "/tmp" not in md
    assert "under `../runs`" in md
    # the command as it reruns from where it ran, not relative to the report (--out .)
    assert "by `svmix report runs --out r` (run in `..`)" in md


def test_report_records_out_as_given(runs_dir, tmp_path, monkeypatch, capsys):
    import argparse

    from svmix.commands import report as report_cmd
    monkeypatch.chdir(tmp_path)
    parser = argparse.ArgumentParser()
    report_cmd.add_parser(parser.add_subparsers())
    for given in ("docs/out", str(tmp_path / "docs" / "out")):
        args = parser.parse_args(["report", "runs", "--out", given, "--bootstrap-reps", "20"])
        assert report_cmd.run(args) == 0
        md = (tmp_path / "docs" / "out" / "report.md").read_text()
        assert "by `svmix report runs --out docs/out` (run in `../..`)" in md, given
        assert "--out ." not in md


def test_a_pipe_in_a_table_cell_is_escaped():
    from svmix.experiments.report.tables import _cell
    assert _cell("2|E_t|*N_para/tau") == "2\\|E_t\\|*N_para/tau"
    assert _cell(7168.0) == "7168.0"


def test_paths_outside_the_report_folder_are_made_relative_once(tmp_path):
    # A runs dir that shares only "/" with the report folder: its relative form ends with
    # its absolute form, which must not be rewritten a second time.
    from pathlib import Path
    from svmix.experiments.report.build import _no_absolute_paths, _rel
    root, out = Path("/svmix-no-such-dir/runs"), tmp_path / "report"
    out.mkdir()
    rel = _rel(root, out)
    assert rel.endswith("/svmix-no-such-dir/runs") and rel.startswith("../")
    text = f"runs under `{rel}`, by `svmix report {root} --out {out}`"
    assert _no_absolute_paths(text, root, out) == \
        f"runs under `{rel}`, by `svmix report {rel} --out .`"


def test_seeds_short_of_the_protocol_are_named(runs_dir, tmp_path):
    """Without a sweep manifest nothing else says that seeds are missing: the report lists,
    per scenario and method, the seeds of the paper's protocol (10 on Figure Eight) that have
    no run folder; a study's hyperparameter cells are not methods and are left out."""
    res = build_report(runs_dir, tmp_path / "report", bootstrap_reps=50)
    short = {m["variant"]: m for m in res["missing_seeds"]}
    assert set(short) == {"svmix", "qmix", "idm", "firl"}
    assert short["svmix"]["missing"] == list(range(2, 10))  # seed2 is only in the manifest
    assert short["qmix"]["have"] == 3 and short["qmix"]["missing"] == list(range(3, 10))
    assert short["firl"]["want"] == 10
    md = (tmp_path / "report" / "report.md").read_text()
    assert "| figureeight1 | QMIX | 3 of 10 | seeds 3–9 |" in md
    # a complete set of seeds is not listed
    root = tmp_path / "full"
    for k in range(5):
        make_run(root, f"merge1/qmix/seed{k}", "merge1", "qmix", k,
                 {0: _u(0, 0), 30: _u(0.1, 0.1), 60: _u(0.2, 0.2)}, learner=VD)
    assert build_report(root, tmp_path / "r2", bootstrap_reps=50)["missing_seeds"] == []


def test_seed_ranges_are_compact():
    from svmix.experiments.report.build import _seed_ranges
    assert _seed_ranges([5, 6, 7, 9]) == "seeds 5–7, 9"
    assert _seed_ranges([3]) == "seed 3"


def test_terms_and_queue_table_on_the_merge(tmp_path):
    """The report shows U's speed term and headway penalty apart, and on the merge the exits
    and the waiting vehicles, from metrics.csv's columns (by hand: two seeds)."""
    root = tmp_path / "runs"
    for seed, (spd, pen, out, wait) in enumerate([(0.30, 0.01, 300, 60), (0.40, 0.03, 320, 80)]):
        d = root / f"merge1-v2/svmix/seed{seed}"
        (d / "checkpoints").mkdir(parents=True)
        (d / "config.yaml").write_text(
            f"protocol:\n  scenario: merge1-v2\n  algo: svmix\n  seed: {seed}\n  episodes: 30\n"
            "  eval_every: 30\n  test_episodes: 1\nenv:\n  num_agents: 13\n")
        (d / "metrics.csv").write_text(
            "episode,test_index,utility,mean_speed,collided,length,speed_term,"
            f"headway_penalty,exited,waiting_end\n0,0,0.1,5,0,750,0.1,0,10,5\n"
            f"30,0,{spd - pen},8,0,750,{spd},{pen},{out},{wait}\n")
        (d / "checkpoints" / "final.pt").write_text("x")
    rows = {r["label"]: r for r in tabs.term_rows(
        tabs.group_runs(discover(root))["merge1-v2"])}
    r = rows["SVMIX"]
    assert r["speed_term"][0] == pytest.approx(0.35) and r["headway_penalty"][0] == pytest.approx(0.02)
    assert r["exited"][0] == pytest.approx(310) and r["waiting_end"][0] == pytest.approx(70)
    md = Path(build_report(root, tmp_path / "r", bootstrap_reps=50)["report"]).read_text()
    assert "### U's terms and the queue" in md
    assert "| SVMIX | 2 | 0.330±0.057 | 0.350±0.071 | 0.020±0.014 | 310.0±14.1 | 70.0±14.1 |" in md


def test_reduced_label_names_the_methods_it_covers():
    """References added with fewer seeds must not label the full-protocol methods reduced."""
    from svmix.experiments.report.build import reduced_note
    from svmix.experiments.report.data import Run
    note = "reduced run (svmix reproduce with overrides): 5 seeds"
    full = [Run(f"fe/svmix/seed{k}", "fe", "svmix", k, "svmix") for k in range(2)]
    refs = [Run(f"fe/vdn/seed{k}", "fe", "vdn", k, "vdn", note=note) for k in range(2)]
    refs += [Run(f"fe/ippo/seed{k}", "fe", "ippo", k, "ippo", note=note) for k in range(2)]
    assert reduced_note(full + refs, None) == f"ippo, vdn only: {note}"
    assert reduced_note(refs, None) == note  # every run reduced: the note as it is
    assert reduced_note(full, None) is None
    assert reduced_note(full, "given") == "given"
