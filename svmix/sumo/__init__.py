"""SUMO backend: the native kernel's interface over libsumo (optional extra `svmix[sumo]`).

Importing this package is cheap: it only checks that libsumo is installed (raising ImportError
with the install hint otherwise); SUMO itself starts when a kernel is made.
"""

from __future__ import annotations

import importlib.util

if (importlib.util.find_spec("libsumo") is None and importlib.util.find_spec("traci") is None) \
        or importlib.util.find_spec("sumo") is None:
    raise ImportError("the SUMO backend needs eclipse-sumo and libsumo (or traci): "
                      "pip install 'svmix[sumo]'")

__all__ = ["make_sumo_kernel"]


def make_sumo_kernel(scenario, num_envs: int, seed: int | None = None):
    """A SumoKernel over `num_envs` SUMO simulations (one process each when num_envs > 1)."""
    from .kernel import SumoKernel
    return SumoKernel(scenario, num_envs, seed)
