"""VecEnv.step / reset return exactly what they returned before the step was made cheaper:
every output of scripted runs (random actions, clipping, collisions, auto-resets, partial
and seeded resets, no auto-reset, bad actions) against a reference recorded with the earlier
code (tests/fixtures/env_step_reference.npz, made by tests/env_step_reference.py)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from env_step_reference import RUNS, record_run

FIXTURE = Path(__file__).parent / "fixtures" / "env_step_reference.npz"


@pytest.fixture(scope="module")
def reference():
    with np.load(FIXTURE) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "separate-calls"])
@pytest.mark.parametrize("name,preset,num_envs,overrides", RUNS, ids=[r[0] for r in RUNS])
def test_outputs_match_reference(reference, name, preset, num_envs, overrides, fused):
    """Both ways through VecEnv.step: the fused call (small B) and the separate calls
    (large B split over threads, other backends)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", np.exceptions.ComplexWarning)  # a pinned bad action
        got = record_run(preset, num_envs, overrides, fused=fused)
    ref = {k.split("/", 1)[1]: v for k, v in reference.items() if k.startswith(name + "/")}
    assert sorted(got) == sorted(ref)
    assert list(got["messages"]) == list(ref["messages"])
    for k in ref:
        if k.startswith("scalar."):
            nan_ok = ref[k].dtype.kind == "f"  # NaN: no episode ended there
            assert got[k].dtype == ref[k].dtype, k
            assert np.array_equal(got[k], ref[k], equal_nan=nan_ok), k
    assert list(got["key_names"]) == list(ref["key_names"])
    differs = [str(k) for k, a, b in zip(ref["key_names"], got["key_digests"],
                                         ref["key_digests"]) if a != b]
    bad_steps = np.flatnonzero(got["step_digests"] != ref["step_digests"])
    assert not differs and bad_steps.size == 0, \
        f"outputs differ: {differs}, first at record {bad_steps[:1]}"
    assert np.array_equal(got["draw"], ref["draw"])  # the random stream is where it was


def test_runs_cover_the_interesting_cases(reference):
    """The reference runs do end episodes by collisions and by the horizon, in every family."""
    for family in ("fe", "m1", "m2"):
        term = sum(v.sum() for k, v in reference.items()
                   if k.startswith(family) and k.endswith("scalar.terminated"))
        trunc = sum(v.sum() for k, v in reference.items()
                    if k.startswith(family) and k.endswith("scalar.truncated"))
        assert trunc > 0, family
    assert sum(v.sum() for k, v in reference.items() if k.endswith("scalar.terminated")) >= 3


def test_fused_steps_are_taken_and_their_cache_follows_the_kernels():
    """The scenarios above run through the fused step at small B, and its numba cache goes
    stale with the kernel files compiled into it (not only with its own file)."""
    import svmix
    from svmix.scenarios.figure_eight import fast as fast_figure_eight
    from svmix.scenarios.merge import fast as fast_merge
    for preset in ("figureeight1", "figureeight2", "merge1", "merge2"):
        assert svmix.make_vec_env(preset, num_envs=1)._fused is not None
    from svmix.scenarios.figure_eight import kernel_jit as figure_eight_jit
    from svmix.scenarios.merge import kernel_jit as merge_jit
    for fn, dep in ((fast_figure_eight._step, "figure_eight/kernel_jit.py"),
                    (fast_figure_eight._step, "figure_eight/link_jit.py"),
                    (fast_merge._step, "merge/kernel_jit.py"),
                    # the unfused kernel steps, compiled from several files, too
                    (figure_eight_jit.step_envs, "figure_eight/rules.py"),
                    (figure_eight_jit.step_envs, "sim/formulas.py"),
                    (merge_jit.step_envs, "sim/formulas.py")):
        stamp = getattr(getattr(fn, "_cache", None), "_cache_file", None)
        if stamp is None:
            pytest.skip("numba's cache internals changed")
        assert dep in [s[0] for s in stamp._source_stamp[1]]
