"""The versioned benchmarks: each registered version's golden trajectory (bit for bit, both
step paths), the IDs and their errors."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from golden_versions import GOLDEN, record

import svmix
from svmix import registry

FIXTURE = Path(__file__).parent / "fixtures" / "golden_versions.npz"


@pytest.fixture(scope="module")
def golden():
    with np.load(FIXTURE) as f:
        return {k: f[k] for k in f.files}


def test_every_registered_version_has_a_golden_trajectory(golden):
    recorded = {k.split("/", 1)[0] for k in golden}
    assert set(registry.VERSIONS) == set(GOLDEN) == recorded


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "separate-calls"])
@pytest.mark.parametrize("version", sorted(GOLDEN))
def test_version_follows_its_golden_trajectory(golden, version, fused):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", np.exceptions.ComplexWarning)  # a pinned bad action
        got = record(version, fused=fused)
    ref = {k.split("/", 1)[1]: v for k, v in golden.items() if k.startswith(version + "/")}
    assert sorted(got) == sorted(ref)
    for k in ref:
        if k.startswith("scalar."):
            assert got[k].dtype == ref[k].dtype, k
            assert np.array_equal(got[k], ref[k], equal_nan=ref[k].dtype.kind == "f"), k
    differs = [str(k) for k, a, b in zip(ref["key_names"], got["key_digests"],
                                         ref["key_digests"]) if a != b]
    assert list(got["key_names"]) == list(ref["key_names"])
    assert not differs, f"{version} no longer does what it did: {differs}"
    assert np.array_equal(got["step_digests"], ref["step_digests"])
    assert np.array_equal(got["draw"], ref["draw"])


def test_bare_names_are_the_latest_versions():
    assert registry.resolve("merge1") == "merge1-v2"
    assert registry.resolve("figureeight1") == "figureeight1-v2"
    assert svmix.make_vec_env("merge1").scenario == registry.VERSIONS["merge1-v2"][0]
    assert registry.VERSIONS["merge1-v1"][0].reward == "distance"


@pytest.mark.parametrize("bad,says,lists", [
    ("merge1-v7", "merge1 has merge1-v1, merge1-v2", "merge1-v2"),
    ("bottleneck0", "is unknown: must be one of figureeight0", "merge2-v2"),
    ("figureeight1-v0", "has no such version", "figureeight1-v1"),
])
def test_unknown_id_or_version_is_one_line(bad, says, lists):
    with pytest.raises(ValueError) as e:
        svmix.make_vec_env(bad)
    msg = str(e.value)
    assert says in msg and "\n" not in msg
    assert lists in msg  # the valid IDs are listed


def test_variants_and_modified_fields_are_named():
    sc = registry.get_scenario("merge1", reward="distance")
    assert registry.variant_fields(sc) == {"reward": "distance"}
    assert registry.label(sc) == "merge1-v2 (reward='distance')"
    mod = registry.get_scenario("figureeight1", human_noise_std=0.0)
    assert registry.modified_fields(mod) == {"human_noise_std": 0.0}
    assert "modified: human_noise_std=0.0" in registry.label(mod)
    with pytest.raises(ValueError, match="not a variant of merge1-v2"):
        registry.check_variants("merge1", {"speed_dev": 0.0})
    with pytest.raises(ValueError, match="desired_gap_m acts only with reward='distance'"):
        registry.check_variants("merge1", {"desired_gap_m": 5.0})
    registry.check_variants("merge1", {"reward": "distance", "desired_gap_m": 5.0})
    with pytest.raises(ValueError, match="rl_protected is not a variant of merge1-v2"):
        registry.check_variants("merge1", {"rl_protected": False})


def test_benchmarks_command_lists_versions_and_variants(capsys):
    import json

    from svmix.cli import main
    assert main(["benchmarks", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ids = [r["id"] for r in out["versions"]]
    assert ids == list(registry.VERSIONS)
    latest = {r["id"] for r in out["versions"] if r["latest"]}
    assert latest == set(registry.LATEST.values()) and "merge1-v1" not in latest
    assert set(out["variants"]) == set(registry.VARIANT_FIELDS)
