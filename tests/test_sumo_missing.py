"""Without SUMO, backend='sumo' fails at once with the install hint (runs with or without
SUMO installed: a missing libsumo is simulated)."""

from __future__ import annotations

import importlib.util
import sys

import pytest

from svmix.registry import PRESETS
from svmix.backends import make_kernel


def test_missing_sumo_says_how_to_install(monkeypatch):
    real = importlib.util.find_spec

    def find_spec(name, *args, **kwargs):
        if name in ("libsumo", "sumo"):
            return None
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    monkeypatch.setitem(sys.modules, "libsumo", None)
    for mod in [m for m in sys.modules if m == "svmix.sumo" or m.startswith("svmix.sumo.")]:
        monkeypatch.delitem(sys.modules, mod)
    with pytest.raises(RuntimeError, match=r"pip install 'svmix\[sumo\]'"):
        make_kernel(PRESETS["figureeight1"], 1, 0, backend="sumo")


def test_importing_svmix_does_not_load_sumo():
    import subprocess
    code = ("import sys, svmix, svmix.sim.kernel; "
            "print('libsumo' in sys.modules, 'svmix.sumo' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("present,ok", [({"sumo", "traci"}, True), ({"sumo", "libsumo"}, True),
                                        ({"libsumo", "traci"}, False), ({"sumo"}, False)])
def test_sumo_counts_as_installed_with_either_client(monkeypatch, present, ok):
    """eclipse-sumo 1.8.0 ships no libsumo: SUMO with traci alone is an installed backend
    (svmix.sumo.client then speaks TraCI); SUMO without any client, or a client without
    SUMO, is not."""
    from svmix import backends
    real = importlib.util.find_spec

    def find_spec(name, *args, **kwargs):
        if name in ("libsumo", "sumo", "traci"):
            return object() if name in present else None
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    assert backends._sumo_installed() is ok
