"""The headline table (svmix.experiments.report.headline) from fixture run folders, by hand."""

from __future__ import annotations


import pytest

from svmix.experiments.report.headline import headline_rows, main, markdown
from svmix.experiments.report.stats import iqm

from test_report import make_run


def _runs(root, algo, finals, late_collided=0.0, finished=True, seeds=None):
    for k, u in enumerate(finals):
        seed = k if seeds is None else seeds[k]
        make_run(root, f"figureeight1/{algo}/seed{seed}", "figureeight1", algo, seed,
                 {0: [(0.0, 1.0, 0.0)] * 2, 210: [(0.1, 2.0, late_collided)] * 2,
                  300: [(u, 8.0, 0.0), (u, 6.0, 0.0)]}, finished=finished, episodes=300,
                 eval_every=10, summary={"idm_reference": {"utility_mean": 0.12}})


def test_headline_rows_by_hand(tmp_path):
    paper, tuned = tmp_path / "paper", tmp_path / "tuned"
    _runs(paper, "svmix", [0.1, 0.2, 0.3, 0.4], late_collided=1.0)
    _runs(paper, "qmix", [0.5])
    _runs(paper, "qmix", [0.9], finished=False, seeds=[1])  # unfinished: left out
    _runs(tuned, "ippo", [0.3, 0.3, 0.3])
    t = headline_rows([paper, tuned], ["paper", "tuned"], "figureeight1", reps=200)
    rows = {(r["label"], r["algo"]): r for r in t["rows"]}
    assert [k for k in rows] == [("paper", "svmix"), ("paper", "qmix"), ("tuned", "ippo")]
    sv = rows["paper", "svmix"]
    assert sv["runs"] == 4 and sv["iqm"] == pytest.approx(iqm([0.1, 0.2, 0.3, 0.4]))
    assert sv["lo"] <= sv["iqm"] <= sv["hi"]
    # tests at episodes 210-300: 2 collided of 4 per run
    assert sv["collided"] == pytest.approx(0.5) and sv["speed"] == pytest.approx(7.0)
    assert sv["paper"] == pytest.approx(0.216)  # the paper's SVMIX at episode 210
    assert rows["paper", "qmix"]["runs"] == 1 and rows["tuned", "ippo"]["paper"] is None
    assert t["idm"][0] == pytest.approx(0.12) and "8 run(s)" in t["idm"][1]
    md = markdown(t)
    assert "| SVMIX | `paper` | 4 |" in md and "| IPPO | `tuned` | 3 | 0.300 [0.300, 0.300]" in md
    assert "50.0 %" in md and "IDM baseline" in md


def test_headline_cli_errors(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main([str(tmp_path / "nowhere")])
    assert "no such runs dir" in capsys.readouterr().err
    (tmp_path / "a").mkdir()
    with pytest.raises(SystemExit):
        main([str(tmp_path / "a"), "--label", "x", "--label", "y"])
    assert "give one per dir" in capsys.readouterr().err
    assert main([str(tmp_path / "a")]) == 0 and capsys.readouterr().out == ""
