"""The SUMO client module: libsumo (in-process, the default) or TraCI (the socket client).

Results differ between SUMO versions (1.8.0 and 1.28 drive Flow's networks differently), and the oldest one on PyPI,
eclipse-sumo 1.8.0, ships no libsumo: with only `traci` installed (or with
SVMIX_SUMO_CLIENT=traci) the backend speaks TraCI, 10-100x slower but the same calls. The
few calls that TraCI 1.8 lacks have fallbacks in sim.py (`HAS_COLLISIONS`, `HAS_PENDING`).
"""

from __future__ import annotations

import importlib
import importlib.util
import os

_CLIENT = None


def client():
    """The libsumo or traci module (imported once)."""
    global _CLIENT
    if _CLIENT is None:
        want = os.environ.get("SVMIX_SUMO_CLIENT", "")
        if want not in ("", "libsumo", "traci"):
            raise ValueError(f"SVMIX_SUMO_CLIENT={want!r} is invalid: must be libsumo or traci")
        name = want or ("libsumo" if importlib.util.find_spec("libsumo") else "traci")
        _CLIENT = importlib.import_module(name)
    return _CLIENT


def available() -> bool:
    return (importlib.util.find_spec("libsumo") is not None
            or importlib.util.find_spec("traci") is not None)
