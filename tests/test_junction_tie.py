"""The crossing's same-step tie, figureeight*-v2: an RL car under commands that meets a
junction foe on its internal lane stops within one step, as SUMO 1.28 stops it under Flow's
slowDown commands and speed mode 1; v1 braked it at most at the emergency deceleration, so
the pair collided natively where SUMO's does not. The traffic is the one that collided."""

from __future__ import annotations

import numpy as np
import pytest

import svmix
from svmix.backends import make_kernel

from reference_sim import ReferenceFigureEight

#: figureeight1, the final QMIX policy of the `tuned` experiment (seed 0), test traffic of
#: evaluation 21, episode 3, at step 170: positions, speeds, time on an internal lane; then
#: the policy's commands of steps 171-190. Natively on v1, RL cars 3 and 11 enter the
#: crossing in the same step (185) and collide; SUMO 1.28 stops car 11 dead instead.
TIE_X = [156.774029759673, 189.158720475465, 207.961465980914, 233.579735499366, 248.918126499104, 299.381693696516, 320.058244695022, 361.194774644662, 379.84700405707, 404.479013393344, 0.979441747494, 23.199854305909, 56.543745121169, 135.150091583302]
TIE_V = [13.747346437224, 11.05413858946, 10.354096397592, 7.293474492761, 8.907697973628, 12.866651441601, 13.328275261573, 11.035926357454, 11.455927621281, 10.846000402479, 10.0999801907, 6.38509593061, 9.859457531349, 13.731359423726]
TIE_T_IN = [0.0, 0.0, 0.0, 0.0, 1.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
TIE_ACTIONS = [
    [2.769263744354, 2.734566926956, 2.746726036072, 2.042187452316, 2.138535499573, 2.617416381836, 2.720747947693],
    [2.768901824951, 2.735921382904, 2.743873119354, 2.024817228317, 2.152913331985, 2.6226541996, 2.719265222549],
    [2.768556594849, 2.737344741821, 2.740729093552, 2.008324623108, 2.167856454849, 2.627786159515, 2.717838048935],
    [2.768178224564, 2.737997055054, 2.737103939056, 1.992260217667, 2.182849407196, 2.633184909821, 2.716479063034],
    [2.767601251602, 2.738861083984, 2.733261585236, 1.976323604584, 2.197957038879, 2.638475894928, 2.715074539185],
    [2.766972064972, 2.739730834961, 2.729163408279, 1.960843324661, 2.212801218033, 2.643994808197, 2.713641643524],
    [2.766334533691, 2.740614414215, 2.7248005867, 1.946032524109, 2.228132247925, 2.649426698685, 2.71235704422],
    [2.765712738037, 2.741454124451, 2.720123052597, 1.93262052536, 2.243648052216, 2.654903411865, 2.711180210114],
    [2.765086174011, 2.742270946503, 2.715147018433, 1.920297622681, 2.259170055389, 2.660109996796, 2.709982872009],
    [2.764449834824, 2.743122339249, 2.709886550903, 1.9087266922, 2.274697065353, 2.66537976265, 2.708874225616],
    [2.763826370239, 2.743968963623, 2.704358577728, 1.898505210876, 2.290464639664, 2.670517206192, 2.707857608795],
    [2.762896537781, 2.744683742523, 2.698523283005, 1.889095067978, 2.30442070961, 2.673201560974, 2.706904888153],
    [2.761535644531, 2.745283842087, 2.692359924316, 1.880955696106, 2.318124294281, 2.675699234009, 2.705942630768],
    [2.759749889374, 2.745689868927, 2.685911655426, 1.874819040298, 2.330264568329, 2.677884101868, 2.705340147018],
    [2.757503032684, 2.745997905731, 2.679033756256, 1.86946606636, 2.340087413788, 2.679449081421, 2.704944610596],
]


def _kernel(version: str):
    sc = svmix.get_scenario(version, human_noise_std=0.0)
    k = make_kernel(sc, 1, seed=0)
    k.x[0], k.v[0], k.time_in_junction[0] = TIE_X, TIE_V, TIE_T_IN
    k._refresh()
    return sc, k


def _drive(version: str, commands: bool = True):
    """Speeds of every step and the step of the first collision (None if none)."""
    sc, k = _kernel(version)
    speeds, hit = [k.v[0].copy()], None
    for t, a in enumerate(TIE_ACTIONS):
        ev = k.step(np.array([a]) if commands else None)
        speeds.append(k.v[0].copy())
        if ev.collided[0]:
            hit = (171 + t, bool(ev.conflict[0]))
            break
    return np.array(speeds), hit


def test_v1_lets_the_same_step_pair_collide_at_the_crossing():
    speeds, hit = _drive("figureeight1-v1")
    assert hit == (185, True)
    # car 11 brakes, but never by more than the emergency deceleration in one step
    drops = -np.diff(speeds[:, 11])
    assert drops.max() <= svmix.get_scenario("figureeight1-v1").emergency_decel_mps2 * 0.1 + 1e-9


def test_v2_stops_the_slower_car_dead_and_nobody_collides():
    speeds, hit = _drive("figureeight1-v2")
    assert hit is None and len(speeds) == len(TIE_ACTIONS) + 1
    drops = -np.diff(speeds[:, 11])
    assert drops.max() > 3.0  # SUMO: 8.4 m/s to 0 in one step
    assert speeds[:, 11].min() == 0.0
    assert speeds[-1, 3] > 9.0  # car 3, the faster, drove on


def test_without_commands_the_versions_drive_the_same():
    """Human-only (and IDM-driven RL cars) are untouched by v2."""
    a, _ = _drive("figureeight1-v1", commands=False)
    b, _ = _drive("figureeight1-v2", commands=False)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("version", ["figureeight1-v1", "figureeight1-v2"])
def test_the_kernel_matches_the_reference_through_the_tie(version):
    sc, k = _kernel(version)
    ref = ReferenceFigureEight(sc, k.x[0], k.v[0], k.time_in_junction[0])
    for t, a in enumerate(TIE_ACTIONS):
        ev = k.step(np.array([a]))
        rear, conflict = ref.step(list(a))
        np.testing.assert_allclose(k.x[0], ref.x, rtol=0, atol=1e-9, err_msg=f"x, step {t}")
        np.testing.assert_allclose(k.v[0], ref.v, rtol=0, atol=1e-9, err_msg=f"v, step {t}")
        assert (bool(ev.rear_end[0]), bool(ev.conflict[0])) == (rear, conflict)
        if conflict:
            break
