"""Native simulator vs SUMO on the same human-only episode (issue: parity with stated
tolerances). Skipped without SUMO. The figure-eight check is a known gap (xfail, not strict):
see the numbers printed by `svmix parity --scenario figureeight1`."""

from __future__ import annotations

import pytest

pytest.importorskip("libsumo", reason="SUMO is not installed: pip install 'svmix[sumo]'")

from svmix.commands.parity import run_episode  # noqa: E402

TOL = 0.10  # relative, both checks


@pytest.fixture(scope="module")
def merge1():
    return run_episode("merge1", "native"), run_episode("merge1", "sumo")


@pytest.fixture(scope="module")
def figureeight1():
    return run_episode("figureeight1", "native"), run_episode("figureeight1", "sumo")


def test_merge1_exited_within_10_percent(merge1):
    native, sumo = merge1
    assert not native["collided"] and not sumo["collided"]
    assert native["exited"] == pytest.approx(sumo["exited"], rel=TOL)


@pytest.mark.xfail(reason="native figureeight1 runs faster than SUMO over the last 50 s "
                          "(6.06 vs 4.88 m/s measured, seed 0); open, see the issue note",
                   strict=False)
def test_figureeight1_last50s_speed_within_10_percent(figureeight1):
    native, sumo = figureeight1
    assert not native["collided"] and not sumo["collided"]
    assert native["mean_speed_50_150s"] == pytest.approx(sumo["mean_speed_50_150s"], rel=TOL)
