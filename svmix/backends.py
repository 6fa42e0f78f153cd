"""The simulator backends, by name: which kernel class runs a scenario on which simulator.

This module sits above svmix.sim (the native kernels) and svmix.sumo (SUMO through libsumo):
it imports them, neither imports it, so the kernel interface (svmix.sim.kernel) never reaches
up into a backend. Backends load on first use, not when svmix is imported.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Callable

from .scenarios.base import Scenario, spec_of

__all__ = ["BACKENDS", "BackendUnavailable", "make_kernel", "check_backend", "register_backend"]

SUMO_HINT = "pip install 'svmix[sumo]' (eclipse-sumo and libsumo)"


class BackendUnavailable(RuntimeError):
    """The backend's optional dependencies are not installed (the message says what to
    install)."""


# name -> (is it installed?, factory(scenario, num_envs, seed) -> Kernel)
_REGISTRY: dict[str, tuple[Callable[[], bool], Callable]] = {}


def register_backend(name: str, factory: Callable, available: Callable[[], bool] = lambda: True
                     ) -> None:
    """Add a backend: ``factory(scenario, num_envs, seed)`` returns its kernel."""
    _REGISTRY[name] = (available, factory)


def _native(scenario: Scenario, num_envs: int, seed: int | None):
    return spec_of(scenario).native_kernel(scenario, num_envs, seed)


def _sumo_installed() -> bool:
    # SUMO itself (the eclipse-sumo wheel) and a client: libsumo, or traci alone (SUMO 1.8.0
    # ships no libsumo; svmix.sumo.client then speaks TraCI)
    have = lambda m: importlib.util.find_spec(m) is not None  # noqa: E731
    return have("sumo") and (have("libsumo") or have("traci"))


def _sumo(scenario: Scenario, num_envs: int, seed: int | None):
    try:
        sumo = importlib.import_module("svmix.sumo")
    except ImportError:
        raise BackendUnavailable(f"--backend sumo needs SUMO, which is not installed: "
                                 f"{SUMO_HINT}") from None
    return sumo.make_sumo_kernel(scenario, num_envs, seed)


register_backend("native", _native)
register_backend("sumo", _sumo, _sumo_installed)

#: The backends known when svmix was imported (``--backend`` choices).
BACKENDS = tuple(_REGISTRY)


def check_backend(backend: str) -> None:
    """Raise a one-line error now (before any work) if ``backend`` is unknown or not
    installed."""
    if backend not in _REGISTRY:
        raise ValueError(f"backend={backend!r} is unknown: must be one of {sorted(_REGISTRY)}")
    if not _REGISTRY[backend][0]():
        hint = SUMO_HINT if backend == "sumo" else "its optional dependencies"
        raise BackendUnavailable(f"--backend {backend} needs {backend.upper()}, which is not "
                                 f"installed: {hint}")


def make_kernel(scenario: Scenario, num_envs: int, seed: int | None = None,
                backend: str = "native"):
    """The kernel of ``backend`` for a scenario (see svmix.sim.kernel.Kernel)."""
    spec = spec_of(scenario)
    if backend == "sumo" and not spec.on_sumo:  # before asking whether SUMO is installed
        name = getattr(scenario, "name", type(scenario).__name__)
        raise ValueError(f"--backend sumo: {name} runs on the native backend only (the "
                         f"{spec.family} benchmarks have no SUMO network)")
    check_backend(backend)
    return _REGISTRY[backend][1](scenario, num_envs, seed)
