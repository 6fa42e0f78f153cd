"""benchmarks/firl_messages.py: a table row from two runs' summaries, and a clear stop when
FIRL never reached a consensus round."""

import importlib.util
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "firl_messages", Path(__file__).resolve().parents[1] / "benchmarks" / "firl_messages.py")
firl_messages = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(firl_messages)


def test_row_counts_updates_and_savings_from_the_summaries():
    # central FIRL, N = 7: 12 rounds of 7 uploads of 9,795 numbers over 120 updates
    firl = {"comm_numbers_sent": 12 * 7 * 9795, "comm_overhead_per_update": 12 * 7 * 9795 / 120,
            "n_para": 9795, "tau": 10}
    row = firl_messages.message_row("figureeight1", "complete", 7, firl,
                                    {"comm_overhead_per_update": 7168})
    assert row["updates"] == 120
    assert row["per_update"] == pytest.approx(6856.5) == row["paper_formula"]
    assert row["saving_vs_paper"] == pytest.approx(100 * (1 - 7168 / 6856.5))


def test_a_run_without_a_consensus_round_stops_with_a_message():
    firl = {"comm_numbers_sent": 0, "comm_overhead_per_update": 0.0, "n_para": 9795, "tau": 10}
    with pytest.raises(SystemExit, match="sent nothing.*more --episodes"):
        firl_messages.message_row("merge1", "complete", 13, firl,
                                  {"comm_overhead_per_update": 13312})
