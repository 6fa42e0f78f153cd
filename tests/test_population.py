"""Population training (issue 12): a member is its solo run, members never mix, a failing
member stops alone, a killed population resumes to the same results, members are grouped by
shape."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest
import torch

from svmix.algos.population import PopulationLearner, population_round
from svmix.algos.population.flat import StackedAdam
from svmix.algos.presets import resolve
from svmix.algos.rollout import train_round
from svmix.experiments import population as pop
from svmix.experiments.protocol import ProtocolConfig, train

ALGOS = ("svmix", "qmix", "vdn", "mgan", "mappo", "ippo", "firl")
SEEDS = (0, 1, 2, 3)
H = 60  # horizon: short rounds
BATCH = 32  # N_batch small enough for two updates in the first round


def _build(algo, preset, seed, **over):
    pc = ProtocolConfig(scenario="figureeight1", algo=algo, seed=seed, horizon=H)
    env, _, policy, gen = pop.build_member(pc, resolve(preset, algo, {"batch_size": BATCH,
                                                                      **over}))
    return env, policy, gen


def _record_solo(policy):
    """Wrap the solo learner: the first update's segment and the gradients of its first
    actor and value steps (after clipping, as the optimiser sees them)."""
    rec = {"segs": [], "grads": {}}
    update = policy.update

    def spy_update(seg):
        rec["segs"].append(seg)
        return update(seg)

    policy.update = spy_update
    for name, opt, params in (("actor", policy.actor_opt, list(policy.actor.parameters())),
                              ("value", policy.value_opt, None)):
        params = params or [p for g in opt.param_groups for p in g["params"]]
        step = opt.step

        def spy_step(*a, _step=step, _name=name, _params=params, **k):
            if _name not in rec["grads"]:
                rec["grads"][_name] = [None if p.grad is None else p.grad.clone()
                                       for p in _params]
            return _step(*a, **k)

        opt.step = spy_step
    return rec


@pytest.mark.parametrize("preset", ["paper", "tuned"])
@pytest.mark.parametrize("algo", ALGOS)
def test_member_equals_its_solo_run(algo, preset, monkeypatch):
    _check_members_equal_solo_runs(algo, preset, SEEDS, monkeypatch)


@pytest.mark.parametrize("preset", ["paper", "tuned"])
@pytest.mark.parametrize("algo", ["svmix", "qmix", "firl"])
def test_a_population_of_one_equals_its_solo_run(algo, preset, monkeypatch):
    # a population of one takes the plain products, fused Adam and fused clip
    _check_members_equal_solo_runs(algo, preset, (2,), monkeypatch)


@pytest.mark.parametrize("algo", ["qmix", "ippo", "firl"])
def test_a_population_of_one_acts_with_its_updated_parameters(algo):
    # A population of one acts through its solo actor module, aliased to the stacked rows:
    # after the round's first update its segments must still be its solo run's.
    env, policy, _ = _build(algo, "paper", 2)
    rec = _record_solo(policy)
    train_round(policy, env)
    env1, one, gen = _build(algo, "paper", 2)
    L = PopulationLearner([one], [gen])
    segs = []
    update = L.update

    def spy_update(ids, ss):
        segs.append(ss[0])
        return update(ids, ss)

    L.update = spy_update
    population_round(L, {0: env1}, [0])
    assert len(segs) == len(rec["segs"]) >= 2
    for mine, theirs in zip(segs[1:], rec["segs"][1:]):  # acted after an update
        torch.testing.assert_close(mine.actions, theirs.actions, rtol=0, atol=1e-5)


def _check_members_equal_solo_runs(algo, preset, seeds, monkeypatch):
    SEEDS = seeds
    solo = {}
    for s in SEEDS:
        env, policy, _ = _build(algo, preset, s)
        init = [p.detach().clone() for p in policy.parameters()]
        rec = _record_solo(policy)
        train_round(policy, env)
        solo[s] = (init, rec)

    built = [_build(algo, preset, s) for s in SEEDS]
    L = PopulationLearner([b[1] for b in built], [b[2] for b in built])
    for k, s in enumerate(SEEDS):  # initial parameters: the solo run's, exactly
        member_init = [p.detach().clone() for p in L.member(k).parameters()]
        for a, b in zip(solo[s][0], member_init):
            assert torch.equal(a, b)
    segs, grads = [], {}
    update, adam_step = L.update, StackedAdam.step

    def spy_update(ids, ss):
        segs.append((list(ids), ss))
        return update(ids, ss)

    def spy_step(self, g, ids):
        name = "actor" if self is L.actor_opt else "value"
        grads.setdefault(name, ([t.clone() for t in g], ids.tolist()))
        return adam_step(self, g, ids)

    monkeypatch.setattr(L, "update", spy_update)
    monkeypatch.setattr(StackedAdam, "step", spy_step)
    population_round(L, {k: b[0] for k, b in enumerate(built)}, list(range(len(SEEDS))))

    ids0, segs0 = segs[0]
    assert ids0 == list(range(len(SEEDS)))  # every member's first segment is ready together
    for k, s in enumerate(SEEDS):
        rec = solo[s][1]
        torch.testing.assert_close(segs0[k].actions, rec["segs"][0].actions, rtol=0, atol=1e-6)
        torch.testing.assert_close(segs0[k].obs, rec["segs"][0].obs, rtol=0, atol=1e-6)
        for name in ("actor", "value"):
            g_pop, _ = grads[name]
            for t, g_solo in zip(g_pop, rec["grads"][name]):
                ref = torch.zeros_like(t[k]) if g_solo is None else g_solo
                torch.testing.assert_close(t[k], ref, rtol=1e-5, atol=1e-6)


def _specs(tmp, algo="qmix", seeds=(0, 1, 2), episodes=4, **learner):
    return [pop.MemberSpec(ProtocolConfig(scenario="figureeight1", algo=algo, seed=s,
                                          episodes=episodes, eval_every=2, horizon=50),
                           resolve("paper", algo, learner), tmp) for s in seeds]


def _metrics(path):
    with open(path / "metrics.csv") as f:
        return [(r["episode"], r["test_index"], float(r["utility"])) for r in csv.DictReader(f)]


def _run_dir(root, algo, seed):
    return root / "figureeight1-v2" / algo / f"seed{seed}"


def test_population_run_folders_match_solo_runs(tmp_path):
    out = pop.train_population(_specs(tmp_path / "pop"), progress=False)
    assert [s["seed"] for s in out] == [0, 1, 2]
    spec = _specs(tmp_path / "solo")[1]
    train(spec.pc, spec.lc, runs_dir=tmp_path / "solo", progress=False, tensorboard=False)
    a = _metrics(_run_dir(tmp_path / "pop", "qmix", 1))
    b = _metrics(_run_dir(tmp_path / "solo", "qmix", 1))
    assert [r[:2] for r in a] == [r[:2] for r in b]
    np.testing.assert_allclose([r[2] for r in a], [r[2] for r in b], rtol=0, atol=1e-6)
    cfg = (_run_dir(tmp_path / "pop", "qmix", 1) / "config.yaml").read_text()
    assert "population:" in cfg


def test_nan_member_is_stopped_and_marked_alone(tmp_path, monkeypatch):
    pop.train_population(_specs(tmp_path / "clean", seeds=(0, 2)), progress=False)
    update = PopulationLearner.update
    calls = {"n": 0}

    def poisoned(self, ids, segs):
        logs = update(self, ids, segs)
        calls["n"] += 1
        if calls["n"] == 3 and 1 in ids:  # member 1 (seed 1) blows up mid-training
            with torch.no_grad():
                self.actor.tensors[0][1].fill_(float("nan"))
        return logs

    monkeypatch.setattr(PopulationLearner, "update", poisoned)
    out = pop.train_population(_specs(tmp_path / "nan"), progress=False)
    assert out[1]["failed"] == "parameters are not finite"
    bad = _run_dir(tmp_path / "nan", "qmix", 1)
    marked = json.loads((bad / "failed.json").read_text())
    assert marked["reason"] == "parameters are not finite"
    assert not (bad / "checkpoints" / "final.pt").exists()
    assert (bad / "checkpoints" / "latest.pt").exists()  # its last good checkpoint stays
    for k, seed in ((0, 0), (2, 2)):  # the others are what they are without it (a batch
        # of another size may round differently in the last bits, nothing more)
        a = _metrics(_run_dir(tmp_path / "nan", "qmix", seed))
        b = _metrics(_run_dir(tmp_path / "clean", "qmix", seed))
        assert [r[:2] for r in a] == [r[:2] for r in b]
        np.testing.assert_allclose([r[2] for r in a], [r[2] for r in b], rtol=0, atol=1e-6)
        assert (_run_dir(tmp_path / "nan", "qmix", seed) / "checkpoints" / "final.pt").exists()


def test_killed_population_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch):
    ref = pop.train_population(_specs(tmp_path / "ref", algo="svmix"), progress=False)
    rounds = {"n": 0}
    real_round = pop.population_round

    def dies_in_round_3(*a, **k):
        rounds["n"] += 1
        if rounds["n"] == 3:
            raise KeyboardInterrupt
        return real_round(*a, **k)

    monkeypatch.setattr(pop, "population_round", dies_in_round_3)
    with pytest.raises(KeyboardInterrupt):
        pop.train_population(_specs(tmp_path / "run", algo="svmix"), progress=False)
    monkeypatch.setattr(pop, "population_round", real_round)
    for s in (0, 1, 2):
        assert not (_run_dir(tmp_path / "run", "svmix", s) / "checkpoints" / "final.pt").exists()
    resumed = [dataclasses.replace(sp, resume=True) for sp in _specs(tmp_path / "run",
                                                                     algo="svmix")]
    out = pop.train_population(resumed, progress=False)
    for s in (0, 1, 2):
        assert _metrics(_run_dir(tmp_path / "run", "svmix", s)) == \
            _metrics(_run_dir(tmp_path / "ref", "svmix", s))
        assert out[s]["env_steps"] == ref[s]["env_steps"]


def test_members_are_grouped_by_shape():
    pc = ProtocolConfig(scenario="figureeight1", algo="svmix", seed=0)
    specs = [(pc, resolve("paper", "svmix")),
             (dataclasses.replace(pc, seed=1), resolve("paper", "svmix", {"keep_prob": 0.3})),
             (pc, resolve("paper", "svmix", {"order": 2})),
             (pc, resolve("paper", "svmix", {"lr_actor": 1e-3, "num_filters": 16})),
             (dataclasses.replace(pc, algo="qmix"), resolve("paper", "qmix")),
             (dataclasses.replace(pc, seed=2), resolve("tuned", "svmix")),
             (dataclasses.replace(pc, seed=3), resolve("paper", "svmix", {"lr_value": 3e-3}))]
    assert pop.group_members(specs) == [[0, 1, 6], [2], [3], [4], [5]]


def test_members_with_their_own_keep_prob_match_their_solo_runs(tmp_path):
    specs = [pop.MemberSpec(ProtocolConfig(scenario="figureeight1", algo="svmix", seed=s,
                                           episodes=2, eval_every=2, horizon=50),
                            resolve("paper", "svmix", {"keep_prob": p}), tmp_path / f"p{p}")
             for s, p in ((0, 0.3), (1, 0.9))]
    out = pop.train_population(specs, progress=False)
    assert len({tuple(o["population"]["seeds"]) for o in out}) == 1  # one population
    for sp, o in zip(specs, out):
        solo = train(sp.pc, sp.lc, runs_dir=tmp_path / "solo" / str(sp.lc.keep_prob),
                     progress=False, tensorboard=False)
        assert o["final_test_utility_mean"] == pytest.approx(solo["final_test_utility_mean"],
                                                             abs=1e-6)


def test_a_population_member_resumes_solo_and_evaluates(tmp_path):
    from svmix.experiments.protocol import evaluate_checkpoint
    pop.train_population(_specs(tmp_path, seeds=(0, 1), episodes=2), progress=False)
    spec = _specs(tmp_path, seeds=(1,), episodes=2)[0]
    s = train(spec.pc, spec.lc, runs_dir=tmp_path, resume=True, resume_episodes=4,
              progress=False, tensorboard=False)
    assert s["episodes_trained"] == 4
    ev = evaluate_checkpoint(_run_dir(tmp_path, "qmix", 0), episodes=2)
    assert len(ev["episodes"]) == 2


def test_bad_population_inputs_are_refused_before_anything_is_written(tmp_path):
    specs = _specs(tmp_path, seeds=(0, 0))
    with pytest.raises(ValueError, match="same run folder"):
        pop.train_population(specs, progress=False)
    sumo = [dataclasses.replace(sp, pc=dataclasses.replace(sp.pc, backend="sumo"))
            for sp in _specs(tmp_path)]
    with pytest.raises(ValueError, match="native backend"):
        pop.train_population(sumo, progress=False)
    assert not any(tmp_path.iterdir())
