"""The member-axis benchmarks time like with like: benchmarks/bench_member_axis.py's three
ways (batched products, torch.func vmap, a loop of solo modules) give every member the same
gradient, and benchmarks/bench_update_of_one.py's solo learner and population of one end
its timed updates with the same parameters (to float rounding)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import torch

_ROOT = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, _ROOT / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_three_ways_give_each_member_the_same_gradient():
    bench = _load("bench_member_axis")
    from svmix.algos.population import PopulationLearner

    solos, gens, env = bench._build("figureeight1", "qmix", "paper", 2)
    L = PopulationLearner(solos, gens)
    x = bench._inputs(env, 2, 16, torch.Generator().manual_seed(0))
    batched = bench._norms(bench.batched_step(L, x))
    vmapped = bench._norms(bench.VmapStep(solos)(x))
    looped = bench._norms(bench.loop_step(solos, x))
    assert batched.shape == (2,) and bool((batched > 0).all())
    assert not torch.allclose(batched[0], batched[1])  # two members, two gradients
    torch.testing.assert_close(vmapped, batched, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(looped, batched, rtol=1e-4, atol=1e-6)


def test_solo_and_population_of_one_do_the_same_updates():
    bench = _load("bench_update_of_one")
    pair = bench.build_pair("figureeight1", "qmix", "paper", updates=1)
    solo, one, segs = pair
    assert len(segs) == 1
    before = [p.detach().clone() for p in solo.actor.parameters()]
    r = bench.measure("figureeight1", "qmix", "paper", updates=1, rounds=2, pair=pair)
    assert r["solo_ms"] > 0 and r["population_ms"] > 0
    after = [p.detach() for p in solo.actor.parameters()]
    assert any(not torch.equal(a, b) for a, b in zip(before, after))  # it did update
    for p, q in zip(after, one.member(0).actor.parameters()):
        # and the population of one did the same (to float rounding: one backward pass
        # over both losses against the solo learner's two)
        torch.testing.assert_close(q.detach(), p, rtol=1e-4, atol=1e-6)
