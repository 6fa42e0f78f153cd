"""benchmarks/collision_study.py classifies a collision from the kernel's state: driven until
RL commands (not held at the junction) cause a crossing collision, it finds one vehicle in
each conflict zone, names their kinds and the commands of that step."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

import svmix

_SPEC = importlib.util.spec_from_file_location(
    "collision_study", Path(__file__).resolve().parents[1] / "benchmarks" / "collision_study.py")
collision_study = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(collision_study)


def test_a_crossing_collision_is_classified():
    env = svmix.make_vec_env("figureeight2", num_envs=3, seed=7, auto_reset=False,
                             rl_protected=False)
    env.reset(seed=1)
    rng = np.random.default_rng(11)
    for _ in range(1500):
        a = rng.normal(0.0, 4.0, (3, env.num_agents))
        _, _, _, term, _, info = env.step(a)
        if term.any():
            break
    assert term.any(), "no collision to classify"
    b = int(np.flatnonzero(term)[0])
    rec = collision_study.classify(env.kernel, b, a, info)
    assert rec["crossing"] or rec["rear_end"]
    if rec["crossing"]:
        assert len(rec["vehicles"]) == 2 and rec["vehicles"][0] != rec["vehicles"][1]
        assert rec["kinds"] == ["rl", "rl"]  # figureeight2: every vehicle is RL
        assert set(rec["rl_commands"]) == {str(m) for m in rec["vehicles"]}
        assert isinstance(rec["same_step_entry"], bool)
    rows = collision_study.summarise([{"run": "r", "backend": "native", "episodes": 3,
                                       "collisions": [rec]}])
    assert rows[0]["collided"] == 1 and rows[0]["rl_involved"] == 1


def test_test_episodes_record_the_kind_of_collision():
    """rollout.evaluate's records say whether a test episode ended at the crossing or by a
    rear-end collision (metrics.csv's conflict_collision / rear_end_collision)."""
    from svmix.algos.rollout import evaluate
    env = svmix.make_vec_env("figureeight2", num_envs=3, seed=7, rl_protected=False)
    env.reset(seed=1)
    rng = np.random.default_rng(11)
    recs = evaluate(lambda obs: rng.normal(0.0, 4.0, (3, env.num_agents)), env)
    assert any(r["collided"] for r in recs)
    for r in recs:
        kinds = r["conflict_collision"] + r["rear_end_collision"]
        assert (kinds > 0) == bool(r["collided"])


def test_the_per_method_table_sums_each_methods_runs_per_backend():
    row = dict(episodes=5, crossing_same_step=0, crossing_other=0, rear_end=0, rl_involved=0,
               actions="mean")
    rows = [{**row, "run": "R/figureeight1-v1/qmix/seed0", "backend": "native", "collided": 2,
             "crossing_same_step": 2},
            {**row, "run": "R/figureeight1-v1/qmix/seed1", "backend": "native", "collided": 0},
            {**row, "run": "R/figureeight1-v1/qmix/seed0", "backend": "sumo", "collided": 1},
            {**row, "run": "R/figureeight1-v1/svmix/seed0", "backend": "native", "collided": 0}]
    got = {(r["method"], r["backend"]): r for r in collision_study.per_method(rows)}
    assert set(got) == {("qmix", "native"), ("qmix", "sumo"), ("svmix", "native")}
    q = got["qmix", "native"]
    assert (q["runs"], q["episodes"], q["collided"], q["crossing_same_step"],
            q["runs_collided"]) == (2, 10, 2, 2, 1)
    assert got["svmix", "native"]["runs_collided"] == 0
